"""Sensitivity study through the FMU: Latin hypercube, steady-state runs on a cluster, contributions.

``reducer doe [MODEL | --fmu PATH] --rpm 4400 --torque 50 --samples N --out DIR [--seed S]
[--scheduler ADDRESS | --workers K] [--factor NAME=LOW:HIGH ...]`` runs the design of
experiments of method.md section 9 at one operating point per call (the study's two are
4400 and 8000 rpm at 50 N.m: two calls, two folders). Factors default to the study's
(``ra_um`` 0.4-1.6, ``waviness_pp_um`` 2.5-10, ``waviness_angle_deg`` 10-40); ``--factor``
overrides a range or adds any Real FMU parameter under its own name in SI (``ra_um`` ->
``Ra`` m, ``waviness_pp_um`` -> ``waviness_pp`` m, ``waviness_angle_deg`` ->
``waviness_angle`` rad; ``Ra=4e-7:1.6e-6`` replaces ``ra_um``).

Each run holds the speed and torque constant, waits for the steady state (5 time
constants ``1/(zeta w)`` of the slowest-decaying mode of the model, from its modal
analysis) and takes peak-to-peak and RMS of the 12 housing accelerations, the dynamic TE
and the mesh force over whole excitation periods (one pinion revolution with pinion
waviness), at least 46 mesh cycles (:mod:`harness.doe_runner`). The headline channel is
the housing at the output-side bearing seat ``output_right`` (:data:`HEADLINE_SEAT`), as
the study's accelerometer; every channel is in the files.

Runs go to a ``dask.distributed`` cluster: a local one of ``--workers K`` processes
(default 2, one thread each), or an existing scheduler (``--scheduler tcp://host:8786``);
``--workers 0`` runs them one after another in one worker process, without dask.

Writes to DIR: ``study.json`` (settings, design, sampling, what ran), ``runs.csv`` (one
row per run, appended and fsync-ed as each run finishes), ``contributions.json`` (per
metric: contribution shares, Sobol S1/ST, R2, Q2 and the definition,
:mod:`harness.contributions`), Pareto and Sobol charts of the headline metrics (PNG) and
``doe_report.html``.

Faults: a killed study loses at most the runs in flight; the same command resumes it
(runs matched by run id: factor values and seed; a folder holding another study is
refused). A failing run is recorded with ``status = failed`` and its error and the
study goes on; on resume failed runs count as finished (the simulation is deterministic,
it would fail again) unless ``--retry-failed`` is given.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reducer_fmu.model import DEG, RPM, UM, with_overrides

from . import doe_runner as runner
from .contributions import CONTRIBUTION_DEFINITION, contributions
from .doe_design import Design, design_points, latin_hypercube
from .progress import Progress
from .runup import CHANNELS, OptionError
from .runup_job import DEFAULT_MODEL, add_model_options, cached_fmu, modal_table, model_and_fmu

HEADLINE_SEAT = "output_right"
EXTRA_CHANNELS = ("dte", "mesh_force")
LHS_OPTIMIZATION = "random-cd"
DEFAULT_SAMPLES = 30
#: Study factor -> (FMU parameter, SI value per unit of the factor): the unit conversion
#: at the edge. Any Real parameter of the FMU is also a factor under its own name (SI).
FACTOR_PARAMETERS: dict[str, tuple[str, float]] = {
    "ra_um": ("Ra", UM),
    "waviness_pp_um": ("waviness_pp", UM),
    "waviness_angle_deg": ("waviness_angle", DEG),
}
DAMPING_PARAMETERS = ("mesh_damping_ratio", "modal_damping_ratio_1", "modal_damping_ratio_2")


def add_arguments(p) -> None:
    add_model_options(p, "results/doe")
    p.add_argument("--rpm", type=float, default=4400.0, help="pinion speed, rpm (default 4400; one per call)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"Latin-hypercube runs (default {DEFAULT_SAMPLES}; contributions need more than "
                        f"the quadratic's 1 + 2k + k(k-1)/2 terms, 11 for 3 factors)")
    p.add_argument("--seed", type=int, default=0, help="design seed (default 0); run ids depend on it")
    p.add_argument("--factor", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="override or add a factor (repeatable), e.g. ra_um=0.4:1.6 or mesh_damping_ratio=0.03:0.1")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2,
                       help="local dask cluster of K worker processes (default 2); 0 = serial, no dask")
    where.add_argument("--scheduler", help="address of a running dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--settling-time-constants", type=float, default=5.0,
                   help="wait this many time constants 1/(zeta w) of the slowest mode (default 5)")
    p.add_argument("--settling-time", type=float, default=None,
                   help="settling time, s (overrides --settling-time-constants)")
    p.add_argument("--mesh-cycles", type=int, default=46,
                   help="the metric window holds whole excitation periods and at least this many mesh "
                        "cycles (default 46)")
    p.add_argument("--sample-rate", type=float, default=20000.0,
                   help="lowest sample rate, Hz; raised to an integer number of samples per mesh cycle "
                        "(default 20000)")
    p.add_argument("--retry-failed", action="store_true",
                   help="on resume, run the failed runs again (default: they count as finished)")
    p.add_argument("--max-runs", type=int, default=None,
                   help="stop after this many new runs (resume later with the same command)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------- study
@dataclass
class Study:
    """Everything a study needs, from :func:`prepare_study` (SI inside, units in names)."""

    fmu: runner.FmuSource
    rpm: float
    torque_nm: float
    factors: list
    design: Design
    seed: int
    specs: list
    plan: runner.SamplingPlan
    channels: tuple
    units: dict
    metric_names: list
    columns: list
    identity: dict
    info: dict
    warnings: list = field(default_factory=list)


def _check_operating_point(model, rpm: float, torque: float) -> None:
    top = model.tables.speed[-1] / RPM
    lo, hi = model.tables.torque[0], model.tables.torque[-1]
    if not (math.isfinite(rpm) and 0 < rpm <= top * (1 + 1e-9)):
        raise OptionError(f"--rpm {rpm:g}: must be > 0 and at most the excitation tables' top speed {top:g} rpm")
    if not (lo <= torque <= hi):
        raise OptionError(f"--torque {torque:g} N.m is outside the model's excitation tables "
                          f"({lo:g} - {hi:g} N.m; coast, torque <= 0, is not modelled)")


def _fmu_variables(fmu_path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    return {v.name: v for v in md.modelVariables}


def _num(text):
    return None if text in (None, "") else float(text)


def _least_damped_model(model, factors, variables):
    """The model with each damping factor at its least damped admissible end (settling bound)."""
    from reducer_fmu.fmu_interface import PARAMETERS

    keys = {p.name: p for p in PARAMETERS}
    overrides = {}
    for f in factors:
        if f.parameter in DAMPING_PARAMETERS and f.parameter in keys:
            low = f.low * f.scale
            vmin = _num(variables[f.parameter].min)
            if vmin is not None:
                low = max(low, vmin)  # runs below the FMU's minimum fail; they do not settle slower
            overrides[keys[f.parameter].key] = low / keys[f.parameter].scale
    return with_overrides(model, **overrides) if overrides else model


def prepare_study(model_path=DEFAULT_MODEL, fmu_path=None, rpm: float = 4400.0, torque: float = 50.0,
                  samples: int = DEFAULT_SAMPLES, seed: int = 0, factor_specs=(),
                  settling_time_constants: float = 5.0, settling_time: float | None = None,
                  mesh_cycles: int = 46, sample_rate: float = 20000.0, quiet: bool = True,
                  fmu_kind: str = "python") -> Study:
    """Design, sampling plan and run specs of one study (builds/caches the FMU if needed).

    Parameters are the command's options (rpm, N.m, s, Hz). Raises OptionError or
    :class:`harness.doe_runner.StudyError` for options that cannot work.
    """
    from reducer_fmu.fmu_build import read_build_info
    from reducer_fmu.geometry import pair_geometry
    from reducer_fmu.surface import excitation_period


    if int(samples) != samples or samples < 2:
        raise OptionError(f"--samples must be an integer >= 2, got {samples}")
    if not (settling_time_constants > 0):
        raise OptionError(f"--settling-time-constants must be > 0, got {settling_time_constants}")
    if settling_time is not None and not (settling_time >= 0 and math.isfinite(settling_time)):
        raise OptionError(f"--settling-time must be >= 0 s, got {settling_time}")
    if not (sample_rate > 0 and math.isfinite(sample_rate)):
        raise OptionError(f"--sample-rate must be > 0 Hz, got {sample_rate}")
    if mesh_cycles < 1:
        raise OptionError(f"--mesh-cycles must be >= 1, got {mesh_cycles}")
    model, fmu_file = model_and_fmu(model_path, fmu_path)
    build_from = None if fmu_file else model_path
    _check_operating_point(model, rpm, torque)
    if fmu_file is None:
        fmu_file = cached_fmu(build_from, quiet=quiet, kind=fmu_kind)
    variables = _fmu_variables(fmu_file)
    # a native FMU's build constants (surface errors) are factors too: each run rewrites its resource file
    params = {n: v.type for n, v in variables.items()
              if v.causality == "parameter" or (v.causality == "local" and v.variability == "constant")}
    factors = runner.resolve_factors(factor_specs, params, FACTOR_PARAMETERS)
    warnings = []
    for f in factors:
        v = variables[f.parameter]
        lo_si, hi_si = f.low * f.scale, f.high * f.scale
        vmin, vmax = _num(v.min), _num(v.max)
        if (vmin is not None and lo_si < vmin) or (vmax is not None and hi_si > vmax):
            warnings.append(f"factor {f.name} = {f.low:g}..{f.high:g} leaves the FMU's range of {f.parameter} "
                            f"[{vmin}, {vmax}]{' ' + v.unit if v.unit else ''}: runs outside it will fail")
    channels = tuple(CHANNELS) + EXTRA_CHANNELS
    missing = [c for c in channels if c not in variables]
    if missing:
        raise OptionError(f"{fmu_file}: no output(s) {missing} (not a reducer FMU?)")
    units = {c: variables[c].unit or "" for c in channels}

    # settling: slowest free decay among the modes the FMU integrates
    cutoff = max([_num(variables["cutoff_frequency"].start) or math.inf]
                 + [f.high * f.scale for f in factors if f.parameter == "cutoff_frequency"])
    nat_hz, descriptions, zeta = modal_table(_least_damped_model(model, factors, variables))
    keep = (nat_hz > 0) & (nat_hz <= cutoff)
    tau = np.where(keep, 1.0 / (np.maximum(zeta, 1e-300) * 2 * math.pi * nat_hz), 0.0)
    slowest = int(np.argmax(tau))
    t_settle_model = runner.settling_time(nat_hz, zeta, settling_time_constants, cutoff)
    t_settle = t_settle_model if settling_time is None else float(settling_time)

    # window: whole excitation periods of the wavy pinion if any run has waviness
    period_model = model
    for f in factors:
        if f.parameter == "waviness_pp" and f.high > 0:
            period_model = with_overrides(model, **{"surface.pinion.waviness_pp_um": f.high * f.scale / UM})
    g = pair_geometry(model.pair)
    period = excitation_period(g, period_model.surface)
    speed = rpm * RPM
    plan = runner.sampling_plan(speed, g.mesh_angle, period, t_settle, mesh_cycles, sample_rate)

    build = read_build_info(fmu_file)
    model_info = {
        "fmu_file": str(fmu_file), "model_name": model.meta.name,
        "settling": {"time_s": t_settle, "from_model_s": t_settle_model, "n_time_constants": settling_time_constants,
                     "given": settling_time is not None, "cutoff_hz": cutoff,
                     "slowest_mode": {"frequency_hz": float(nat_hz[slowest]), "zeta": float(zeta[slowest]),
                                      "description": str(descriptions[slowest]),
                                      "time_constant_s": float(tau[slowest])}},
        "window": {"excitation_period_rad": period},
    }
    return assemble_study(runner.FmuSource.of(fmu_file), build, rpm, torque, factors, samples, seed, plan,
                          channels, units, model_info, warnings)


def assemble_study(fmu: runner.FmuSource, build_info: dict, rpm: float, torque: float, factors: list,
                   samples: int, seed: int, plan: runner.SamplingPlan, channels, units: dict,
                   model_info: dict, warnings=()) -> Study:
    """The design, run specs, runs.csv columns and study identity from the model-derived parts.

    ``build_info``: the FMU's ``build_info.json`` (model hash, package digest);
    ``model_info``: settling and window facts for study.json and the report.
    """
    box = {f.name: (f.low, f.high) for f in factors}
    design = latin_hypercube(box, int(samples), int(seed), optimization=LHS_OPTIMIZATION)
    points = design_points(box, design.samples, int(seed))
    specs = runner.build_specs(factors, points, rpm * RPM, torque, plan, channels,
                               record_extra=(("rpm", float(rpm)), ("torque_nm", float(torque))))
    metric_names = runner.metric_columns(channels, units)
    columns = runner.csv_columns([f.name for f in factors] + ["rpm", "torque_nm"], metric_names)
    identity = {
        "fmu": {"model_hash": build_info.get("model_hash"), "package_digest": build_info.get("package_digest")},
        "rpm": float(rpm), "torque_nm": float(torque),
        "factors": [[f.name, f.low, f.high, f.parameter, f.scale] for f in factors],
        "samples": int(samples), "seed": int(seed), "lhs_optimization": LHS_OPTIMIZATION,
        "sampling": {"step_s": plan.step_s, "n_settle": plan.n_settle, "n_window": plan.n_window},
        "channels": list(channels),
    }
    info = {
        **model_info,
        "design": {"centred_discrepancy": design.centred_discrepancy, "optimization": LHS_OPTIMIZATION},
        "window": {**model_info.get("window", {}), "n_periods": plan.n_periods, "mesh_cycles": plan.mesh_cycles,
                   "duration_s": plan.window_s, "sample_rate_hz": plan.sample_rate_hz,
                   "samples_per_mesh_cycle": plan.samples_per_mesh_cycle},
        "simulated_time_per_run_s": plan.settle_s + plan.window_s,
        "headline_channel": f"housing.{HEADLINE_SEAT}",
        "metrics": {"p2p": "max - min over the window", "rms": "sqrt(mean((y - mean y)^2)) over the window"},
        "units": dict(units),
    }
    return Study(fmu, float(rpm), float(torque), list(factors), design, int(seed), specs, plan, tuple(channels),
                 dict(units), metric_names, columns, identity, info, list(warnings))


# ---------------------------------------------------------------------------- analysis
def headline_metrics(study: Study) -> list[str]:
    """Metric columns of the headline seat (3 directions x p2p, RMS) and of the dynamic TE."""
    pre = (f"housing.{HEADLINE_SEAT}.", "dte.")
    return [m for m in study.metric_names if m.startswith(pre)]


def metric_label(column: str, study: Study) -> str:
    """Chart label of a metric column, e.g. "RMS housing acceleration output_right X (m/s2), 4400 rpm, 50 N.m"."""
    channel, stat = column.rsplit(".", 1)
    stat_text = "peak-to-peak" if stat.startswith("p2p") else "RMS"
    unit = study.units.get(channel, "")
    if channel.startswith("housing."):
        _, seat, axis = channel.split(".")
        what = f"housing acceleration {seat} {axis[-1].upper()}"
    elif channel == "dte":
        what = "dynamic transmission error"
    else:
        what = channel.replace("_", " ")
    return f"{stat_text} {what} ({unit}), {study.rpm:g} rpm, {study.torque_nm:g} N.m"


def analyse(study: Study, rows: list[dict]) -> dict:
    """contributions.json content: per metric, :func:`harness.contributions.contributions` of the
    finished runs (failed runs counted in ``n_excluded``), or ``{"error": ...}`` if undefined."""
    index = {s.run_id: i for i, s in enumerate(study.specs)}
    finished = [r for r in rows if r["run_id"] in index]
    unit = study.design.unit_samples[[index[r["run_id"]] for r in finished]] if finished else np.zeros((0, 0))
    names = [f.name for f in study.factors]
    n_ok = sum(r["status"] == runner.STATUS_OK for r in finished)
    out = {"definition": CONTRIBUTION_DEFINITION,
           "inputs": {f.name: {"low": f.low, "high": f.high, "fmu_parameter": f.parameter, "si_per_unit": f.scale}
                      for f in study.factors},
           "rpm": study.rpm, "torque_nm": study.torque_nm, "headline_channel": f"housing.{HEADLINE_SEAT}",
           "headline_metrics": headline_metrics(study), "n_runs_design": len(study.specs),
           "n_runs_finished": len(finished), "n_runs_ok": n_ok, "units": study.units, "metrics": {}}
    for m in study.metric_names:
        y = np.array([r.get(m, math.nan) for r in finished], dtype=float)
        try:
            res = contributions(unit, y, names, space="unit", seed=study.seed)
        except ValueError as exc:
            res = {"definition": CONTRIBUTION_DEFINITION, "names": names, "error": str(exc),
                   "n_runs": int(np.isfinite(y).sum())}
        res["label"] = metric_label(m, study)
        out["metrics"][m] = res
    return out


def write_outputs(out: Path, study: Study, rows: list[dict], sobol: bool = True) -> list[Path]:
    """contributions.json, the headline charts and doe_report.html from the rows of runs.csv."""
    from .doe_plots import plot_pareto_charts

    result = analyse(study, rows)
    files = [runner.write_json(out / "contributions.json", result)]
    charted = {result["metrics"][m]["label"]: result["metrics"][m] for m in headline_metrics(study)
               if "error" not in result["metrics"][m]}
    charts = plot_pareto_charts(out, charted, sobol=sobol) if charted else []
    files += charts
    files.append(write_report(out, study, rows, result, charts))
    return files


def _fmt(v, spec=".4g"):
    return format(v, spec) if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def write_report(out: Path, study: Study, rows: list[dict], result: dict, charts: list[Path]) -> Path:
    """doe_report.html: settings, contribution tables, Pareto/Sobol charts and the runs table."""
    from .report import write_report as write_html

    names = [f.name for f in study.factors]
    inf = study.info
    settings = [
        ("operating point", f"{study.rpm:g} rpm, {study.torque_nm:g} N.m (constant)"),
        ("factors", "; ".join(f"{f.name} {f.low:g} - {f.high:g} (FMU {f.parameter} = value x {f.scale:.6g})"
                              for f in study.factors)),
        ("design", f"Latin hypercube, {len(study.specs)} runs, seed {study.seed}, scipy.stats.qmc "
                   f"optimization={LHS_OPTIMIZATION}, centred L2 discrepancy "
                   f"{inf['design']['centred_discrepancy']:.5g}"),
        ("settling", f"{inf['settling']['time_s'] * 1e3:.2f} ms = {inf['settling']['n_time_constants']:g} x "
                     f"1/(zeta w) of the slowest mode ({inf['settling']['slowest_mode']['frequency_hz']:.1f} Hz, "
                     f"zeta {inf['settling']['slowest_mode']['zeta']:.4f})"
                     + (" [given with --settling-time]" if inf["settling"]["given"] else "")),
        ("metric window", f"{inf['window']['n_periods']} excitation period(s) = {inf['window']['mesh_cycles']} mesh "
                          f"cycles = {inf['window']['duration_s'] * 1e3:.2f} ms at "
                          f"{inf['window']['sample_rate_hz']:.1f} Hz ({inf['window']['samples_per_mesh_cycle']} "
                          f"samples per mesh cycle)"),
        ("metrics", "p2p = max - min; RMS = sqrt(mean((y - mean y)^2)) over the window"),
        ("headline channel", f"housing at bearing seat {HEADLINE_SEAT} (the study's accelerometer near the "
                             f"output-side bearing seat); all 12 housing channels, dte and mesh_force in the files"),
        ("FMU", f"{inf['fmu_file']} (model {study.identity['fmu']['model_hash']}, package "
                f"{study.identity['fmu']['package_digest']})"),
        ("runs", f"{result['n_runs_finished']} of {len(study.specs)} finished, {result['n_runs_ok']} ok"),
    ]
    set_rows = [{"k": k, "v": v} for k, v in settings]
    head = headline_metrics(study)
    con_rows = []
    for m in study.metric_names:
        r = result["metrics"][m]
        row = {"metric": m}
        if "error" in r:
            row["note"] = r["error"]
        else:
            row.update({n: r["contributions_pct"][n] for n in names})
            row["inter"] = sum(r["interactions_pct"].values())
            row.update(R2=r["R2"], Q2=r["Q2"], note="POOR FIT" if r["fit_poor"] else "")
        con_rows.append(row)
    con_cols = [("metric", "metric", "")] + [(n, f"{n} (%)", ".1f") for n in names] + [
        ("inter", "interactions (%)", ".1f"), ("R2", "R2", ".3f"), ("Q2", "Q2 (LOO)", ".3f"), ("note", "note", "")]
    order = {s.run_id: i for i, s in enumerate(study.specs)}
    run_rows = sorted(rows, key=lambda r: order.get(r["run_id"], 1 << 30))
    run_cols = ([("run_id", "run id", "")] + [(n, n, ".4g") for n in names]
                + [(m, m, ".4g") for m in head] + [("status", "status", ""), ("error", "error", ""),
                                                   ("wall_time_s", "wall time (s)", ".2f")])
    run_rows = [{**r, **{m: r.get(m) if isinstance(r.get(m), float) and math.isfinite(r.get(m)) else "-"
                         for m in head}} for r in run_rows]
    sections = [
        {"heading": "Study", "table": (set_rows, [("k", "setting", ""), ("v", "value", "")])},
        {"heading": "Contribution rates (all metrics)", "text": CONTRIBUTION_DEFINITION,
         "table": (con_rows, con_cols)},
        {"heading": f"Pareto charts: headline channel housing.{HEADLINE_SEAT} and dynamic TE",
         "text": CONTRIBUTION_DEFINITION if charts else
         "no chart: the contributions are undefined (see the table above: too few finished runs?)",
         "images": [(p, p.stem.replace("_", " ")) for p in charts if p.stem.startswith("pareto")]},
        {"heading": "Sobol indices (SALib) of the fitted surface",
         "images": [(p, p.stem.replace("_", " ")) for p in charts if p.stem.startswith("sobol")]},
        {"heading": "Runs (all metrics in runs.csv)",
         "text": "units: " + ", ".join(f"{c}: {u}" for c, u in study.units.items()),
         "table": (run_rows, run_cols)},
    ]
    if study.warnings:
        sections.insert(1, {"heading": "Warnings", "text": " | ".join(study.warnings)})
    return write_html(out / "doe_report.html", f"reducer-fmu sensitivity study at {study.rpm:g} rpm, "
                                                f"{study.torque_nm:g} N.m", sections)


# ---------------------------------------------------------------------------- job
def study_json(study: Study, run=None, extra=None) -> dict:
    d = {"identity": study.identity, **study.info, "warnings": study.warnings,
         "runs_csv_columns": study.columns}
    if run is not None:
        d["last_call"] = {k: getattr(run, k) for k in run.__dataclass_fields__}
    if extra:
        d.update(extra)
    return d


def run(args) -> int:
    t0 = time.perf_counter()
    try:
        study = prepare_study(args.model, args.fmu, args.rpm, args.torque, args.samples, args.seed, args.factor,
                              args.settling_time_constants, args.settling_time, args.mesh_cycles,
                              args.sample_rate, quiet=args.quiet, fmu_kind=args.fmu_kind)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        runner.check_study_file(out / "study.json", study.identity)
    except (OptionError, runner.StudyError) as exc:
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    for w in study.warnings:
        print(f"reducer doe: warning: {w}", file=sys.stderr)
    runner.write_json(out / "study.json", study_json(study))
    inf = study.info
    if not args.quiet:
        print(f"DOE {len(study.specs)} runs at {study.rpm:g} rpm, {study.torque_nm:g} N.m; factors "
              f"{', '.join(f'{f.name} {f.low:g}-{f.high:g}' for f in study.factors)}; centred discrepancy "
              f"{inf['design']['centred_discrepancy']:.4g}; per run {inf['settling']['time_s'] * 1e3:.1f} ms "
              f"settling + {inf['window']['duration_s'] * 1e3:.1f} ms window at "
              f"{inf['window']['sample_rate_hz']:.0f} Hz", file=sys.stderr)
    bar = Progress(f"doe {study.rpm:g} rpm", "runs", enabled=not args.quiet)
    try:
        res = runner.run_study(study.specs, study.fmu, out / "runs.csv", study.columns, study.metric_names,
                               lambda: runner.make_backend(args.workers, args.scheduler),
                               retry_failed=args.retry_failed, max_runs=args.max_runs, progress=bar)
    except runner.StudyError as exc:
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nreducer doe: interrupted; the finished runs are in {out / 'runs.csv'}: run the same "
              f"command again to resume", file=sys.stderr)
        return 130
    for rep in res.package_reports:
        if "WARNING" in rep:
            print(f"reducer doe: warning: {rep}", file=sys.stderr)
    runner.write_json(out / "study.json", study_json(study, res))
    rows = runner.read_runs(out / "runs.csv", study.columns).rows
    files = write_outputs(out, study, rows)
    n_failed = sum(r["status"] == runner.STATUS_FAILED for r in rows)
    now = f"{res.ran} now on {res.backend}" if res.ran else "nothing left to run"
    print(f"{len(rows)}/{len(study.specs)} runs finished ({res.skipped} from an earlier call, {now}), "
          f"{n_failed} failed; {time.perf_counter() - t0:.1f} s")
    if res.pending:
        print(f"  {res.pending} runs left (--max-runs): run the same command again to continue")
    for p in [out / "runs.csv", out / "study.json", *files]:
        print(f"  wrote {p}")
    return 0
