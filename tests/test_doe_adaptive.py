"""DOE study runner: the analysis wiring (each run's design point in the contributions; variance
shares of a known linear response) and the adaptive batches (target met, budget ended).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from harness.doe import backends as backends
from harness.doe import metrics as metrics
from harness.doe import records as records
from harness.doe import worker as worker
from harness.doe.design import resolve_factors
from harness.doe.adaptive import adaptive_study
from harness.doe.study import FACTOR_PARAMETERS, HEADLINE_SEAT, assemble_study
from harness.doe.report import write_outputs
from harness.runup.settings import DEFAULT_SAMPLE_RATE
from reducer_fmu.model.units import RPM

from doe_helpers import FMU_PARAMS, MESH_ANGLE


# ------------------------------------------------------------------ analysis wiring
def _synthetic_study(n=14, seed=3, max_samples=None, orders=()):
    factors = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    plan = metrics.sampling_plan(4400 * RPM, MESH_ANGLE, 2 * math.pi, 0.05, 46, DEFAULT_SAMPLE_RATE)
    channels = (f"housing.{HEADLINE_SEAT}.ax", "dte", "housing.input_left.ax")
    units = {channels[0]: "m/s2", "dte": "m", channels[2]: "m/s2"}
    info = {"fmu_file": "none.fmu", "model_name": "synthetic",
            "settling": {"time_s": 0.05, "from_model_s": 0.05, "n_time_constants": 5.0, "given": False,
                         "cutoff_hz": 2e4, "step_s": plan.settle_step_s,
                         "slowest_mode": {"frequency_hz": 713.0, "zeta": 0.02}}}
    return assemble_study(worker.FmuSource("none.fmu", "0" * 64), {"model_hash": "m", "package_digest": "p"},
                          4400.0, 50.0, factors, n, seed, plan, channels, units, info, max_samples=max_samples,
                          orders=orders)


def test_contributions_use_the_design_point_of_each_run(tmp_path):
    """y = 3 x_ra + x_pp on coded inputs: shares 90 / 10 / 0 % exactly (V_i = b_i^2 / 3)."""
    study = _synthetic_study(32)
    coded = 2.0 * study.unit_samples - 1.0
    rows = []
    for spec, x in zip(study.specs, coded):
        y = 5.0 + 3.0 * x[0] + 1.0 * x[1]
        row = {"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": ""}
        row.update(dict(zip(study.metric_names, [y, 0.5 * y, 2 * y, y * y, y, y])))
        rows.append(row)
    rows[4] = {**rows[4], "status": "failed", "error": "x", **{m: math.nan for m in study.metric_names}}
    rows = rows[::-1]  # completion order is not design order
    files = write_outputs(tmp_path, study, rows)
    res = json.loads((tmp_path / "contributions.json").read_text())
    head = res["metrics"][f"housing.{HEADLINE_SEAT}.ax.p2p_m_s2"]
    assert head["definition"] == res["definition"] and "Sobol" in head["definition"]
    assert head["n_runs"] == 31 and head["n_excluded"] == 1 and head["validated"]
    for shares in (head["contributions_pct"], head["quadratic_anova"]["contributions_pct"]):
        assert shares["ra_um"] == pytest.approx(90.0, abs=1e-6)
        assert shares["waviness_pp_um"] == pytest.approx(10.0, abs=1e-6)
        assert shares["waviness_angle_deg"] == pytest.approx(0.0, abs=1e-6)
    # analysed: the headline seat and the dynamic TE, not the other seats
    assert set(res["metrics"]) == {m for m in study.metric_names if not m.startswith("housing.input_left")}
    pngs = sorted(p.name for p in files if p.suffix == ".png")
    assert pngs == sorted(["contribution_map.png", "contributions_peak_to_peak_housing_acceleration_output_right_x_m_s2.png",
                           "contributions_rms_housing_acceleration_output_right_x_m_s2.png"])  # headline + map
    html = (tmp_path / "doe_report.html").read_text()
    assert all(s.run_id in html for s in study.specs) and "first-order Sobol index" in html


def test_contributions_do_not_depend_on_the_order_the_runs_finished():
    """runs.csv holds the runs in the order they came back (dask's order): the analysis reads
    them in design order, so the jackknife's groups, and the intervals, are the same."""
    from harness.doe.report import analyse

    study = _synthetic_study(32)
    coded = 2.0 * study.unit_samples - 1.0
    rows = []
    for spec, x in zip(study.specs, coded):
        y = 5.0 + np.sin(2.5 * x[0]) + x[1] ** 2 + 0.3 * x[0] * x[2]
        row = {"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": ""}
        row.update(dict(zip(study.metric_names, [y, 0.5 * y, 2 * y, y * y, y, y])))
        rows.append(row)
    m = f"housing.{HEADLINE_SEAT}.ax.p2p_m_s2"
    a = analyse(study, rows)["metrics"][m]["indices"]
    b = analyse(study, rows[::-1])["metrics"][m]["indices"]
    assert a["contributions_pct_interval"] == b["contributions_pct_interval"]
    assert a["ST_interval"] == b["ST_interval"]


def _synthetic_runs(response):
    """A run_fn for the synthetic study: every metric = response(coded factors) (+ its channel's scale)."""
    study = None

    def run_fn(fmu, spec):
        rec = dict(spec.record)
        x = np.array([2 * (rec[f.name] - f.low) / (f.high - f.low) - 1 for f in study.factors])
        y = float(response(x))
        n = len(study.metric_names)
        return {"run_id": spec.run_id, "status": "ok", "error": "", "metrics": [y * (1 + 0.1 * i) for i in range(n)],
                "wall_time_s": 0.0, "fmu_init_s": 0.0, "fmu_steps_s": 0.0, "worker": "w"}

    def bind(s):
        nonlocal study
        study = s
        return run_fn
    return bind


def test_adaptive_study_stops_when_the_target_is_met(tmp_path):
    """A smooth response: the quadratic is exact, but 16 runs are too few to validate 3
    factors (10 per factor); the batch of 32 is enough and the study stops there."""
    study = _synthetic_study(16, max_samples=128)
    fn = _synthetic_runs(lambda x: 2.0 + x[0] + 0.5 * x[1] ** 2 - 0.3 * x[1] * x[2])(study)
    adaptive, last = adaptive_study(study, tmp_path, backends.InlineBackend(), run_fn=fn)
    assert adaptive["stopped"] == "target" and adaptive["n_runs"] == 32 and last.ran == 16
    assert [b["n"] for b in adaptive["batches"]] == [16, 32]
    assert adaptive["batches"][0]["best"][f"housing.{HEADLINE_SEAT}.ax.rms_m_s2"]["Q2"] > 0.99  # fit, not runs
    assert len(records.read_runs(tmp_path / "runs.csv", study.columns).rows) == 32


@pytest.mark.slow
def test_adaptive_study_extends_and_stops_at_the_budget_with_the_warning(tmp_path):
    """A response the runs cannot resolve (fine ripple): batches 16 -> 32 -> 48, each keeping
    the earlier runs, then the budget ends and every output says so in words."""
    study = _synthetic_study(16, max_samples=48)
    fn = _synthetic_runs(lambda x: 1.0 + 0.1 * np.sin(40 * x[0]) * np.cos(37 * x[2]) + 0.01 * x[1])(study)
    adaptive, last = adaptive_study(study, tmp_path, backends.InlineBackend(), run_fn=fn)
    assert adaptive["stopped"] == "budget" and [b["n"] for b in adaptive["batches"]] == [16, 32, 48]
    assert last.skipped == 32 and last.ran == 16  # extended, nothing re-run
    assert adaptive["message"].startswith("RUN BUDGET ENDED FIRST") and "NOT validated" in adaptive["message"]
    rows = records.read_runs(tmp_path / "runs.csv", study.columns).rows
    assert sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in study.specs[:48])
    files = write_outputs(tmp_path, study, rows, 48, adaptive)
    res = json.loads((tmp_path / "contributions.json").read_text())
    assert res["adaptive"]["message"] == adaptive["message"]
    head = res["metrics"][f"housing.{HEADLINE_SEAT}.ax.p2p_m_s2"]
    assert not head["validated"] and head["contributions_pct"] is None and "indices" in head
    assert "RUN BUDGET ENDED FIRST" in (tmp_path / "doe_report.html").read_text()
    assert any(p.suffix == ".png" for p in files)
    # resuming with a larger budget continues the same design
    study2 = _synthetic_study(16, max_samples=64)
    adaptive2, last2 = adaptive_study(study2, tmp_path, backends.InlineBackend(), run_fn=_synthetic_runs(
        lambda x: 1.0 + 0.1 * np.sin(40 * x[0]) * np.cos(37 * x[2]) + 0.01 * x[1])(study2))
    assert last2.skipped == 48 and last2.ran == 16 and adaptive2["n_runs"] == 64


def test_negligible_orders_are_the_small_ones_and_a_bad_fit_of_a_real_order_holds_the_study():
    """Order 23 at 1e-4 of its channel's RMS is negligible; order 46 at 0.3 is not. With the
    other metrics fitted exactly, order 46 (pure scatter, no surrogate fits it) keeps the
    study from being called validated."""
    from harness.doe.adaptive import batch_check, negligible_metrics
    from harness.orders.model_orders import TrackedOrder

    study = _synthetic_study(32, orders=(TrackedOrder(23.0, "mesh 1x", "mesh"), TrackedOrder(46.0, "mesh 2x", "mesh")))
    head = f"housing.{HEADLINE_SEAT}.ax"
    o23, o46 = (next(m for m in study.metric_names if m.startswith(f"{head}.o{n}_")) for n in (23, 46))
    rng = np.random.default_rng(0)
    rows = []
    for spec, x in zip(study.specs, 2.0 * study.unit_samples - 1.0):
        y = 2.0 + x[0] + 0.5 * x[1] ** 2
        row = {"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": ""}
        row.update({m: y for m in study.metric_names})
        row[o23] = 1e-4 * y
        row[o46] = 0.3 * 2.0 * (1.0 + 0.2 * rng.standard_normal())
        rows.append(row)
    neg = negligible_metrics(study, rows)
    assert set(n for n in neg if n.startswith(head)) == {o23} and neg[o23] == pytest.approx(1e-4)
    check = batch_check(study, rows, 32)
    assert check["best"][o23][0] == "negligible"
    assert check["best"][o46][1] < 0.9 and not check["validated"]
    # without the scattered order the same runs validate: order 46 alone held the study back
    for r in rows:
        r[o46] = 0.3 * r[f"{head}.rms_m_s2"]
    assert batch_check(study, rows, 32)["validated"]


@pytest.mark.slow  # quick tier: charts of a whole analysis (2.6 CPU-s); the file's contribution tests stay quick
def test_an_unvalidated_surrogate_gets_no_interval_and_the_map_fits_its_title(tmp_path, monkeypatch):
    """11 runs of 3 factors (fewer than 10 per factor: nothing can be validated): the report's table,
    the Pareto/Sobol charts and the contribution map show the shares without any 95 % interval, the
    charts say why, and the map's title and red lines lie inside the figure."""
    import re

    import harness.doe.plots as doe_plots
    from matplotlib.container import ErrorbarContainer

    figs = {}
    real = doe_plots._save

    def spy(fig, path, *a, **kw):
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        texts = [t for t in fig.texts + [fig._suptitle] if t is not None and t.get_text()]
        figs[path.name] = {"inside": all(fig.bbox.contains(b.x0, b.y0) and fig.bbox.contains(b.x1, b.y1)
                                         for b in (t.get_window_extent(r) for t in texts)),
                           "errorbars": sum(isinstance(c, ErrorbarContainer) for ax in fig.axes for c in ax.containers),
                           "why": [t.get_text() for ax in fig.axes for t in ax.texts if t.get_gid() == "no-interval"],
                           "cells": [t.get_text() for ax in fig.axes for t in ax.texts]}
        return real(fig, path, *a, **kw)

    monkeypatch.setattr(doe_plots, "_save", spy)
    study = _synthetic_study(11)
    coded = 2.0 * study.unit_samples - 1.0
    rows = []
    for spec, x in zip(study.specs, coded):
        y = 100.0 + 3.0 * x[0] + 0.01 * np.sin(9 * x[1])
        rows.append({"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": "",
                     **{m: y for m in study.metric_names}})
    write_outputs(tmp_path, study, rows)
    res = json.loads((tmp_path / "contributions.json").read_text())
    assert not any(r.get("validated") for r in res["metrics"].values())
    charts = [n for n in figs if n.startswith("contributions_")]
    assert charts
    for n in charts:
        assert figs[n]["errorbars"] == 0 and len(figs[n]["why"]) == 2, n  # Pareto and Sobol panels say why
        assert "not validated" in figs[n]["why"][0]
    cmap = figs["contribution_map.png"]
    assert cmap["inside"] and not any("[" in c for c in cmap["cells"] if re.match(r"^\d", c))
    html = (tmp_path / "doe_report.html").read_text()
    table = html[html.index("NOT VALIDATED"):] if "NOT VALIDATED" in html else html
    assert not re.search(r"<td class='text'>\d+\.\d \[", html), "an interval printed for an unvalidated surrogate"
    assert "no interval" in table
