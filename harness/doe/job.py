"""Sensitivity study through the FMU: nested design, adaptive batches, validated contributions.

``reducer doe [MODEL | --fmu PATH] --rpm 4400 --torque 50 --samples N --max-samples M
--out DIR [--seed S] [--scheduler ADDRESS | --workers K] [--factor NAME=LOW:HIGH ...]``
runs the design of experiments of method.md section 9 at one operating point per call
(the study's two are 4400 and 8000 rpm at 50 N.m: two calls, two folders). Factors
default to the study's (``ra_um`` 0.4-1.6, ``waviness_pp_um`` 2.5-10,
``waviness_angle_deg`` 10-40); ``--factor`` overrides a range or adds any Real FMU
parameter under its own name in SI, or any field of any waviness component of the model
in display units (``waviness_2_pp_um``, ``gear_waviness_angle_deg``, ...:
:func:`harness.doe.study.factor_aliases`). The method is in docs/doe.md.

Each run holds the speed and torque constant, waits for the steady state (5 time
constants ``1/(zeta w)`` of the slowest-decaying mode of the model) and takes, over whole
excitation periods sampled at >= 50 kHz (the run-up's rate), the peak-to-peak, the RMS
and the RMS amplitude of every tracked order (the run-up's orders,
:func:`harness.orders.model_orders.tracked_orders`: mesh order 23 and harmonics, waviness orders
and their sidebands) of the 12 housing accelerations, the dynamic TE and the mesh force
(:mod:`harness.doe.metrics`). The headline channel is the housing at the output-side
bearing seat ``output_right`` (:data:`HEADLINE_SEAT`), as the study's accelerometer, in X,
Y and Z.

A first batch (``--samples``) smaller than the analysis needs (one run more than the full
quadratic's terms, 11 for 3 factors: :func:`harness.doe.study.check_sample_count`) is
refused before the FMU is built.

Adaptive sampling: the design is the nested scrambled Sobol' sequence
(:func:`harness.doe.design.nested_design`). The study runs ``--samples`` runs, fits the
surrogates of :mod:`harness.doe.surrogates` to every headline metric and stops if each has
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
ANOVA with R2/Q2, :mod:`harness.doe.contributions`), the charts (PNG) and
``doe_report.html`` (:mod:`harness.doe.report`; ``--charts key``, the default, draws the
Pareto/Sobol PNGs of the headline channel's peak-to-peak, RMS and mesh order, ``--charts all``
one per headline metric, ``--no-charts`` none). At the end it prints its phase split
(:mod:`harness.doe.phases`: wall time per phase, CPU per kind of process).

Faults: a killed study loses at most the runs in flight; the same command resumes it
(runs matched by run id: factor values and seed; a folder holding another study is
refused; a larger ``--max-samples`` continues the same design). A failing run is
recorded with ``status = failed`` and its error and the study goes on; on resume failed
runs count as finished unless ``--retry-failed`` is given.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from . import records as records
from .adaptive import adaptive_study
from .analysis_pool import AnalysisPool
from .backends import LazyBackend, make_backend
from .design import StudyError
from .phases import Phases
from .study import (DEFAULT_MAX_SAMPLES, DEFAULT_SAMPLES, Study, check_sample_count, factor_count,
                        prepare_study)
from .worker import STATUS_FAILED
from harness.runup.ramp import OptionError
from harness.runup.options import add_model_options
from harness.runup.settings import DEFAULT_SAMPLE_RATE


def add_arguments(p) -> None:
    add_model_options(p, "results/doe")
    p.add_argument("--rpm", type=float, default=4400.0, help="pinion speed, rpm (default 4400; one per call)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"runs of the first batch (default {DEFAULT_SAMPLES}; a power of two keeps the "
                        f"Latin-hypercube stratification; at least one more than the quadratic's "
                        f"1 + 2k + k(k-1)/2 terms: 11 for 3 factors, refused below)")
    p.add_argument("--max-samples", type=int, default=None,
                   help=f"run budget: extend the design in doubling batches until every headline metric has a "
                        f"surrogate with Q2 >= 0.9 or this many runs (default max(--samples, {DEFAULT_MAX_SAMPLES}))")
    p.add_argument("--seed", type=int, default=0, help="design seed (default 0); run ids depend on it")
    p.add_argument("--factor", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="override or add a factor (repeatable), e.g. ra_um=0.4:1.6, mesh_damping_ratio=0.03:0.1 or "
                        "any waviness component's field: waviness_2_pp_um=0:5, gear_waviness_angle_deg=-30:30")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2,
                       help="local dask cluster of K worker processes (default 2); 0 = serial, no dask")
    where.add_argument("--scheduler", help="address of a running dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--mesh", choices=("nonlinear", "linear"), default="nonlinear",
                   help="the runs' mesh model (default nonlinear: the default factors lose contact at 50 N.m, outside "
                        "the linear model's validity)")
    p.add_argument("--start", choices=("periodic", "settle"), default=None,
                   help="periodic (default): each run starts on the periodic steady state of its operating point "
                        "(no settling); settle: the free response dies out first (default with --settling-time)")
    p.add_argument("--settling-time-constants", type=float, default=5.0,
                   help="--start settle: wait this many time constants 1/(zeta w) of the slowest mode (default 5)")
    p.add_argument("--settling-time", type=float, default=None,
                   help="settling time, s (overrides --settling-time-constants; implies --start settle)")
    p.add_argument("--mesh-cycles", type=int, default=46,
                   help="the metric window holds whole excitation periods and at least this many mesh "
                        "cycles (default 46)")
    p.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE,
                   help=f"lowest sample rate, Hz; raised to an integer number of samples per mesh cycle "
                        f"(default {DEFAULT_SAMPLE_RATE:g}, the run-up's)")
    p.add_argument("--max-order", type=float, default=None,
                   help="highest derived order, as reducer runup (default: the higher of 3 x the mesh order and every waviness order "
                        "plus the mesh order, i.e. its first sideband; every mesh harmonic below it is tracked)")
    p.add_argument("--retry-failed", action="store_true",
                   help="on resume, run the failed runs again (default: they count as finished)")
    p.add_argument("--max-runs", type=int, default=None,
                   help="stop after this many new runs (resume later with the same command)")
    p.add_argument("--no-analysis", action="store_true",
                   help="run and record the first batch (--samples) only: no surrogate fits, no extension, no "
                        "contributions (run the command again without it to analyse and extend)")
    p.add_argument("--charts", choices=("key", "all"), default="key",
                   help="Pareto/Sobol PNGs of the headline channel: 'key' (default) per direction the peak-to-peak, "
                        "the RMS and the mesh order, 'all' one per headline metric (~1 CPU-s each); the "
                        "contribution map, contributions.json and the report hold every metric either way")
    p.add_argument("--no-charts", action="store_true",
                   help="write contributions.json and the report without any PNG (faster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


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
    phases = Phases()
    out = Path(args.out)
    backend = LazyBackend(lambda: make_backend(args.workers, args.scheduler))
    try:
        check_sample_count(args.samples, factor_count(args.factor))  # before the FMU is even built
        # a new study on a dask cluster: its workers start while the study's modal table and design are
        # made (a resumed one may have no run left: its cluster starts at its first run, if any)
        eager = bool(args.workers or args.scheduler) and not (out / "runs.csv").exists()
        t_prep = time.perf_counter()
        study = prepare_study(args.model, args.fmu, args.rpm, args.torque, args.samples, args.seed, args.factor,
                              args.settling_time_constants, args.settling_time, args.mesh_cycles,
                              args.sample_rate, quiet=args.quiet, max_samples=args.max_samples,
                              design_size=_earlier_design_size(out / "study.json"), max_order=args.max_order,
                              fmu_kind=args.fmu_kind, start=args.start,
                              mesh=args.mesh, phases=phases, ready=backend.start_soon if eager else None)
        phases.add("preparation", time.perf_counter() - t_prep - phases.wall.get("FMU", 0.0))
        check_sample_count(args.samples, len(study.factors))
        out.mkdir(parents=True, exist_ok=True)
        records.check_study_file(out / "study.json", study.identity)
    except (OptionError, StudyError) as exc:
        backend.close()
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    except BaseException:
        backend.close()
        raise
    for w in study.warnings:
        print(f"reducer doe: warning: {w}", file=sys.stderr)
    study.info["design"]["size"] = study.design_size
    records.write_json(out / "study.json", study_json(study))
    inf = study.info
    sizes = inf["design"]["batches"]
    if not args.quiet:
        start = ("a periodic start" if inf["start"] == "periodic" else
                 f"{inf['settling']['time_s'] * 1e3:.1f} ms settling")
        print(f"DOE at {study.rpm:g} rpm, {study.torque_nm:g} N.m: {sizes[0]} runs, extended in batches to "
              f"{sizes[-1]} until Q2 >= 0.9; factors "
              f"{', '.join(f'{f.name} {f.low:g}-{f.high:g}' for f in study.factors)}; mesh {inf['mesh']}; per run "
              f"{start} + {inf['window']['duration_s'] * 1e3:.1f} ms "
              f"window at {inf['window']['sample_rate_hz']:.0f} Hz; orders "
              f"{', '.join(format(o.order, 'g') for o in study.orders)}", file=sys.stderr)
    # the batch checks and the contributions share one pool of analysis processes
    pool = AnalysisPool(max(1, args.workers))
    fits = {}  # the batch checks' GP fits, reused by the final analysis of the same runs
    try:
        adaptive, res = adaptive_study(study, out, backend, retry_failed=args.retry_failed, max_runs=args.max_runs,
                                       quiet=args.quiet, analysis=not args.no_analysis, pool=pool, fits=fits,
                                       phases=phases)
    except StudyError as exc:
        pool.close()
        print(f"reducer doe: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pool.close()
        print(f"\nreducer doe: interrupted; the finished runs are in {out / 'runs.csv'}: run the same "
              f"command again to resume", file=sys.stderr)
        return 130
    except BaseException:
        pool.close()
        raise
    finally:
        backend.close()
        phases.children_done("compilers and run workers")
    for rep in res.package_reports if res else ():
        if "WARNING" in rep:
            print(f"reducer doe: warning: {rep}", file=sys.stderr)
    n_final = adaptive["n_runs"]
    records.write_json(out / "study.json", study_json(study, res, {"adaptive": adaptive}))
    rows = records.read_runs(out / "runs.csv", study.columns).rows
    from .report import write_outputs

    with pool:
        files = [] if args.no_analysis else write_outputs(out, study, rows, n_final, adaptive,
                                                          charts=None if args.no_charts else args.charts,
                                                          pool=pool, fits=fits, phases=phases)
    phases.children_done("analysis processes")
    n_failed = sum(r["status"] == STATUS_FAILED for r in rows)
    print(f"{len(rows)} runs finished ({n_failed} failed); {adaptive['message']}; {time.perf_counter() - t0:.1f} s")
    for p in [out / "runs.csv", out / "study.json", *files]:
        print(f"  wrote {p}")
    print(f"  {phases.line()}")
    return 0
