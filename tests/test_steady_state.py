"""Steady-state order response of the modal model (reducer_fmu/steady_state.py, `reducer orders`).

References: closed forms (Fourier series of a sampled sinusoid under linear interpolation,
a single mode's frequency response), an independent time simulation at constant speed,
and the limit of a slow sweep.
"""
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

from harness import order_peaks, runup
from harness.runup import CHANNELS
from reducer_fmu import dynamics
from reducer_fmu import steady_state as ss
from reducer_fmu.model import RPM

FS = 51200.0


def test_fourier_coefficients_of_a_sampled_sinusoid_under_linear_interpolation():
    # u(phi) = A cos(k phi + p) sampled at n points over 2 pi: the hat-function interpolant has the
    # coefficient A/2 e^{ip} sinc^2(k dphi / 2) at order k (eq. S2) and nothing at other harmonics below n/2
    n, k, amp, ph = 256, 13, 2.0, 0.7
    phi = np.arange(n) * 2 * np.pi / n
    u = amp * np.cos(k * phi + ph)
    c = ss.fourier_coefficients(u, 2 * np.pi, [k, 5, 13.5])
    x = k * (2 * np.pi / n) / 2
    assert c[0] == pytest.approx(amp / 2 * np.exp(1j * ph) * (math.sin(x) / x) ** 2, rel=1e-12)
    assert abs(c[1]) < 1e-14
    assert c[2] == 0.0  # not a harmonic of the period: no content
    assert ss.fourier_coefficients(u, 2 * np.pi, [k], hold=False)[0] == pytest.approx(amp / 2 * np.exp(1j * ph))
    # the interpolant's coefficient, independently: integrate the piecewise-linear function exactly
    fine = np.linspace(0, 2 * np.pi, 200001)
    ui = np.interp(fine, np.append(phi, 2 * np.pi), np.append(u, u[0]))
    direct = trapezoid(ui * np.exp(-1j * k * fine), fine) / (2 * np.pi)
    assert c[0] == pytest.approx(direct, rel=1e-6)


def test_order_response_of_one_mode_is_the_sdof_frequency_response():
    w, z, g, r = 2 * np.pi * 1000.0, 0.02, 3.0, 0.5
    we = 2 * np.pi * np.array([300.0, 1000.0, 2500.0])
    coef = np.array([[0.1 + 0.05j] * 3])
    a = ss.order_response([w], [z], [[r]], [[g]], coef, we)
    expected = -(we**2) * r * g * coef[0] / (w**2 - we**2 + 2j * z * w * we)
    np.testing.assert_allclose(a[:, 0], expected, rtol=1e-13)
    # at resonance the acceleration is r g U / (2 zeta) in magnitude
    assert abs(a[1, 0]) == pytest.approx(r * g * abs(coef[0, 1]) / (2 * z), rel=1e-12)


@pytest.mark.parametrize("samples_per_rev", [1138, 512])  # 2699.5 and 6000 rpm
def test_steady_state_equals_a_time_simulation_at_constant_speed(default_dm, samples_per_rev):
    """Independent check: simulate the FMU's model at constant speed until the transient has died
    (0.1 s = 9 time constants of the slowest mode) and take the exact DFT over 10 revolutions."""
    dm = default_dm
    rev_s = FS / samples_per_rev
    speed = 2 * np.pi * rev_s
    settle, nrev = int(math.ceil(0.1 * rev_s)), 10
    _, y, _ = dynamics.simulate(dm, np.full((settle + nrev) * samples_per_rev, speed), 50.0, 1 / FS)
    acc = y[-nrev * samples_per_rev:, :12]
    orders = np.array([22.0, 23.0, 24.0, 46.0, 47.0, 69.0, 70.0, 92.0, 93.0])
    td = np.sqrt(2) * np.abs(np.fft.rfft(acc, axis=0)[(orders * nrev).astype(int)]) / acc.shape[0]
    st = ss.steady_state_orders(dm, orders, [speed], 50.0, step_size=1 / FS)
    ref = st.amplitude[0]
    scale = ref.max(axis=0)  # each channel's strongest order
    assert np.all(np.abs(td - ref) < 2e-3 * scale[None, :])
    # the two hold factors (eqs. S2, S3) matter at high orders: without them order 93 is > 1 % high
    k = list(orders).index(93.0)
    dphi = dm.d_angle
    ds = speed / FS / dynamics.propagator(dm, 1 / FS).m
    bare = ref[k] / (np.sinc(93 * dphi / 2 / np.pi) ** 2 * np.sinc(93 * ds / 2 / np.pi) ** 2)
    assert np.abs(bare / td[k] - 1).min() > 0.01
    assert np.abs(ref[k] / td[k] - 1).max() < 0.1 * np.abs(bare / td[k] - 1).min()


def test_slow_sweep_converges_to_the_steady_state(default_dm):
    """A run-up through the 1018 Hz resonance (order 23 at 2656 rpm) read by the run-up's own tracker:
    swept at the rate of a 32 s 600-6000 rpm ramp the cut lies on the steady state; at the rate of a
    4 s ramp its peaks fall short. Sub-range 2450-2850 rpm keeps the test short."""
    from harness.model_orders import TrackedOrder
    from harness.runup_job import analyse

    dm = default_dm
    tracked = [TrackedOrder(23.0, "mesh", "mesh")]
    out = {}
    for full_ramp_s in (32.0, 4.0):
        duration = full_ramp_s * 400.0 / 5400.0
        sig = runup.input_signal(2450.0, 2850.0, duration, 50.0, FS)
        res = runup.simulate_in_process(dm, sig)
        ana = analyse(res, tracked, "rms", FS, False, dm=dm, torque=50.0, band_hz=3000.0)
        cut = ana.cut.amplitude[:, 0, :]
        ref = np.stack([np.interp(ana.cut.rpm, ana.steady.rpm, ana.steady.amplitude[:, 0, c]) for c in range(12)], 1)
        peak_ratio = ana.maxima[0][1] / order_peaks.cut_maximum(ana.steady.rpm, ana.steady.amplitude[:, 0, :])[1]
        out[full_ramp_s] = (np.abs(cut - ref).max(axis=0) / ref.max(axis=0), peak_ratio)
    curve_err, ratio = out[32.0]
    print("slow: curve", curve_err.max(), "peaks", ratio, "fast peaks", out[4.0][1])
    assert curve_err.max() < 0.03, curve_err  # the whole curve within 3 % of its peak (a 5 rpm lag on the flanks)
    assert np.abs(ratio - 1).max() < 0.01, ratio  # peaks within 1 %
    _, fast = out[4.0]
    assert np.abs(fast - 1).max() > 3 * np.abs(ratio - 1).max()  # the test can tell a fast sweep


def test_orders_job_writes_the_steady_state(tmp_path, capsys):
    import json

    from harness.cli import main

    out = tmp_path / "ss"
    assert main(["orders", "--out", str(out), "--rpm-from", "2000", "--rpm-to", "3000", "--rpm-step", "5",
                 "--max-order", "30", "--orders", "70", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "steady state" in printed and "input_left" in printed
    summary = json.loads((out / "steady_state.json").read_text())
    assert [(s["order"], s["kind"]) for s in summary["orders"]] == [(23, "mesh"), (70, "user")]
    mesh = next(s for s in summary["orders"] if s["order"] == 23)
    assert len(mesh["channels"]) == 12
    # the 1018 Hz mode at 60 x 1018 / 23 = 2656 rpm
    assert all(abs(r["rpm_at_max"] - 2656) < 15 for r in mesh["channels"] if r["seat"].startswith("output"))
    data = np.load(out / "steady_state.npz")
    assert data["amplitude"].shape == (201, 2, 12) and list(data["outputs"]) == list(CHANNELS)
    assert (out / "steady_state_70.png").stat().st_size > 10000
    assert main(["orders", "--out", str(out), "--torque", "500"]) == 2
    assert "outside the model's excitation tables" in capsys.readouterr().err


def test_steady_state_refuses_speeds_outside_the_tables(default_dm):
    with pytest.raises(dynamics.InputError):
        ss.steady_state_orders(default_dm, [23.0], [12000 * RPM], 50.0)
    with pytest.raises(ValueError):
        ss.steady_state_orders(default_dm, [23.0], [0.0], 50.0)
