"""Steady-state order response of the modal model (reducer_fmu/dynamics/steady_state.py, `reducer orders`).

References: closed forms (Fourier series of a sampled sinusoid under linear interpolation,
a single mode's frequency response), an independent time simulation at constant speed,
and the limit of a slow sweep.
"""
import math

import numpy as np
import pytest
from conftest import DEFAULT_MODEL
from scipy.integrate import trapezoid

from harness.orders import peaks as order_peaks
from harness.runup import ramp as runup
from harness.runup.ramp import CHANNELS
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.dynamics import steady_state as ss
from reducer_fmu.model.schema import load_model
from reducer_fmu.model.units import RPM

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


def _folded_content(dm, orders, speed, h):
    """What the time simulation's samples at 1/h fold onto each order besides the order itself
    (n_orders, n_seat_channels), two-sided complex, from eq. S1 at the folding orders.

    At a speed with a whole number ``n`` of samples per revolution, the sampled output at order
    O also carries the continuous response at O + k n (k != 0): the images of the sub-step
    first-order hold around multiples of the sub-step rate (k a multiple of the ``m`` sub-steps:
    relative size ~ sin^2(O ds / 2) / (pi j)^2, answered by the outputs' direct, mass-line term)
    and the table's own content above the Nyquist order. The excitation is the exact sub-step
    sequence the FMU reads; its hold is ``sinc^2(O ds / 2)`` at every order (eq. S3).
    """
    m = dynamics.propagator(dm, h).m
    n = int(round(2 * np.pi / (speed * h)))
    N = n * m  # sub-steps per revolution
    ds = 2 * np.pi / N
    chans = ss.excitation_channels(dm)  # every excitation column, its modal force and table
    cols, w = dynamics._columns(dm, 50.0, speed)
    blend = np.zeros(chans[0].table.shape[1])
    np.add.at(blend, cols, w)
    grid = np.arange(chans[0].table.shape[0] + 1) * dm.d_angle
    phi = np.arange(N) * ds
    spectra = np.stack([np.fft.fft(np.interp(phi, grid, np.append(c.table @ blend, c.table[0] @ blend))) / N
                        for c in chans])  # the sub-step sequences the FMU reads
    forces = np.stack([c.force for c in chans])
    names, rows = ss.acceleration_outputs(dm, CHANNELS)
    k = np.arange(-200, 201)
    k = k[k != 0]
    out = []
    for o in orders:
        oo = o + k * n
        coef = spectra[:, np.round(oo).astype(int) % N] * np.sinc(oo * ds / 2 / np.pi) ** 2
        out.append(ss.order_response(dm.omega, dm.zeta, rows, forces, coef, oo * speed).sum(axis=0))
    return np.array(out)


def _periodic_state(dm, speed: float, torque: float, h: float, steps_per_period: int) -> np.ndarray:
    """The state on the periodic orbit of the FMU's own step at constant inputs: one excitation
    period maps the modal state affinely, ``x -> P x + q`` (``P`` the period's transition, ``q``
    the period simulated from rest), so the orbit starts at ``(I - P)^-1 q``. No settling wait
    (the reducer form's 32 Hz driveline mode would need 2.2 s for 9 time constants)."""
    n2 = 2 * dm.n_modes
    rest = dynamics.initial_state(dm, speed, torque)
    rest[dynamics.STATE_SIZE_FIXED:] = 0.0
    _, _, after = dynamics.simulate(dm, np.full(steps_per_period, speed), torque, h, state=rest)
    P = np.linalg.matrix_power(dynamics.propagator(dm, h).G[:, :n2], steps_per_period)
    x = after.copy()
    x[dynamics.STATE_SIZE_FIXED:] = np.linalg.solve(np.eye(n2) - P, after[dynamics.STATE_SIZE_FIXED:])
    return x


@pytest.fixture(scope="module")
def smooth_friction_dm(model):
    """The default model with Xu 2007 friction: mu continuous through the pitch point. The default ISO/TR
    14179-2 law is one value along the path, so the friction force jumps there and its table content falls
    only as 1 / order: the folded content above the Nyquist order then exceeds this test's 1e-4 bound
    (measured 5e-4), which is about the steady-state formula, not the friction law."""
    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.model.schema import with_overrides

    m = with_overrides(model, **{"friction.model": "xu2007"})
    return dynamics.build_dynamic_model(m, excitation.build_tables(m), mesh_model="linear")


@pytest.mark.parametrize("samples_per_rev", [pytest.param(1138, marks=pytest.mark.slow), 512])  # 2699.5 and 6000 rpm; 1138 slow (2.9 CPU-s), 512 quick
def test_steady_state_equals_a_time_simulation_at_constant_speed(smooth_friction_dm, samples_per_rev):
    """Independent check: simulate the FMU's model at constant speed over 10 revolutions from the
    periodic orbit of its own step (:func:`_periodic_state`) and take the exact DFT.

    Like with like: the sampled outputs also carry, folded onto each order, the images of the
    sub-step hold and the content above the Nyquist order (:func:`_folded_content`), which the
    steady state (eqs. S1-S3, the response at the order itself) leaves out. They are up to
    0.16 % of order 93 at 6000 rpm on the default model (0.05 % at 2700 rpm); added, the two
    agree to 3e-5 (bound 1e-4); the steady state alone agrees within 2e-3 of each channel's
    strongest order, and its two hold factors are then 10 x more than what is left.
    """
    dm = smooth_friction_dm
    rev_s = FS / samples_per_rev
    speed = 2 * np.pi * rev_s
    assert dm.period == pytest.approx(2 * np.pi)  # the excitation repeats every revolution
    nrev = 10
    start = _periodic_state(dm, speed, 50.0, 1 / FS, samples_per_rev)
    _, y, _ = dynamics.simulate(dm, np.full(nrev * samples_per_rev, speed), 50.0, 1 / FS, state=start)
    acc = y[1:, :12]
    # on the orbit: the last revolution repeats the first
    np.testing.assert_allclose(acc[-samples_per_rev:], acc[:samples_per_rev], rtol=0, atol=1e-9 * np.abs(acc).max())
    orders = np.array([22.0, 23.0, 24.0, 46.0, 47.0, 69.0, 70.0, 92.0, 93.0])
    td = np.sqrt(2) * np.abs(np.fft.rfft(acc, axis=0)[(orders * nrev).astype(int)]) / acc.shape[0]
    st = ss.steady_state_orders(dm, orders, [speed], 50.0, step_size=1 / FS, outputs=CHANNELS)
    ref = st.amplitude[0]
    scale = ref.max(axis=0)  # each channel's strongest order
    assert np.all(np.abs(td - ref) < 2e-3 * scale[None, :])
    sampled = np.sqrt(2) * np.abs(st.complex_amplitude[0] + _folded_content(dm, orders, speed, 1 / FS))
    # to 1e-4 of the reading, or 1e-6 of the channel's strongest order (weak sidebands: 2e-4 of theirs)
    assert np.all(np.abs(td - sampled) < 1e-4 * td + 1e-6 * scale[None, :])
    # the two hold factors (eqs. S2, S3) matter at high orders: without them order 93 is > 1 % high
    k = list(orders).index(93.0)
    dphi = dm.d_angle
    ds = speed / FS / dynamics.propagator(dm, 1 / FS).m
    hold = np.sinc(93 * dphi / 2 / np.pi) ** 2 * np.sinc(93 * ds / 2 / np.pi) ** 2
    bare = ref[k] / hold
    assert np.abs(bare / td[k] - 1).min() > 0.01
    assert np.abs(sampled[k] / td[k] - 1).max() < 0.1 * np.abs(bare / td[k] - 1).min()


def _strongest_crossing_rpm(dm, order, rpm_lo, rpm_hi):
    """Speed of the largest steady-state peak of ``order`` over the 12 seat channels in a range."""
    grid = np.arange(rpm_lo, rpm_hi, 1.0)
    st = ss.steady_state_orders(dm, [order], grid * RPM, 50.0, outputs=CHANNELS)
    return float(grid[np.unravel_index(np.argmax(st.amplitude[:, 0, :]), st.amplitude[:, 0, :].shape)[0]])


@pytest.mark.slow
def test_slow_sweep_converges_to_the_steady_state(default_dm, core_lib):
    """A run-up through the strongest order-23 resonance between 2000 and 3000 rpm (default
    model with every excitation channel on: 1118 Hz, output shaft bending, at ~2920 rpm; TE
    alone: 954 Hz, the housing on its mounts, at ~2490 rpm; the study form's 1018 Hz at 2656 rpm)
    read by the run-up's own tracker: swept at the rate of a 64 s 600-6000 rpm ramp the cut lies
    on the steady state; at the rate of a 4 s ramp its peaks fall short. (32 s sufficed on the
    housing before issue 20 for 1 %; the cast housing's modes lie closer together there: at 32 s
    one seat reads 3.2 % low, at 64 s 1.9 %. The rate a sweep needs follows the mode spacing,
    harness.runup.sweep; here the claim is the run-up's 2 % rule and the convergence.) The sub-range is that
    peak +/- 200 rpm (two half-power bandwidths 2 zeta rpm ~ 100 rpm of a 2 % mode): the start-up
    transient (the run starts quasi-static, not in the steady state) has died before the flank,
    which a range starting on the flank would read as a sweep error. The run-ups step the FMU's model on
    the native FMU's compiled core (tests/core_runup.py: the numpy step's record to 1e-12)."""
    from core_runup import simulate_on_core
    from harness.orders.model_orders import TrackedOrder
    from harness.runup.analysis import analyse

    dm = default_dm
    centre = _strongest_crossing_rpm(dm, 23.0, 2000.0, 3000.0)
    lo, hi = centre - 200.0, centre + 200.0
    tracked = [TrackedOrder(23.0, "mesh", "mesh")]
    out = {}
    for full_ramp_s in (64.0, 32.0, 4.0):
        duration = full_ramp_s * (hi - lo) / 5400.0
        sig = runup.input_signal(lo, hi, duration, 50.0, FS)
        res = simulate_on_core(core_lib, dm, sig, CHANNELS)
        ana = analyse(res, tracked, "rms", FS, False, dm=dm, torque=50.0, band_hz=3000.0,
                      spectra=False)  # the cut and the steady state; not every channel's spectra
        # the comparison starts 50 rpm into the ramp: the run starts quasi-static, not in the steady
        # state, and a crossing next to the start (the default model's 1050 Hz mode at 2738 rpm)
        # would read its start-up transient (50 rpm: 0.3 s at the slow rate, > 30 decay times of
        # a 1 kHz 2 % mode)
        after = ana.cut.rpm >= lo + 50.0
        cut = ana.cut.amplitude[after, 0, :]
        ref = np.stack([np.interp(ana.cut.rpm[after], ana.steady.rpm, ana.steady.amplitude[:, 0, c])
                        for c in range(12)], 1)
        peak_ratio = ana.maxima[0][1] / order_peaks.cut_maximum(ana.steady.rpm, ana.steady.amplitude[:, 0, :])[1]
        out[full_ramp_s] = (np.abs(cut - ref).max(axis=0) / ref.max(axis=0), peak_ratio)
    curve_err, ratio = out[64.0]
    print("slow: curve", curve_err.max(), "peaks", ratio, "fast peaks", out[4.0][1])
    assert curve_err.max() < 0.03, curve_err  # the whole curve within 3 % of its peak (a 5 rpm lag on the flanks)
    # peaks within the run-up's own 2 % rule, and converging: the sweep's lag is first order in its
    # rate, so halving the rate (32 -> 64 s) must take off a good part of the largest deficit
    assert np.abs(ratio - 1).max() < 0.02, ratio
    assert np.abs(ratio - 1).max() < 0.75 * np.abs(out[32.0][1] - 1).max()
    _, fast = out[4.0]
    assert np.abs(fast - 1).max() > 3 * np.abs(ratio - 1).max()  # the test can tell a fast sweep


@pytest.mark.slow
def test_orders_job_writes_the_steady_state(tmp_path, capsys, monkeypatch):
    """The job's files; its PNGs are drawn by its forked workers, order 70's as the job draws it, order 23's
    built on the same path and counted (its panels with curves), not rendered (~1 CPU-s)."""
    import json

    import harness.orders.plots as order_plots
    from harness.cli import main

    from figure_helpers import count_instead_of_drawing, panels_with_curves

    count_instead_of_drawing(monkeypatch, order_plots, lambda path: path.name == "steady_state_23.png",
                             panels_with_curves)
    out = tmp_path / "ss"
    assert main(["orders", "--out", str(out), "--rpm-from", "2000", "--rpm-to", "3000", "--rpm-step", "5",
                 "--max-order", "30", "--orders", "70", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "steady state" in printed and "input_left" in printed
    summary = json.loads((out / "steady_state.json").read_text())
    assert [(s["order"], s["kind"]) for s in summary["orders"]] == [(23, "mesh"), (70, "user")]
    mesh = next(s for s in summary["orders"] if s["order"] == 23)
    channels = runup.model_channels(load_model(DEFAULT_MODEL))  # the seats, then the sensors
    assert [f"housing.{r['seat']}.a{r['direction'].lower()}" for r in mesh["channels"]] == list(channels)
    # each output seat whose maximum lies inside the range (a peak, not the range's edge on the
    # flank of a mode beyond it) peaks where order 23 crosses one of the model's modes (60 f / 23
    # rpm), inside that mode's half-power band (+/- zeta x rpm: ~50 rpm; the default model's
    # crossings in 2000-3000 rpm lie >= 150 rpm apart, so a wrong speed axis fails)
    crossings = 60.0 * np.asarray(summary["natural_frequencies_hz"]) / 23.0
    half_band = np.asarray(summary["damping_ratios"]) * crossings
    inside = [r for r in mesh["channels"] if r["seat"].startswith("output") and 2000.0 < r["rpm_at_max"] < 3000.0]
    assert len(inside) >= 4
    assert all(np.any(np.abs(crossings - r["rpm_at_max"]) < half_band) for r in inside)
    data = np.load(out / "steady_state.npz")
    assert data["amplitude"].shape == (201, 2, len(channels)) and list(data["outputs"]) == list(channels)
    assert (out / "steady_state_70.png").stat().st_size > 10000
    assert (out / "steady_state_23.png").read_text() == f"{len(channels)} panels"
    assert main(["orders", "--out", str(out), "--torque", "500"]) == 2
    assert "outside the model's excitation tables" in capsys.readouterr().err


def test_steady_state_refuses_speeds_outside_the_tables(default_dm):
    with pytest.raises(dynamics.InputError):
        ss.steady_state_orders(default_dm, [23.0], [12000 * RPM], 50.0)
    with pytest.raises(ValueError):
        ss.steady_state_orders(default_dm, [23.0], [0.0], 50.0)


def test_key_orders_are_the_mesh_orders_and_the_largest_others():
    from harness.jobs.orders import key_orders
    from harness.orders.model_orders import TrackedOrder

    tracked = [TrackedOrder(1.0, "w", "waviness"), TrackedOrder(22.0, "s", "sideband"), TrackedOrder(23.0, "m", "mesh"),
               TrackedOrder(24.0, "s", "sideband"), TrackedOrder(46.0, "m2", "mesh"), TrackedOrder(70.0, "u", "user")]
    amp = np.ones((5, 6, 3))
    amp[2, 1, 1] = 9.0  # 22 the largest response, 70 the next
    amp[4, 5, 0] = 4.0
    amp[:, 2, :] = amp[:, 4, :] = 0.0  # the mesh orders are plotted whatever their level
    assert key_orders(tracked, amp) == [1, 2, 4, 5]
    assert key_orders(tracked, amp, n_extra=0) == [2, 4]


@pytest.mark.slow
def test_orders_job_writes_the_key_pngs_by_default_and_every_png_on_request(tmp_path, no_figures):
    """Which PNGs the job writes (their names; conftest.no_figures leaves each an empty file: what a
    figure holds is test_orders_job_writes_the_steady_state's)."""
    import json

    from harness.cli import main

    common = ["orders", "--rpm-from", "2000", "--rpm-to", "2400", "--rpm-step", "20", "--max-order", "30",
              "--orders", "50,70,71", "--quiet", "--workers", "1"]
    assert main([*common, "--out", str(tmp_path / "key")]) == 0
    assert main([*common, "--out", str(tmp_path / "all"), "--plots", "all"]) == 0
    key = json.loads((tmp_path / "key" / "steady_state.json").read_text())
    every = [s["order"] for s in key["orders"]]
    mesh = [s["order"] for s in key["orders"] if s["kind"] == "mesh"]
    assert len(every) > len(mesh) + 2  # the default leaves some out
    assert set(mesh) <= set(key["plotted_orders"]) and len(key["plotted_orders"]) == len(mesh) + 2

    def pngs(d):
        return sorted(float(p.stem.split("_")[-1]) for p in (tmp_path / d).glob("steady_state_*.png"))

    assert pngs("key") == sorted(key["plotted_orders"])
    assert pngs("all") == sorted(every)
    for d in ("key", "all"):  # the data files hold every order either way
        assert np.load(tmp_path / d / "steady_state.npz")["amplitude"].shape[1] == len(every)
