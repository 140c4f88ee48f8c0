"""Global structural model (eqs. 27-38): size, numbering, symmetry, rigid-body content, mass, damping."""
import json
import math

import numpy as np
import pytest
import scipy.linalg

from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import parse_model, with_overrides
from reducer_fmu.structure import assembly
from reducer_fmu.structure import mesh_stiffness
from reducer_fmu.structure import damping
from reducer_fmu.structure.gear import blank_properties
from reducer_fmu.structure.frame_housing import parametric_housing



@pytest.fixture(scope="session")
def model(study_model):
    """These tests are of the study's 180-DOF form (models/ev_reducer_study.toml)."""
    return study_model

@pytest.fixture(scope="module")
def k_mesh(model):
    return assembly.mean_mesh_stiffness(model)


@pytest.fixture(scope="module")
def structure(model, k_mesh):
    return assembly.build_structure(model, k_mesh=k_mesh)


@pytest.fixture(scope="module")
def free(model, k_mesh):
    return assembly.build_structure(model, k_mesh=k_mesh, mounts=False)


def _rigid_motion(s, u, w):
    """Global DOF vector of a small rigid motion (translation u, rotation w about the origin)."""
    X = s.coordinates
    q = np.zeros((X.shape[0], 6))
    q[:, :3] = u + np.cross(w, X)
    q[:, 3:] = w
    return q.ravel()


def _freq(s):
    w2 = scipy.linalg.eigvalsh(s.K, s.M)
    return np.sign(w2) * np.sqrt(np.abs(w2)) / (2 * math.pi), w2


def test_default_model_has_180_dof_and_documented_numbering(structure, model):
    n = model.structure.nodes_per_shaft
    assert n == 13 and structure.n_dof == 180
    np.testing.assert_array_equal(structure.node_groups["input shaft"], np.arange(13))
    np.testing.assert_array_equal(structure.node_groups["output shaft"], np.arange(13, 26))
    np.testing.assert_array_equal(structure.seat_nodes, [26, 27, 28, 29])
    X = structure.coordinates
    # shafts along z with the gear planes at z = 0, output shaft one centre distance away
    assert np.allclose(X[:13, :2], 0.0)
    assert np.allclose(np.linalg.norm(X[13:26, :2], axis=1), structure.geometry.a)
    assert X[structure.pinion_node, 2] == pytest.approx(0.0, abs=1e-12)
    assert X[structure.gear_node, 2] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(X[:13, 2]) > 0) and np.all(np.diff(X[13:26, 2]) > 0)
    # every bearing node sits on its seat
    np.testing.assert_allclose(X[structure.bearing_nodes], X[structure.seat_nodes], atol=1e-12)
    assert structure.dof(27, "thz") == 167
    # the mesh couples only the two gear nodes
    nz = np.flatnonzero(np.abs(structure.K_mesh).sum(axis=0))
    assert set(nz // 6) == {structure.pinion_node, structure.gear_node}


def test_matrices_symmetric_and_mass_positive_definite(structure):
    for A in (structure.M, structure.K, structure.C):
        np.testing.assert_allclose(A, A.T, rtol=0, atol=1e-12 * np.abs(A).max())
    assert np.linalg.eigvalsh(structure.M).min() > 0


def test_mounted_model_has_no_zero_frequency_mode(structure):
    f, w2 = _freq(structure)
    assert w2.min() > 0
    # a bolted gearbox: the first mode a few hundred Hz, not a rigid-body artefact
    assert 100.0 < f[0] < 2000.0


def test_free_model_has_exactly_the_six_rigid_body_modes(free):
    """Unmounted, with the bearings' k_rr > 0 (default model): the whole reducer moves rigidly
    in 6 ways; the gear train's own rotation is restrained by k_rr, so no 7th zero mode."""
    f, w2 = _freq(free)
    rigid = np.abs(w2) < 1e-10 * w2.max()
    assert rigid.sum() == 6
    assert f[6] > 100.0
    # and the 6 rigid motions are exact null vectors of K
    for u, w in ((np.eye(3)[i], np.zeros(3)) for i in range(3)):
        q = _rigid_motion(free, u, w)
        assert np.linalg.norm(free.K @ q) < 1e-9 * np.abs(free.K).max() * np.linalg.norm(q)
    for i in range(3):
        q = _rigid_motion(free, np.zeros(3), np.eye(3)[i])
        assert np.linalg.norm(free.K @ q) < 1e-9 * np.abs(free.K).max() * np.linalg.norm(q)


def test_free_model_without_k_rr_adds_the_drivetrain_rotation(model, k_mesh):
    """k_rr = 0 on all four bearings: 7 zero modes, the 7th being the geared rotation
    theta_out = -theta_in z1/z2 of both whole shafts (the mesh's only null torsion)."""
    over = {f"bearings.{b}.k_rr_nm_per_rad": 0.0 for b in assembly.SEAT_ORDER}
    m0 = with_overrides(model, **over)
    s = assembly.build_structure(m0, k_mesh=k_mesh, mounts=False)
    _, w2 = _freq(s)
    assert (np.abs(w2) < 1e-10 * w2.max()).sum() == 7
    q = np.zeros(s.n_dof)
    g = s.geometry
    q[6 * s.node_groups["input shaft"] + 5] = 1.0
    q[6 * s.node_groups["output shaft"] + 5] = -g.z1 / g.z2
    assert np.linalg.norm(s.K @ q) < 1e-9 * np.abs(s.K).max()
    # the wrong sense closes the mesh by 2 rb1 per radian: only the mesh spring is strained
    q[6 * s.node_groups["output shaft"] + 5] = +g.z1 / g.z2
    assert q @ s.K @ q == pytest.approx(k_mesh * (2 * g.rb1) ** 2, rel=1e-9)
    # mounted but still without k_rr: exactly that one zero mode remains
    sm = assembly.build_structure(m0, k_mesh=k_mesh)
    _, w2m = _freq(sm)
    assert (np.abs(w2m) < 1e-10 * w2m.max()).sum() == 1


def test_rigid_translation_mass_is_the_sum_of_the_parts(model, free):
    """u^T M u for a unit translation = shafts + gear blanks + housing (Guyan keeps rigid-body mass)."""
    shafts = 0.0
    for sh in (model.shafts.input, model.shafts.output):
        b = np.diff(sh.section_bounds)
        D, d = np.array(sh.section_D), np.array(sh.section_d)
        shafts += sh.rho * math.pi / 4 * np.sum((D**2 - d**2) * b)
    g = free.geometry
    blanks = 0.0
    for gb, r in ((model.gear_blanks.pinion, g.r1), (model.gear_blanks.gear, g.r2)):
        blanks += blank_properties(r, g.b, gb.rim_inner_d / 2, gb.web_width, gb.hub_outer_d / 2,
                                   gb.hub_width, gb.bore_d / 2, model.material.rho).mass + gb.added_mass
    _, _, _, fe = parametric_housing(assembly.seat_positions(model), assembly.housing_params(model.housing))
    total = shafts + blanks + fe.total_mass
    for i in range(3):
        q = _rigid_motion(free, np.eye(3)[i], np.zeros(3))
        assert q @ free.M @ q == pytest.approx(total, rel=1e-9)


def test_damping_is_rayleigh_on_the_structure_plus_mesh(model, structure):
    alpha, beta = structure.rayleigh
    d = model.damping
    # the two target ratios are met by zeta(w) = alpha / (2 w) + beta w / 2
    for z, w in ((d.ratio_1, d.omega_1), (d.ratio_2, d.omega_2)):
        assert alpha / (2 * w) + beta * w / 2 == pytest.approx(z, rel=1e-12)
    C_expected = alpha * structure.M + beta * (structure.K - structure.K_mesh) + structure.C_mesh
    np.testing.assert_allclose(structure.C, C_expected, rtol=0, atol=1e-9 * np.abs(C_expected).max())
    assert np.abs(structure.C_mesh).max() > 0
    # equal ratios: the textbook closed form alpha = 2 z w1 w2 / (w1 + w2), beta = 2 z / (w1 + w2)
    a2, b2 = damping.rayleigh_coefficients(0.02, 300.0, 0.02, 5000.0)
    assert a2 == pytest.approx(2 * 0.02 * 300.0 * 5000.0 / 5300.0, rel=1e-12)
    assert b2 == pytest.approx(2 * 0.02 / 5300.0, rel=1e-12)


def test_mean_mesh_stiffness_is_in_the_expected_range(k_mesh, model, geometry):
    """method.md section 1: ~3.2e8 (ISO) to ~3.9e8 N/m (potential energy, transverse pair)."""
    from reducer_fmu.excitation import stiffness

    assert 2.8e8 < k_mesh < 5.1e8
    phi = mesh_stiffness.mesh_cycle_angles(geometry, 8)
    assert phi[-1] < geometry.mesh_angle and phi[1] == pytest.approx(geometry.mesh_angle / 8)
    km, _, _ = stiffness.mesh_stiffness(geometry, model.material, mesh_stiffness.mesh_cycle_angles(
        geometry, model.numerics.positions_per_mesh_cycle), model.numerics.slices,
        n_quad=model.numerics.quadrature_points)
    assert k_mesh == pytest.approx(km.mean(), rel=1e-12)


def test_housing_from_files_gives_the_same_model(model, k_mesh, structure, tmp_path):
    """[housing] source = "file" reads the 24 x 24 matrices (paths relative to the model file)."""
    K_h, M_h, _, _ = parametric_housing(assembly.seat_positions(model), assembly.housing_params(model.housing))
    np.savez(tmp_path / "housing.npz", K=K_h, M=M_h)
    raw = json.loads(json.dumps(model.raw))
    raw["housing"]["source"] = "file"
    raw["housing"]["stiffness_file"] = "housing.npz"
    m2 = parse_model(raw, str(tmp_path / "model.toml"))
    s2 = assembly.build_structure(m2, k_mesh=k_mesh)
    np.testing.assert_allclose(s2.K, structure.K, rtol=0, atol=1e-12 * np.abs(structure.K).max())
    np.testing.assert_allclose(s2.M, structure.M, rtol=0, atol=1e-12 * np.abs(structure.M).max())


def test_structure_tables_are_validated(model):
    with pytest.raises(ModelError, match=r"\[shafts.input\].section_bounds_mm: must run from 0 to length_mm"):
        with_overrides(model, **{"shafts.input.length_mm": 170.0})
    with pytest.raises(ModelError, match=r"\[shafts.output\].bearing_positions_mm"):
        with_overrides(model, **{"shafts.output.bearing_positions_mm": [130.0, 40.0]})
    with pytest.raises(ModelError, match=r"\[damping\].mesh_damping_ratio: must be <= 0.17"):
        with_overrides(model, **{"damping.mesh_damping_ratio": 0.2})
    with pytest.raises(ModelError, match=r"\[gear_blanks.gear\]: need bore <= hub outer"):
        with_overrides(model, **{"gear_blanks.gear.hub_outer_diameter_mm": 40.0})
