"""Run-up through the FMU with order tracking and the resonance report (the main job).

``reducer runup [MODEL | --fmu PATH] --out DIR`` drives the reducer FMU with fmpy
through a speed ramp at constant input torque (default: the study's 600 -> 6000 rpm at
50 N.m, method.md section 8), tracks the mesh order (23) and the orders asked for, and
writes: the raw result (``runup.csv`` in fmpy's CSV format and ``runup.npz``),
``resonances.json`` and the printed resonance table, order cuts of the 12 housing
channels, the order map, the Campbell diagram (PNG) and ``report.html``.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from reducer_fmu.model import RPM, load_model, parse_model

from . import order_plots, orders
from .cli import DEFAULT_MODEL
from .progress import Progress
from .runup import CHANNELS, OptionError, check_options, default_duration, format_resonance_table, \
    input_signal, resonance_table, sensor_band

CACHE_DIR = Path("build") / "fmu-cache"
# 2.5 x the FMU's default 20 kHz modal cut-off (Nyquist 25 kHz: no integrated mode aliases;
# at 20 kHz the response above 10 kHz folded into descending lines on the Campbell diagram)
# and a step of exactly 20 000 ns, so integer-nanosecond hosts (libcosim) run the same
# steps as fmpy; 51.2 kHz would be 19 531.25 ns (docs/fmu.md)
DEFAULT_SAMPLE_RATE = 50000.0
FMU_KINDS = ("python", "native")


def add_arguments(p) -> None:
    add_model_options(p, "results/runup")
    p.add_argument("--rpm-from", type=float, default=600.0, help="start speed of the pinion, rpm (default 600)")
    p.add_argument("--rpm-to", type=float, default=6000.0, help="end speed of the pinion, rpm (default 6000)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--duration", type=float, default=None,
                   help="ramp duration, s (default: shortest that passes every resonance of the mesh "
                        "order quasi-statically, see harness.runup.default_duration)")
    p.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE,
                   help=f"FMU communication and output rate, Hz (default {DEFAULT_SAMPLE_RATE:g}: 2.5 x the FMU's 20 kHz "
                        "modal cut-off, so no modal response aliases, and a whole-nanosecond step)")
    p.add_argument("--orders", default="23,46,69",
                   help="orders to track, comma separated; the first is the report's order (default 23,46,69)")
    p.add_argument("--scaling", choices=("rms", "peak"), default="rms", help="order amplitude: RMS (default) or peak")
    p.add_argument("--sensor-band", action="store_true",
                   help="apply the study's accelerometer band (2 - 15000 Hz, Table 6) to the accelerations")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------- FMU
def model_from_fmu(fmu_path) -> tuple:
    """The model file bundled in an FMU (resources/*.toml): (Model, text)."""
    with zipfile.ZipFile(fmu_path) as z:
        names = [n for n in z.namelist() if n.startswith("resources/") and n.endswith(".toml")]
        if not names:
            raise OptionError(f"{fmu_path}: no model file in the FMU's resources (not a reducer FMU?)")
        text = z.read(names[0]).decode("utf-8")
    import tomllib

    return parse_model(tomllib.loads(text), f"{fmu_path}!{names[0]}"), text


def model_and_fmu(model_path, fmu_path=None):
    """``(model, fmu)`` for a job given MODEL or ``--fmu PATH``: with an FMU, the model bundled in it;
    without, the model file and ``fmu = None`` (the caller builds or takes it from the cache)."""
    if fmu_path:
        fmu = Path(fmu_path)
        if not fmu.exists():
            raise OptionError(f"--fmu {fmu}: no such file")
        return model_from_fmu(fmu)[0], fmu
    return load_model(model_path), None


def add_model_options(p, out_default: str) -> None:
    """The options every FMU job shares: MODEL, ``--fmu``, ``--fmu-kind`` and ``--out``."""
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL, help=f"model file (default {DEFAULT_MODEL})")
    p.add_argument("--fmu", help="use this FMU instead of building one from MODEL")
    p.add_argument("--fmu-kind", choices=FMU_KINDS, default="python",
                   help="FMU built from MODEL: python (pythonfmu, default) or native (step in C, no Python in the "
                        "host; a DOE rewrites its resource file per run)")
    p.add_argument("--out", default=out_default, help=f"output directory (default {out_default})")


def cached_fmu(model_path, cache_dir: Path = CACHE_DIR, quiet: bool = False, kind: str = "python") -> Path:
    """Build the FMU of ``kind`` (:data:`FMU_KINDS`) for ``model_path`` once per model content and code.

    Cache key: the kind, the model hash and the digest of the ``reducer_fmu`` sources, so a
    code change rebuilds instead of serving a stale FMU.
    """
    from reducer_fmu.fmu_build import PACKAGE_DIR, build_fmu
    from reducer_fmu.fmu_bundle import package_digest
    from reducer_fmu.fmu_native_build import build_native_fmu

    if kind not in FMU_KINDS:
        raise OptionError(f"--fmu-kind must be one of {FMU_KINDS}, got {kind!r}")
    model = load_model(model_path)
    suffix = "" if kind == "python" else f"-{kind}"
    target = Path(cache_dir) / f"{model.hash}-{package_digest(PACKAGE_DIR)}{suffix}"
    fmu = next(target.glob("*.fmu"), None) if target.exists() else None
    if fmu is not None:
        return fmu
    if not quiet:
        print(f"building the {kind} FMU for {model_path} (model hash {model.hash}) ...", file=sys.stderr)
    return Path((build_native_fmu if kind == "native" else build_fmu)(model_path, target))


def _simulate_worker(fmu_path: str, signal: np.ndarray, stop_time: float, output_interval: float,
                     show_progress: bool):
    """Run fmpy in a fresh process: a pythonfmu FMU must not share the module cache of a builder."""
    import fmpy

    bar = Progress("run-up", "s simulated", enabled=show_progress)
    last = [0.0]

    def step_finished(t, recorder):
        if show_progress and t - last[0] >= stop_time / 100:
            last[0] = t
            bar(round(t / stop_time * 100), 100)
        return True

    res = fmpy.simulate_fmu(fmu_path, start_time=0.0, stop_time=stop_time, output_interval=output_interval,
                            input=signal, output=["motor_speed", *CHANNELS, "dte", "mesh_force",
                                                  "output_speed", "output_torque", "mesh_power_loss"],
                            step_finished=step_finished, fmi_type="CoSimulation")
    if show_progress:
        bar(100, 100)
    return res


def simulate(fmu_path, signal: np.ndarray, output_interval: float, show_progress: bool = True) -> np.ndarray:
    """fmpy.simulate_fmu of ``fmu_path`` with ``signal`` in a worker process; checks it ran to the end."""
    stop = float(signal["time"][-1])
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        res = pool.submit(_simulate_worker, str(fmu_path), signal, stop, output_interval, show_progress).result()
    if res["time"][-1] < stop - 0.5 * output_interval:
        raise RuntimeError(f"the FMU stopped at t = {res['time'][-1]:.6g} s of {stop:.6g} s "
                           f"(fmi2Discard: see the FMU log; an input left the model's range?)")
    return res


# ----------------------------------------------------------------------- analysis
def analyse(res: np.ndarray, track: list[float], scaling: str, sample_rate: float, with_sensor: bool) -> dict:
    """Order cuts, map, Campbell and peaks of a run-up result (structured array)."""
    t = res["time"]
    speed = res["motor_speed"]
    acc = np.column_stack([res[c] for c in CHANNELS])
    keep = speed > 0
    t, speed, acc = t[keep], speed[keep], acc[keep]
    if with_sensor:
        acc = sensor_band(acc, sample_rate)
    rpm, cut = orders.order_cut(t, acc, speed, track, scaling=scaling)  # (blocks, orders, 12)
    peaks = orders.resonance_peaks(rpm, cut[:, 0, :], track[0])
    o_axis, m_rpm, omap = orders.order_map(t, acc[:, -2], speed, max_order=1.1 * max(track), scaling=scaling)
    f, c_rpm, camp = orders.campbell(t, acc[:, -2], speed, scaling=scaling)
    return {"rpm": rpm, "cut": cut, "peaks": peaks, "map": (o_axis, m_rpm, omap), "campbell": (f, c_rpm, camp)}


def modal_table(model):
    """Natural frequencies (Hz), descriptions and modal damping ratios of the model's structure."""
    from reducer_fmu.dynamics import modal_damping_ratios
    from reducer_fmu.structure.assembly import build_structure
    from reducer_fmu.structure.modal import modal_analysis

    st = build_structure(model)
    res = modal_analysis(st)
    return res.frequencies_hz, res.descriptions, modal_damping_ratios(st, res)


# -------------------------------------------------------------------------- job
def run(args) -> int:
    try:
        track = [float(o) for o in args.orders.split(",") if o.strip()]
    except ValueError:
        print(f"reducer runup: error: --orders must be numbers separated by commas, got {args.orders!r}",
              file=sys.stderr)
        return 2
    try:
        model, fmu = model_and_fmu(args.model, args.fmu)
        nat_hz, descriptions, zeta = modal_table(model)
        duration = args.duration
        if duration is None:
            duration = default_duration(nat_hz, zeta, track[0], args.rpm_from, args.rpm_to)
        check_options(args.rpm_from, args.rpm_to, args.torque, duration, args.sample_rate, track, model.pair.z1,
                      table_rpm_max=model.tables.speed[-1] / RPM,
                      table_torque=(model.tables.torque[0], model.tables.torque[-1]))
    except OptionError as exc:
        print(f"reducer runup: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if fmu is None:
        fmu = cached_fmu(args.model, quiet=args.quiet, kind=args.fmu_kind)
    t_build = time.perf_counter() - t0
    signal = input_signal(args.rpm_from, args.rpm_to, duration, args.torque, args.sample_rate)
    if not args.quiet:
        print(f"run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm in {duration:.2f} s at {args.torque:g} N.m, "
              f"{args.sample_rate:g} Hz, FMU {fmu}", file=sys.stderr)
    t1 = time.perf_counter()
    res = simulate(fmu, signal, 1.0 / args.sample_rate, show_progress=not args.quiet)
    t_sim = time.perf_counter() - t1

    import fmpy.util

    fmpy.util.write_csv(out / "runup.csv", res)
    np.savez_compressed(out / "runup.npz", **{name: res[name] for name in res.dtype.names},
                        units=np.str_(json.dumps({"time": "s", "motor_speed": "rad/s", "housing.*": "m/s2",
                                                  "dte": "m", "mesh_force": "N", "output_speed": "rad/s",
                                                  "output_torque": "N.m", "mesh_power_loss": "W"})))
    ana = analyse(res, track, args.scaling, args.sample_rate, args.sensor_band)
    peaks = ana["peaks"]
    by_channel = [[(r, a) for ch, r, a in zip(peaks.channel, peaks.rpm, peaks.amplitude) if ch == c]
                  for c in range(len(CHANNELS))]
    rows = resonance_table(ana["rpm"], ana["cut"][:, 0, :], track[0], nat_hz, descriptions, by_channel)
    summary = {
        "order": track[0], "orders_tracked": track, "scaling": args.scaling,
        "sensor_band_hz": [2.0, 15000.0] if args.sensor_band else None,
        "rpm_from": args.rpm_from, "rpm_to": args.rpm_to, "torque_Nm": args.torque, "duration_s": duration,
        "sample_rate_hz": args.sample_rate, "fmu": str(fmu), "model_hash": model.hash,
        "natural_frequencies_hz": [float(f) for f in nat_hz[:40]],
        "channels": rows, "fmu_build_seconds": t_build, "simulation_seconds": t_sim,
    }
    (out / "resonances.json").write_text(json.dumps(summary, indent=2) + "\n")
    label = "sensor band 2-15000 Hz" if args.sensor_band else "unfiltered"
    labels = [f"{c.split('.')[1]} {c.split('.')[2][-1].upper()}" for c in CHANNELS]
    files = []
    for k, o in enumerate(track):
        files.append(order_plots.plot_order_cuts(
            out / f"order_cut_{o:g}.png", ana["rpm"], ana["cut"][:, k, :], labels, o, scaling=args.scaling,
            peaks=peaks if k == 0 else None, title=f"Order {o:g} cut of the housing accelerations ({label})"))
    o_axis, m_rpm, omap = ana["map"]
    files.append(order_plots.plot_order_map(out / "order_map.png", o_axis, m_rpm, omap, scaling=args.scaling,
                                            channel_label=labels[-2]))
    f, c_rpm, camp = ana["campbell"]
    files.append(order_plots.plot_campbell(out / "campbell.png", f, c_rpm, camp, natural_freqs_hz=nat_hz[nat_hz < 0.5 * args.sample_rate],
                                           scaling=args.scaling, channel_label=labels[-2],
                                           max_frequency_hz=0.5 * args.sample_rate))
    print(format_resonance_table(rows, track[0], args.scaling))
    report = write_report(out, model, summary, files)
    for p in [out / "runup.csv", out / "runup.npz", out / "resonances.json", *files, report]:
        print(f"  wrote {p}")
    print(f"  FMU build {t_build:.1f} s, simulation {t_sim:.1f} s")
    return 0


def write_report(out: Path, model, summary: dict, files: list[Path]) -> Path:
    """report.html: model summary, excitation plots (rebuilt here), run-up plots and tables."""
    from . import excitation_job
    from .report import write_report as write_html

    exc_dir = out / "excitation"
    exc_dir.mkdir(exist_ok=True)
    exc_summary, curves = excitation_job.summarise(model)
    exc_files = excitation_job.write_plots(model, exc_dir, curves)
    p = model.pair
    gear_rows = [{"quantity": k, "value": v} for k, v in (
        ("teeth (pinion / gear)", f"{p.z1} / {p.z2}"), ("normal module (mm)", f"{p.mn * 1e3:g}"),
        ("face width (mm)", f"{p.b * 1e3:g}"), ("helix angle (deg)", f"{math.degrees(p.beta):g}"),
        ("Ra (um)", f"{model.surface.ra * 1e6:g}"),
        ("pinion waviness PP (um) / angle (deg) / waves per rev",
         f"{model.surface.pinion.pp * 1e6:g} / {math.degrees(model.surface.pinion.theta):g} / "
         f"{model.surface.pinion.waves_per_rev}"),
        ("mean mesh stiffness (N/m)", f"{exc_summary['mean_mesh_stiffness_N_per_m']:.4g}"),
        ("contact ratios (transverse / overlap)",
         f"{exc_summary['contact_ratio_transverse']:.3f} / {exc_summary['contact_ratio_overlap']:.3f}"),
        ("model hash", model.hash))]
    res_rows = [{"seat": r["seat"], "dir": r["direction"], "rpm": r["rpm_at_max"], "amp": r["max_amplitude_m_per_s2"],
                 "mode": (lambda b: f"{b['natural_frequency_hz']:.0f} Hz, {b['mode_description']}" if b else "-")(
                     max(r["peaks"], key=lambda q: q["amplitude_m_per_s2"]) if r["peaks"] else None)}
                for r in summary["channels"]]
    order = summary["order"]
    sections = [
        {"heading": "Model", "table": (gear_rows, [("quantity", "quantity", ""), ("value", "value", "")])},
        {"heading": f"Resonances of order {order:g}",
         "text": (f"{summary['rpm_from']:g} -> {summary['rpm_to']:g} rpm in {summary['duration_s']:.2f} s at "
                  f"{summary['torque_Nm']:g} N.m; amplitudes {summary['scaling'].upper()}; mesh frequency = "
                  f"{order:g} x rpm / 60 (eq. 43)."),
         "table": (res_rows, [("seat", "bearing seat", ""), ("dir", "direction", ""), ("rpm", "speed (rpm)", ".0f"),
                              ("amp", "amplitude (m/s2)", ".4g"), ("mode", "natural frequency of the largest peak", "")])},
        {"heading": "Run-up", "images": [(f, f.stem.replace("_", " ")) for f in files]},
        {"heading": "Excitation at the operating point", "images": [(f, f.stem.replace("_", " ")) for f in exc_files]},
        {"heading": "Natural frequencies (Hz)", "json": summary["natural_frequencies_hz"][:20]},
    ]
    return write_html(out / "report.html", f"reducer-fmu run-up: {model.meta.name}", sections)
