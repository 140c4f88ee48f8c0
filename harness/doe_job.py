"""Sensitivity study through the FMU: nested design, adaptive batches, validated contributions.

``reducer doe [MODEL | --fmu PATH] --rpm 4400 --torque 50 --samples N --max-samples M
--out DIR [--seed S] [--scheduler ADDRESS | --workers K] [--factor NAME=LOW:HIGH ...]``
runs the design of experiments of method.md section 9 at one operating point per call
(the study's two are 4400 and 8000 rpm at 50 N.m: two calls, two folders). Factors
default to the study's (``ra_um`` 0.4-1.6, ``waviness_pp_um`` 2.5-10,
``waviness_angle_deg`` 10-40); ``--factor`` overrides a range or adds any Real FMU
parameter under its own name in SI. The method is in docs/doe.md.

Each run holds the speed and torque constant, waits for the steady state (5 time
constants ``1/(zeta w)`` of the slowest-decaying mode of the model) and takes, over whole
excitation periods sampled at >= 51.2 kHz (the run-up's rate), the peak-to-peak, the RMS
and the RMS amplitude of every tracked order (mesh order 23 and harmonics, waviness
orders: :func:`harness.doe_metrics.tracked_orders`) of the 12 housing accelerations, the
dynamic TE and the mesh force (:mod:`harness.doe_metrics`). The headline channel is the
housing at the output-side bearing seat ``output_right`` (:data:`HEADLINE_SEAT`), as the
study's accelerometer, in X, Y and Z.

Adaptive sampling: the design is the nested scrambled Sobol' sequence
(:func:`harness.doe_design.nested_design`). The study runs ``--samples`` runs, fits the
surrogates of :mod:`harness.surrogates` to every headline metric and stops if each has
one with cross-validated Q2 >= 0.9; otherwise it doubles the design (the next power of
two keeps the Latin-hypercube stratification) up to ``--max-samples``. If the budget ends
first, study.json, contributions.json, the report and every chart say so in words.

Runs go to a ``dask.distributed`` cluster: a local one of ``--workers K`` processes
(default 2, one thread each), or an existing scheduler (``--scheduler tcp://host:8786``);
``--workers 0`` runs them one after another in one worker process, without dask.

Writes to DIR: ``study.json`` (settings, design, sampling, batches, stop reason),
``runs.csv`` (one row per run, appended and fsync-ed as each run finishes),
``contributions.json`` (per analysed metric: candidates and their Q2, the chosen
surrogate, contributions and Sobol indices with 95 % intervals, the study's quadratic
ANOVA with R2/Q2, :mod:`harness.contributions`), the charts (PNG) and
``doe_report.html`` (:mod:`harness.doe_report`; ``--no-charts`` skips the PNGs).

Faults: a killed study loses at most the runs in flight; the same command resumes it
(runs matched by run id: factor values and seed; a folder holding another study is
refused; a larger ``--max-samples`` continues the same design). A failing run is
recorded with ``status = failed`` and its error and the study goes on; on resume failed
runs count as finished unless ``--retry-failed`` is given.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reducer_fmu.model import DEG, RPM, UM, with_overrides

from . import doe_records as records
from .doe_backends import LazyBackend, make_backend
from .doe_design import NESTED_DESIGN, StudyError, batch_sizes, design_points, is_power_of_two, nested_design, \
    resolve_factors
from . import doe_metrics
from .doe_metrics import SamplingPlan, metric_columns, sampling_plan, tracked_orders
from .doe_worker import STATUS_FAILED, STATUS_OK, FmuSource, build_specs
from .progress import Progress
from .runup import CHANNELS, OptionError
from .runup_job import DEFAULT_MODEL, DEFAULT_SAMPLE_RATE, add_model_options, cached_fmu, modal_table, \
    model_and_fmu

HEADLINE_SEAT = "output_right"
EXTRA_CHANNELS = ("dte", "mesh_force")
DEFAULT_SAMPLES = 32
DEFAULT_MAX_SAMPLES = 128
#: Study factor -> (FMU parameter, SI value per unit of the factor): the unit conversion
#: at the edge. Any Real parameter of the FMU is also a factor under its own name (SI).
FACTOR_PARAMETERS: dict[str, tuple[str, float]] = {
    "ra_um": ("Ra", UM),
    "waviness_pp_um": ("waviness_pp", UM),
    "waviness_angle_deg": ("waviness_angle", DEG),
}
DAMPING_PARAMETERS = ("mesh_damping_ratio", "modal_damping_ratio_1", "modal_damping_ratio_2")
#: An order whose median amplitude is below this fraction of its channel's RMS is
#: "negligible": the runs are periodic only to ~1e-4 of the RMS (measured 3e-5 - 7e-5 between
#: one and two revolutions, whatever the settling), so such an amplitude is >10 % numerical
#: floor. It is analysed and reported, flagged, and does not hold the adaptive study back.
NEGLIGIBLE_ORDER_RATIO = 1e-3
OPERATING_POINT_TABLES = "operating_point_tables"  # the FMU's Boolean (reducer_fmu.fmu_slave)


def add_arguments(p) -> None:
    add_model_options(p, "results/doe")
    p.add_argument("--rpm", type=float, default=4400.0, help="pinion speed, rpm (default 4400; one per call)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"runs of the first batch (default {DEFAULT_SAMPLES}; a power of two keeps the "
                        f"Latin-hypercube stratification)")
    p.add_argument("--max-samples", type=int, default=None,
                   help=f"run budget: extend the design in doubling batches until every headline metric has a "
                        f"surrogate with Q2 >= 0.9 or this many runs (default max(--samples, {DEFAULT_MAX_SAMPLES}))")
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
    p.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE,
                   help=f"lowest sample rate, Hz; raised to an integer number of samples per mesh cycle "
                        f"(default {DEFAULT_SAMPLE_RATE:g}, the run-up's)")
    p.add_argument("--max-order", type=float, default=None,
                   help="highest tracked order (default 3.5 x the pinion tooth count)")
    p.add_argument("--retry-failed", action="store_true",
                   help="on resume, run the failed runs again (default: they count as finished)")
    p.add_argument("--max-runs", type=int, default=None,
                   help="stop after this many new runs (resume later with the same command)")
    p.add_argument("--no-analysis", action="store_true",
                   help="run and record the first batch (--samples) only: no surrogate fits, no extension, no "
                        "contributions (run the command again without it to analyse and extend)")
    p.add_argument("--no-charts", action="store_true",
                   help="write contributions.json and the report without the PNG charts (faster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------- study
@dataclass
class Study:
    """Everything a study needs, from :func:`prepare_study` (SI inside, units in names).

    ``specs`` is the nested design up to ``design_size`` runs; a batch of ``n`` runs is
    ``specs[:n]``.
    """

    fmu: FmuSource
    rpm: float
    torque_nm: float
    factors: list
    unit_samples: np.ndarray
    seed: int
    specs: list
    plan: SamplingPlan
    channels: tuple
    units: dict
    orders: list
    metric_names: list
    columns: list
    identity: dict
    info: dict
    samples: int = DEFAULT_SAMPLES
    max_samples: int = DEFAULT_MAX_SAMPLES
    warnings: list = field(default_factory=list)

    @property
    def design_size(self) -> int:
        return len(self.specs)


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
    from reducer_fmu.fmu_slave import PARAMETERS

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
                  mesh_cycles: int = 46, sample_rate: float = DEFAULT_SAMPLE_RATE, quiet: bool = True,
                  max_samples: int | None = None, design_size: int | None = None,
                  max_order: float | None = None) -> Study:
    """Design, sampling plan and run specs of one study (builds/caches the FMU if needed).

    Parameters are the command's options (rpm, N.m, s, Hz). ``design_size``: runs of the
    nested design to generate (default ``max_samples``; more when runs.csv holds an
    earlier, larger budget's runs). Raises OptionError or
    :class:`harness.doe_design.StudyError` for options that cannot work.
    """
    from reducer_fmu.fmu_build import read_build_info
    from reducer_fmu.geometry import pair_geometry
    from reducer_fmu.surface import excitation_period

    max_samples = max(int(samples), DEFAULT_MAX_SAMPLES) if max_samples is None else max_samples
    if int(samples) != samples or samples < 2:
        raise OptionError(f"--samples must be an integer >= 2, got {samples}")
    if int(max_samples) != max_samples or max_samples < samples:
        raise OptionError(f"--max-samples ({max_samples}) must be an integer >= --samples ({samples})")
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
        fmu_file = cached_fmu(build_from, quiet=quiet)
    variables = _fmu_variables(fmu_file)
    params = {n: v.type for n, v in variables.items() if v.causality == "parameter"}
    factors = resolve_factors(factor_specs, params, FACTOR_PARAMETERS)
    warnings = []
    for f in factors:
        v = variables[f.parameter]
        lo_si, hi_si = f.low * f.scale, f.high * f.scale
        vmin, vmax = _num(v.min), _num(v.max)
        if (vmin is not None and lo_si < vmin) or (vmax is not None and hi_si > vmax):
            warnings.append(f"factor {f.name} = {f.low:g}..{f.high:g} leaves the FMU's range of {f.parameter} "
                            f"[{vmin}, {vmax}]{' ' + v.unit if v.unit else ''}: runs outside it will fail")
    if not is_power_of_two(int(samples)):
        warnings.append(f"--samples {samples} is not a power of two: that batch is not exactly Latin-hypercube "
                        f"stratified (the doubling batches after it are)")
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
    t_settle_model = doe_metrics.settling_time(nat_hz, zeta, settling_time_constants, cutoff)
    t_settle = t_settle_model if settling_time is None else float(settling_time)

    # window: whole excitation periods of the wavy pinion if any run has waviness
    period_model = model
    for f in factors:
        if f.parameter == "waviness_pp" and f.high > 0:
            period_model = with_overrides(model, **{"surface.pinion.waviness_pp_um": f.high * f.scale / UM})
    g = pair_geometry(model.pair)
    period = excitation_period(g, period_model.surface)
    speed = rpm * RPM
    plan = sampling_plan(speed, g.mesh_angle, period, t_settle, mesh_cycles, sample_rate)
    orders = tracked_orders(period_model, max_order)
    fixed = ((OPERATING_POINT_TABLES, True),) if OPERATING_POINT_TABLES in params else ()

    build = read_build_info(fmu_file)
    model_info = {
        "fmu_file": str(fmu_file), "model_name": model.meta.name,
        "settling": {"time_s": t_settle, "from_model_s": t_settle_model, "n_time_constants": settling_time_constants,
                     "given": settling_time is not None, "cutoff_hz": cutoff, "step_s": plan.settle_step_s,
                     "slowest_mode": {"frequency_hz": float(nat_hz[slowest]), "zeta": float(zeta[slowest]),
                                      "description": str(descriptions[slowest]),
                                      "time_constant_s": float(tau[slowest])}},
        "window": {"excitation_period_rad": period},
        "fmu_operating_point_tables": bool(fixed),
    }
    return assemble_study(FmuSource.of(fmu_file), build, rpm, torque, factors, samples, seed, plan, channels,
                          units, model_info, warnings, max_samples=max_samples,
                          design_size=design_size, orders=orders, fixed_parameters=fixed)


def assemble_study(fmu: FmuSource, build_info: dict, rpm: float, torque: float, factors: list,
                   samples: int, seed: int, plan: SamplingPlan, channels, units: dict,
                   model_info: dict, warnings=(), *, max_samples: int | None = None,
                   design_size: int | None = None, orders=(), fixed_parameters=()) -> Study:
    """The design, run specs, runs.csv columns and study identity from the model-derived parts.

    ``build_info``: the FMU's ``build_info.json`` (model hash, package digest);
    ``model_info``: settling and window facts for study.json and the report; ``orders``:
    :class:`harness.doe_metrics.TrackedOrder` list.
    """
    max_samples = int(samples) if max_samples is None else int(max_samples)
    n_design = max(max_samples, int(design_size or 0), int(samples))
    box = {f.name: (f.low, f.high) for f in factors}
    design = nested_design(box, n_design, int(seed))
    points = design_points(box, design.samples, int(seed))
    order_values = [o.order for o in orders]
    specs = build_specs(factors, points, rpm * RPM, torque, plan, channels,
                        record_extra=(("rpm", float(rpm)), ("torque_nm", float(torque))), orders=order_values,
                        fixed_parameters=fixed_parameters)
    metric_names = metric_columns(channels, units, order_values)
    columns = records.csv_columns([f.name for f in factors] + ["rpm", "torque_nm"], metric_names)
    identity = {
        "fmu": {"model_hash": build_info.get("model_hash"), "package_digest": build_info.get("package_digest")},
        "rpm": float(rpm), "torque_nm": float(torque),
        "factors": [[f.name, f.low, f.high, f.parameter, f.scale] for f in factors],
        "design": NESTED_DESIGN, "seed": int(seed),
        "sampling": {"step_s": plan.step_s, "n_settle": plan.n_settle, "settle_step_s": plan.settle_step_s,
                     "n_window": plan.n_window},
        "channels": list(channels), "orders": order_values, "fixed_parameters": [list(p) for p in fixed_parameters],
    }
    info = {
        **model_info,
        "design": {"kind": NESTED_DESIGN, "seed": int(seed), "first_batch": int(samples),
                   "max_samples": max_samples, "batches": batch_sizes(int(samples), max_samples)},
        "window": {**model_info.get("window", {}), "n_periods": plan.n_periods, "mesh_cycles": plan.mesh_cycles,
                   "duration_s": plan.window_s, "sample_rate_hz": plan.sample_rate_hz,
                   "samples_per_mesh_cycle": plan.samples_per_mesh_cycle, "samples_per_rev": plan.samples_per_rev,
                   "revolutions": plan.window_revolutions},
        "simulated_time_per_run_s": plan.settle_s + plan.window_s,
        "headline_channel": f"housing.{HEADLINE_SEAT}",
        "tracked_orders": [{"order": o.order, "label": o.label, "kind": o.kind} for o in orders],
        "metrics": {"p2p": "max - min over the window", "rms": "sqrt(mean((y - mean y)^2)) over the window",
                    "o<N>_rms": "RMS amplitude of order N (cycles per pinion revolution) over the window: exact DFT "
                                "bin of whole revolutions sampled synchronously"},
        "units": dict(units),
    }
    return Study(fmu, float(rpm), float(torque), list(factors), design.unit_samples, int(seed), specs, plan,
                 tuple(channels), dict(units), list(orders), metric_names, columns, identity, info,
                 int(samples), max_samples, list(warnings))


# ---------------------------------------------------------------------------- headline
def headline_metrics(study: Study) -> list[str]:
    """Metric columns of the headline seat (3 directions x p2p, RMS, tracked orders)."""
    return [m for m in study.metric_names if m.startswith(f"housing.{HEADLINE_SEAT}.")]


def analysed_metrics(study: Study) -> list[str]:
    """Metrics contributions.json analyses: the headline ones and the dynamic TE's."""
    return [m for m in study.metric_names if m.startswith((f"housing.{HEADLINE_SEAT}.", "dte."))]


def negligible_metrics(study: Study, rows: list[dict]) -> dict:
    """Order metrics below :data:`NEGLIGIBLE_ORDER_RATIO` of their channel's RMS (median over
    the ok runs): metric -> that median ratio."""
    ok = [r for r in rows if r["status"] == STATUS_OK]
    out = {}
    if not ok:
        return out
    for m in study.metric_names:
        channel, stat = m.rsplit(".", 1)
        if not stat.startswith("o"):
            continue
        rms_col = next(c for c in study.metric_names if c.startswith(f"{channel}.rms"))
        ratio = float(np.median([r[m] / r[rms_col] if r[rms_col] > 0 else 0.0 for r in ok]))
        if ratio < NEGLIGIBLE_ORDER_RATIO:
            out[m] = ratio
    return out


def batch_check(study: Study, rows: list[dict], n: int) -> dict:
    """Q2 of the best surrogate of each headline metric over the finished runs of the
    first ``n`` design points: ``{"n": n, "n_ok": ..., "best": {metric: (name, Q2)},
    "validated": bool}`` (no Sobol indices: the adaptive loop needs only the fit)."""
    from .contributions import analyse_metric

    ids = {s.run_id: i for i, s in enumerate(study.specs[:n])}
    ok = [r for r in rows if r["run_id"] in ids and r["status"] == STATUS_OK]
    unit = study.unit_samples[[ids[r["run_id"]] for r in ok]] if ok else np.zeros((0, len(study.factors)))
    names = [f.name for f in study.factors]
    best, all_ok = {}, True
    negligible = negligible_metrics(study, ok)
    for m in headline_metrics(study):
        if m in negligible:
            best[m] = ("negligible", math.nan)
            continue
        y = np.array([r[m] for r in ok], dtype=float)
        try:
            res = analyse_metric(unit, y, names, seed=study.seed, indices=False)
            best[m] = (res["surrogate"], res["Q2"])
            all_ok &= res["validated"]
        except ValueError as exc:  # no variance: nothing to explain, does not hold the study back
            best[m] = (None, math.nan)
            if "no variance" not in str(exc):
                all_ok = False
    return {"n": n, "n_ok": len(ok), "best": best, "validated": bool(all_ok and ok)}


def budget_message(study: Study, last: dict) -> str:
    """The words every chart and file carries when the budget ended before the target."""
    bad = [f"{m.split('.', 2)[-1]} (best Q2 {q:.2f})" for m, (s, q) in last["best"].items()
           if s != "negligible" and not (np.isfinite(q) and q >= 0.9)]
    return (f"RUN BUDGET ENDED FIRST: after {last['n']} runs (--max-samples {study.max_samples}) no surrogate "
            f"reaches Q2 >= 0.9 for {len(bad)} headline metric(s): {', '.join(bad[:6])}"
            f"{' ...' if len(bad) > 6 else ''}. Their contributions are NOT validated.")


def adaptive_study(study: Study, out: Path, backend, *, run_fn=None, retry_failed: bool = False,
                   max_runs: int | None = None, quiet: bool = True, analysis: bool = True) -> tuple[dict, object]:
    """Run the study's batches (module docstring) into ``out/runs.csv`` until every headline
    metric has a validated surrogate or the budget is spent.

    Returns ``(adaptive, last_call)``: ``adaptive`` = target_q2, stopped ("target",
    "budget" or "max_runs"), n_runs (design points of the last batch), max_samples,
    batches (per batch: n, n_ok, validated, best surrogate and Q2 per headline metric) and
    message (in words; for "budget" the text every chart carries); ``last_call`` the
    :class:`harness.doe_records.StudyRun` of the last batch. ``analysis=False`` runs the
    first batch only (stopped = "no_analysis").
    """
    from .doe_worker import simulate_run

    sizes = study.info["design"]["batches"]
    all_ids = [s.run_id for s in study.specs]
    history, stop, res, left = [], "budget", None, max_runs
    for n in sizes:
        bar = Progress(f"doe {study.rpm:g} rpm, batch of {n}", "runs", enabled=not quiet)
        res = records.run_study(study.specs[:n], study.fmu, out / "runs.csv", study.columns, study.metric_names,
                                backend, retry_failed=retry_failed, max_runs=left, progress=bar,
                                design_ids=all_ids, run_fn=run_fn or simulate_run)
        if left is not None:
            left -= res.ran
        if res.pending:
            stop = "max_runs"
            break
        if not analysis:
            stop = "no_analysis"
            break
        check = batch_check(study, records.read_runs(out / "runs.csv", study.columns).rows, n)
        history.append(check)
        if not quiet:
            worst = min((q for _, q in check["best"].values() if np.isfinite(q)), default=math.nan)
            print(f"  {n} runs ({check['n_ok']} ok): lowest best-surrogate Q2 over the headline metrics "
                  f"{worst:.3f}{' -> target met' if check['validated'] else ''}", file=sys.stderr)
        if check["validated"]:
            stop = "target"
            break
    n_final = history[-1]["n"] if history else sizes[0]
    adaptive = {"target_q2": 0.9, "stopped": stop, "n_runs": n_final, "max_samples": study.max_samples,
                "batches": [{"n": h["n"], "n_ok": h["n_ok"], "validated": h["validated"],
                             "best": {m: {"surrogate": s, "Q2": q} for m, (s, q) in h["best"].items()}}
                            for h in history]}
    if stop == "target":
        adaptive["message"] = f"every headline metric has a surrogate with Q2 >= 0.9 after {n_final} runs"
    elif stop == "budget":
        adaptive["message"] = budget_message(study, history[-1])
    elif stop == "no_analysis":
        adaptive["message"] = (f"{sizes[0]} runs recorded without analysis (--no-analysis): run the command "
                               f"again without it to analyse and extend")
    else:
        adaptive["message"] = (f"stopped by --max-runs with runs left in the batch of {sizes[len(history)]}: "
                               f"run the same command again to continue")
    return adaptive, res


# ---------------------------------------------------------------------------- job
def study_json(study: Study, run=None, extra=None) -> dict:
    d = {"identity": study.identity, **study.info, "warnings": study.warnings,
         "runs_csv_columns": study.columns}
    if run is not None:
        d["last_call"] = {k: getattr(run, k) for k in run.__dataclass_fields__}
    if extra:
        d.update(extra)
    return d


def _earlier_design_size(path: Path) -> int:
    import json

    try:
        return int(json.loads(path.read_text(encoding="utf-8")).get("design", {}).get("size", 0))
    except (OSError, ValueError, AttributeError, TypeError):
        return 0


def run(args) -> int:
    t0 = time.perf_counter()
    out = Path(args.out)
    try:
        study = prepare_study(args.model, args.fmu, args.rpm, args.torque, args.samples, args.seed, args.factor,
                              args.settling_time_constants, args.settling_time, args.mesh_cycles,
                              args.sample_rate, quiet=args.quiet, max_samples=args.max_samples,
                              design_size=_earlier_design_size(out / "study.json"), max_order=args.max_order)
        out.mkdir(parents=True, exist_ok=True)
        records.check_study_file(out / "study.json", study.identity)
    except (OptionError, StudyError) as exc:
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    for w in study.warnings:
        print(f"reducer doe: warning: {w}", file=sys.stderr)
    study.info["design"]["size"] = study.design_size
    records.write_json(out / "study.json", study_json(study))
    inf = study.info
    sizes = inf["design"]["batches"]
    if not args.quiet:
        print(f"DOE at {study.rpm:g} rpm, {study.torque_nm:g} N.m: {sizes[0]} runs, extended in batches to "
              f"{sizes[-1]} until Q2 >= 0.9; factors "
              f"{', '.join(f'{f.name} {f.low:g}-{f.high:g}' for f in study.factors)}; per run "
              f"{inf['settling']['time_s'] * 1e3:.1f} ms settling + {inf['window']['duration_s'] * 1e3:.1f} ms "
              f"window at {inf['window']['sample_rate_hz']:.0f} Hz; orders "
              f"{', '.join(format(o.order, 'g') for o in study.orders)}", file=sys.stderr)
    backend = LazyBackend(lambda: make_backend(args.workers, args.scheduler))
    try:
        adaptive, res = adaptive_study(study, out, backend, retry_failed=args.retry_failed, max_runs=args.max_runs,
                                       quiet=args.quiet, analysis=not args.no_analysis)
    except StudyError as exc:
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nreducer doe: interrupted; the finished runs are in {out / 'runs.csv'}: run the same "
              f"command again to resume", file=sys.stderr)
        return 130
    finally:
        backend.close()
    for rep in res.package_reports if res else ():
        if "WARNING" in rep:
            print(f"reducer doe: warning: {rep}", file=sys.stderr)
    n_final = adaptive["n_runs"]
    records.write_json(out / "study.json", study_json(study, res, {"adaptive": adaptive}))
    rows = records.read_runs(out / "runs.csv", study.columns).rows
    from .doe_report import write_outputs

    files = [] if args.no_analysis else write_outputs(out, study, rows, n_final, adaptive, charts=not args.no_charts,
                                                      processes=max(1, args.workers))
    n_failed = sum(r["status"] == STATUS_FAILED for r in rows)
    print(f"{len(rows)} runs finished ({n_failed} failed); {adaptive['message']}; {time.perf_counter() - t0:.1f} s")
    for p in [out / "runs.csv", out / "study.json", *files]:
        print(f"  wrote {p}")
    return 0
