"""Run-up study through the FMU: input signals, option checks, sweep rate, resonance table.

Plain functions over plain data (numpy structured arrays as fmpy uses them). Speeds
are rpm only at the edges (names say so); inside everything is SI.
"""
from __future__ import annotations

import math

import numpy as np

from reducer_fmu.model.units import RPM
from reducer_fmu.structure.global_assembly import SEAT_ORDER

AXES = ("ax", "ay", "az")
#: the 12 bearing-seat channels every model has; a model's own list (seats, then its sensors)
#: is :func:`model_channels`
CHANNELS = tuple(f"housing.{seat}.{ax}" for seat in SEAT_ORDER for ax in AXES)
SENSOR_BAND_HZ = (2.0, 15000.0)  # study Table 6 accelerometers


class OptionError(ValueError):
    """A run-up option that cannot work; the message says why and what to change."""


#: the speed profiles of a run-up: ``adaptive`` sweeps at the rate the order cut can read at each
#: speed (:mod:`harness.runup.sweep`), ``linear`` at one constant rate (:func:`default_duration`)
RAMPS = ("adaptive", "linear")


def check_duration(duration: float, rpm_from: float, rpm_to: float, min_revolutions: float = 0.0,
                   revolutions: float | None = None) -> None:
    """Refuse a ramp duration the analysis cannot use: the ramp turns the pinion ``revolutions``
    times (a linear ramp: ``duration * (rpm_from + rpm_to) / 120``), which must reach
    ``min_revolutions`` (the analysis's longest block and one hop)."""
    if not duration > 0:
        raise OptionError(f"--duration must be > 0 s, got {duration:g}")
    revs = duration * (rpm_from + rpm_to) / 120.0 if revolutions is None else revolutions
    if revs < min_revolutions:
        raise OptionError(f"--duration {duration:g} s turns the pinion {revs:.1f} revolutions from "
                          f"{rpm_from:g} to {rpm_to:g} rpm; the analysis needs at least {min_revolutions:g}: "
                          f"use --duration >= {duration * min_revolutions / revs:.3g} s")


def check_options(rpm_from: float, rpm_to: float, torque: float, duration: float | None, sample_rate: float,
                  orders, z1: int, table_rpm_max: float | None = None, table_torque=None,
                  min_revolutions: float = 0.0, ramp: str = "linear") -> None:
    """Refuse options that cannot give a valid run-up, before anything is simulated.

    The sample rate must resolve the highest tracked order at the top speed:
    ``sample_rate > 2 * max(orders) * rpm_to / 60`` (Nyquist). ``duration`` None (the default
    duration, which needs the modes) is left to :func:`check_duration` once it is known.
    """
    if not (math.isfinite(rpm_from) and math.isfinite(rpm_to)) or rpm_from < 0:
        raise OptionError(f"--rpm-from must be >= 0 and finite, got {rpm_from}")
    if rpm_from >= rpm_to:
        raise OptionError(f"--rpm-from ({rpm_from:g}) must be below --rpm-to ({rpm_to:g}): a run-up goes up")
    if ramp not in RAMPS:
        raise OptionError(f"--ramp must be one of {RAMPS}, got {ramp!r}")
    if ramp == "adaptive" and not rpm_from > 0:
        raise OptionError("--ramp adaptive needs --rpm-from > 0 (its rate falls with the speed squared): "
                          "from standstill use --ramp linear")
    if not (math.isfinite(torque) and torque != 0.0):
        raise OptionError(f"--torque must be finite and nonzero, N.m (> 0 the drive flank, < 0 the coast flank), "
                          f"got {torque:g}")
    if table_torque is not None and not (table_torque[0] <= abs(torque) <= table_torque[1]):
        raise OptionError(f"--torque {torque:g} N.m: |T| is outside the model's excitation tables "
                          f"({table_torque[0]:g} - {table_torque[1]:g} N.m, either flank); widen [tables].torque_nm")
    if table_rpm_max is not None and rpm_to > table_rpm_max * (1 + 1e-9):
        raise OptionError(f"--rpm-to {rpm_to:g} rpm is above the excitation tables' top speed {table_rpm_max:g} rpm")
    if duration is not None and ramp == "linear":  # the adaptive profile's revolutions need the model
        check_duration(duration, rpm_from, rpm_to, min_revolutions)
    orders = list(orders)
    if not orders or min(orders) <= 0:
        raise OptionError(f"orders must be positive, got {orders}")
    f_top = max(orders) * rpm_to / 60.0
    if not sample_rate > 2.0 * f_top:
        raise OptionError(f"--sample-rate {sample_rate:g} Hz is too low: order {max(orders):g} at {rpm_to:g} rpm "
                          f"is {f_top:.0f} Hz, so the Nyquist limit needs more than {2 * f_top:.0f} Hz")


def _allowed_rates(natural_hz, zeta, order: float, rpm_from: float, rpm_to: float, n_time_constants: float,
                   revs_per_block: float | None, smear_fraction: float):
    """``(rate, n)``: the highest shaft acceleration (rev/s^2) each mode ``order`` crosses
    allows (:func:`default_duration`'s two rules) and the speed (rev/s) where it is crossed."""
    natural_hz = np.atleast_1d(np.asarray(natural_hz, dtype=float))
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), natural_hz.shape)
    f_lo, f_hi = order * rpm_from / 60.0, order * rpm_to / 60.0
    crossed = (natural_hz >= f_lo) & (natural_hz <= f_hi)
    fn, z = natural_hz[crossed], zeta[crossed]
    rate = 4.0 * math.pi * z**2 * fn**2 / n_time_constants / order  # rev/s^2
    if revs_per_block is not None:
        rate = np.minimum(rate, 2.0 * smear_fraction * z * fn**2 / (revs_per_block * order**2))
    return rate, fn / order


def default_duration(natural_hz, zeta, order: float, rpm_from: float, rpm_to: float,
                     n_time_constants: float = 5.0, minimum: float = 1.0, revs_per_block: float | None = None,
                     smear_fraction: float = 0.5) -> float:
    """Shortest linear run-up (s) whose order cut reads every resonance of ``order`` at its steady-state height.

    Two conditions, each on every mode the order crosses (docs/method.md section 8):

    * Physical: a ramp sweeps the order's frequency at ``df/dt = order a`` (``a`` the shaft
      acceleration, rev/s^2); crossing the half-power band ``2 zeta f_n`` of a mode then
      takes ``2 zeta f_n / (df/dt)``, and asking that to last ``n_time_constants`` decay
      times ``1 / (2 pi zeta f_n)`` gives ``df/dt <= 4 pi zeta^2 f_n^2 / n``.
    * Analysis (when ``revs_per_block`` is given): an order-tracking block of ``R``
      revolutions lasts ``R O / f_n`` at the speed where the order meets the mode, so
      the shaft accelerates by ``a R O / f_n`` (rev/s) over it and the
      order's frequency by ``a R O^2 / f_n``; this speed smear must stay within
      ``smear_fraction`` of the half-power band: ``a <= 2 smear_fraction zeta f_n^2 /
      (R O^2)``.

    The slowest-allowed ramp over the crossed modes sets ``T`` (at least ``minimum``).
    """
    rate, _ = _allowed_rates(natural_hz, zeta, order, rpm_from, rpm_to, n_time_constants, revs_per_block,
                             smear_fraction)
    if not rate.size:
        return minimum
    return max(minimum, (rpm_to - rpm_from) / 60.0 / float(rate.min()))


def mode_rule_constant(natural_hz, zeta, order: float, rpm_from: float, rpm_to: float,
                       n_time_constants: float = 5.0, revs_per_block: float | None = None,
                       smear_fraction: float = 0.5):
    """``c`` (1/rev) of the profile ``a = c n^2`` (n in rev/s, a in rev/s^2) that meets
    :func:`default_duration`'s two rules at every mode ``order`` crosses, or None when it
    crosses none.

    Both rules allow a rate that grows with the square of the crossing speed ``n_j = f_n / O``
    (``4 pi zeta^2 O n_j^2 / n`` and ``2 smear_fraction zeta n_j^2 / R``): ``c`` is the smallest
    ``a_j / n_j^2``, so every mode is swept within its rules where it is crossed and the
    tightest one at its limit.
    """
    rate, n_j = _allowed_rates(natural_hz, zeta, order, rpm_from, rpm_to, n_time_constants, revs_per_block,
                               smear_fraction)
    return float(np.min(rate / n_j**2)) if rate.size else None


def input_signal(rpm_from: float, rpm_to: float, duration: float, torque: float, sample_rate: float) -> np.ndarray:
    """fmpy input: structured array (time s, motor_speed rad/s, motor_torque N.m), linear ramp."""
    n = int(round(duration * sample_rate)) + 1
    t = np.arange(n) / sample_rate
    sig = np.zeros(n, dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    sig["time"] = t
    sig["motor_speed"] = (rpm_from + (rpm_to - rpm_from) * t / duration) * RPM
    sig["motor_torque"] = torque
    return sig


def sensor_band(x, sample_rate: float, band=SENSOR_BAND_HZ, order: int = 4):
    """The accelerometers' pass band (study Table 6: 2 - 15000 Hz), zero-phase Butterworth.

    ``x`` (n,) or (n, channels) in m/s2, sampled at ``sample_rate`` (Hz). The upper edge is
    dropped when it is above 0.95 x Nyquist (the signal holds nothing above Nyquist).
    """
    from scipy.signal import butter, sosfiltfilt

    nyq = 0.5 * sample_rate
    lo, hi = band
    if hi < 0.95 * nyq:
        sos = butter(order, [lo, hi], btype="bandpass", fs=sample_rate, output="sos")
    else:
        sos = butter(order, lo, btype="highpass", fs=sample_rate, output="sos")
    return sosfiltfilt(sos, np.asarray(x, dtype=float), axis=0)


def _nearest_steady_peak(steady_peaks, c: int, rpm: float, window_rpm: float):
    """The steady-state peak of channel ``c`` nearest ``rpm`` within ``window_rpm``, or None."""
    if steady_peaks is None:
        return None
    cand = steady_peaks.of_channel(c)
    if not cand:
        return None
    r, a = min(cand, key=lambda p: abs(p[0] - rpm))
    return (r, a) if abs(r - rpm) <= window_rpm else None


def resonance_table(order: float, rpm_at_max, max_amplitude, peaks, natural_hz, descriptions,
                    channels=CHANNELS, smear=None, steady_peaks=None, steady_window: float = 0.05,
                    damping=None) -> list[dict]:
    """Rows of the study's result table for one order: per channel, its maximum and its peaks.

    Parameters
    ----------
    order : the order of the cut.
    rpm_at_max, max_amplitude : (n_channels,) the channel maxima of the cut
        (:func:`harness.orders.peaks.cut_maximum`), rpm and m/s2.
    peaks : :class:`harness.orders.peaks.ResonancePeaks` of the same cut (same estimator).
    natural_hz, descriptions : natural frequencies (Hz) of the modes a peak may sit on,
        their descriptions; mode numbers count from 1 in this list.
    channels : channel names ``housing.<seat or sensor>.a<x|y|z>``.
    smear : optional ``(rpm, smear_rpm)`` of the cut's blocks: the speed change over the
        block at each peak is interpolated from it.
    steady_peaks : optional ResonancePeaks of the steady-state reference of the same order;
        each peak gets the steady-state peak of its channel within ``steady_window``
        (relative, in rpm) and the ratio run-up / steady state.
    damping : optional modal damping ratios of ``natural_hz``: then the steady-state peak is
        the one on the same mode, within its half-power band
        (:func:`harness.orders.peaks.same_mode_pairs`), instead of the nearest in rpm.

    For each peak the excitation frequency ``order rpm / 60`` (eq. 43) is matched to the
    nearest natural frequency.
    """
    natural_hz = np.asarray(natural_hz, dtype=float)
    rows = []
    for c, name in enumerate(channels):
        _, seat, ax = name.split(".")
        out = []
        pairs = None
        if damping is not None and steady_peaks is not None:
            from harness.orders.peaks import same_mode_pairs

            mine, theirs = peaks.of_channel(c), steady_peaks.of_channel(c)
            pairs = same_mode_pairs(order, [p[0] for p in mine], [p[1] for p in mine], [p[0] for p in theirs],
                                    natural_hz, damping)
        for i, (p_rpm, p_amp) in enumerate(peaks.of_channel(c)):
            f = order * p_rpm / 60.0
            j = int(np.argmin(np.abs(np.log(natural_hz / f))))
            entry = {"rpm": p_rpm, "amplitude_m_per_s2": p_amp, "excitation_hz": f,
                     "natural_frequency_hz": float(natural_hz[j]), "mode": j + 1,
                     "mode_description": descriptions[j],
                     "relative_difference": float((f - natural_hz[j]) / natural_hz[j])}
            if smear is not None:
                entry["speed_smear_rpm"] = float(np.interp(p_rpm, *smear))
            if pairs is None:
                ss = _nearest_steady_peak(steady_peaks, c, p_rpm, steady_window * p_rpm)
            else:
                ss = theirs[pairs[i]] if pairs[i] >= 0 else None
            if steady_peaks is not None:
                entry["steady_state"] = None if ss is None else {
                    "rpm": ss[0], "amplitude_m_per_s2": ss[1], "ratio": p_amp / ss[1] if ss[1] > 0 else None}
            out.append(entry)
        rows.append({"seat": seat, "direction": ax[-1].upper(), "channel": name,
                     "rpm_at_max": float(rpm_at_max[c]), "max_amplitude_m_per_s2": float(max_amplitude[c]),
                     "peaks": out})
    return rows


def largest_peak(row: dict):
    """The peak of a resonance-table row with the largest amplitude, or None."""
    return max(row["peaks"], key=lambda p: p["amplitude_m_per_s2"]) if row["peaks"] else None


def format_resonance_table(rows, order: float, scaling: str, label: str = "") -> str:
    """The resonance table of one order as text, laid out like the study's result tables."""
    title = f"Order {order:g}" + (f" ({label})" if label else "")
    lines = [f"{title}, {scaling.upper()}: speed at maximum amplitude per bearing seat or sensor and direction",
             f"{'seat/sensor':<14}{'dir':>4}{'speed (rpm)':>13}{'amplitude (m/s2)':>18}  nearest mode of the largest peak"]
    for r in rows:
        best = largest_peak(r)
        mode = (f"{best['natural_frequency_hz']:.0f} Hz (mode {best['mode']}, {best['mode_description']})"
                if best else "-")
        # the cut's maximum can lie at an end of the record, still rising into a resonance above it:
        # then the mode beside it belongs to another speed, so say which
        if best and best["amplitude_m_per_s2"] < r["max_amplitude_m_per_s2"]:
            mode = (f"maximum not a peak; largest peak {best['amplitude_m_per_s2']:.4g} at {best['rpm']:.0f} rpm: "
                    + mode)
        elif not best:
            mode = "maximum not a peak; no peak"
        lines.append(f"{r['seat']:<14}{r['direction']:>4}{r['rpm_at_max']:>13.0f}"
                     f"{r['max_amplitude_m_per_s2']:>18.4g}  {mode}")
    return "\n".join(lines)


def model_channels(model) -> tuple:
    """The housing acceleration channels of a model file, as its FMU names them: the 4 bearing
    seats x, y, z (:data:`CHANNELS`), then each ``[[sensors]]`` entry's (CONTRACTS.md C1)."""
    from reducer_fmu.dynamics.forced_response import acc_output_names

    return acc_output_names(model)


def simulate_in_process(dm, signal: np.ndarray, outputs=None) -> np.ndarray:
    """The run-up of :func:`input_signal` through the FMU's physics in this process (no FMI).

    ``dm`` is the FMU's :class:`reducer_fmu.dynamics.forced_response.DynamicModel`; the result is a
    structured array like fmpy's (``time``, ``motor_speed`` and ``outputs``), one row per
    communication point; ``outputs`` default to the model's acceleration channels (seats, then
    sensors). Each step holds the inputs of its start, as the FMU does; the
    FMU equals this in-process model bit for bit (tests/test_fmu_runs.py), so tests and
    studies that need many run-ups can skip the FMI layer.
    """
    from reducer_fmu.dynamics import forced_response as dynamics

    t = signal["time"]
    times, y, _ = dynamics.simulate(dm, signal["motor_speed"][:-1], signal["motor_torque"][:-1], float(t[1] - t[0]))
    return runup_record(dm, signal, times, y, outputs)


def runup_record(dm, signal: np.ndarray, times: np.ndarray, y: np.ndarray, outputs=None) -> np.ndarray:
    """The structured array of :func:`simulate_in_process` from a stepped run-up: ``times`` and the
    outputs ``y`` (one column per ``dm.output_names``) of ``signal``'s inputs; ``outputs`` default to
    the acceleration channels."""
    names = dm.output_names
    outputs = tuple(dm.acc_names) if outputs is None else tuple(outputs)
    res = np.zeros(times.size, dtype=[("time", float), ("motor_speed", float)] + [(n, float) for n in outputs])
    res["time"] = times
    res["motor_speed"] = signal["motor_speed"]
    for n in outputs:
        res[n] = y[:, names.index(n)]
    return res
