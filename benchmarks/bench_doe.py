"""DOE study speed: per-run cost settled against started periodic, serial against 2 dask workers, in one run.

Command: ``python benchmarks/bench_doe.py [MODEL] [--samples 64] [--rpm 4400] [--before 8] [--no-analysis]``

Builds the reducer FMU into a temporary folder and prepares the study as ``reducer doe``
does (default factors, the nonlinear mesh, 2-revolution window at >= 50 kHz, tracked orders).
Then, in one process:

1. **Per-run cost, settled and periodic.** ``--before`` runs of the same design points, one
   worker process, each measured on the worker (``wall_time_s``; the first run of each
   set, which pays the instantiation, is left out):
   * settled (the DOE before issue 24's periodic start): the modes start quasi-static and
     the free response decays for 5 time constants of the slowest mode (0.27 s on the default
     model) in steps of one mesh cycle;
   * periodic (``reducer doe`` now): the FMU starts on the periodic steady state
     (``periodic_start_step``) and only the window is simulated.
   The metrics of the two must agree within 1e-3 of the channel RMS (printed).
2. **Serial against 2 workers.** The ``--samples`` runs (periodic) with
   :class:`harness.doe.backends.ProcessBackend` (``--workers 0``: one spawned worker process,
   its start included) and with a ``dask.distributed`` ``LocalCluster`` of 2 worker
   processes x 1 thread (``--workers 2``, the cluster start included). The two
   ``runs.csv`` must hold the same values (checked).

3. **Analysis, before and after** (issue 24; skipped with ``--no-analysis``): the contribution
   analysis of every analysed metric (:func:`harness.doe.report.analyse`'s per-metric work, in
   this one process, one BLAS thread) over the serial study's runs, with the code as it is (the GP
   likelihood written out, :mod:`harness.doe.gp_fit`; the jackknife in closed form) and with the
   path before it (scikit-learn's ``GaussianProcessRegressor.fit``; each jackknife fold
   refitted), in one run; the chosen surrogates and Q2 must agree. Then as ``reducer doe`` does it
   at its last batch: the batch check of the headline metrics, then the analysis reusing the
   check's GP fits (the results must be identical to fitting afresh).

``--job-path DIR`` times the last-batch analysis alone as the job does it and prints the digest of
its results (to compare checkouts: ``python CHECKOUT/benchmarks/bench_doe.py --job-path DIR``).
``--analysis-only DIR`` does step 3 alone on an existing study folder (its ``runs.csv`` and
``study.json``, e.g. a 128-run ``reducer doe``), without building or running the FMU.

Printed: the per-run times and their ratio; wall times, speed-up serial / dask (target
>= 1.7 on 2 cores, cluster start included) and without the start; as a ceiling for the
machine, the same pure-Python loop timed alone and as two concurrent processes, and the load
average; the analysis CPU times before / after and their ratio. No test asserts these.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# one BLAS thread everywhere, as in the workers (harness.doe.backends.WORKER_ENVIRON)
for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_k, "1")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t0


def parallel_ceiling(n: int = 15_000_000) -> float:
    """2 x (time of a pure-Python loop alone) / (time of two in two processes): 2 on 2 free cores."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.starmap(_spin, [(1000,), (1000,)])
        t0 = time.perf_counter()
        pool.apply(_spin, (n,))
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        pool.starmap(_spin, [(n,), (n,)], chunksize=1)
        two = time.perf_counter() - t0
    return 2.0 * one / two


def _before(spec, study):
    """The same run as the DOE ran it before the periodic start: quasi-static start, settled for the
    study's settling time (5 time constants of the slowest mode) in steps of one mesh cycle."""
    from harness.doe.study import PERIODIC_START_STEP

    params = tuple(p for p in spec.parameters if p[0] != PERIODIC_START_STEP)
    t = study.info["settling"]["from_model_s"]
    return spec.replace(parameters=params, n_settle=int(np.ceil(t / study.plan.settle_step_s - 1e-9)))


def _before_path():
    """Context manager: the analysis as before issue 24 (scikit-learn's fit, refitted jackknife folds)."""
    import contextlib
    import warnings

    from harness.doe import contributions, gp_fit

    @contextlib.contextmanager
    def patched():
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        fit, candidates = gp_fit.fit, contributions.fit_candidates

        def sklearn_fit(x, y, theta0, bounds, n_restarts, seed, alpha=1e-10):
            k = x.shape[1]
            kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * Matern(np.full(k, 0.7), (0.02, 50.0), nu=2.5)
                      + WhiteKernel(1e-4, (1e-10, 1e-1)))
            gp = GaussianProcessRegressor(kernel, alpha=alpha, n_restarts_optimizer=n_restarts,
                                          random_state=seed).fit(x, y)
            return gp.kernel_.theta, float(gp.log_marginal_likelihood_value_)

        def refitting(x, y, *a, **kw):
            out, skipped = candidates(x, y, *a, **kw)
            for sur in out.values():
                sur.refit_without = (lambda drop, s=sur: s.refit(x[~drop], y[~drop]))
            return out, skipped

        gp_fit.fit, contributions.fit_candidates = sklearn_fit, refitting
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # scikit-learn's ConvergenceWarnings at the bounds
                yield
        finally:
            gp_fit.fit, contributions.fit_candidates = fit, candidates
    return patched()


def analysis_timing(unit, columns: dict, names, seed: int = 0, headline=()) -> dict:
    """CPU time of the contribution analysis of every column, after then before (one process), and
    as ``reducer doe`` does it at its last batch: the batch check of the ``headline`` columns (fits
    only, cheapest validated candidate first), then the final analysis reusing the check's GP fits
    (:func:`harness.doe.gp_fit.shared_fits`)."""
    from threadpoolctl import threadpool_limits

    from harness.doe.contributions import analyse_metric
    from harness.doe.gp_fit import shared_fits

    out = {}
    with threadpool_limits(limits=1, user_api="blas"):
        analyse_metric(unit, next(iter(columns.values())), names, seed=seed)  # imports, first-call costs
        for name, ctx in (("after", None), ("before", _before_path())):
            t0 = time.process_time()
            res = {}
            if ctx is None:
                res = {m: analyse_metric(unit, y, names, seed=seed) for m, y in columns.items()}
            else:
                with ctx:
                    res = {m: analyse_metric(unit, y, names, seed=seed) for m, y in columns.items()}
            out[name] = (time.process_time() - t0, res)
        t0 = time.process_time()
        fits = {}
        for m in headline:
            with shared_fits() as made:
                analyse_metric(unit, columns[m], names, seed=seed, indices=False)
            fits.update(made)
        t_check = time.process_time() - t0
        with shared_fits(fits):
            res = {m: analyse_metric(unit, y, names, seed=seed) for m, y in columns.items()}
        out["job"] = (t_check, time.process_time() - t0 - t_check, res, len(fits))
    return out


def print_analysis(unit, columns: dict, names, headline=()) -> bool:
    import json

    t = analysis_timing(unit, columns, names, headline=headline)
    (ta, ra), (tb, rb) = t["after"], t["before"]
    same = all(ra[m]["surrogate"] == rb[m]["surrogate"] for m in columns)
    dq2 = max(abs(ra[m]["Q2"] - rb[m]["Q2"]) for m in columns)
    print(f"analysis of {len(columns)} metrics x {len(unit)} runs, one process, CPU: before {tb:.1f} s "
          f"({tb / len(columns):.2f} s per metric), after {ta:.1f} s ({ta / len(columns):.2f} s per metric): "
          f"{tb / ta:.2f}x; chosen surrogates {'the same' if same else 'DIFFERENT'}, Q2 differ by <= {dq2:.1e}")
    t_check, t_final, rj, n_fits = t["job"]
    equal = json.dumps(rj, sort_keys=True) == json.dumps(ra, sort_keys=True)
    print(f"as reducer doe at its last batch: batch check of {len(headline)} headline metrics {t_check:.1f} s CPU, "
          f"then the analysis reusing its {n_fits} GP fits {t_final:.1f} s (fitting afresh: {ta:.1f} s); "
          f"results {'identical' if equal else 'DIFFERENT'}")
    return same and equal
def _study_columns(folder: Path):
    """``(factors, unit design (n, k), {metric: values} of the analysed metrics, their prefixes)`` of a
    study folder's successful runs."""
    import csv
    import json

    info = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    factors = info["identity"]["factors"]
    rows = [r for r in csv.DictReader((folder / "runs.csv").open(encoding="utf-8")) if r["status"] == "ok"]
    unit = np.array([[(float(r[f[0]]) - f[1]) / (f[2] - f[1]) for f in factors] for r in rows])
    prefixes = (info["headline_channel"] + ".", "dte.")  # harness.doe.study.analysed_metrics
    cols = {m: np.array([float(r[m]) for r in rows]) for m in rows[0] if m.startswith(prefixes)}
    return factors, unit, cols, prefixes


def analysis_only(folder: Path) -> int:
    factors, unit, cols, prefixes = _study_columns(folder)
    headline = [m for m in cols if m.startswith(prefixes[0])]
    return 0 if print_analysis(unit, cols, [f[0] for f in factors], headline) else 1


def job_path(folder: Path) -> int:
    """``--job-path DIR``: the CPU of the study's last-batch analysis as ``reducer doe`` does it (the
    batch check of the headline metrics, then every analysed metric reusing the check's GP fits), in
    this one process, and the SHA-256 of the results' JSON (every number; compare two checkouts)."""
    import hashlib
    import json

    from threadpoolctl import threadpool_limits

    from harness.doe.contributions import analyse_metric
    from harness.doe.gp_fit import shared_fits

    factors, unit, cols, prefixes = _study_columns(folder)
    names = [f[0] for f in factors]

    def analysed(m, **kw):
        try:
            return analyse_metric(unit, cols[m], names, **kw)
        except ValueError as exc:  # no variance, as the job records it
            return str(exc)

    with threadpool_limits(limits=1, user_api="blas"):
        analysed(next(iter(cols)))  # imports, first-call costs
        t0, fits = time.process_time(), {}
        for m in (m for m in cols if m.startswith(prefixes[0])):
            with shared_fits() as made:
                analysed(m, indices=False)
            fits.update(made)
        t1 = time.process_time()
        with shared_fits(fits):
            res = {m: analysed(m) for m in cols}
        t2 = time.process_time()
    digest = hashlib.sha256(json.dumps(res, sort_keys=True, default=float).encode()).hexdigest()
    print(f"{len(unit)} runs, {len(cols)} metrics, one process: batch check {t1 - t0:.1f} CPU-s, analysis "
          f"reusing its {len(fits)} GP fits {t2 - t1:.1f} CPU-s, together {t2 - t0:.1f} CPU-s; results sha256 "
          f"{digest[:16]}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", default=str(ROOT / "models" / "ev_reducer.toml"))
    p.add_argument("--samples", type=int, default=64)
    p.add_argument("--rpm", type=float, default=4400.0)
    p.add_argument("--before", type=int, default=8, help="runs of the per-run comparison (default 8)")
    p.add_argument("--analysis-only", metavar="DIR", help="time the analysis of the study in DIR only (step 3)")
    p.add_argument("--no-analysis", action="store_true", help="skip step 3 (the analysis timing)")
    p.add_argument("--job-path", metavar="DIR", help="time the last-batch analysis of the study in DIR as the job "
                   "does it (check, then analysis reusing its fits) and print the results' digest")
    args = p.parse_args(argv)
    if args.job_path:
        return job_path(Path(args.job_path))
    if args.analysis_only:
        return analysis_only(Path(args.analysis_only))

    from harness.doe import backends as backends
    from harness.doe import records as records
    from harness.doe.study import prepare_study
    from harness.doe.worker import simulate_run
    from reducer_fmu.fmu.build import build_fmu

    load = [os.getloadavg()[0]]
    ceiling = [parallel_ceiling()]
    with tempfile.TemporaryDirectory(prefix="bench_doe_") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        fmu = build_fmu(args.model, tmp / "fmu")
        t_build = time.perf_counter() - t0
        study = prepare_study(fmu_path=fmu, rpm=args.rpm, samples=args.samples, max_samples=args.samples, seed=0)
        plan, specs = study.plan, study.specs[:args.samples]
        settled = _before(specs[0], study)
        print(f"FMU build {t_build:.1f} s; study: {len(specs)} runs at {args.rpm:g} rpm, mesh {study.info['mesh']}, "
              f"start {study.info['start']}: {plan.n_window} window steps of {plan.step_s * 1e6:.2f} us "
              f"({plan.window_s * 1e3:.1f} ms simulated per run; settled before: + {settled.n_settle} steps of "
              f"{plan.settle_step_s * 1e3:.3f} ms = {settled.n_settle * plan.settle_step_s:.3f} s), "
              f"{len(study.metric_names)} metrics")

        # 1. per-run cost before / after, on one worker process
        n_b = max(2, args.before)
        sets = {"before": [_before(s, study) for s in specs[:n_b]], "after": specs[:n_b]}
        per_run, values = {}, {}
        for name, batch in sets.items():
            be = backends.ProcessBackend()
            try:
                res = [r for _, r in be.results(simulate_run, study.fmu, batch)]
            finally:
                be.close()
            bad = [r for r in res if not isinstance(r, dict) or r["status"] != "ok"]
            assert not bad, bad
            per_run[name] = {k: float(np.mean([r[k] for r in res[1:]])) for k in ("wall_time_s", "fmu_init_s",
                                                                                   "fmu_steps_s")}
            values[name] = np.array([r["metrics"] for r in res])
        k = 2 + len(study.orders)
        rel = np.abs(values["before"] - values["after"]).reshape(n_b, -1, k) / values["after"].reshape(n_b, -1, k)[:, :, 1:2]
        print(f"per run on a worker (mean of {n_b - 1}, first run left out):")
        for name, t in per_run.items():
            print(f"  {name:6s} {t['wall_time_s']:.3f} s  (initialisation {t['fmu_init_s']:.3f} s, "
                  f"steps {t['fmu_steps_s']:.3f} s)")
        print(f"  before (settled) / after (periodic): "
              f"{per_run['before']['wall_time_s'] / per_run['after']['wall_time_s']:.2f}x; "
              f"metrics agree to {np.max(rel):.1e} of the channel RMS (limit 1e-3)")

        # 2. serial against 2 dask workers, starts included
        results = {}
        for name, workers, make in (("serial", 1, backends.ProcessBackend),
                                    ("dask 2 workers", 2, lambda: backends.DaskBackend(workers=2))):
            out = tmp / name.replace(" ", "_")
            out.mkdir()
            res = records.run_study(specs, study.fmu, out / "runs.csv", study.columns, study.metric_names, make)
            rows = sorted(records.read_runs(out / "runs.csv", study.columns).rows, key=lambda r: r["run_id"])
            assert res.ran == len(specs) and res.failed == 0, [r["error"] for r in rows if r["error"]]
            results[name] = (res, rows, workers)
        ceiling.append(parallel_ceiling())
        load.append(os.getloadavg()[0])

    a = np.array([[r[c] for c in study.metric_names] for r in results["serial"][1]])
    b = np.array([[r[c] for c in study.metric_names] for r in results["dask 2 workers"][1]])
    same = np.allclose(a, b, rtol=1e-9, atol=0)
    print(f"values serial vs dask: {'equal' if same else 'DIFFERENT'} (max rel diff "
          f"{np.max(np.abs(b - a) / np.abs(a)):.1e})")
    print(f"{'':16s} {'wall (s)':>9s} {'start (s)':>9s} {'per run on worker (s)':>22s}")
    for name, (res, rows, workers) in results.items():
        print(f"{name:16s} {res.elapsed_s:9.2f} {res.backend_start_s:9.2f} "
              f"{np.mean([r['wall_time_s'] for r in rows]):22.3f}")
    rs, rd = results["serial"][0], results["dask 2 workers"][0]
    print(f"speed-up serial / dask 2 workers: {rs.elapsed_s / rd.elapsed_s:.2f} with both starts "
          f"(without them {(rs.elapsed_s - rs.backend_start_s) / (rd.elapsed_s - rd.backend_start_s):.2f}); "
          f"target >= 1.7")
    print("parallel ceiling of this machine, 2 x (alone) / (two in 2 processes), pure-Python loop, before and "
          "after: " + ", ".join(f"{c:.2f}" for c in ceiling)
          + "; load average (1 min) before and after: " + ", ".join(f"{v:.1f}" for v in load))
    if args.no_analysis:
        return 0 if same else 1

    # 3. analysis before / after, on the serial study's runs
    from harness.doe.study import analysed_metrics, headline_metrics

    index = {sp.run_id: i for i, sp in enumerate(study.specs)}
    rows = results["serial"][1]
    unit = study.unit_samples[[index[r["run_id"]] for r in rows]]
    cols = {m: np.array([r[m] for r in rows]) for m in analysed_metrics(study)}
    same_analysis = print_analysis(unit, cols, [f.name for f in study.factors], headline_metrics(study))
    return 0 if same and same_analysis else 1


if __name__ == "__main__":
    sys.exit(main())
