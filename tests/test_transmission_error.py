"""Load sharing and STE (eqs. 21-26): exact solve vs independent root finding and the study's stepping."""
import numpy as np
import pytest
from scipy.optimize import brentq

from reducer_fmu.excitation import transmission_error as te


def _random_contacts(rng, n_pos=50, n_c=30, open_fraction=0.3):
    k = rng.uniform(1e6, 1e7, (n_pos, n_c))
    k[rng.random((n_pos, n_c)) < open_fraction] = 0.0
    k[:, 0] = np.maximum(k[:, 0], 1e6)  # at least one contact per row
    eps = rng.normal(0.0, 2e-6, (n_pos, n_c))
    return k, eps


def test_no_waviness_gives_p_over_km():
    rng = np.random.default_rng(1)
    k, _ = _random_contacts(rng)
    load = 2280.0
    x, loads = te.solve_load_sharing(k, np.zeros_like(k), load)
    np.testing.assert_allclose(x, load / k.sum(axis=1), rtol=1e-13)
    np.testing.assert_allclose(loads.sum(axis=1), load, rtol=1e-13)


def test_exact_solve_matches_brentq_and_balances():
    rng = np.random.default_rng(2)
    k, eps = _random_contacts(rng)
    load = rng.uniform(100.0, 5000.0, len(k))
    x, loads = te.solve_load_sharing(k, eps, load)
    for i in range(len(k)):
        f = lambda xv: np.sum(k[i] * np.maximum(xv - eps[i], 0.0)) - load[i]
        ref = brentq(f, -1e-3, 1e-3, xtol=1e-18, rtol=1e-15)
        assert x[i] == pytest.approx(ref, rel=1e-10, abs=1e-16)
    np.testing.assert_allclose(loads.sum(axis=1), load, rtol=1e-12)
    assert np.all(loads >= 0.0)
    # contacts whose separation exceeds the approach carry nothing (delta < 0)
    assert np.all(loads[eps > x[:, None]] == 0.0)


def test_light_load_on_one_contact_only():
    # P small enough that only the lowest-separation contact touches: x = eps_min + P/k_min
    k = np.array([[1e7, 2e7, 3e7]])
    eps = np.array([[1e-6, 0.0, 2e-6]])
    x, loads = te.solve_load_sharing(k, eps, 1.0)
    assert x[0] == pytest.approx(0.0 + 1.0 / 2e7, rel=1e-14)
    assert loads[0, 0] == 0.0 and loads[0, 2] == 0.0


def test_step_iteration_agrees_to_its_step():
    rng = np.random.default_rng(3)
    k, eps = _random_contacts(rng, n_pos=40)
    load = 2000.0
    x_exact, _ = te.solve_load_sharing(k, eps, load)
    for step in (1e-8, 1e-9):
        x_step, n = te.solve_load_sharing_stepping(k, eps, load, step)
        assert np.max(np.abs(x_step - x_exact)) <= step * (1 + 1e-9)
        assert n > 1


def test_bad_load_and_empty_mesh_rejected():
    k = np.array([[1e7, 0.0]])
    with pytest.raises(ValueError, match="positive"):
        te.solve_load_sharing(k, np.zeros_like(k), 0.0)
    with pytest.raises(ValueError, match="no tooth"):
        te.solve_load_sharing(np.zeros((1, 2)), np.zeros((1, 2)), 1.0)


def test_mre_closed_form_and_csv(tmp_path):
    assert te.mean_relative_error([1.1, 0.9], [1.0, 1.0]) == pytest.approx(10.0)
    with pytest.raises(ValueError, match="zero"):
        te.mean_relative_error([1.0], [0.0])
    p = tmp_path / "te.csv"
    p.write_text("pinion_angle_deg,te_urad\n0,100\n10,200\n")
    ang, te_m = te.load_te_csv(p, rb1=0.02)
    np.testing.assert_allclose(te_m, [2e-6, 4e-6])
    np.testing.assert_allclose(ang, np.radians([0, 10]))
    with pytest.raises(ValueError, match="rb1"):
        te.load_te_csv(p)
    bad = tmp_path / "bad.csv"
    bad.write_text("angle,te\n0,1\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv.*pinion_angle_deg"):
        te.load_te_csv(bad)
    bad.write_text("pinion_angle_deg,te_um\n0,1\n1,x\n")
    with pytest.raises(ValueError, match="row 3"):
        te.load_te_csv(bad)
    # MRE against a measurement equal to the simulation is zero; a 10 % offset gives 10 %
    a = np.linspace(0, 1, 50, endpoint=False)
    y = 5e-6 + 1e-6 * np.sin(2 * np.pi * a)
    assert te.mre_against_measurement(a, y, 1.0, a + 1.0, y) == pytest.approx(0.0, abs=1e-9)
    assert te.mre_against_measurement(a, 1.1 * y, 1.0, a, y) == pytest.approx(10.0)
