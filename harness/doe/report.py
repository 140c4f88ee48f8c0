"""Outputs of a DOE study: contributions.json, the Pareto/Sobol charts and doe_report.html.

:func:`analyse` runs :func:`harness.doe.contributions.analyse_metric` on every analysed
metric (:func:`harness.doe.study.analysed_metrics`) over the finished runs of the first
``n`` design points; :func:`write_outputs` writes the files. Every chart and table says
which surrogate the numbers come from, its cross-validated Q2, whether it is validated
(Q2 >= 0.9), and the adaptive study's stop reason when the run budget ended first.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .analysis_pool import AnalysisPool
from .contributions import CONTRIBUTION_DEFINITION, QUADRATIC_ANOVA_DEFINITION, analyse_metric
from .records import write_json
from .worker import STATUS_OK


def metric_label(column: str, study) -> str:
    """Chart label of a metric column, e.g. "RMS housing acceleration output_right X (m/s2), 4400 rpm, 50 N.m"."""
    channel, stat = column.rsplit(".", 1)
    unit = study.units.get(channel, "")
    if stat.startswith("p2p"):
        stat_text = "peak-to-peak"
    elif stat.startswith("rms"):
        stat_text = "RMS"
    else:
        order = float(stat.split("_")[0][1:].replace("p", "."))
        label = next((o.label for o in study.orders if abs(o.order - order) < 1e-9), "")
        stat_text = f"order {order:g} RMS amplitude ({label})" if label else f"order {order:g} RMS amplitude"
    if channel.startswith("housing."):
        _, seat, axis = channel.split(".")
        what = f"housing acceleration {seat} {axis[-1].upper()}"
    elif channel == "dte":
        what = "dynamic transmission error"
    else:
        what = channel.replace("_", " ")
    return f"{stat_text}, {what} ({unit}), {study.rpm:g} rpm, {study.torque_nm:g} N.m"


def _one(args):
    """One metric's analysis (``{"error": ...}`` if undefined) and, for a ``chart`` ``(folder,
    label, note)``, its PNG drawn right there (:func:`harness.doe.plots.plot_pareto_charts`):
    ``(result, [png paths])``. ``fits``: GP fits already made on these runs
    (:func:`harness.doe.gp_fit.shared_fits`)."""
    from .gp_fit import shared_fits

    unit, y, names, seed, chart, fits = args
    try:
        with shared_fits(fits):
            res = analyse_metric(unit, y, names, seed=seed)
    except ValueError as exc:
        return {"names": names, "error": str(exc), "n_runs": int(np.isfinite(y).sum()),
                "definition": CONTRIBUTION_DEFINITION}, []
    if chart is None or "indices" not in res:
        return res, []
    from .plots import plot_pareto_charts

    folder, label, note = chart
    return res, plot_pareto_charts(folder, {label: res}, note=note)


def key_chart_metrics(study) -> list[str]:
    """The headline metrics ``--charts key`` draws: per direction the peak-to-peak, the RMS and the
    mesh order's amplitude (the lowest tracked order of kind "mesh")."""
    from .metrics import order_slug
    from .study import headline_metrics

    mesh = min((o.order for o in study.orders if o.kind == "mesh"), default=None)
    stats = ("p2p", "rms") + (() if mesh is None else (order_slug(mesh) + "_",))
    return [m for m in headline_metrics(study) if m.rsplit(".", 1)[1].startswith(stats)]


CHART_CHOICES = ("key", "all")


def analyse(study, rows: list[dict], n: int | None = None, adaptive: dict | None = None,
            processes: int = 1, pool=None, charts: dict | None = None, fits: dict | None = None) -> dict:
    """contributions.json content over the finished runs of the first ``n`` design points
    (default all): per analysed metric, :func:`harness.doe.contributions.analyse_metric` (or
    ``{"error": ...}`` if undefined), with its label; ``processes`` > 1 analyses the
    metrics in that many spawned processes, ``pool`` (an
    :class:`harness.doe.analysis_pool.AnalysisPool`) in its processes. ``charts``: metric ->
    ``(folder, label, note)`` of the Pareto/Sobol PNGs to draw where the metric is analysed
    (their paths in ``out["_charts"]``, metric -> list); ``fits``: GP fits made on the same
    runs before (:func:`harness.doe.adaptive.batch_check`)."""
    from .adaptive import negligible_metrics
    from .study import HEADLINE_SEAT, NEGLIGIBLE_ORDER_RATIO, analysed_metrics, headline_metrics

    n = study.design_size if n is None else n
    index = {s.run_id: i for i, s in enumerate(study.specs[:n])}
    # in design order, not the order the runs finished in: the jackknife's groups are by position
    finished = sorted((r for r in rows if r["run_id"] in index), key=lambda r: index[r["run_id"]])
    names = [f.name for f in study.factors]
    unit = (study.unit_samples[[index[r["run_id"]] for r in finished]] if finished
            else np.zeros((0, len(names))))
    n_ok = sum(r["status"] == STATUS_OK for r in finished)
    metrics = analysed_metrics(study)
    jobs = [(unit, np.array([r.get(m, math.nan) for r in finished], dtype=float), names, study.seed,
             (charts or {}).get(m), fits) for m in metrics]
    if pool is not None:
        results = pool.map(_one, jobs)
    else:
        with AnalysisPool(processes) as own:
            results = own.map(_one, jobs)
    drawn = {m: paths for m, (_, paths) in zip(metrics, results)}
    results = [res for res, _ in results]
    out = {"definition": CONTRIBUTION_DEFINITION, "quadratic_anova_definition": QUADRATIC_ANOVA_DEFINITION,
           "inputs": {f.name: {"low": f.low, "high": f.high, "fmu_parameter": f.parameter, "si_per_unit": f.scale}
                      for f in study.factors},
           "rpm": study.rpm, "torque_nm": study.torque_nm, "headline_channel": f"housing.{HEADLINE_SEAT}",
           "headline_metrics": headline_metrics(study), "n_runs_design": n, "n_runs_finished": len(finished),
           "n_runs_ok": n_ok, "units": study.units,
           "tracked_orders": [{"order": o.order, "label": o.label, "kind": o.kind} for o in study.orders],
           "adaptive": adaptive or {}, "metrics": {}}
    negligible = negligible_metrics(study, finished)
    for m, res in zip(metrics, results):
        res["label"] = metric_label(m, study)
        if m in negligible:
            res["negligible"] = {"median_ratio_to_channel_rms": negligible[m], "threshold": NEGLIGIBLE_ORDER_RATIO}
            res.setdefault("warnings", []).append(
                f"negligible order: median amplitude {negligible[m]:.1e} of the channel's RMS (< "
                f"{NEGLIGIBLE_ORDER_RATIO:g}), at the simulation's periodicity floor; not part of the adaptive target")
        out["metrics"][m] = res
    if charts:
        out["_charts"] = drawn
    return out


def write_outputs(out: Path, study, rows: list[dict], n: int | None = None, adaptive: dict | None = None,
                  charts="all", processes: int = 1, pool=None, fits: dict | None = None,
                  phases=None) -> list[Path]:
    """contributions.json, the charts and doe_report.html from the rows of runs.csv.

    ``charts``: "all" (or True) one Pareto/Sobol PNG per headline metric that is not a negligible
    order, "key" those of :func:`key_chart_metrics`, None (or False) none; the contribution map
    (every headline metric) with any. The PNGs are drawn in the processes that analyse their
    metrics. ``fits``: as :func:`analyse`; ``phases``: a :class:`harness.doe.phases.Phases` that
    gets "analysis" (charts included) and "map + report"."""
    from contextlib import nullcontext

    from .adaptive import negligible_metrics
    from .study import headline_metrics
    from .plots import plot_contribution_map

    mode = "all" if charts is True else (None if charts is False else charts)
    if mode not in (None, *CHART_CHOICES):
        raise ValueError(f"charts must be one of {CHART_CHOICES} or None, got {charts!r}")
    note = (adaptive or {}).get("message", "") if (adaptive or {}).get("stopped") == "budget" else ""
    # one chart per headline metric that is not a negligible order (those are in the map)
    index = {s.run_id for s in study.specs[:study.design_size if n is None else n]}
    negligible = negligible_metrics(study, [r for r in rows if r["run_id"] in index])
    wanted = [] if mode is None else key_chart_metrics(study) if mode == "key" else headline_metrics(study)
    chart_jobs = {m: (out, metric_label(m, study), note) for m in wanted if m not in negligible}
    with phases.phase("analysis") if phases else nullcontext():
        result = analyse(study, rows, n, adaptive, processes, pool, charts=chart_jobs, fits=fits)
    drawn = result.pop("_charts", {})
    with phases.phase("map + report") if phases else nullcontext():
        files = [write_json(out / "contributions.json", result)]
        pngs = [p for m in headline_metrics(study) for p in drawn.get(m, [])]
        if any("error" not in result["metrics"].get(m, {"error": ""}) for m in chart_jobs):
            pngs.append(plot_contribution_map(out / "contribution_map.png", result, headline_metrics(study),
                                              note=note, title=f"Which surface error acts on which order: "
                                                               f"{study.info['headline_channel']}, {study.rpm:g} rpm, "
                                                               f"{study.torque_nm:g} N.m"))
        files += pngs
        files.append(write_report(out, study, rows, result, pngs, adaptive or {}))
    return files


def _fmt(v, spec=".4g"):
    return format(v, spec) if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def _pm(point, interval, scale=1.0, validated: bool = True):
    """``point [low, high]``; the point alone for a surrogate that is not validated (no interval: its
    bootstrap spread is that of a model that does not predict its left-out runs)."""
    if point is None:
        return "-"
    if interval is None or not validated:
        return f"{point * scale:.1f}"
    return f"{point * scale:.1f} [{interval[0] * scale:.1f}, {interval[1] * scale:.1f}]"


def write_report(out: Path, study, rows: list[dict], result: dict, charts: list[Path], adaptive: dict) -> Path:
    """doe_report.html: settings, stop reason, contribution tables, charts and the runs table."""
    from .study import HEADLINE_SEAT, headline_metrics
    from harness.output.report import write_report as write_html

    names = [f.name for f in study.factors]
    inf = study.info
    settings = [
        ("operating point", f"{study.rpm:g} rpm, {study.torque_nm:g} N.m (constant)"),
        ("factors", "; ".join(f"{f.name} {f.low:g} - {f.high:g} (FMU {f.parameter} = value x {f.scale:.6g})"
                              for f in study.factors)),
        ("design", f"{inf['design']['kind']}, seed {study.seed}; batches {inf['design']['batches']}"),
        ("adaptive stop", adaptive.get("message", "-")),
        ("mesh", f"{inf.get('mesh', 'the FMU default')} (FMU parameter nonlinear_mesh)"),
        ("settling", "none: every run starts on the periodic steady state of its operating point (FMU parameter "
                     "periodic_start_step = the window's step)" if inf.get("start") == "periodic" else
                     f"{inf['settling']['time_s'] * 1e3:.2f} ms = {inf['settling']['n_time_constants']:g} x "
                     f"1/(zeta w) of the slowest mode ({inf['settling']['slowest_mode']['frequency_hz']:.1f} Hz, "
                     f"zeta {inf['settling']['slowest_mode']['zeta']:.4f}), steps of "
                     f"{inf['settling']['step_s'] * 1e3:.3f} ms"
                     + (" [given with --settling-time]" if inf["settling"]["given"] else "")),
        ("metric window", f"{inf['window']['n_periods']} excitation period(s) = {inf['window']['mesh_cycles']} mesh "
                          f"cycles = {inf['window']['duration_s'] * 1e3:.2f} ms at "
                          f"{inf['window']['sample_rate_hz']:.1f} Hz ({inf['window']['samples_per_mesh_cycle']} "
                          f"samples per mesh cycle)"),
        ("metrics", "p2p = max - min; RMS = sqrt(mean((y - mean y)^2)); order N = RMS amplitude of order N at the "
                    "exact DFT bin of the whole-revolution window"),
        ("tracked orders", "; ".join(f"{o.order:g} ({o.label})" for o in study.orders)),
        ("headline channel", f"housing at bearing seat {HEADLINE_SEAT} (the study's accelerometer near the "
                             f"output-side bearing seat); all channels in runs.csv"),
        ("FMU", f"{inf['fmu_file']} (model {study.identity['fmu']['model_hash']}, package "
                f"{study.identity['fmu']['package_digest']})"),
        ("runs", f"{result['n_runs_finished']} of {result['n_runs_design']} finished, {result['n_runs_ok']} ok"),
    ]
    set_rows = [{"k": k, "v": v} for k, v in settings]
    con_rows = []
    for m, r in result["metrics"].items():
        row = {"metric": m}
        if "error" in r:
            row["note"] = r["error"]
        else:
            ind = r.get("indices") or {}
            ok = bool(r["validated"])
            for n in names:
                row[n] = _pm(ind.get("contributions_pct", {}).get(n), ind.get("contributions_pct_interval", {}).get(n),
                             validated=ok)
            row["inter"] = _pm(ind.get("interactions_pct"), ind.get("interactions_pct_interval"), validated=ok)
            row["sur"] = r["surrogate"] or "-"
            row["Q2"] = r["Q2"]
            qa = r.get("quadratic_anova", {})
            row["qQ2"] = qa.get("Q2", math.nan)
            row["note"] = "validated" if r["validated"] else "NOT VALIDATED (Q2 < 0.9 or too few runs): no interval"
        con_rows.append(row)
    con_cols = ([("metric", "metric", "")] + [(n, f"{n} (%, 95 % interval)", "") for n in names]
                + [("inter", "interactions (%)", ""), ("sur", "surrogate", ""), ("Q2", "Q2 (LOO)", ".3f"),
                   ("qQ2", "quadratic Q2", ".3f"), ("note", "note", "")])
    q_rows = []
    for m, r in result["metrics"].items():
        qa = r.get("quadratic_anova") or {}
        if "contributions_pct" not in qa:
            continue
        q_rows.append({"metric": m, **{n: qa["contributions_pct"][n] for n in names},
                       "inter": sum(qa["interactions_pct"].values()), "R2": qa["R2"], "Q2": qa["Q2"]})
    q_cols = ([("metric", "metric", "")] + [(n, f"{n} (%)", ".1f") for n in names]
              + [("inter", "interactions (%)", ".1f"), ("R2", "R2", ".3f"), ("Q2", "Q2 (LOO)", ".3f")])
    head = headline_metrics(study)[:3]
    order = {s.run_id: i for i, s in enumerate(study.specs)}
    run_rows = sorted(rows, key=lambda r: order.get(r["run_id"], 1 << 30))
    run_cols = ([("run_id", "run id", "")] + [(n, n, ".4g") for n in names]
                + [(m, m, ".4g") for m in head] + [("status", "status", ""), ("error", "error", ""),
                                                   ("wall_time_s", "wall time (s)", ".2f")])
    run_rows = [{**r, **{m: r.get(m) if isinstance(r.get(m), float) and math.isfinite(r.get(m)) else "-"
                         for m in head}} for r in run_rows]
    sections = [
        {"heading": "Study", "table": (set_rows, [("k", "setting", ""), ("v", "value", "")])},
        {"heading": "Contributions from the chosen surrogate (analysed metrics)",
         "text": CONTRIBUTION_DEFINITION, "table": (con_rows, con_cols)},
        {"heading": "Which surface error acts on which order",
         "images": [(p, p.stem.replace("_", " ")) for p in charts if p.stem.startswith("contribution_map")]},
        {"heading": f"Pareto and Sobol charts (one surrogate each): headline channel housing.{HEADLINE_SEAT}",
         "text": CONTRIBUTION_DEFINITION,
         "images": [(p, p.stem.replace("_", " ")) for p in charts if p.stem.startswith("contributions_")]},
        {"heading": "The study's quadratic ANOVA (for comparison)", "text": QUADRATIC_ANOVA_DEFINITION,
         "table": (q_rows, q_cols)},
        {"heading": "Runs (all metrics in runs.csv)",
         "text": "units: " + ", ".join(f"{c}: {u}" for c, u in study.units.items()),
         "table": (run_rows, run_cols)},
    ]
    warn = list(study.warnings)
    if adaptive.get("stopped") == "budget":
        warn.insert(0, adaptive["message"])
    if warn:
        sections.insert(1, {"heading": "Warnings", "text": " | ".join(warn)})
    return write_html(out / "doe_report.html", f"reducer-fmu sensitivity study at {study.rpm:g} rpm, "
                                                f"{study.torque_nm:g} N.m", sections)
