"""The reducer form (default model): numbering, mounts at the feet, driveline, modal damping,
mesh damper, the shipped housing superelement and its file formats."""
import json
import math
import re
import shutil

import numpy as np
import pytest
import scipy.linalg

from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import parse_model, with_overrides
from reducer_fmu.structure import assembly
from reducer_fmu.structure.solid import superelement_lookup as superelement
from reducer_fmu.structure.bearing import Bearing
from reducer_fmu.structure.damping import modal_ratios
from reducer_fmu.structure.driveline import TorsionalSpring, chain_frequencies
from reducer_fmu.structure.modal import modal_analysis
from reducer_fmu.structure.solid.superelement_io import SuperelementError, read_superelement, write_superelement

from conftest import ROOT


@pytest.fixture(scope="module")
def model():
    """The reducer in its car (half shafts, wheels, tyres: the driveline these tests check)."""
    from reducer_fmu.model.schema import load_model
    return load_model(ROOT / "models" / "ev_reducer_vehicle.toml")


@pytest.fixture(scope="module")
def k_mesh(model):
    return assembly.mean_mesh_stiffness(model)


@pytest.fixture(scope="module")
def structure(model, k_mesh):
    return assembly.build_structure(model, k_mesh=k_mesh)


@pytest.fixture(scope="module")
def modes(structure):
    return modal_analysis(structure)


def test_numbering_and_interface(structure, model):
    n = model.structure.nodes_per_shaft
    se = structure.superelement
    assert structure.form == "reducer"
    np.testing.assert_array_equal(structure.seat_nodes, np.arange(2 * n, 2 * n + 4))
    assert [nd.kind for nd in se.nodes].count("mount") == 2 * model.housing.solid.bolts_per_side
    assert [nd.name for nd in se.of_kind("sensor")] == [s.name for s in model.sensors]
    # seat master nodes sit on the bearing centres; the outputs are the seats then the sensors
    np.testing.assert_allclose(structure.coordinates[structure.seat_nodes], assembly.seat_positions(model), atol=1e-12)
    names = [a for a, _ in structure.acc_outputs]
    assert names == list(assembly.SEAT_ORDER) + [s.name for s in model.sensors]
    # the superelement's DOFs are placed once each; the driveline has 3 DOF at the end
    assert np.unique(se.global_dofs).size == se.n_dof
    assert structure.dof_groups["driveline"].tolist() == [structure.n_dof - 3, structure.n_dof - 2,
                                                         structure.n_dof - 1]


def test_no_spring_grounds_a_seat_and_bearings_carry_no_torsion(structure, model):
    grounded = [e for e in structure.elements if isinstance(e, Bearing) and len(e.nodes) == 1]
    mount_nodes = set(structure.node_groups["housing"][4:].tolist())
    assert len(grounded) == 2 * model.housing.solid.bolts_per_side and {e.nodes[0] for e in grounded} == mount_nodes
    assert not {e.nodes[0] for e in grounded} & set(structure.seat_nodes.tolist())
    bearings = [e for e in structure.elements if isinstance(e, Bearing) and len(e.nodes) == 2]
    assert all(e.stiffness[5] == 0.0 for e in bearings)
    with pytest.raises(ModelError, match=r"\[bearings.input_left\].k_rr_nm_per_rad: must be 0 in the reducer form"):
        with_overrides(model, **{"bearings.input_left.k_rr_nm_per_rad": 100.0})


def test_reaction_torque_reaches_the_ground_through_the_mounts(structure, model):
    """Static torque T on the rotor: the tyres react T z2/z1, the mounts the rest, -T (z2/z1 + 1)."""
    g = structure.geometry
    rotor = int(structure.dof_groups["rotor"][0])
    f = np.zeros(structure.n_dof)
    T = 50.0
    f[rotor] = T
    q = np.linalg.solve(structure.K, f)
    mz, tyres = 0.0, 0.0
    for e in structure.elements:
        if isinstance(e, Bearing) and len(e.nodes) == 1:
            node = e.nodes[0]
            F = -np.asarray(e.stiffness) * q[6 * node:6 * node + 6]  # force of the spring on the housing
            x = structure.coordinates[node]
            mz += x[0] * F[1] - x[1] * F[0] + F[5]
        if isinstance(e, TorsionalSpring) and len(e.dofs) == 1:
            tyres += -e.k * q[e.dofs[0]]
    ratio = g.z2 / g.z1
    assert tyres == pytest.approx(T * ratio, rel=1e-9)  # same sense as T: the gear turns the other way
    # the output turns the other way, so the housing reacts input and output torque together
    assert mz == pytest.approx(-T * (ratio + 1.0), rel=1e-9)


def test_driveline_torsion_against_the_closed_form_chain(modes, model, k_mesh):
    """The 3 lowest modes against a 4-inertia chain (rotor, gear train, 2 wheels) with the shafts'
    torsional compliance in series, reflected to the pinion; no zero mode once mounted.

    For the chain to hold the mesh and bearings are made 1000 x stiffer (the housing between the
    seats still leaves 0.75 % on the rotor mode; in the default
    model the mesh, bearing and housing compliance between pinion and gear is about half
    the coupling's: the rotor mode is then 2.2 % below this chain, shown here too).
    """
    # the chain's differential is rigid on the gear (kind "vehicle_rigid_differential"), the
    # bearings stiff diagonal springs; the vehicle's own modes (the default fixture) stay below it
    raw = json.loads(json.dumps(model.raw))
    raw.pop("differential")
    raw["configuration"]["kind"] = "vehicle_rigid_differential"
    raw["driveline"].update(differential_mass_kg=3.0, differential_polar_inertia_kg_m2=0.008,
                            differential_diametral_inertia_kg_m2=0.006)
    raw["bearings"] = {b: {"kxx_n_per_m": 2e11, "kyy_n_per_m": 2e11, "kzz_n_per_m": 5e10, "k_thx_nm_per_rad": 2e7,
                           "k_thy_nm_per_rad": 2e7} for b in assembly.SEAT_ORDER}
    stiff = parse_model(raw, model.source)
    dl = stiff.driveline
    structure = assembly.build_structure(stiff, k_mesh=1e3 * k_mesh)
    f = modal_analysis(structure).frequencies_hz
    g = structure.geometry
    r = g.z1 / g.z2
    th = lambda node: 6 * node + 5  # noqa: E731
    n = model.structure.nodes_per_shaft
    M = structure.M
    # the gear train as one rigid torsional body: every shaft node's thz in the ratio
    psi = np.zeros(structure.n_dof)
    psi[[th(k) for k in range(n)]] = 1.0
    psi[[th(k) for k in range(n, 2 * n)]] = -r
    J_train = psi @ M @ psi
    # series compliances: input shaft (node 0 -> pinion) and output shaft (gear -> each end)

    def shaft_k(shaft, z0, z1):
        from reducer_fmu.structure.beam_section import section_properties

        G = shaft.E / (2 * (1 + shaft.nu))
        c = 0.0
        b = shaft.section_bounds
        for i in range(len(b) - 1):
            lo, hi = max(b[i], min(z0, z1)), min(b[i + 1], max(z0, z1))
            if hi > lo:
                c += (hi - lo) / (G * float(section_properties(shaft.section_D[i], shaft.section_d[i])[2]))
        return 1.0 / c

    si, so = model.shafts.input, model.shafts.output
    k_in = 1.0 / (1.0 / dl.coupling_stiffness + 1.0 / shaft_k(si, 0.0, si.gear_position))
    k_out_l = 1.0 / (1.0 / dl.half_shaft_stiffness + 1.0 / shaft_k(so, 0.0, so.gear_position))
    k_out_r = 1.0 / (1.0 / dl.half_shaft_stiffness + 1.0 / shaft_k(so, so.gear_position, so.length))
    chain = chain_frequencies([dl.rotor_inertia, J_train, dl.wheel_inertia * r**2, dl.wheel_inertia * r**2],
                              [(0, 1, k_in), (1, 2, k_out_l * r**2), (1, 3, k_out_r * r**2),
                               (2, None, dl.tyre_stiffness * r**2), (3, None, dl.tyre_stiffness * r**2)])
    print("stiff model", np.round(f[:3], 3), "chain", np.round(chain[:3], 3), "default model",
          np.round(modes.frequencies_hz[:3], 3))
    assert modes.frequencies_hz[0] > 1.0  # mounted and grounded through the tyres: no zero-frequency mode
    np.testing.assert_allclose(f[:3], chain[:3], rtol=1e-2)  # 0.75 %: the housing between the seats
    assert modes.frequencies_hz[0] < f[0]
    assert all(d.startswith("driveline torsion") for d in modes.descriptions[:3])
    # and the two-inertia closed form of the element alone
    J1, J2, k = 0.03, 0.01, 3e4
    f2 = chain_frequencies([J1, J2], [(0, 1, k)])
    assert f2[0] == pytest.approx(0.0, abs=1e-6)
    assert f2[1] == pytest.approx(math.sqrt(k * (J1 + J2) / (J1 * J2)) / (2 * math.pi), rel=1e-12)


def test_modal_damping_ratios_of_the_assembled_model_are_the_requested_ones(model, k_mesh):
    """Band table: the damped eigenvalues of (M, C_s, K) have exactly the requested ratio per band."""
    m = parse_model({**json.loads(json.dumps(model.raw)),
                     "damping": {"model": "modal", "modal_ratio": 0.02, "mesh_damping_ratio": 0.07,
                                 "bands": {"upper_frequency_hz": [200.0, 3000.0, 1e9],
                                           "ratio": [0.06, 0.02, 0.03]}}}, model.source)
    st = assembly.build_structure(m, k_mesh=k_mesh)
    C_s = st.C - st.C_mesh  # structural part only
    n = st.n_dof
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(st.M, st.K), -np.linalg.solve(st.M, C_s)]])
    lam = scipy.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-6]
    wn = np.abs(lam)
    order = np.argsort(wn)
    zeta = -lam.real[order] / wn[order]
    f = wn[order] / (2 * math.pi)
    wanted = modal_ratios(m.damping, f)
    np.testing.assert_allclose(zeta, wanted, atol=1e-8)
    assert set(np.round(wanted, 6)) == {0.06, 0.02, 0.03}
    # the time integration's ratios: the requested ones plus the mesh damper's diagonal share
    from reducer_fmu.dynamics.modal_model import modal_damping_ratios

    res = modal_analysis(st)
    z_all = modal_damping_ratios(st, res)
    w = np.sqrt(res.omega2)
    z_mesh = np.einsum("im,ij,jm->m", res.Phi, st.C_mesh, res.Phi) / (2 * w)
    np.testing.assert_allclose(z_all - z_mesh, modal_ratios(m.damping, res.frequencies_hz), atol=1e-9)


def test_mesh_damper_uses_the_whole_gear_bodies(structure, model):
    """eq. 32 with J_i = blank + the shaft inside it: the integral pinion's core is in (issue 14)."""
    from reducer_fmu.structure.gear import annulus
    from reducer_fmu.structure.mesh import mesh_damping

    g = structure.geometry
    pin_rim = annulus(model.gear_blanks.pinion.rim_inner_d / 2, g.r1, g.b, model.material.rho).polar
    core = annulus(0.0, model.shafts.input.section_D[2] / 2, g.b, model.shafts.input.rho).polar
    J1 = pin_rim + core
    assert 2.5 < J1 / pin_rim < 3.5
    gb = model.gear_blanks.gear
    from reducer_fmu.structure.gear import blank_properties

    blank = blank_properties(g.r2, g.b, gb.rim_inner_d / 2, gb.web_width, gb.hub_outer_d / 2, gb.hub_width,
                             gb.bore_d / 2, model.material.rho).polar
    seat = annulus(0.0, model.shafts.output.section_D[2] / 2, max(g.b, gb.hub_width), model.shafts.output.rho).polar
    J2 = blank + seat + model.driveline.differential_polar
    c_t = mesh_damping(structure.k_mesh_transverse, J1 / g.rb1**2, J2 / g.rb2**2, model.damping.zeta_m)
    assert structure.mesh.c == pytest.approx(c_t / math.cos(g.beta_b) ** 2, rel=1e-12)


def test_mount_stiffness_moves_no_seat_directly(model, k_mesh, structure):
    """Halving the mounts changes the modes (they are real springs) but the seats are not grounded."""
    soft = assembly.build_structure(with_overrides(model, **{
        "mounts.translational_stiffness_n_per_m": [v / 2 for v in model.raw["mounts"]["translational_stiffness_n_per_m"]]}),
        k_mesh=k_mesh)
    # the bearings' stiffness follows their static load, which the mounts change a little: compare
    # the structure without them
    K0, K1 = structure.static.K_nb, soft.static.K_nb
    seats = [6 * s + i for s in structure.seat_nodes for i in range(6)]
    np.testing.assert_array_equal(K0[np.ix_(seats, seats)], K1[np.ix_(seats, seats)])
    assert not np.array_equal(K0, K1)


# --------------------------------------------------------------------- superelement
def _mesh_mass_properties(points, tets, rho):
    """(mass, centre, inertia about it) of a straight-tet mesh, each tet of density ``rho[t]``:
    per tet, int dV = V, int x dV = V mean(x_a), int x x^T dV = V/20 (sum x_a x_a^T + s s^T)
    with s = sum x_a (the exact moments of a tetrahedron)."""
    X = np.asarray(points)[np.asarray(tets)]  # (T, 4, 3)
    V = np.abs(np.linalg.det(X[:, 1:] - X[:, :1])) / 6.0
    w = rho * V
    s = X.sum(axis=1)
    mass = w.sum()
    cg = (w[:, None] * s).sum(axis=0) / 4.0 / mass
    second = np.einsum("t,tai,taj->ij", w, X, X) / 20.0 + np.einsum("t,ti,tj->ij", w, s, s) / 20.0
    second_c = second - mass * np.outer(cg, cg)  # int rho (x - c)(x - c)^T dV
    return mass, cg, np.trace(second_c) * np.eye(3) - second_c


@pytest.mark.slow
def test_shipped_superelement_is_what_the_builder_makes(model):
    """The shipped file's hash is the default model's input hash (geometry, mesh size, couplings,
    sensors, reduction, and the build code), and a spot check: the mass properties of its
    rigid-body motion equal the mesh's, integrated in closed form over its straight tetrahedra
    (the consistent quadratic-tet mass matrix integrates a rigid motion's kinetic energy exactly;
    gmsh re-meshes the geometry here)."""
    from reducer_fmu.structure.solid import solid_fe
    from reducer_fmu.structure.solid.housing_solid import HOUSING, mesh_housing

    path = ROOT / "models" / model.housing.superelement_file
    se = read_superelement(path)
    assert se.input_hash == superelement.solid_input_hash(model), (
        f"{path} is stale: refresh it with `reducer housing {ROOT / 'models' / 'ev_reducer.toml'} --write-shipped`")
    geom = superelement.solid_geometry(model)
    points, tets, material = mesh_housing(geom)
    assert (points.shape[0], tets.shape[0]) == (se.info["n_vertices"], se.info["n_tetrahedra"])
    mass, cg, inertia = _mesh_mass_properties(points, tets, np.where(material == HOUSING, se.rho_ref,
                                                                           model.housing.solid.ring_rho))
    R = np.zeros((se.n_dof, 6))
    row = 0
    for nd in se.nodes:
        R[row:row + nd.n_dof] = solid_fe.rigid_modes(np.repeat([nd.xyz], nd.n_dof, axis=0),
                                                     np.arange(nd.n_dof) % 3, np.zeros(3))[:nd.n_dof]
        if nd.n_dof == 6:
            R[row + 3:row + 6] = np.hstack([np.zeros((3, 3)), np.eye(3)])
        row += nd.n_dof
    m_r, cg_r, inertia_r = solid_fe.mass_properties_of(R.T @ se.M @ R)
    assert m_r == pytest.approx(mass, rel=1e-9)
    np.testing.assert_allclose(cg_r, cg, atol=1e-9)
    print("mass", m_r, mass, "inertia diff", np.abs(inertia_r - inertia).max() / np.abs(inertia).max())
    np.testing.assert_allclose(inertia_r, inertia, rtol=1e-7, atol=1e-9 * np.abs(inertia).max())
    assert np.abs(se.K @ R).max() < 1e-6 * np.abs(se.K).max()  # free-free: rigid motions cost nothing
    assert se.top_fixed_interface_hz >= 1.5 * 20000.0


@pytest.fixture(scope="module")
def superelement_w2(structure):
    """The built-in superelement's free-free eigenvalues (rad2/s2), once for the three formats."""
    return scipy.linalg.eigvalsh(structure.superelement.K, structure.superelement.M)


@pytest.mark.parametrize("fmt", ["npz", "mtx", "op4"])
def test_superelement_file_round_trip_gives_the_same_modes(structure, modes, superelement_w2, model, k_mesh,
                                                           tmp_path, fmt):
    se = structure.superelement
    files = write_superelement(se, tmp_path / f"housing.{fmt}")
    back = read_superelement(files[0], files[1] if fmt == "mtx" else None)
    w0 = superelement_w2
    w1 = scipy.linalg.eigvalsh(back.K, back.M)
    np.testing.assert_allclose(w1[6:], w0[6:], rtol=1e-9)
    assert [n.name for n in back.nodes] == [n.name for n in se.nodes] and back.n_modal == se.n_modal
    # used as a file housing, the reducer gives the same modes as the built-in one
    raw = json.loads(json.dumps(model.raw))
    raw["housing"] = {"source": "file", "stiffness_file": files[0].name,
                      "mass_file": files[1].name if fmt == "mtx" else "", "youngs_modulus_pa": model.housing.E,
                      "poisson_ratio": model.housing.nu, "density_kg_per_m3": model.housing.rho,
                      "reduction": "craig_bampton"}
    st = assembly.build_structure(parse_model(raw, str(tmp_path / "model.toml")), k_mesh=k_mesh)
    f0 = modes.frequencies_hz[:40]  # modal_analysis(structure), computed once for the module
    np.testing.assert_allclose(modal_analysis(st).frequencies_hz[:40], f0, rtol=1e-8)


def test_malformed_superelement_files_give_clear_errors(structure, tmp_path):
    se = structure.superelement
    npz = write_superelement(se, tmp_path / "good.npz")[0]
    data = dict(np.load(npz))
    bad = dict(data, K=data["K"][:-1, :-1])
    np.savez(tmp_path / "size.npz", **bad)
    with pytest.raises(SuperelementError, match=r"size\.npz: housing stiffness K must be"):
        read_superelement(tmp_path / "size.npz")
    K = data["K"].copy()
    K[0, 1] += 1e-3 * np.abs(K).max()
    np.savez(tmp_path / "asym.npz", **dict(data, K=K))
    with pytest.raises(SuperelementError, match=r"asym\.npz: housing stiffness K is not symmetric"):
        read_superelement(tmp_path / "asym.npz")
    np.savez(tmp_path / "nomap.npz", K=data["K"], M=data["M"])
    with pytest.raises(SuperelementError, match=r"nomap\.npz: missing array\(s\) n_modal, node_kinds"):
        read_superelement(tmp_path / "nomap.npz")
    files = write_superelement(se, tmp_path / "h.op4")
    files[1].unlink()  # the interface map
    with pytest.raises(SuperelementError, match=r"h\.interface\.json: missing interface map"):
        read_superelement(files[0])
    shutil.copy(npz, tmp_path / "x.dat")
    with pytest.raises(SuperelementError, match=r"x\.dat: unsupported superelement file"):
        read_superelement(tmp_path / "x.dat")
    names = [str(n) for n in data["node_names"]]
    names[0] = "somewhere"
    np.savez(tmp_path / "noseat.npz", **dict(data, node_names=np.array(names)))
    with pytest.raises(SuperelementError, match=r"noseat\.npz: interface map has no seat node\(s\) input_left"):
        read_superelement(tmp_path / "noseat.npz")


def test_housing_rescales_exactly_with_modulus_and_density(model, k_mesh, structure):
    """E x 1.1 and rho x 0.9: no new FE solve (same hash), K x 1.1 and M x 0.9 exactly."""
    m2 = with_overrides(model, **{"housing.youngs_modulus_pa": 1.1 * model.raw["housing"]["youngs_modulus_pa"],
                                  "housing.density_kg_per_m3": 0.9 * model.raw["housing"]["density_kg_per_m3"]})
    assert superelement.solid_input_hash(m2) == superelement.solid_input_hash(model)
    se0, se1 = structure.superelement, superelement.housing_superelement(m2)
    np.testing.assert_allclose(se1.K, 1.1 * se0.K, rtol=1e-14, atol=0)
    np.testing.assert_allclose(se1.M, 0.9 * se0.M, rtol=1e-14, atol=0)


def _synthetic_superelement(n_modal=3):
    """4 seats (24 DOF) + ``n_modal`` fixed-interface modes: M_qq = I, K_qq = diag(w^2)."""
    from reducer_fmu.structure.solid.superelement import InterfaceNode, Superelement

    rng = np.random.default_rng(1)
    n = 24 + n_modal
    A = rng.standard_normal((n, n))
    K, M = A @ A.T + n * np.eye(n), np.eye(n) + 0.01 * (A + A.T)
    w = 2 * math.pi * np.array([3000.0, 5000.0, 8000.0])[:n_modal]
    K[24:, 24:], M[24:, 24:] = np.diag(w ** 2), np.eye(n_modal)
    nodes = tuple(InterfaceNode(s, "seat", (0.0, 0.0, 0.01 * i), 6) for i, s in enumerate(
        ("input_left", "input_right", "output_left", "output_right")))
    return Superelement(K=K, M=M, nodes=nodes, n_modal=n_modal, reduction="craig_bampton", omega_fixed=w,
                        E_ref=70e9, rho_ref=2700.0)


def test_rescaled_fixed_interface_frequencies_go_as_sqrt_e_over_rho():
    """omega = sqrt(k/m) with k ~ E and m ~ rho: 4 E doubles them, 4 rho halves them, and they stay
    the square roots of the rescaled modal block's diag(K_qq) / diag(M_qq)."""
    se = _synthetic_superelement()
    for E, rho, factor in ((4 * 70e9, 2700.0, 2.0), (70e9, 4 * 2700.0, 0.5)):
        r = se.rescaled(E, rho)
        np.testing.assert_allclose(r.omega_fixed, factor * se.omega_fixed, rtol=1e-14)
        q = slice(24, None)
        np.testing.assert_allclose(r.omega_fixed, np.sqrt(np.diag(r.K[q, q]) / np.diag(r.M[q, q])), rtol=1e-14)
        assert r.top_fixed_interface_hz == pytest.approx(factor * 8000.0)


def test_modes_and_housing_commands_describe_both_kinds_of_modes(tmp_path, capsys):
    from harness.cli import main

    assert main(["modes", str(ROOT / "models" / "ev_reducer.toml"), "-n", "30"]) == 0
    text = capsys.readouterr().out
    assert "reducer form" in text
    n_dof = int(re.search(r"(\d+) DOF", text).group(1))
    for kind in ("driveline torsion", "output shaft axial", "shaft bending",
                 "housing wall", "housing on mounts", "the housing alone on its mounts"):
        assert kind in text, kind
    assert main(["housing", str(ROOT / "models" / "ev_reducer.toml"), "--export", str(tmp_path / "h.op4"),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["modal_coordinates"] == 280 and not summary["built_now"]
    kinds = [n["kind"] for n in summary["interface"]]
    assert kinds.count("sensor") == 2 and kinds.count("mount") == 6  # the flange's 2 x 3 bolts
    # the bench's DOFs: 2 x 13 shaft nodes, 6 per seat and bolt node, 3 per sensor, the housing's
    # modal coordinates, and 2 driveline angles (rotor, load machine)
    assert n_dof == 2 * 13 * 6 + 6 * (kinds.count("seat") + kinds.count("mount")) + 3 * 2 \
        + summary["modal_coordinates"] + 2
    seats = summary["seat_point_stiffness"]
    assert sorted(seats) == sorted(n["name"] for n in summary["interface"] if n["kind"] == "seat")
    assert all(sorted(k) == ["axial", "radial_x", "radial_y", "tilt_x", "tilt_y"] and min(k.values()) > 0
               for k in seats.values())
    assert (tmp_path / "h.op4").exists() and (tmp_path / "h.interface.json").exists()


@pytest.mark.slow
def test_the_study_form_runs_through_the_fmu(tmp_path):
    """The study's 180-DOF form builds an FMU with the 12 seat outputs and runs in fmpy."""
    import subprocess
    import sys

    from reducer_fmu.fmu.build import build_fmu

    fmu = build_fmu(ROOT / "models" / "ev_reducer_study.toml", tmp_path)
    code = ("import fmpy, numpy as np; "
            f"r = fmpy.simulate_fmu({str(fmu)!r}, stop_time=0.01, output_interval=5e-5, "
            "start_values={'motor_speed': 300.0, 'motor_torque': 50.0}); "
            "print(len([n for n in r.dtype.names if n.startswith('housing.')]), r['time'][-1], "
            "float(np.abs(r['housing.output_right.ay']).max()))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]  # a normal interpreter exit, no abort
    out = proc.stdout.split()
    assert int(out[0]) == 12 and float(out[1]) == pytest.approx(0.01) and float(out[2]) > 0.0
