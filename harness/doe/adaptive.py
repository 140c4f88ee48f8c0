"""Adaptive sampling of a DOE study: run a batch, check the headline metrics' surrogates, extend.

:func:`adaptive_study` runs the batches of the nested design
(:func:`harness.doe.design.batch_sizes`) into ``runs.csv`` until every headline metric
that is not a negligible order has a validated surrogate (:mod:`harness.doe.surrogates`:
Q2 >= 0.9 on >= 10 runs per factor) or ``--max-samples`` is spent; then it says which, in
words (:func:`budget_message`). Method: docs/doe.md section 2.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from . import records as records
from .study import NEGLIGIBLE_ORDER_RATIO, Study, headline_metrics
from .worker import STATUS_OK
from harness.output.progress import Progress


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


def _check_one(job):
    """(best surrogate, its Q2, whether the metric lets the study stop, the GP fits made) of one
    headline metric."""
    from .contributions import analyse_metric
    from .gp_fit import shared_fits

    unit, y, names, seed = job
    with shared_fits() as made:
        try:
            res = analyse_metric(unit, y, names, seed=seed, indices=False)
            return res["surrogate"], res["Q2"], bool(res["validated"]), made
        except ValueError as exc:  # no variance: nothing to explain, does not hold the study back
            return None, math.nan, "no variance" in str(exc), made


def batch_check(study: Study, rows: list[dict], n: int, pool=None, fits: dict | None = None) -> dict:
    """Q2 of the best surrogate of each headline metric over the finished runs of the first
    ``n`` design points: ``{"n": n, "n_ok": ..., "best": {metric: (name, Q2)},
    "validated": bool}`` (no Sobol indices: the adaptive loop needs only the fit); the
    metrics are fitted in ``pool``'s processes (:class:`harness.doe.analysis_pool.AnalysisPool`)
    if given. ``fits``: a dict that gets the GP fits made (:func:`harness.doe.gp_fit.shared_fits`),
    for the final analysis of the same runs."""
    ids = {s.run_id: i for i, s in enumerate(study.specs[:n])}
    ok = sorted((r for r in rows if r["run_id"] in ids and r["status"] == STATUS_OK), key=lambda r: ids[r["run_id"]])
    unit = study.unit_samples[[ids[r["run_id"]] for r in ok]] if ok else np.zeros((0, len(study.factors)))
    names = [f.name for f in study.factors]
    negligible = negligible_metrics(study, ok)
    fitted = [m for m in headline_metrics(study) if m not in negligible]
    jobs = [(unit, np.array([r[m] for r in ok], dtype=float), names, study.seed) for m in fitted]
    checks = dict(zip(fitted, pool.map(_check_one, jobs) if pool is not None else map(_check_one, jobs)))
    best, all_ok = {}, True
    for m in headline_metrics(study):
        if m in negligible:
            best[m] = ("negligible", math.nan)
            continue
        name, q2, good, made = checks[m]
        if fits is not None:
            fits.update(made)
        best[m] = (name, q2)
        all_ok &= good
    return {"n": n, "n_ok": len(ok), "best": best, "validated": bool(all_ok and ok)}


def budget_message(study: Study, last: dict) -> str:
    """The words every chart and file carries when the budget ended before the target."""
    bad = [f"{m.split('.', 2)[-1]} (best Q2 {q:.2f})" for m, (s, q) in last["best"].items()
           if s != "negligible" and not (np.isfinite(q) and q >= 0.9)]
    return (f"RUN BUDGET ENDED FIRST: after {last['n']} runs (--max-samples {study.max_samples}) no surrogate "
            f"reaches Q2 >= 0.9 for {len(bad)} headline metric(s): {', '.join(bad[:6])}"
            f"{' ...' if len(bad) > 6 else ''}. Their contributions are NOT validated.")


def adaptive_study(study: Study, out: Path, backend, *, run_fn=None, retry_failed: bool = False,
                   max_runs: int | None = None, quiet: bool = True, analysis: bool = True,
                   pool=None, fits: dict | None = None, phases=None) -> tuple[dict, object]:
    """Run the study's batches (module docstring) into ``out/runs.csv`` until every headline
    metric has a validated surrogate or the budget is spent.

    Returns ``(adaptive, last_call)``: ``adaptive`` = target_q2, stopped ("target",
    "budget" or "max_runs"), n_runs (design points of the last batch), max_samples,
    batches (per batch: n, n_ok, validated, best surrogate and Q2 per headline metric) and
    message (in words; for "budget" the text every chart carries); ``last_call`` the
    :class:`harness.doe.records.StudyRun` of the last batch. ``analysis=False`` runs the
    first batch only (stopped = "no_analysis"). ``pool``: the processes of the batch checks
    (:class:`harness.doe.analysis_pool.AnalysisPool`; default this process); ``fits``: a dict
    that gets the last batch check's GP fits (:func:`batch_check`); ``phases``: a :class:`harness.doe.phases.Phases`
    that gets the phases "runs" and "batch checks".
    """
    from contextlib import nullcontext
    from .worker import simulate_run

    sizes = study.info["design"]["batches"]
    all_ids = [s.run_id for s in study.specs]
    history, stop, res, left = [], "budget", None, max_runs
    for n in sizes:
        bar = Progress(f"doe {study.rpm:g} rpm, batch of {n}", "runs", enabled=not quiet)
        with phases.phase("runs") if phases else nullcontext():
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
        if n == sizes[-1] and hasattr(backend, "close_soon"):
            backend.close_soon()  # no run follows the last batch: the workers leave during its check
        if fits is not None:
            fits.clear()  # the final analysis is of the last batch's runs: only its fits can serve
        with phases.phase("batch checks") if phases else nullcontext():
            check = batch_check(study, records.read_runs(out / "runs.csv", study.columns).rows, n, pool, fits)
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


