"""Tests of the modal time integrators (reducer_fmu.dynamics.integrators, method.md eq. 41).

References are computed here, independently of the integrator code: the
analytic steady-state response of a harmonically forced SDOF, the bilinear
(Tustin) frequency warping that average-acceleration Newmark is known to
have, the Fourier-series response to a linearly interpolated sinusoid,
closed-form free vibration and rigid-body motion, scipy.signal.lsim / dlsim of
the same state-space system, and an arbitrary-precision (mpmath) matrix
exponential of the augmented (Van Loan) matrix.
"""
import numpy as np
import pytest
import scipy.signal as sig

from reducer_fmu.dynamics.integrators import (
    exact_coefficients, exact_step, modal_acceleration, newmark_coefficients, newmark_step)

EPS = np.finfo(float).eps


# --------------------------------------------------------------------------- helpers
def run_newmark(coeffs, state, f):
    """Newmark over forces f (n_steps + 1, n_modes) from state at t0; states (n+1, 3, m)."""
    out = [np.asarray(state, dtype=float)]
    for k in range(1, len(f)):
        out.append(newmark_step(coeffs, out[-1], f[k]))
    return np.array(out)


def run_exact(coeffs, state, f):
    out = [np.asarray(state, dtype=float)]
    for k in range(len(f) - 1):
        out.append(exact_step(coeffs, out[-1], f[k], f[k + 1]))
    return np.array(out)


def sdof_ss(w, zeta):
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    return A, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1))


def steady_state_phasor(eta, t, Omega):
    """Least-squares a, b of eta = a cos(Omega t) + b sin(Omega t); returns a + i b.

    For eta = X cos(Omega t - phi) this is X exp(i phi)."""
    a, b = np.linalg.lstsq(np.c_[np.cos(Omega * t), np.sin(Omega * t)], eta, rcond=None)[0]
    return a + 1j * b


def harmonic_response(integrator, w, zeta, Omega, h, n_fit):
    """Sampled steady-state phasor of eta under f = cos(Omega t), from rest."""
    n_steps = int(np.ceil(40.0 / (zeta * w * h)))  # transient decays to e^-40
    t = np.arange(n_steps + n_fit + 1) * h
    f = np.cos(Omega * t)[:, None]
    if integrator == "newmark":
        c = newmark_coefficients([w], [zeta], h)
        x = run_newmark(c, [[0.0], [0.0], [f[0, 0]]], f)
    else:
        c = exact_coefficients([w], [zeta], h, hold="foh")
        x = run_exact(c, [[0.0], [0.0]], f)
    return steady_state_phasor(x[-n_fit:, 0, 0], t[-n_fit:], Omega)


def receptance(w, zeta, Omega):
    """Continuous receptance of eq. 41, H = 1 / (w^2 - Omega^2 + 2 i zeta w Omega).

    Response to cos(Omega t) is |H| cos(Omega t - phi) with phi = -arg H, i.e.
    phasor conj(H) in the convention of steady_state_phasor."""
    return 1.0 / (w * w - Omega * Omega + 2j * zeta * w * Omega)


# --------------------------------------------------------------------------- Newmark
def test_newmark_harmonic_steady_state_within_half_percent():
    # 20 steps per forcing period, forcing at 0.4 x natural frequency (modes
    # above the excitation, the common case). Expected Newmark error here
    # from its bilinear frequency warping: +0.32 % amplitude, 5e-4 rad phase.
    Omega = 2 * np.pi * 1000.0
    w, zeta, h = Omega / 0.4, 0.05, (2 * np.pi / Omega) / 20
    Z = harmonic_response("newmark", w, zeta, Omega, h, n_fit=200)
    Z_ref = np.conj(receptance(w, zeta, Omega))
    assert abs(abs(Z) / abs(Z_ref) - 1) < 0.005
    assert abs(np.angle(Z / Z_ref)) < 0.005  # rad: 0.5 % of the complex amplitude
    assert abs(np.angle(Z_ref)) > 0.04  # the phase being checked is not trivially 0


@pytest.mark.parametrize("ratio, zeta", [(0.4, 0.05), (1.0, 0.02), (3.0, 0.02)])
def test_newmark_error_is_bilinear_frequency_warping(ratio, zeta):
    # Average-acceleration Newmark = trapezoidal rule = Tustin map: sampled
    # steady state equals the continuous receptance at (2/h) tan(Omega h/2).
    # This pins down the size of its error, including where the 0.5 % claim
    # fails: at a zeta = 0.02 resonance and 20 steps/period the amplitude is
    # 8.4 % low and the phase 0.39 rad off.
    Omega = 2 * np.pi * 1000.0
    w, h = Omega / ratio, (2 * np.pi / Omega) / 20
    Z = harmonic_response("newmark", w, zeta, Omega, h, n_fit=200)
    Omega_warped = 2.0 / h * np.tan(Omega * h / 2)
    Z_pred = np.conj(receptance(w, zeta, Omega_warped))
    assert abs(Z / Z_pred - 1) < 1e-9
    if ratio == 1.0:
        Z_true = np.conj(receptance(w, zeta, Omega))
        assert abs(Z) / abs(Z_true) - 1 == pytest.approx(-0.0835, abs=5e-4)


def test_newmark_conserves_energy_undamped_free():
    w = np.array([2 * np.pi * 1000.0])
    c = newmark_coefficients(w, 0.0, 1.0 / (20 * 1000.0))
    x = np.array([[1.0], [0.3 * w[0]], [0.0]])
    x[2] = modal_acceleration(w, 0.0, x, 0.0)
    f0 = np.zeros(1)
    n = 10_000
    E = np.empty(n + 1)
    E[0] = 0.5 * (x[1, 0] ** 2 + w[0] ** 2 * x[0, 0] ** 2)
    for k in range(n):
        x = newmark_step(c, x, f0)
        E[k + 1] = 0.5 * (x[1, 0] ** 2 + w[0] ** 2 * x[0, 0] ** 2)
    # At most one rounding per step (any truncation-level energy error, e.g.
    # gamma != 1/2, would be orders of magnitude larger over 1e4 steps).
    assert np.max(np.abs(E / E[0] - 1)) < n * EPS
    assert np.all(np.isfinite(x))


def test_newmark_acceleration_consistent_with_equation_of_motion():
    rng = np.random.default_rng(3)
    w = 2 * np.pi * rng.uniform(100, 5000, 8)
    zeta = rng.uniform(0, 0.3, 8)
    h = 2e-5
    f = rng.standard_normal((51, 8))
    c = newmark_coefficients(w, zeta, h)
    x0 = np.zeros((3, 8))
    x0[2] = modal_acceleration(w, zeta, x0, f[0])
    x = run_newmark(c, x0, f)
    for k in range(len(f)):
        a = modal_acceleration(w, zeta, x[k], f[k])
        scale = np.abs(f[k]) + 2 * zeta * w * np.abs(x[k, 1]) + w**2 * np.abs(x[k, 0])
        assert np.all(np.abs(x[k, 2] - a) <= 1e-13 * scale)


# --------------------------------------------------------------------------- exact
def test_exact_foh_harmonic_error_is_only_the_hold():
    # The FOH propagator is exact for the piecewise-linear interpolant of the
    # sampled force; the interpolant of cos(Omega t) has lines at
    # Omega + m Omega_s with weights sinc^2, all aliasing onto the samples.
    # So the sampled response is sum_m sinc^2(nu_m h / 2 pi) H(nu_m): at 20
    # steps per period 0.82 % low at any frequency ratio, with no phase error
    # and no resonance shift (contrast with Newmark above).
    Omega = 2 * np.pi * 1000.0
    h = (2 * np.pi / Omega) / 20
    for ratio, zeta in [(0.4, 0.05), (1.0, 0.02)]:
        w = Omega / ratio
        Z = harmonic_response("exact", w, zeta, Omega, h, n_fit=200)
        nu = Omega + np.arange(-20000, 20001) * 2 * np.pi / h
        Z_pred = np.conj(np.sum(np.sinc(nu * h / (2 * np.pi)) ** 2 * receptance(w, zeta, nu)))
        assert abs(Z / Z_pred - 1) < 1e-9
        Z_true = np.conj(receptance(w, zeta, Omega))
        assert abs(Z) / abs(Z_true) - 1 == pytest.approx(np.sinc(1 / 20) ** 2 - 1, abs=2e-4)
        assert abs(np.angle(Z / Z_true)) < 1e-4


SYSTEMS = [  # (w rad/s, zeta): under-, lightly, critically, overdamped, rigid body
    (2 * np.pi * 800.0, 0.02),
    (2 * np.pi * 3000.0, 0.3),
    (2 * np.pi * 1500.0, 1.0),
    (2 * np.pi * 1200.0, 2.5),
    (0.0, 0.0),
]


def _test_input(n, h, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    u = (np.cos(2 * np.pi * 700 * t) + 0.5 * np.sin(2 * np.pi * 2300 * t + 1)
         + 0.3 * rng.standard_normal(n))
    return t, u * 1e6  # modal force scale: w^2 * eta with eta ~ 1e-6..1


@pytest.mark.parametrize("w, zeta", SYSTEMS)
def test_exact_foh_matches_lsim(w, zeta):
    h, n = 3e-5, 400
    t, u = _test_input(n, h, seed=1)
    x0 = np.array([1e-3, -2.0])
    _, _, x_ref = sig.lsim(sdof_ss(w, zeta), u, t, X0=x0, interp=True)
    x = run_exact(exact_coefficients([w], [zeta], h, hold="foh"), x0[:, None], u[:, None])[:, :, 0]
    for i in range(2):
        atol = 1e-8 * np.abs(x_ref[:, i]).max()
        np.testing.assert_allclose(x[:, i], x_ref[:, i], rtol=0, atol=atol)


@pytest.mark.parametrize("w, zeta", SYSTEMS)
def test_exact_zoh_matches_dlsim_and_lsim(w, zeta):
    h, n = 3e-5, 400
    t, u = _test_input(n, h, seed=2)
    x0 = np.array([-1e-3, 3.0])
    sysd = sig.cont2discrete(sdof_ss(w, zeta), h, method="zoh")
    _, _, x_d = sig.dlsim(sysd, u, t=t, x0=x0)
    _, _, x_c = sig.lsim(sdof_ss(w, zeta), u, t, X0=x0, interp=False)
    c = exact_coefficients([w], [zeta], h, hold="zoh")
    x = [x0[:, None]]
    for k in range(n - 1):
        x.append(exact_step(c, x[-1], u[k:k + 1]))  # f_next unused under ZOH
    x = np.array(x)[:, :, 0]
    for ref in (x_d, x_c):
        for i in range(2):
            atol = 1e-8 * np.abs(ref[:, i]).max()
            np.testing.assert_allclose(x[:, i], ref[:, i], rtol=0, atol=atol)
    # ZOH and FOH really differ on this input (the hold is honoured).
    xf = run_exact(exact_coefficients([w], [zeta], h, "foh"), x0[:, None], u[:, None])[:, 0, 0]
    assert np.abs(xf - x[:, 0]).max() > 1e-4 * np.abs(x[:, 0]).max()


def test_large_step_free_vibration_exact_vs_newmark_period_error():
    w = 2 * np.pi * 1000.0
    T = 2 * np.pi / w
    h = 0.3 * T
    n = 60
    k = np.arange(n + 1)
    # Undamped, eta(0) = 1, eta'(0) = 0: eta = cos(w t).
    xe = run_exact(exact_coefficients([w], [0.0], h), [[1.0], [0.0]], np.zeros((n + 1, 1)))
    np.testing.assert_allclose(xe[:, 0, 0], np.cos(w * k * h), rtol=0, atol=1e-12)
    np.testing.assert_allclose(xe[:, 1, 0], -w * np.sin(w * k * h), rtol=0, atol=1e-12 * w)
    xn = run_newmark(newmark_coefficients([w], [0.0], h), [[1.0], [0.0], [-w * w]],
                     np.zeros((n + 1, 1)))
    # Newmark's rotation per step is 2 arctan(w h / 2), not w h: T_num/T = 1.2470 here.
    theta = 2 * np.arctan(w * h / 2)
    np.testing.assert_allclose(xn[:, 0, 0], np.cos(k * theta), rtol=0, atol=1e-12)
    assert w * h / theta == pytest.approx(1.2470, abs=1e-4)
    assert np.abs(xn[:, 0, 0] - np.cos(w * k * h)).max() > 1.0  # visibly wrong
    # Damped: eta = exp(-s t)(cos wd t + s/wd sin wd t), exact at the same step.
    zeta = 0.05
    s, wd = zeta * w, w * np.sqrt(1 - zeta**2)
    xe = run_exact(exact_coefficients([w], [zeta], h), [[1.0], [0.0]], np.zeros((n + 1, 1)))
    tk = k * h
    ref = np.exp(-s * tk) * (np.cos(wd * tk) + s / wd * np.sin(wd * tk))
    np.testing.assert_allclose(xe[:, 0, 0], ref, rtol=0, atol=1e-12)


def test_rigid_body_mode():
    h, n = 1e-3, 50
    t = np.arange(n + 1) * h
    eta0, v0, a, b = 0.2, -1.5, 3.0, 40.0
    f = (a + b * t)[:, None]
    # FOH is exact for a linear force: eta = eta0 + v0 t + a t^2/2 + b t^3/6.
    xe = run_exact(exact_coefficients([0.0], [0.3], h, "foh"), [[eta0], [v0]], f)
    ref = eta0 + v0 * t + a * t**2 / 2 + b * t**3 / 6
    np.testing.assert_allclose(xe[:, 0, 0], ref, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(xe[:, 1, 0], v0 + a * t + b * t**2 / 2, rtol=1e-13, atol=1e-15)
    # Newmark (constant average acceleration) is exact for a constant force.
    fc = np.full((n + 1, 1), a)
    xn = run_newmark(newmark_coefficients([0.0], [0.3], h), [[eta0], [v0], [a]], fc)
    np.testing.assert_allclose(xn[:, 0, 0], eta0 + v0 * t + a * t**2 / 2, rtol=1e-13, atol=1e-15)


def test_modal_acceleration_matches_analytic_second_derivative():
    w, zeta = 2 * np.pi * 1500.0, 0.1
    s, wd = zeta * w, w * np.sqrt(1 - zeta**2)
    h, n = 2e-5, 80
    x = run_exact(exact_coefficients([w], [zeta], h), [[0.0], [1.0]], np.zeros((n + 1, 1)))
    t = np.arange(n + 1) * h
    # eta = exp(-s t) sin(wd t)/wd; eta'' by differentiating twice by hand.
    acc = np.exp(-s * t) * ((s * s - wd * wd) * np.sin(wd * t) - 2 * s * wd * np.cos(wd * t)) / wd
    a = np.array([modal_acceleration([w], [zeta], xk, [0.0])[0] for xk in x])
    np.testing.assert_allclose(a, acc, rtol=0, atol=1e-11 * np.abs(acc).max())


# --------------------------------------------------------------------------- coefficients
ZETAS = [0.0, 0.02, 0.3, 0.7, 1 - 1e-6, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 1e-6, 1.01, 1.1, 1.5,
         2.0, 10.0, 100.0]
TAUS = np.logspace(-5, 2, 15)  # w h


def test_exact_coefficients_match_arbitrary_precision_expm():
    # Covers every branch: series (small w h), trig/hyperbolic, two-exponential
    # overdamped, zeta at and within rounding of 1, and the region boundaries.
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 80
    w = 1000.0
    worst = 0.0
    for zeta in ZETAS:
        for tau in TAUS:
            h = tau / w
            W, Z, H = mp.mpf(w), mp.mpf(zeta), mp.mpf(h)
            M = mp.zeros(4, 4)  # Van Loan: expm([[A h, B h, 0], [0, 0, 1], [0, 0, 0]])
            M[0, 1], M[1, 0], M[1, 1], M[1, 2], M[2, 3] = H, -W * W * H, -2 * Z * W * H, H, 1
            E = mp.expm(M)
            ref = {
                "zoh": np.array([[float(E[i, 0]), float(E[i, 1]), float(E[i, 2])]
                                 for i in range(2)]),
                "foh": np.array([[float(E[i, 0]), float(E[i, 1]), float(E[i, 2] - E[i, 3]),
                                  float(E[i, 3])] for i in range(2)]),
            }
            for hold, R in ref.items():
                c = exact_coefficients([w], [zeta], h, hold).matrix[:, :, 0]
                # Scale entries by the magnitudes they multiply (eta ~ 1,
                # eta' ~ w, f ~ w^2) and compare row-wise: the error each row
                # contributes to the new state, relative to that row's size.
                nf = R.shape[1] - 2
                scale = np.array([[1.0, w] + [w * w] * nf, [1.0 / w, 1.0] + [w] * nf])
                d, b = np.abs(c - R) * scale, np.abs(R) * scale
                err_row = (d.max(axis=1) / b.max(axis=1)).max()
                err_phi = (d[:, :2].max(axis=1) / b[:, :2].max(axis=1)).max()
                worst = max(worst, err_row, err_phi)
                assert err_row < 1e-13 and err_phi < 1e-13, (hold, zeta, tau, err_row, err_phi)
    assert worst > 0  # the comparison actually ran on non-identical numbers


def test_rejects_invalid_parameters():
    with pytest.raises(ValueError, match="w"):
        exact_coefficients([-1.0], [0.1], 1e-4)
    with pytest.raises(ValueError, match="w"):
        newmark_coefficients([np.nan], [0.1], 1e-4)
    with pytest.raises(ValueError, match="zeta"):
        newmark_coefficients([1.0], [-0.1], 1e-4)
    with pytest.raises(ValueError, match="h"):
        exact_coefficients([1.0], [0.1], 0.0)
    with pytest.raises(ValueError, match="hold"):
        exact_coefficients([1.0], [0.1], 1e-4, hold="tustin")
    with pytest.raises(ValueError, match="1-D"):
        newmark_coefficients(np.ones((2, 2)), 0.1, 1e-4)


# --------------------------------------------------------------------------- vectorisation, state
def _modal_set(n, seed):
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.geomspace(100.0, 20e3, n)
    zeta = rng.choice([0.0, 0.02, 0.05, 0.999999, 1.0, 1.7, 20.0], n)
    w[::17] = 0.0  # some rigid-body modes
    return w, zeta


@pytest.mark.parametrize("integrator", ["newmark", "zoh", "foh"])
def test_vectorised_equals_per_mode(integrator):
    n, n_steps, h = 60, 120, 1 / (20 * 20e3)
    w, zeta = _modal_set(n, seed=5)
    f = np.random.default_rng(6).standard_normal((n_steps + 1, n)) * (w**2 + 1e6)
    x0 = np.random.default_rng(7).standard_normal((3, n)) * 1e-6

    def run(wi, zi, fi, xi):
        if integrator == "newmark":
            xi = xi.copy()
            xi[2] = modal_acceleration(wi, zi, xi, fi[0])
            return run_newmark(newmark_coefficients(wi, zi, h), xi, fi)
        return run_exact(exact_coefficients(wi, zi, h, integrator), xi[:2], fi)

    x_all = run(w, zeta, f, x0)
    for i in range(n):
        s = slice(i, i + 1)
        x_i = run(w[s], zeta[s], f[:, s], x0[:, s])
        for r in range(x_i.shape[1]):
            ref = x_i[:, r, 0]
            atol = 1e-13 * np.abs(ref).max()
            np.testing.assert_allclose(x_all[:, r, i], ref, rtol=1e-13, atol=atol)


@pytest.mark.parametrize("integrator", ["newmark", "foh"])
def test_state_bytes_round_trip_is_bit_identical(integrator):
    n, h = 80, 1 / (20 * 20e3)
    w, zeta = 2 * np.pi * np.geomspace(100, 20e3, n), 0.02
    f = np.random.default_rng(8).standard_normal((101, n))
    if integrator == "newmark":
        c = newmark_coefficients(w, zeta, h)
        step = lambda x, k: newmark_step(c, x, f[k + 1])  # noqa: E731
        x = np.zeros((3, n))
        x[2] = f[0]
    else:
        c = exact_coefficients(w, zeta, h, "foh")
        step = lambda x, k: exact_step(c, x, f[k], f[k + 1])  # noqa: E731
        x = np.zeros((2, n))
    straight = x
    for k in range(100):
        straight = step(straight, k)
    y = x
    for k in range(50):
        y = step(y, k)
    assert y.flags.c_contiguous and y.dtype == np.float64
    blob = y.tobytes()
    y_before = y.copy()
    restored = np.frombuffer(blob, dtype=np.float64).reshape(y.shape)
    for k in range(50, 100):
        restored = step(restored, k)
    np.testing.assert_array_equal(restored, straight)
    np.testing.assert_array_equal(y, y_before)  # stepping did not modify its input
    assert restored.tobytes() == straight.tobytes()


def test_tuple_state_accepted():
    w, zeta, h = np.array([1000.0, 2000.0]), 0.05, 1e-4
    f = np.array([1.0, 2.0])
    c = newmark_coefficients(w, zeta, h)
    x = np.array([[1e-3, 2e-3], [0.1, -0.1], [0.0, 0.0]])
    x[2] = modal_acceleration(w, zeta, x, f)
    np.testing.assert_array_equal(newmark_step(c, tuple(x), f), newmark_step(c, x, f))
    ce = exact_coefficients(w, zeta, h)
    np.testing.assert_array_equal(exact_step(ce, tuple(x[:2]), f, f), exact_step(ce, x[:2], f, f))
