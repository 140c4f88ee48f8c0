"""The run-up's analysis: order cuts, peaks, steady-state reference, order map, Campbell diagram and
spectra of one FMU result (:class:`RunupAnalysis`), the reading limits of its peaks, and the
per-order sections and processing settings of resonances.json.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from reducer_fmu.model.units import RPM

from harness.orders import peaks as order_peaks, spectra as order_spectra
from harness.orders.angle_domain import RPM_PER_RAD_S
from harness.orders.campbell_diagram import campbell
from .ramp import resonance_table, sensor_band
from .settings import CUT_HOP_REVS, CUT_REVS, DEFAULT_MAP_CHANNEL, MAP_HOP_REVS, MAP_REVS, SPECTRUM_RESOLUTION_HZ, \
    STEADY_RPM_STEP, UFF_RPM_STEP


CHANNEL_GROUP = 6  # channels order-tracked at once (the memory they take: above)


@dataclass
class RunupAnalysis:
    """Everything the files and plots of a run-up are made from (one estimator for all of them).

    ``cut``: :class:`harness.orders.spectra.OrderCut` of every tracked order and channel;
    ``peaks`` / ``maxima``: per order, :func:`harness.orders.peaks.resonance_peaks` and
    :func:`harness.orders.peaks.cut_maximum` of its cut; ``steady``: the steady-state
    reference (:class:`reducer_fmu.dynamics.steady_state.SteadyState`, or None) and
    ``steady_peaks`` its peaks per order; ``map`` / ``campbell``: (axis, rpm, amplitude)
    of the map channel; ``spectra``: (frequency, rpm, amplitude (n_f, n_seg, n_channels)).
    """

    tracked: list
    channels: tuple
    map_channel: str
    cut: object
    peaks: list
    maxima: list
    steady: object
    steady_peaks: list
    map: tuple
    campbell: tuple
    spectra: tuple
    band_hz: float
    sample_rate: float


def analysis_band_hz(tracked, rpm_to: float, sample_rate: float, cutoff_hz: float) -> float:
    """Top of the frequency band the run-up is read in: 10 % above the highest tracked order at
    the top speed, within the modal cut-off and the Nyquist frequency."""
    top = 1.1 * max(t.order for t in tracked) * rpm_to / 60.0
    return float(min(top, cutoff_hz, 0.5 * sample_rate))


def steady_grid(record_rpm) -> np.ndarray:
    """The steady-state reference's speeds (rpm) for a record from ``record_rpm[0]`` to ``record_rpm[1]``."""
    lo, hi = record_rpm
    return np.arange(max(lo, STEADY_RPM_STEP), hi + 0.5 * STEADY_RPM_STEP, STEADY_RPM_STEP)


def record_rpm_of(signal) -> tuple:
    """``(first, last)`` speed (rpm) of the record a run on ``signal`` (time, motor_speed, ...) gives, as
    :func:`analyse` reads it: the FMU's ``motor_speed`` output after each step is the input that step
    held, so the record runs from the signal's first to its last but one speed (rows at standstill
    left out)."""
    s = np.asarray(signal["motor_speed"][:-1], dtype=float)
    s = s[s > 0]
    return float(s[0] * RPM_PER_RAD_S), float(s[-1] * RPM_PER_RAD_S)  # as harness.orders.spectra.track_orders


def steady_reference(dm, orders, grid_rpm, torque: float, scaling: str, sample_rate: float, channels):
    """The steady-state reference of the run-up's ``orders`` at ``channels`` on ``grid_rpm``
    (:func:`steady_grid`): :func:`reducer_fmu.dynamics.steady_state.steady_state_orders` with the FMU
    step's first-order hold."""
    from reducer_fmu.dynamics.steady_state import steady_state_orders

    return steady_state_orders(dm, orders, np.asarray(grid_rpm) * RPM, torque, scaling=scaling,
                               step_size=1.0 / sample_rate, outputs=channels)


def _tracked_group(res, names, keep, with_sensor: bool, sample_rate: float, orders, scaling: str, max_order: float):
    """The order cuts of the channels ``names`` of ``res`` (speed > 0 rows ``keep``, or None: all)."""
    t, speed = (res["time"], res["motor_speed"]) if keep is None else (res["time"][keep], res["motor_speed"][keep])
    a = np.column_stack([res[c] if keep is None else res[c][keep] for c in names])
    a = sensor_band(a, sample_rate) if with_sensor else a
    return order_spectra.track_orders(t, a, speed, orders, revs_per_block=CUT_REVS, hop_revs=CUT_HOP_REVS,
                                      scaling=scaling, max_order=max_order)


def analyse(res: np.ndarray, tracked, scaling: str, sample_rate: float, with_sensor: bool,
            map_channel: str = DEFAULT_MAP_CHANNEL, dm=None, torque: float | None = None,
            band_hz: float | None = None, channels=None, spectra: bool = True, steady=None,
            workers=None, shared_record: str | None = None) -> RunupAnalysis:
    """Order cuts, peaks, steady state, map, Campbell and spectra of a run-up result (structured array).

    ``channels``: the housing channels to analyse (default: every ``housing.*`` field of ``res``,
    in its order: the seats, then the sensors). ``spectra=False`` leaves the spectra of every
    channel (spectra.uff) out: ``RunupAnalysis.spectra`` is then None. ``steady``: the steady-state
    reference computed beforehand (the job computes it beside the FMU run, on the grid of
    :func:`record_rpm_of`); used when its speeds are this record's :func:`steady_grid`, else computed.
    ``workers`` (:class:`harness.output.workers.Workers`) whose ``shared`` object ``shared_record`` is
    ``res`` itself (shared memory allocated before their fork, :func:`harness.runup.simulation.shared_record`):
    the channel groups after the first are order-tracked there, beside this process, with no copy of the
    record; the same values."""
    if channels is None:
        channels = tuple(n for n in res.dtype.names if n.startswith("housing."))
    t = res["time"]
    speed = res["motor_speed"]
    keep = speed > 0
    trim = not keep.all()
    if trim:
        t, speed = t[keep], speed[keep]

    def stacked(names):  # the channels ``names`` as columns, trimmed, in the sensor band when asked
        a = np.column_stack([res[c][keep] if trim else res[c] for c in names])
        return sensor_band(a, sample_rate) if with_sensor else a

    orders = np.array([o.order for o in tracked])
    max_order = 1.1 * orders.max()
    # a few channels at a time: each group's copy, anti-alias filtered and resampled signals are all
    # that is held besides the record (every channel at once: ~330 MB more on the default run-up)
    groups = [channels[i:i + CHANNEL_GROUP] for i in range(0, len(channels), CHANNEL_GROUP)]
    piece = (None if not trim else keep, with_sensor, sample_rate, orders, scaling, max_order)
    if workers is not None and workers.parallel and shared_record is not None:
        from harness.output.workers import Shared

        others = [workers.submit(_tracked_group, Shared(shared_record), g, *piece) for g in groups[1:]]
        cuts = [_tracked_group(res, groups[0], *piece)] + [f.result() for f in others]
    else:
        cuts = [_tracked_group(res, g, *piece) for g in groups]
    cut = replace(cuts[0], amplitude=np.concatenate([c.amplitude for c in cuts], axis=2))
    del cuts
    peaks = [order_peaks.resonance_peaks(cut.rpm, cut.amplitude[:, k, :], o) for k, o in enumerate(orders)]
    maxima = [order_peaks.cut_maximum(cut.rpm, cut.amplitude[:, k, :]) for k in range(orders.size)]
    steady_peaks = [None] * orders.size
    if dm is None:
        steady = None
    else:
        grid = steady_grid(cut.record_rpm)
        if steady is None or not np.array_equal(steady.rpm, grid):
            steady = steady_reference(dm, orders, grid, torque, scaling, sample_rate, channels)
        steady_peaks = [order_peaks.resonance_peaks(steady.rpm, steady.amplitude[:, k, :], o)
                        for k, o in enumerate(orders)]
    x_map = stacked([map_channel])[:, 0]
    o_axis, m_rpm, omap = order_spectra.order_map(t, x_map, speed, max_order=max_order, revs_per_block=MAP_REVS,
                                                  hop_revs=MAP_HOP_REVS, scaling=scaling)
    nseg = int(round(sample_rate / SPECTRUM_RESOLUTION_HZ))
    band = band_hz if band_hz is not None else 0.5 * sample_rate
    camp = campbell(t, x_map, speed, nperseg=nseg, scaling=scaling, max_frequency_hz=band)
    spec = campbell(t, stacked(channels), speed, nperseg=nseg, overlap=0.0, scaling=scaling, max_frequency_hz=band) \
        if spectra else None
    return RunupAnalysis(list(tracked), tuple(channels), map_channel, cut, peaks, maxima, steady, steady_peaks,
                         (o_axis, m_rpm, omap), camp, spec, float(band), float(sample_rate))


#: a reading below this fraction of the strongest tracked order in the same block and channel is
#: at the floor: the run-up's accelerations carry content locked to no order at 1e-5 to 1e-4 of
#: the strongest order (wandering between orders 0.3 and 3.5 with speed in the default run-up,
#: absent at constant speed; docs/method.md section 8), and the tracker itself reaches -100 dB
FLOOR_FRACTION = 1e-3
#: a tracked order within this distance and this many times stronger leaks into the reading
LEAK_DISTANCE, LEAK_RATIO = 1.5, 10.0


#: a peak this many times above the steady state of its order at that speed is not the order's
#: own response (a swept resonance reads a few per cent either side of it, never this much)
ABOVE_STEADY_RATIO = 3.0


def reading_limit(cut_amplitude, orders, k: int, c: int, block: int, steady=None):
    """Why a peak of order ``orders[k]`` in channel ``c`` at ``block`` may not be the order's own
    amplitude, or None: the floor, leakage from a much stronger order next to it (2-revolution
    blocks separate orders one apart only while the neighbour changes slowly), or a reading far
    above ``steady``, the order's steady-state amplitude at that speed (when known)."""
    a = cut_amplitude[block, :, c]
    if a[k] < FLOOR_FRACTION * a.max():
        return "analysis floor"
    near = [j for j in range(len(orders)) if j != k and abs(orders[j] - orders[k]) <= LEAK_DISTANCE]
    if near:
        j = max(near, key=lambda i: a[i])
        if a[j] > LEAK_RATIO * a[k]:
            return f"leakage from order {orders[j]:g} ({a[j] / a[k]:.0f}x stronger)"
    if steady is not None and a[k] > ABOVE_STEADY_RATIO * steady:
        return (f"{a[k] / steady:.0f}x the steady state: not this order's own response (content locked to "
                f"no order, or leakage)") if steady > 0 else "no steady-state response: not this order's own"
    return None


def order_sections(ana: RunupAnalysis, natural_hz, descriptions, damping=None) -> list[dict]:
    """resonances.json's per-order sections: order, label, kind, the channel rows and the
    comparison with the steady state (peaks whose reading is limited are flagged and left out
    of the comparison). ``damping``: the modes' damping ratios; with them a run-up peak is
    compared with the steady-state peak of the same mode (half-power band), else the nearest
    in rpm."""
    out = []
    smear = (ana.cut.rpm, ana.cut.speed_smear_rpm)
    orders = [t.order for t in ana.tracked]
    for k, tr in enumerate(ana.tracked):
        pk = ana.peaks[k]
        rows = resonance_table(tr.order, ana.maxima[k][0], ana.maxima[k][1], pk, natural_hz, descriptions,
                               ana.channels, smear=smear, steady_peaks=ana.steady_peaks[k], damping=damping)
        for c, r in enumerate(rows):
            def limit(block):
                ss = None if ana.steady is None else float(np.interp(ana.cut.rpm[block], ana.steady.rpm,
                                                                     ana.steady.amplitude[:, k, c]))
                return reading_limit(ana.cut.amplitude, orders, k, c, block, ss)

            for p, block in zip(r["peaks"], pk.index[pk.channel == c]):
                p["reading_limit"] = limit(int(block))
            r["max_reading_limit"] = limit(int(np.argmin(np.abs(ana.cut.rpm - r["rpm_at_max"]))))
        ratios = [p["steady_state"]["ratio"] for r in rows for p in r["peaks"]
                  if p.get("steady_state") and p["steady_state"]["ratio"] is not None and not p["reading_limit"]]
        section = {"order": tr.order, "label": tr.label, "kind": tr.kind, "channels": rows}
        if ana.steady is not None:
            section["steady_state_comparison"] = {
                "n_peaks_matched": len(ratios),
                "n_peaks_limited": sum(bool(p["reading_limit"]) for r in rows for p in r["peaks"]),
                "worst_ratio": max(ratios, key=lambda r: abs(r - 1.0)) if ratios else None,
                "within_5_percent": bool(ratios) and all(abs(r - 1.0) <= 0.05 for r in ratios)}
        out.append(section)
    return out


def processing_settings(ana: RunupAnalysis) -> dict:
    """The processing settings of a run-up, as resonances.json and the report state them."""
    c = ana.cut
    pk_rpm = np.concatenate([p.rpm for p in ana.peaks]) if ana.peaks else np.zeros(0)
    return {
        "order_cut": {**c.settings.as_dict(), "estimator": "single-frequency DFT at the exact order per block "
                      "(harness.orders.spectra.order_amplitudes), window-corrected",
                      "speed_smear_rpm": {"min": float(c.speed_smear_rpm.min()), "max": float(c.speed_smear_rpm.max()),
                                          "definition": "speed change from the first to the last sample of a block"},
                      "covered_rpm": [float(c.rpm[0]), float(c.rpm[-1])], "record_rpm": list(c.record_rpm)},
        "order_map": {"revs_per_block": MAP_REVS, "hop_revs": MAP_HOP_REVS, "window": "hann",
                      "order_resolution": 1.0 / MAP_REVS, "channel": ana.map_channel},
        "campbell": {"resolution_hz": SPECTRUM_RESOLUTION_HZ, "segment_s": 1.0 / SPECTRUM_RESOLUTION_HZ,
                     "overlap": 0.5, "window": "hann", "band_hz": [0.0, ana.band_hz], "channel": ana.map_channel},
        "order_cuts_uff": {"rpm_step": UFF_RPM_STEP, "blocks": "the block nearest each step of the speed grid"},
        "spectra_uff": None if ana.spectra is None else {"resolution_hz": SPECTRUM_RESOLUTION_HZ, "overlap": 0.0,
                                                         "band_hz": [0.0, ana.band_hz]},
        "peak_estimator": order_peaks.PEAK_ESTIMATOR,
        "peak_selection": "scipy.signal.find_peaks: height >= 20 % and prominence >= 10 % of the channel maximum",
        "n_peaks": int(pk_rpm.size),
    }
