"""Plots and report.html of a drive-cycle run (:mod:`harness.cycle.job`; PNG, matplotlib Agg).

Time in s on every abscissa (a drive cycle's speed is not monotonic, so nothing is plotted
against speed); levels in dB re 1 m/s2 (RMS), speeds in rpm, torque in N.m, as labelled.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import analysis as ca
from harness.orders.angle_domain import RPM_PER_RAD_S
from harness.output.plots import _save, plt

DB_RANGE = 60.0  # colour range of a spectrogram below its maximum, as the run-up's maps


def _torque_panel(ax, trace, events):
    """Torque (left axis) and speed (right axis) of the trace, with the reversal events marked."""
    ax.plot(trace.time, trace.torque, color="k", lw=1.0)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_ylabel("torque (N.m)")
    ax.set_xlabel("time (s)")
    right = ax.twinx()
    right.plot(trace.time, trace.speed * RPM_PER_RAD_S, color="tab:blue", lw=1.0)
    right.set_ylabel("speed (rpm)", color="tab:blue")
    for ev in events:
        ax.axvline(ev.time, color="tab:red", ls=":", lw=0.8)
        ax.annotate(ev.kind, (ev.time, ax.get_ylim()[1]), fontsize=7, color="tab:red", ha="center", va="bottom")


def plot_spectrogram(path, f, t_seg, level_db, trace, events, location: str, z1: int, n_harmonics: int = 3):
    """Spectrogram of one location over the torque and speed of the trace."""
    fig = plt.figure(figsize=(10, 7))
    # a column of its own for the colour bar: the speed axis of the lower panel needs the right margin
    grid = fig.add_gridspec(2, 2, height_ratios=[3, 1], width_ratios=[40, 1], hspace=0.08, wspace=0.03,
                            left=0.08, right=0.9, top=0.94, bottom=0.08)
    ax = fig.add_subplot(grid[0, 0])
    low = fig.add_subplot(grid[1, 0], sharex=ax)
    top = 5.0 * np.ceil(level_db.max() / 5.0)
    mesh = ax.pcolormesh(t_seg, f, level_db, shading="nearest", cmap="viridis", vmin=top - DB_RANGE, vmax=top)
    fig.colorbar(mesh, cax=fig.add_subplot(grid[0, 1]), label="dB re 1 m/s2 (RMS, X+Y+Z)")
    rpm = trace.speed * RPM_PER_RAD_S
    for h in range(1, n_harmonics + 1):
        ax.plot(trace.time, h * z1 * rpm / 60.0, color="w", lw=1.0 if h == 1 else 0.7, ls="-" if h == 1 else "--",
                label=f"order {h * z1} ({h} x mesh)")
    for ev in events:
        ax.axvline(ev.time, color="tab:red", ls=":", lw=0.8)
    ax.set_ylim(f[0], f[-1])
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"Housing {location}: spectrogram ({1 / ca.SPECTROGRAM_SEGMENT_S:g} Hz bins, "
                 f"{1e3 * ca.SPECTROGRAM_SEGMENT_S:g} ms Hann, {100 * ca.SPECTROGRAM_OVERLAP:g} % overlap)")
    ax.legend(loc="upper left", fontsize=8, facecolor="0.25", labelcolor="w", framealpha=0.8)
    ax.tick_params(labelbottom=False)
    _torque_panel(low, trace, events)
    return _save(fig, path, tight=False)


def plot_order_cut(path, cuts, orders, locs: dict, order: float, trace, events):
    """Order ``order`` against time, per location (RMS of the 3 axes' order amplitudes), over the torque."""
    k = list(orders).index(order)
    fig, (ax, low) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    col = 0
    for i, (loc, names) in enumerate(locs.items()):
        n = len(names)
        for s, c in enumerate(cuts):
            a = np.sqrt(np.sum(c.amplitude[:, k, col:col + n] ** 2, axis=1))
            ax.plot(c.time, 20 * np.log10(np.maximum(a, 1e-12)), color=f"C{i % 10}",
                    label=loc if s == 0 else None, lw=1.0)
        col += n
    ax.set_ylabel("dB re 1 m/s2 (RMS)")
    ax.set_title(f"Order {order:g} of the housing accelerations (2-revolution blocks; the speed stretches the "
                 f"tracker can read)")
    ax.legend(fontsize=8, ncol=3)
    ax.grid(alpha=0.3)
    _torque_panel(low, trace, events)
    return _save(fig, path)


def write_plots(out: Path, res, locs: dict, trace, events, cuts, orders, z1: int, sample_rate: float):
    """Spectrogram per location and the mesh order's cut: ``[(path, caption), ...]``."""
    figures = []
    speed_top = float(res["motor_speed"].max() * RPM_PER_RAD_S)
    band = min(0.5 * sample_rate, 1.1 * 3 * z1 * speed_top / 60.0)
    for loc, names in locs.items():
        f, ts, level = ca.spectrogram_db(res["time"], res, names, sample_rate, band)
        path = plot_spectrogram(out / f"spectrogram_{loc}.png", f, ts, level, trace, events, loc, z1)
        figures.append((path, f"Housing {loc}: power of X, Y and Z summed, dB re 1 m/s2, 0 - {band:.0f} Hz (10 % above "
                              f"3 x the mesh frequency at the top speed). White: the mesh order {z1} x rpm / 60 and "
                              f"its harmonics (dashed); red dotted: the trace's tip-in / tip-out events. Below: the "
                              f"trace's torque (black) and speed (blue)."))
    if cuts and z1 in orders:
        path = plot_order_cut(out / f"order_cut_{z1:g}.png", cuts, orders, locs, z1, trace, events)
        figures.append((path, f"Mesh order {z1}: RMS amplitude per housing location against time, from the run-up's "
                              f"order tracker on the stretches above the speed threshold."))
    return figures


def write_report(out: Path, model, summary: dict, figures) -> Path:
    """report.html of a drive cycle: contact, events, figures, settings, files."""
    from harness.output.report import write_report as write_html

    c = summary["contact"]
    frac = c["contact_loss_time_fraction"]
    rows = []
    for ev in summary["events"]:
        peaks = ev["peak_acceleration_m_s2"]
        row = {"kind": ev["kind"], "time": ev["time_s"], "rpm": ev["rpm"], "line": ev["trace_line"],
               "impacts": ev.get("impacts", ca.NOT_AVAILABLE)}
        if not isinstance(peaks, str):
            loc, p = max(peaks.items(), key=lambda kv: kv[1]["peak"])
            row.update(peak=p["peak"], where=loc)
        rows.append(row)
    sections = [{
        "heading": "What this run shows",
        "text": [f"Drive trace {summary['input']}: {summary['duration_s']:g} s, {summary['rows']} rows, through the "
                 f"FMU at {summary['sample_rate_hz']:g} Hz with the {summary['mesh_model']} mesh.",
                 "Contact loss: " + (frac if isinstance(frac, str) else f"{100 * frac:.4g} % of the time")
                 + f"; impacts: {c['impact_count']}." + (f" ({c['reason']})" if "reason" in c else "")],
        "table": (rows, [("kind", "event", ""), ("time", "time (s)", ".4f"), ("rpm", "speed (rpm)", ".0f"),
                         ("line", "trace line", ""), ("peak", "peak |a| (m/s2)", ".4g"), ("where", "location", ""),
                         ("impacts", "impacts", "")]),
    }, {"heading": "Time-frequency picture and orders", "images": list(figures)},
        {"heading": "Settings", "json": {k: summary[k] for k in ("event_rule", "spectrogram", "order_tracking")}},
        {"heading": "Peak acceleration magnitude over the whole cycle (m/s2)", "json": summary["peak_acceleration_m_s2"]},
        {"heading": "Files", "table": ([{"file": k, "size": v / 1e6} for k, v in summary.get("files", {}).items()],
                                       [("file", "file", ""), ("size", "size (MB)", ".2f")])}]
    p = model.pair
    return write_html(out / "report.html", f"reducer-fmu drive cycle: {model.meta.name}, {p.z1}/{p.z2} teeth", sections)
