"""Forced response (eqs. 38-42): exact sub-stepping, modal vs full-DOF, limits, inputs, determinism."""
import math

import numpy as np
import pytest
import scipy.linalg

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.model.schema import with_overrides
from reducer_fmu.model.units import RPM
from reducer_fmu.structure.assembly import build_structure
from reducer_fmu.dynamics.integrators import exact_coefficients, exact_step



@pytest.fixture(scope="module")
def small_tables(model):
    return excitation.build_tables(model, torques=[25.0, 50.0, 100.0],
                                   speeds=[500 * RPM, 3000 * RPM, 6000 * RPM])


@pytest.fixture(scope="module")
def structure(model):
    return build_structure(model)


@pytest.fixture(scope="module")
def dm(model, small_tables, structure):
    return dynamics.build_dynamic_model(model, small_tables, structure=structure, mesh_model="linear")


@pytest.fixture(scope="module")
def dm_te(model, small_tables, structure):
    """The transmission-error channel alone (the tests of its closed forms)."""
    return dynamics.build_dynamic_model(model, small_tables, structure=structure, channels=("te",), mesh_model="linear")


def test_collapsed_substeps_equal_a_loop_of_exact_foh_steps(dm):
    # every excitation column (TE, load centre, 3 friction columns) through the one matrix
    h = 5e-5
    prop = dynamics.propagator(dm, h)
    assert prop.m > 1 and dm.n_x == 4
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=2 * dm.n_modes) * 1e-9
    u = rng.normal(size=(1 + dm.n_x, prop.m + 1)) * np.array([1e-7, 1.0, 10.0, 0.1, 0.1])[:, None]
    new = prop.G @ np.concatenate((x0, u.ravel()))
    gammas = np.vstack([dm.gamma, dm.x_gamma])  # (columns, modes)
    c = exact_coefficients(dm.omega, dm.zeta, h / prop.m, hold="foh")
    x = x0.reshape(2, -1)
    for j in range(prop.m):
        x = exact_step(c, x, u[:, j] @ gammas, u[:, j + 1] @ gammas)
    np.testing.assert_allclose(new, x.ravel(), rtol=1e-10, atol=1e-12 * np.abs(x).max())


def test_modal_sum_converges_to_full_dof_frequency_response(study_model, small_tables):
    # harmonic mesh excitation at 2 kHz: full-DOF (K - w^2 M + i w C)^-1 F against the modal sum
    # (the study form: all its modes can be kept; a Craig-Bampton housing bounds the cut-off)
    model = study_model
    st = build_structure(model)
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    w = 2 * math.pi * 2000.0
    q_full = scipy.linalg.solve(st.K - w**2 * st.M + 1j * w * st.C, V)
    seat = st.dof(st.seat_nodes[3], "y")
    errors = []
    for cutoff in (3e3, 8e3, 2e4, 1e6):
        d = dynamics.build_dynamic_model(model, small_tables, cutoff_hz=cutoff, structure=st, mesh_model="linear")
        Phi_rows = d.phi_out[3 * 3 + 1]  # output_right y
        modal = Phi_rows * d.v_modes / (d.omega**2 - w**2 + 2j * d.zeta * d.omega * w)
        errors.append(abs(modal.sum() - q_full[seat]) / abs(q_full[seat]))
    assert errors[-1] < 0.02  # all modes: only the modal-damping (diagonal) approximation is left
    assert errors[0] > errors[2] > errors[-1] * 0.999


def test_residual_compliance_makes_the_static_mesh_approach_exact(dm, structure):
    st = structure
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    full = V @ np.linalg.solve(st.K, V)
    assert np.sum(dm.v_modes**2 / dm.omega**2) + dm.r_mesh == pytest.approx(full, rel=1e-10)
    assert dm.r_mesh > 0


def test_constant_ste_gives_static_mesh_force_and_no_vibration(model, small_tables, structure):
    flat = dict(small_tables)
    flat["ste"] = np.broadcast_to(small_tables["ste"].mean(axis=0), small_tables["ste"].shape).copy()
    d = dynamics.build_dynamic_model(model, flat, structure=structure, channels=("te",), mesh_model="linear")
    _, y, _ = dynamics.simulate(d, np.full(400, 3000 * RPM), 50.0, 5e-5)
    p_n = 50.0 / (d.rb1 * d.cos_beta_b)
    np.testing.assert_allclose(y[:, d.output_names.index("mesh_force")], p_n, rtol=1e-12)
    assert np.abs(y[:, :d.n_acc]).max() < 1e-15  # rounding of the angle mean only (m/s2)


def test_quasi_static_limit_follows_the_static_deflection(dm_te, structure):
    # at a crawl the structure follows the excitation statically: the dynamic approach is
    # k_n e_n V^T K^-1 V (modal part plus residual) and the DTE the STE seen through it
    st = structure
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    flex = V @ np.linalg.solve(st.K, V)
    dm = dm_te
    speed = 0.5 * RPM
    _, y, _ = dynamics.simulate(dm, np.full(200, speed), 50.0, 1e-3)
    N = dm.output_names
    ste = y[:, N.index("ste")]
    ste_mean = dynamics.mean_ste(dm, 50.0, speed)
    e_n = dm.cos_beta_b * (ste - ste_mean)
    delta = (y[:, N.index("dte")] - ste_mean) * dm.cos_beta_b
    np.testing.assert_allclose(delta, dm.k_n * flex * e_n, rtol=1e-3, atol=1e-4 * np.abs(e_n).max() * dm.k_n * flex)


def test_ideal_teeth_vibrate_at_mesh_orders(model, structure):
    ideal = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0})
    tab = excitation.build_tables(ideal, torques=[25.0, 100.0], speeds=[3000 * RPM, 5000 * RPM])
    d = dynamics.build_dynamic_model(ideal, tab, structure=structure, mesh_model="linear")
    rpm, h, n = 4000.0, 5e-5, 8192
    _, y, _ = dynamics.simulate(d, np.full(n, rpm * RPM), 50.0, h)
    acc = y[n // 4:, d.output_names.index("housing.output_right.ay")]
    spec = np.abs(np.fft.rfft(acc * np.hanning(len(acc))))
    f = np.fft.rfftfreq(len(acc), h)
    orders = f / (rpm / 60.0)
    top = orders[np.argsort(spec)[-3:]]
    # the three largest lines sit on multiples of the mesh order 23 (within the bin width)
    width = (1 / (len(acc) * h)) / (rpm / 60.0)
    assert np.all(np.abs(top / 23 - np.round(top / 23)) * 23 <= 1.5 * width), top


def test_bad_inputs_raise_input_error(dm):
    prop = dynamics.propagator(dm, 5e-5)
    st = dynamics.initial_state(dm, 100.0, 50.0)
    for speed, torque, msg in ((float("nan"), 50.0, "motor_speed is not finite"),
                               (100.0, float("inf"), "motor_torque is not finite"),
                               (-1.0, 50.0, "negative"),
                               (7000 * RPM, 50.0, "above the excitation tables"),
                               (100.0, -5.0, "nonlinear mesh"),  # the coast flank, below the tables' |T|
                               (100.0, 0.0, "nonlinear mesh"),
                               (100.0, -500.0, "outside the excitation tables"),
                               (100.0, 500.0, "outside the excitation tables")):
        with pytest.raises(dynamics.InputError, match=msg):
            dynamics.step(dm, prop, st, speed, torque)
    with pytest.raises(dynamics.InputError, match="communication step"):
        dynamics.propagator(dm, 0.0)
    # zero speed is valid: the mesh stands still, the outputs stay finite
    new, y = dynamics.step(dm, prop, st, 0.0, 50.0)
    assert np.all(np.isfinite(y)) and new[0] == st[0]


def test_deterministic_and_restartable(dm):
    speed = np.linspace(600, 5000, 300) * RPM
    t1, y1, s1 = dynamics.simulate(dm, speed, 50.0, 5e-5)
    t2, y2, s2 = dynamics.simulate(dm, speed, 50.0, 5e-5)
    assert np.array_equal(y1, y2) and np.array_equal(s1, s2)
    _, ya, sa = dynamics.simulate(dm, speed[:100], 50.0, 5e-5)
    _, yb, sb = dynamics.simulate(dm, speed[100:], 50.0, 5e-5, state=sa)
    assert np.array_equal(sb, s1)
    assert np.array_equal(yb[1:], y1[101:])


def test_power_flow_and_outputs_consistent(dm):
    speed = 3000 * RPM
    _, y, _ = dynamics.simulate(dm, np.full(50, speed), 50.0, 5e-5)
    N = dm.output_names
    out_speed, out_torque, loss = (y[:, N.index(k)] for k in ("output_speed", "output_torque", "mesh_power_loss"))
    np.testing.assert_allclose(out_speed, speed * 23 / 62, rtol=1e-14)
    np.testing.assert_allclose(out_torque * out_speed + loss, 50.0 * speed, rtol=1e-12)
    assert np.all(loss > 0) and np.all(loss < 0.02 * 50.0 * speed)


@pytest.mark.parametrize("channels", [("te",), None])
def test_seat_response_static_limit_and_consistency(model, small_tables, structure, channels):
    # quasi-static state: the seat displacement is the full static response to the mesh forces
    st = structure
    dm = dynamics.build_dynamic_model(model, small_tables, structure=st, channels=channels, mesh_model="linear")
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    q = np.linalg.solve(st.K, V)
    q += np.linalg.solve(st.K, V - st.K @ q)  # one refinement: K is ill-conditioned (soft driveline)
    rows = [d for _, dofs in st.acc_outputs for d in dofs]
    state = dynamics.initial_state(dm, 100.0, 50.0, angle=0.3)
    r = dynamics.seat_response(dm, state, 50.0, 100.0)
    cols = dynamics._columns(dm, 50.0, 100.0)
    u = dynamics._scalar_at(dm, dm.dste_t, 0.3, *cols)
    expected = q[rows] * dm.k_n * dm.cos_beta_b * u
    # precision scale: the modal sum adds terms of either sign; in the reducer form the soft
    # driveline modes' terms (~2e-7 m here) are 1e15 x their sum at the seats (~1e-22 m, the
    # excitation is nearly zero at this angle), and mode shapes of the ill-conditioned model
    # are good to ~1e-12 of those terms: the sum is checked to 1e-10 of them
    n = dm.n_modes
    terms = np.abs(dm.phi_out) @ np.abs(state[2:2 + n]) + np.abs(dm.r_out) * dm.k_n * dm.cos_beta_b * abs(u)
    if dm.n_x:  # the further columns' generalised forces, each solved statically on its own
        from reducer_fmu.dynamics import mesh_forces
        fr = mesh_forces.frame(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                               pinion_centre=st.coordinates[st.pinion_node])
        ux = dynamics._extra_at(dm, 0.3, *cols)
        for col, val, r_x in zip(mesh_forces.columns(small_tables, fr), ux, dm.x_r_out):
            Q = np.zeros(st.n_dof)
            Q[st.mesh.dof_map()] = col.vector
            qx = np.linalg.solve(st.K, Q)
            qx += np.linalg.solve(st.K, Q - st.K @ qx)
            expected = expected + qx[rows] * val
            terms = terms + np.abs(r_x) * abs(val)
    np.testing.assert_allclose(r["displacement"], expected, rtol=1e-9,
                               atol=1e-12 * np.abs(expected).max() + 1e-10 * terms.max())
    assert np.all(r["velocity"] == 0.0)
    # the accelerations agree with the FMU-facing outputs after a step
    prop = dynamics.propagator(dm, 5e-5)
    new, y = dynamics.step(dm, prop, state, 100.0, 50.0)
    na = dm.n_acc
    np.testing.assert_allclose(dynamics.seat_response(dm, new, 50.0, 100.0)["acceleration"], y[:na],
                               rtol=1e-12, atol=1e-12 * np.abs(y[:na]).max())


@pytest.mark.slow
def test_modal_model_is_bit_identical_whatever_the_blas_thread_count(model, small_tables, tmp_path):
    # the FMU runs in its host's process: OpenBLAS threading must not change its results
    import os
    import subprocess
    import sys

    from conftest import DEFAULT_MODEL

    mine = dynamics.build_dynamic_model(model, small_tables, mesh_model="linear")
    tabs = tmp_path / "t.npz"
    excitation.save_tables(tabs, small_tables)
    code = ("import numpy as np, sys; from reducer_fmu.model.schema import load_model; "
            "from reducer_fmu import excitation, dynamics; "
            f"d = dynamics.build_dynamic_model(load_model({str(DEFAULT_MODEL)!r}), excitation.load_tables({str(tabs)!r}), mesh_model='linear'); "
            f"np.savez({str(tmp_path / 'd.npz')!r}, phi=d.phi_out, w=d.omega, g=d.gamma, r=d.r_mesh, x=d.x_gamma)")
    # the other process runs another BLAS thread count than this one (one: tests/conftest.py)
    threads = "2" if os.environ.get("OPENBLAS_NUM_THREADS") == "1" else "1"
    env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    with np.load(tmp_path / "d.npz") as other:
        assert np.array_equal(other["phi"], mine.phi_out)
        assert np.array_equal(other["w"], mine.omega) and np.array_equal(other["g"], mine.gamma)
        assert float(other["r"]) == mine.r_mesh
        assert np.array_equal(other["x"], mine.x_gamma)
