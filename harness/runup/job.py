"""Run-up through the FMU with order tracking and the resonance report (the main job).

``reducer runup [MODEL | --fmu PATH] --out DIR`` drives the reducer FMU (native by default) through
its host loop (:mod:`harness.runup.host_loop`) along a speed ramp at constant input torque
(default: the study's 600 -> 6000 rpm at 50 N.m, the adaptive profile of :mod:`harness.runup.sweep`,
docs/method.md section 8), tracks every order the model excites
(:func:`harness.orders.model_orders.tracked_orders`: mesh orders, waviness orders and their
sidebands, plus ``--orders``), computes the steady-state reference of each order from
the modal model (:mod:`reducer_fmu.dynamics.steady_state`) and writes:

* ``runup.npz`` (the raw result), ``runup.csv`` with ``--csv``, ``runup.mf4`` (ASAM MDF4)
  with ``--mdf``;
* ``resonances.json`` and the printed resonance table of the mesh order;
* ``order_cuts.uff`` (at 10 rpm resolution) and, with ``--spectra``, ``spectra.uff`` (universal file
  type 58, :mod:`harness.output.nvh_files`);
* an order-cut PNG per key order (``--plots all``: per tracked order), the order map, the Campbell
  diagram and ``report.html`` (:mod:`harness.runup.report`), drawn by worker processes
  (:mod:`harness.output.workers`) while the job writes the data files; the excitation figures and
  the steady-state reference are computed in them beside the FMU run.

Excitation channels (:mod:`harness.runup.channel_shares`, docs/excitation.md): the report shows
each channel's share of the seat response (transmission error, + load centre, + friction;
``channel_cuts.npz``, ``channel_cuts_<O>.png``, ``excitation_channels`` in
``resonances.json``), from the steady-state response of each channel by default, or with
``--channel-shares time`` from the run-up's own inputs through the FMU's dynamic model in
a worker process beside the FMU run; speeds outside the linear model's validity are shaded.

Processing settings (docs/method.md section 8, :mod:`harness.runup.settings`): order cuts
from Hann blocks of :data:`~harness.runup.settings.CUT_REVS` revolutions every
:data:`~harness.runup.settings.CUT_HOP_REVS` revolution, the order map from blocks of
:data:`~harness.runup.settings.MAP_REVS` revolutions (finer order resolution), the Campbell
diagram and spectra at 10 Hz resolution. All of them are written into resonances.json and the report.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from reducer_fmu.model.units import RPM

from harness.orders import model_orders
from .analysis import analyse, analysis_band_hz, order_sections, processing_settings, record_rpm_of, steady_grid, \
    steady_reference
from .fmu_cache import cached_fmu
from .fmu_model import fmu_dynamic_model, model_and_fmu
# add_arguments: harness.cli finds the job's options here, next to run
from .options import _parse_orders, add_arguments, parse_channel, parse_db_range  # noqa: F401
from .ramp import CHANNELS, OptionError, check_duration, check_options, default_duration, format_resonance_table, \
    input_signal, model_channels
from .result_files import decimation_factor, write_result_files
from .settings import CUT_HOP_REVS, CUT_REVS, MAP_HOP_REVS, MAP_REVS, STEADY_RPM_STEP, \
    UFF_RPM_STEP
from .simulation import fmu_outputs, simulate


def _build(args):
    """The cached FMU of ``--fmu-kind``; without a working C compiler the native kind is refused
    with the way out (the pythonfmu FMU steps with numpy then)."""
    from reducer_fmu.fmu.native.binding import CompileError

    try:
        return cached_fmu(args.model, quiet=args.quiet, kind=args.fmu_kind)
    except CompileError as exc:
        raise OptionError(f"the native FMU needs a C compiler ({str(exc).splitlines()[0]}); "
                          f"use --fmu-kind python") from None


def _ramp(args, dm, model, channels):
    """``(duration, input signal)`` of the run: the adaptive profile (:mod:`harness.runup.sweep`) or a
    linear ramp, from the FMU's own modes and steady state; ``--duration`` stretches either."""
    from . import sweep

    if args.ramp == "linear":
        duration = args.duration
        if duration is None:
            duration = default_duration(dm.omega / (2.0 * np.pi), dm.zeta, model.pair.z1, args.rpm_from,
                                        args.rpm_to, revs_per_block=CUT_REVS)
            check_duration(duration, args.rpm_from, args.rpm_to, MAP_REVS + MAP_HOP_REVS)
        return duration, input_signal(args.rpm_from, args.rpm_to, duration, args.torque, args.sample_rate)
    rpm, t_of = sweep.adaptive_profile(dm, model.pair.z1, channels, args.rpm_from, args.rpm_to, args.torque,
                                       CUT_REVS, step_size=1.0 / args.sample_rate)
    duration = float(t_of[-1]) if args.duration is None else args.duration
    check_duration(duration, args.rpm_from, args.rpm_to, MAP_REVS + MAP_HOP_REVS,
                   revolutions=sweep.profile_revolutions(rpm, t_of * duration / t_of[-1]))
    return duration, sweep.profile_signal(rpm, t_of, args.torque, args.sample_rate, duration)


def _run_mesh(dm, torque: float, rpm_from: float, rpm_to: float) -> tuple[dict, str]:
    """The FMU's mesh for a run-up at ``torque`` (N.m) over ``rpm_from`` - ``rpm_to``, and why.

    A drive-flank run whose every operating point lies inside the linear model's validity runs the
    linear mesh (``nonlinear_mesh = false``): its steady-state reference, the order cuts' yardstick,
    is that model's. Elsewhere (contact loss, the coast flank) the FMU's own default mesh runs.
    The nonlinear mesh's 1.5 - 2.8x at the 1146 Hz mode (issue 21) was its contact law without the
    tables' static misalignment, now fixed; it still reads 1.5 - 3.5 % below the linear model there
    (its law is dry; the tables' slice stiffness carries friction: docs/nonlinear.md section 6), so
    the linear model stays the mesh of a run its steady state is the yardstick of.
    """
    from reducer_fmu.dynamics import forced_response as dynamics

    if torque < 0.0:
        return {}, "the FMU's default (the coast flank: no linear reference)"
    rpm = np.linspace(rpm_from, rpm_to, 109)
    if any(dynamics.validity_message(dm, torque, float(r * RPM)) for r in rpm):
        return {}, "the FMU's default (part of the run is outside the linear model's validity)"
    return {"nonlinear_mesh": False}, "linear (every operating point of the run inside the linear model's validity)"


def run(args) -> int:
    from harness.output.folders import make_dirs, remove_created
    from harness.output.workers import Shared, Workers
    from . import report as runup_report

    try:
        extra = _parse_orders(args.orders)
        if any(o <= 0 for o in extra):
            raise OptionError(f"--orders must be positive, got {args.orders!r}")
        db_range = parse_db_range(args.db_range)
        model, fmu = model_and_fmu(args.model, args.fmu)
        channels = model_channels(model)
        map_channel = parse_channel(args.map_channel, channels)
        tracked = model_orders.tracked_orders(model, args.max_order, extra)
        if not tracked:
            raise OptionError(f"no order to track below --max-order {args.max_order:g}")
        # the options first (cheap), then the modes the default duration needs
        check_options(args.rpm_from, args.rpm_to, args.torque, args.duration, args.sample_rate,
                      [t.order for t in tracked], model.pair.z1, table_rpm_max=model.tables.speed[-1] / RPM,
                      table_torque=(model.tables.torque[0], model.tables.torque[-1]),
                      min_revolutions=MAP_REVS + MAP_HOP_REVS, ramp=args.ramp)
        try:
            decimation_factor(args.sample_rate, args.record_rate)
        except ValueError as exc:
            raise OptionError(str(exc)) from None
        t0 = time.perf_counter()
        if fmu is None:
            fmu = _build(args)
        t_build = time.perf_counter() - t0
        # the FMU's own modes (natural frequencies and damping ratios) set the default duration
        dm, tables = fmu_dynamic_model(fmu, model)
        duration, signal = _ramp(args, dm, model, channels)
    except OptionError as exc:
        print(f"reducer runup: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    created = make_dirs(out)
    if not args.quiet:
        print(f"run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm in {duration:.2f} s ({args.ramp} ramp) at "
              f"{args.torque:g} N.m, "
              f"{args.sample_rate:g} Hz, {len(tracked)} orders ({', '.join(f'{t.order:g}' for t in tracked)}), "
              f"FMU {fmu}", file=sys.stderr)
    t1 = time.perf_counter()
    from . import channel_shares

    # the steady state and the channel shares are the drive flank's linear model: the coast flank has neither
    coast = args.torque < 0.0
    if coast and not args.quiet:
        print("coast flank (--torque < 0): no steady-state reference and no channel shares (both are of the drive "
              "flank's linear model)", file=sys.stderr)
    mesh_choice = _run_mesh(dm, args.torque, args.rpm_from, args.rpm_to)
    if not args.quiet:
        print(f"mesh: {mesh_choice[1]}", file=sys.stderr)
    orders = [t.order for t in tracked]
    misalignment = (float(np.interp(abs(args.torque), np.asarray(tables["torque"], dtype=float),
                                    np.asarray(tables["misalignment_um"], dtype=float)))
                    if "misalignment_um" in tables else None)
    # what needs no FMU result runs in the workers beside the FMU run (one core): the excitation
    # figures and the steady-state reference with its channel shares (on the grid the record will have)
    from .host_loop import is_pythonfmu
    from .simulation import shared_record

    # the native FMU writes its record into shared memory that the workers, forked below, read in the analysis
    record = None if is_pythonfmu(fmu) else shared_record(len(signal), fmu_outputs(channels))
    workers = Workers(args.workers, shared={"model": model, "dm": dm, "record": record, "signal": signal})
    excitation = workers.submit(runup_report.excitation_figures, out, Shared("model"), args.torque,
                                runup_report.excitation_rpms(vars(args)), misalignment)
    early = None if coast else workers.submit(
        _steady_piece, Shared("dm"), orders, steady_grid(record_rpm_of(signal)), args.torque, args.scaling,
        args.sample_rate, channels, args.channel_shares == "steady")
    time_shares = None
    if not coast and args.channel_shares == "time":  # in a worker too, with the FMU's model it inherits
        cut_settings = {"revs_per_block": CUT_REVS, "hop_revs": CUT_HOP_REVS,
                        "max_order": 1.1 * max(t.order for t in tracked)}  # as analyse(): the same blocks
        time_shares = workers.submit(channel_shares.analyse_channels, str(fmu), Shared("signal"),
                                     [t.order for t in tracked], args.scaling, args.sensor_band, args.sample_rate,
                                     cut_settings, dm=Shared("dm"))
    try:
        res = simulate(fmu, signal, 1.0 / args.sample_rate, show_progress=not args.quiet,
                       outputs=fmu_outputs(channels), booleans=mesh_choice[0], record=record)
        chan = None if time_shares is None else time_shares.result()
    except RuntimeError as exc:  # the FMU stopped early (fmi2Discard): its reason is on stderr above
        workers.close(cancel=True)
        print(f"reducer runup: error: {exc}", file=sys.stderr)
        print(f"reducer runup: {remove_created(created, out)}", file=sys.stderr)
        return 2
    with workers:
        return _analyse_and_write(args, out, res, chan, early, excitation, workers, model, fmu, dm, tables, tracked,
                                  channels, map_channel, db_range, duration, mesh_choice, misalignment,
                                  t0, t_build, time.perf_counter() - t1,
                                  shared_record="record" if record is not None and res is record else None)


def _steady_piece(dm, orders, grid, torque: float, scaling: str, sample_rate: float, channels, shares: bool):
    """The steady-state reference on ``grid`` (rpm) and, with ``shares``, the steady channel shares on it."""
    from . import channel_shares

    steady = steady_reference(dm, orders, grid, torque, scaling, sample_rate, channels)
    chan = channel_shares.steady_channels(dm, orders, steady.rpm, torque, scaling, 1.0 / sample_rate,
                                          outputs=channels) if shares else None
    return steady, chan


def _analyse_and_write(args, out, res, chan, early, excitation, workers, model, fmu, dm, tables, tracked, channels,
                       map_channel, db_range, duration, mesh_choice, misalignment, t0, t_build, t_sim,
                       shared_record=None) -> int:
    """The analysis of the FMU result, the figures (drawn by ``workers``), the files and the report."""
    from harness.output import nvh_files, validity as run_validity
    from . import channel_shares, report as runup_report, sweep

    coast = args.torque < 0.0
    steady, early_chan = (None, None) if early is None else early.result()
    t2 = time.perf_counter()
    band = analysis_band_hz(tracked, args.rpm_to, args.sample_rate, dm.cutoff_hz)
    ana = analyse(res, tracked, args.scaling, args.sample_rate, args.sensor_band, map_channel,
                  None if coast else dm, args.torque, band, channels, spectra=args.spectra, steady=steady,
                  workers=workers, shared_record=shared_record)
    modes = runup_report.mode_rows(dm, model.pair.z1, args.rpm_from, args.rpm_to)
    integrated = [m for m in modes if m["integrated"]]
    nat_int = np.array([m["frequency_hz"] for m in integrated])
    desc_int = [m["description"] for m in integrated]
    sections = order_sections(ana, nat_int, desc_int, [m["damping_ratio"] for m in integrated])
    mesh = next((s for s in sections if s["order"] == model.pair.z1), sections[0])
    k_mesh = [t.order for t in tracked].index(mesh["order"])
    if chan is None and not coast:  # steady-state channel shares on the run-up's steady-state grid
        chan = early_chan if early_chan is not None and np.array_equal(early_chan["rpm"], ana.steady.rpm) else \
            channel_shares.steady_channels(dm, [t.order for t in tracked], ana.steady.rpm, args.torque,
                                           args.scaling, 1.0 / args.sample_rate, outputs=channels)
    # one validity source for every plot, the report's banner and the last terminal line
    x_rpm = np.concatenate(([ana.cut.record_rpm[0]], ana.cut.rpm, [ana.cut.record_rpm[1]]))
    # the linear model's flags: its steady state, channel shares and (where valid) the run's own mesh
    outside = run_validity.validity_of_points(dm, x_rpm, args.torque, x_rpm * RPM, "rpm")
    shared = list(CHANNELS) if chan is None else list(chan.get("outputs", CHANNELS))
    t_ana = time.perf_counter() - t2
    t3 = time.perf_counter()
    summary = {
        "order": mesh["order"], "order_label": mesh["label"], "channels": mesh["channels"],
        "orders_tracked": [t.order for t in tracked], "orders": sections,
        "scaling": args.scaling, "amplitude_unit": "m/s2",
        "sensor_band_hz": [2.0, 15000.0] if args.sensor_band else None,
        "rpm_from": args.rpm_from, "rpm_to": args.rpm_to, "torque_Nm": args.torque, "duration_s": duration,
        "ramp": args.ramp,
        "duration_rule": None if args.duration is not None else (
            f"harness.runup.ramp.default_duration: every resonance of order {model.pair.z1} crossed in >= 5 decay "
            f"times and within half its half-power band of block speed smear ({CUT_REVS:g}-revolution blocks)"
            if args.ramp == "linear" else
            f"harness.runup.sweep.adaptive_profile: at each speed the lower of the rate every resonance of order "
            f"{model.pair.z1} allows (>= 5 decay times across its half-power band, block smear within half of it, "
            f"a = c n^2) and the rate whose {CUT_REVS:g}-revolution block smear keeps the reading of the order's "
            f"steady state within {100 * sweep.SMEAR_DEFICIT:g} % at every channel"),
        "sample_rate_hz": args.sample_rate, "fmu": str(fmu), "model_hash": model.hash,
        "processing": processing_settings(ana),
        "steady_state": {"method": "reducer_fmu.dynamics.steady_state (docs/method.md section 10): modal frequency response "
                                   "at order x speed times the order's Fourier coefficient of the excitation tables",
                         "rpm_step": STEADY_RPM_STEP, "step_size_s": 1.0 / args.sample_rate},
        "modes": modes, "natural_frequencies_hz": [m["frequency_hz"] for m in integrated],
        "validity": runup_report.validity_flags(tables, args.torque, args.rpm_from, args.rpm_to),
        "outside_validity": outside,
        # the channel shares of every location (steady; the time method has the 12 seat channels, ana's first)
        "excitation_channels": None if coast else channel_shares.summary(
            chan, [r for r in mesh["channels"] if r["channel"] in shared], k_mesh, res,
            None if ana.steady is None else ana.steady.amplitude[:, :, :len(shared)]),
        # the reducer's static gear tilt at |T| as the FMU's tables carry it (equivalent f_beta, um)
        "mesh_misalignment_um": misalignment,
        "mesh": mesh_choice[1],
        "fmu_build_seconds": t_build, "simulation_seconds": t_sim, "analysis_seconds": t_ana,
    }
    # the figures in the workers while this process writes the data files; the channel cuts (the
    # costliest figure: 2.1 CPU-s of 14 in benchmarks/runup_timeline.py) first, so that the workers end together
    if chan is not None:
        path = out / f"channel_cuts_{mesh['order']:g}.png"
        workers.submit(channel_shares.plot_cumulative_cuts, path, chan, mesh["order"], k_mesh,
                       [runup_report.channel_label(c) for c in shared], args.scaling, outside["spans"])
    files = runup_report.write_plots(out, ana, summary, db_range, shared_y=args.cut_scale == "shared",
                                     plots=args.plots, workers=workers)
    if chan is not None:
        files.append((path,
                      f"Order {mesh['order']:g} by excitation channel: its {args.scaling.upper()} amplitude at every "
                      f"location (seats, then sensors; X, Y, Z) for the channels added one at a time (TE alone, + "
                      f"load centre, + friction = the FMU's output), from the FMU's own dynamic model "
                      f"({chan['method']})"
                      + ("; red hatching the speeds outside the linear model's validity." if outside["spans"] else ".")))
    written = write_result_files(out, res, args, model, nvh_files)
    if chan is not None:
        written.append(channel_shares.save(out / "channel_cuts.npz", chan, [t.order for t in tracked], UFF_RPM_STEP))
    if not args.no_uff:
        written += runup_report.write_uff(out, ana, model, nvh_files, rpm_step=UFF_RPM_STEP)
    workers.wait()
    summary["files"] = {p.name: p.stat().st_size for p in [*written, *(f for f, _ in files)]}
    report = runup_report.write_report(out, model, summary, files, fmu, excitation=excitation.result())
    summary["files"][report.name] = report.stat().st_size
    summary["files_seconds"] = time.perf_counter() - t3  # plots, result files, report
    (out / "resonances.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(format_resonance_table(mesh["channels"], mesh["order"], args.scaling, mesh["label"]))
    print(runup_report.steady_state_line(sections, model.pair.z1))
    for p in [*written, out / "resonances.json", *(f for f, _ in files), report]:
        print(f"  wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
    print(f"  FMU build {t_build:.1f} s, simulation {t_sim:.1f} s, analysis {t_ana:.1f} s, "
          f"files {summary['files_seconds']:.1f} s, total {time.perf_counter() - t0:.1f} s")
    line = run_validity.terminal_line(outside)
    if line:  # last, where a reader looks for the verdict
        print(f"  {line}")
    return 0
