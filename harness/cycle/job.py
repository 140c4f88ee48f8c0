"""Drive cycle through the FMU: a speed/torque trace in; contact, reversal events, spectrograms, orders out.

``reducer cycle [MODEL | --fmu PATH] --input trace.csv --out DIR`` reads the trace
(:mod:`harness.cycle.trace`: layout, checks, resampling), builds or loads the FMU as the
run-up does (:func:`harness.runup.fmu_model.model_and_fmu`, ``--fmu-kind``), drives it on a uniform
communication grid (default :data:`harness.runup.settings.DEFAULT_SAMPLE_RATE`, 50 kHz) through the
jobs' host loop with the calls and values ``fmpy.simulate_fmu`` makes (:func:`_simulate_worker`) and
writes to DIR:

* ``cycle.npz``: every recorded FMU output over time (the speed and torque inputs, the
  housing accelerations, the scalar outputs, the mesh-contact outputs (docs/fmu.md) when
  the FMU has them), with ``units``; ``cycle.csv`` with ``--csv`` (fmpy's CSV),
  ``cycle.mf4`` (ASAM MDF4) with ``--mdf``;
* ``summary.json``: the contact-loss time fraction and the impact count (the FMU's own
  counters; "not available" from an FMU without them), per tip-in / tip-out event of the
  trace the peak acceleration magnitude of every housing location, and the settings;
* ``spectrogram_<location>.png``: per housing location the time-frequency picture (dB re
  1 m/s2) with the mesh-order line ``z1 x rpm / 60`` and its harmonics overlaid, and the
  torque and speed under it;
* ``order_cuts.npz`` and ``order_cut_<z1>.png``: the run-up's order tracking on every
  stretch where the speed allows it (:mod:`harness.cycle.analysis`);
* ``report.html``: all of it on one page.

The job drives the FMU and reads its outputs; the FMU decides what it accepts (negative
torque, torque through zero): a refused step stops the run, the FMU's own message is shown
with the trace line, and the run removes the output folder it made (nothing else). The
dynamic model is built in-process only for the validity flags (the FMU's tables,
:func:`harness.runup.fmu_model.fmu_dynamic_model`): the stretches of the trace outside the
linear model's validity are hatched on every plot, open the report and end the terminal output.
docs/cycle.md describes the quantities and the settings.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from . import analysis as ca
from . import trace as drive_trace
from harness.output import validity as validity_marks
from harness.output.folders import make_dirs, remove_created
from harness.output.progress import Progress
from harness.runup.ramp import OptionError, model_channels
from harness.runup.fmu_cache import cached_fmu
from harness.runup.fmu_model import model_and_fmu
from harness.runup.options import add_model_options
from harness.runup.settings import CUT_HOP_REVS, CUT_REVS, DEFAULT_SAMPLE_RATE
from harness.runup.simulation import SCALAR_CHANNELS, unit_of

MESH_MODELS = ("linear", "nonlinear")
FMI_DISCARD = 2  # fmi2Status: the FMU's refusals are logged at this status or above


def add_arguments(p) -> None:
    add_model_options(p, "results/cycle")
    p.add_argument("--input", required=True, metavar="TRACE.csv",
                   help="drive trace: CSV with columns time_s, motor_speed_rpm, motor_torque_nm (docs/cycle.md; "
                        "example: models/drive_cycle.csv)")
    p.add_argument("--mesh-model", choices=MESH_MODELS, default=None,
                   help="mesh force law of the FMU (parameter nonlinear_mesh; default: the model file's [mesh] model)")
    p.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE,
                   help=f"FMU communication and output rate, Hz (default {DEFAULT_SAMPLE_RATE:g}, as the run-up)")
    p.add_argument("--gap-factor", type=float, default=drive_trace.GAP_FACTOR,
                   help="refuse a time step above this many times the trace's median step (default "
                        f"{drive_trace.GAP_FACTOR:g}; 0: no check)")
    p.add_argument("--order-min-rpm", type=float, default=ca.ORDER_MIN_RPM,
                   help=f"order tracking where the speed is at or above this, rpm (default {ca.ORDER_MIN_RPM:g})")
    p.add_argument("--csv", action="store_true", help="also write cycle.csv (fmpy's CSV format; large)")
    p.add_argument("--mdf", action="store_true", help="also write cycle.mf4 (ASAM MDF4 of the time channels)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------- checks
def check_trace(trace: drive_trace.Trace, model) -> None:
    """Refuse, before anything is built, what no FMU mode accepts: speed above the excitation tables'
    top speed, |torque| above their top torque. Sign and small torques are the FMU's call."""
    over = np.flatnonzero(trace.speed > model.tables.speed[-1] * (1 + 1e-9))
    k = int(over[0]) if over.size else 0  # the first row over the limit, where the user looks first
    if over.size:
        raise drive_trace.TraceError(trace.path, trace.line[k], f"motor_speed_rpm {trace.speed[k] / drive_trace.RPM:g} "
                                     f"is above the excitation tables' top speed "
                                     f"{model.tables.speed[-1] / drive_trace.RPM:g} rpm")
    over = np.flatnonzero(np.abs(trace.torque) > model.tables.torque[-1] * (1 + 1e-9))
    k = int(over[0]) if over.size else 0
    if over.size:
        raise drive_trace.TraceError(trace.path, trace.line[k], f"motor_torque_nm {trace.torque[k]:g} is beyond the "
                                     f"excitation tables' top torque {model.tables.torque[-1]:g} N.m (either sign)")


def check_mesh(trace: drive_trace.Trace, model, mesh_model: str) -> None:
    """Refuse, before the simulation, a trace the run's mesh model cannot run: the linear mesh below the
    tables' smallest |torque| (where the flanks may part; through zero torque), naming the flag to set."""
    lo = model.tables.torque[0]
    tq = np.asarray(trace.torque, dtype=float)
    # a row below |T_min|, or a sign change between two rows (linear between rows: through zero)
    low = np.flatnonzero((np.abs(tq) < lo * (1 - 1e-12)) | np.r_[False, tq[1:] * tq[:-1] < 0.0])
    if mesh_model == "linear" and low.size:
        k = int(low[0])
        raise drive_trace.TraceError(trace.path, trace.line[k], f"motor_torque_nm {trace.torque[k]:g}: |T| below the "
                                     f"excitation tables' {lo:g} N.m, which the linear mesh (FMU parameter "
                                     f"nonlinear_mesh = false) does not run; use the nonlinear mesh (nonlinear_mesh = "
                                     f"true, --mesh-model nonlinear), which goes through zero torque")


def fmu_variables(fmu) -> dict:
    """``{name: start}`` of the FMU's variables (start None where it has none)."""
    import fmpy

    return {v.name: v.start for v in fmpy.read_model_description(str(fmu)).modelVariables}


def mesh_start(variables: dict, requested: str | None) -> tuple[dict, str]:
    """fmpy ``start_values`` for ``--mesh-model`` and the mesh model the run uses (the FMU's Boolean
    parameter ``nonlinear_mesh``). An FMU without it is linear: asking it for ``nonlinear`` is refused."""
    if "nonlinear_mesh" not in variables:
        if requested == "nonlinear":
            raise OptionError("--mesh-model nonlinear: this FMU has no nonlinear_mesh parameter (built before the "
                              "nonlinear mesh); rebuild it from the current code")
        return {}, "linear"
    if requested is None:
        return {}, "nonlinear" if str(variables["nonlinear_mesh"]).lower() in ("true", "1") else "linear"
    return {"nonlinear_mesh": requested == "nonlinear"}, requested


# ---------------------------------------------------------------------------- FMU
def _simulate_worker(fmu_path: str, sig: np.ndarray, outputs, start_values: dict, show_progress: bool):
    """The FMU run in a fresh process (as the run-up: a pythonfmu FMU must not share a builder's module
    cache) through the jobs' host loop (:func:`harness.runup.host_loop.run_fmu`) with the calls and values
    ``fmpy.simulate_fmu`` makes for this input (its communication points, its interpolated inputs, the
    FMU's debug logging on), without its 50 us of Python per step. Returns the result as fmpy's (``time``,
    then ``outputs`` in the FMU's variable order; the rows up to the refused step), the FMU's log messages
    at fmi2Discard or above and the time the run reached."""
    import fmpy

    from harness.runup.host_loop import INPUTS, fmpy_inputs, fmpy_points, run_fmu

    t0, stop = float(sig["time"][0]), float(sig["time"][-1])
    bar = Progress("cycle", "s simulated", enabled=show_progress, fmt=".3f")
    messages = []

    def logger(env, instance, status, category, message):
        if status >= FMI_DISCARD:
            messages.append(message.decode("utf-8", errors="replace"))

    md = fmpy.read_model_description(fmu_path)
    kinds = {v.name: v.type for v in md.modelVariables}
    names = [v.name for v in md.modelVariables if v.name in set(outputs)]  # fmpy's column order
    not_real = [n for n in (*names, *start_values) if kinds[n] != ("Boolean" if n in start_values else "Real")]
    try:
        if not_real:
            raise ValueError(f"the host loop records Real outputs and sets Boolean parameters, not {not_real}")
        times = fmpy_points(t0, stop, float(sig["time"][1] - sig["time"][0]))
        u = fmpy_inputs(sig, times, INPUTS)
    except ValueError as exc:
        return None, [f"{type(exc).__name__}: {exc}"], t0
    values, reached = run_fmu(fmu_path, u["motor_speed"], u["motor_torque"], 0.0, names, times=times,
                              stop_time=stop, booleans=start_values, logger=logger,
                              instance_name=md.coSimulation.modelIdentifier,
                              progress=(lambda t, s: bar(t - t0, s - t0)) if show_progress else None)
    rows = int(np.searchsorted(times, reached)) + 1  # fmpy's record ends at the last step computed
    res = np.empty(rows, dtype=[("time", float)] + [(n, float) for n in names])
    res["time"] = times[:rows]
    for j, n in enumerate(names):
        res[n] = values[:rows, j]
    return res, messages, reached


def simulate(fmu, sig: np.ndarray, outputs, start_values: dict, trace: drive_trace.Trace,
             show_progress: bool = True) -> np.ndarray:
    """Run the FMU over ``sig`` (:func:`harness.cycle.trace.resample`); raise :class:`OptionError`
    with the FMU's message and the trace line if it stopped early (a refused step ends the run)."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        res, messages, t = pool.submit(_simulate_worker, str(fmu), sig, tuple(outputs), dict(start_values),
                                       show_progress).result()
    stop, step = float(sig["time"][-1]), float(sig["time"][1] - sig["time"][0])
    if res is None or t < stop - 0.5 * step:
        # the first refusals say why; the last line is fmpy's exception when the FMU answered fmi2Error
        why = " | ".join(dict.fromkeys(messages[:2] + messages[-1:])) or "no message from the FMU"
        raise OptionError(f"the FMU refused the step at t = {t:.6g} s of {stop:.6g} s ({trace.path}, line "
                          f"{drive_trace.line_at(trace, t)}): {why}")
    return res


# -------------------------------------------------------------------------- job
def run(args) -> int:
    from . import plots as cycle_plots
    from harness.orders import model_orders

    try:
        trace = drive_trace.read_trace(args.input, gap_factor=args.gap_factor)
        model, fmu = model_and_fmu(args.model, args.fmu)
        check_trace(trace, model)
        # the mesh model is known before anything is built: an FMU's from its parameter's start, the
        # one to build from the model file's [mesh] model, so a trace it cannot run costs no build
        if fmu is not None:
            check_mesh(trace, model, mesh_start(fmu_variables(fmu), args.mesh_model)[1])
        else:
            check_mesh(trace, model, args.mesh_model or model.mesh_model)
        if not args.sample_rate > 0:
            raise OptionError(f"--sample-rate must be > 0 Hz, got {args.sample_rate:g}")
        sig = drive_trace.resample(trace, args.sample_rate)
        if sig.size < 2:
            raise OptionError(f"{args.input}: the trace lasts {trace.time[-1] - trace.time[0]:g} s, less than one "
                              f"communication step at {args.sample_rate:g} Hz")
        tracked = model_orders.tracked_orders(model)
        nyquist_order = 0.5 * args.sample_rate * 60.0 / max(trace.speed.max() / drive_trace.RPM, 1e-9)
        tracked = [o for o in tracked if 1.1 * o.order < 0.9 * nyquist_order]
        orders = [o.order for o in tracked]
    except (ValueError, OSError) as exc:  # OptionError and TraceError are ValueErrors
        print(f"reducer cycle: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    created = make_dirs(out)
    t0 = time.perf_counter()
    if fmu is None:
        fmu = cached_fmu(args.model, quiet=args.quiet, kind=args.fmu_kind)
    t_build = time.perf_counter() - t0
    variables = fmu_variables(fmu)
    channels = model_channels(model)
    wanted = ("motor_speed", "motor_torque", *channels, *SCALAR_CHANNELS, *ca.CONTACT_OUTPUTS)
    outputs = [n for n in wanted if n in variables]
    try:
        start, mesh_model = mesh_start(variables, args.mesh_model)
        check_mesh(trace, model, mesh_model)
        if not args.quiet:
            print(f"cycle {trace.path}: {trace.time[-1] - trace.time[0]:g} s, {sig.size} steps at "
                  f"{args.sample_rate:g} Hz, mesh {mesh_model}, FMU {fmu}", file=sys.stderr)
        t1 = time.perf_counter()
        res = simulate(fmu, sig, outputs, start, trace, show_progress=not args.quiet)
    except (OptionError, drive_trace.TraceError) as exc:
        print(f"reducer cycle: error: {exc}", file=sys.stderr)
        print(f"reducer cycle: {remove_created(created, out)}", file=sys.stderr)
        return 2
    t_sim = time.perf_counter() - t1

    t2 = time.perf_counter()
    locs = ca.locations([c for c in channels if c in res.dtype.names])
    events = drive_trace.torque_reversals(trace)
    segments = ca.order_segments(res["time"], res["motor_speed"], CUT_REVS, CUT_HOP_REVS, args.order_min_rpm)
    acc = np.column_stack([res[c] for names in locs.values() for c in names])
    cuts, skipped = ca.track_segments(res["time"], acc, res["motor_speed"], orders, segments, CUT_REVS,
                                      CUT_HOP_REVS) if orders else ([], [])
    outside = cycle_validity(fmu, model, trace, mesh_model)
    t_ana = time.perf_counter() - t2
    z1 = model.pair.z1
    summary = {
        "input": trace.path, "duration_s": float(res["time"][-1] - res["time"][0]), "rows": int(trace.time.size),
        "sample_rate_hz": args.sample_rate, "steps": int(sig.size - 1), "fmu": str(fmu), "model_hash": model.hash,
        "mesh_model": mesh_model, "contact": ca.contact_summary(res, mesh_model),
        "events": ca.event_peaks(res, events, locs),
        "peak_acceleration_m_s2": {loc: float(ca.magnitude(res, names).max()) for loc, names in locs.items()},
        "event_rule": {"band_nm": drive_trace.REVERSAL_BAND_NM, "half_window_s": drive_trace.EVENT_HALF_WINDOW_S,
                       "definition": "sign change of the trace torque between rows at least band_nm from zero; "
                                     "event time = last zero crossing; peak of sqrt(ax^2+ay^2+az^2) per location "
                                     "within +/- half_window_s (cut halfway to the neighbouring events)"},
        "spectrogram": {"segment_s": ca.SPECTROGRAM_SEGMENT_S, "overlap": ca.SPECTROGRAM_OVERLAP, "window": "hann",
                        "resolution_hz": 1.0 / ca.SPECTROGRAM_SEGMENT_S, "unit": "dB re 1 m/s2 (RMS), 3 axes summed",
                        "mesh_order": z1},
        "order_tracking": {"orders": orders, "min_rpm": args.order_min_rpm, "revs_per_block": CUT_REVS,
                           "hop_revs": CUT_HOP_REVS, "window": "hann", "scaling": "rms",
                           "segments_s": [[float(res["time"][i0]), float(res["time"][i1 - 1])] for i0, i1 in segments
                                          if not any(sk[0] == (i0, i1) for sk in skipped)],
                           "skipped": [{"segment_s": [float(res["time"][i0]), float(res["time"][i1 - 1])],
                                        "reason": why} for (i0, i1), why in skipped]},
        "outside_validity": outside,
        "fmu_build_seconds": t_build, "simulation_seconds": t_sim, "analysis_seconds": t_ana,
    }
    written = write_result_files(out, res, args, model)
    if cuts:
        written.append(save_cuts(out / "order_cuts.npz", cuts, orders, locs))
    figures = cycle_plots.write_plots(out, res, locs, trace, events, cuts, orders, z1, args.sample_rate,
                                      tracked=tracked, outside=outside["spans"] if outside else ())
    summary["files"] = {p.name: p.stat().st_size for p in [*written, *(f for f, _ in figures)]}
    report = cycle_plots.write_report(out, model, summary, figures)
    summary["files"][report.name] = report.stat().st_size
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(format_summary(summary))
    for p in [*written, out / "summary.json", *(f for f, _ in figures), report]:
        print(f"  wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
    print(f"  FMU build {t_build:.1f} s, simulation {t_sim:.1f} s, analysis {t_ana:.1f} s, "
          f"total {time.perf_counter() - t0:.1f} s")
    line = validity_marks.terminal_line(outside)
    if line:
        print(f"  {line}")
    return 0


def cycle_validity(fmu, model, trace, mesh_model: str):
    """Where the cycle is outside the linear model's validity (:mod:`harness.output.validity`), at the
    trace's rows (s), from the FMU's tables. With the nonlinear mesh, and on the coast flank or at
    zero torque (the FMU steps those with the mesh-input model, which models the contact), the
    linear model's flags do not apply: no span, and no dynamic model is built."""
    drive = trace.torque > 0.0
    if mesh_model != "linear" or not drive.any():
        return {"axis_unit": "s", "spans": [], "n_points": int(trace.time.size), "n_flagged": 0, "messages": [],
                "definition": f"{mesh_model} mesh or no drive-flank row: the linear model's flags do not apply"}
    from harness.runup.fmu_model import fmu_dynamic_model

    dm, _ = fmu_dynamic_model(fmu, model)
    return validity_marks.validity_of_points(dm, trace.time, trace.torque, trace.speed, "s", applies=drive)


def format_summary(summary: dict) -> str:
    """The printed result: contact figures and the event table (the location with the largest peak)."""
    c = summary["contact"]
    frac = c["contact_loss_time_fraction"]
    lines = [f"drive cycle {summary['input']} ({summary['duration_s']:g} s, mesh {summary['mesh_model']}): "
             f"contact loss {frac if isinstance(frac, str) else f'{100 * frac:.3g} % of the time'}, "
             f"impacts {c['impact_count']}"]
    for ev in summary["events"]:
        peaks = ev["peak_acceleration_m_s2"]
        if isinstance(peaks, str):
            lines.append(f"  {ev['kind']:8s} at {ev['time_s']:.4f} s: {peaks}")
            continue
        loc, p = max(peaks.items(), key=lambda kv: kv[1]["peak"])
        lines.append(f"  {ev['kind']:8s} at {ev['time_s']:.4f} s ({ev['rpm']:.0f} rpm, trace line {ev['trace_line']}): "
                     f"peak |a| {p['peak']:.3g} m/s2 at {loc}")
    return "\n".join(lines)


def write_result_files(out: Path, res, args, model) -> list[Path]:
    """cycle.npz (always), cycle.csv (--csv) and cycle.mf4 (--mdf): the time channels."""
    from harness.output import nvh_files

    names = res.dtype.names
    # time and the inputs in double precision; the responses in float32 (as the run-up)
    exact = ("time", "motor_speed", "motor_torque", *ca.CONTACT_OUTPUTS)
    arrays = {n: (res[n] if n in exact else res[n].astype(np.float32)) for n in names}
    units = {n: unit_of(n) for n in names}
    units.update(motor_torque="N.m", contact_loss_time="s", mesh_contact="1", impact_count="1")
    units = {n: units[n] for n in names}
    np.savez_compressed(out / "cycle.npz", **arrays, units=np.str_(json.dumps(units)))
    files = [out / "cycle.npz"]
    if args.csv:
        nvh_files.write_csv(out / "cycle.csv", res)  # fmpy.util.write_csv's text, at a third of its CPU
        files.append(out / "cycle.csv")
    if args.mdf:
        chans = {n: (res[n].astype(float), units[n].replace("m/s2", "m/s^2"), n) for n in names if n != "time"}
        files.append(nvh_files.write_mdf(out / "cycle.mf4", res["time"], chans,
                                         comment=f"reducer-fmu drive cycle {args.input}, model {model.meta.name} "
                                                 f"({model.hash})"))
    return files


def save_cuts(path: Path, cuts, orders, locs: dict) -> Path:
    """order_cuts.npz: the blocks of every stretch, one after the other (``segment`` gives the stretch):
    ``time`` s, ``rpm``, ``amplitude`` (n_blocks, n_orders, n_channels) RMS m/s2, ``orders``, ``channels``."""
    np.savez_compressed(path, time=np.concatenate([c.time for c in cuts]), rpm=np.concatenate([c.rpm for c in cuts]),
                        amplitude=np.concatenate([c.amplitude for c in cuts]),
                        segment=np.concatenate([np.full(c.rpm.size, k) for k, c in enumerate(cuts)]),
                        orders=np.asarray(orders, dtype=float),
                        channels=np.array([c for names in locs.values() for c in names]))
    return path
