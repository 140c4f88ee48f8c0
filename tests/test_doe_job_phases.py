"""The `reducer doe` job's cost levers keep its results: the batch checks' GP fits reused by the final
analysis, `--charts key`, the modal table kept beside a cached FMU, the printed phase split."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from harness.doe import gp_fit
from harness.doe import metrics as metrics
from harness.doe import study as doe_study
from harness.doe import worker as worker
from harness.doe.adaptive import batch_check
from harness.doe.contributions import analyse_metric
from harness.doe.design import resolve_factors
from harness.doe.phases import Phases
from harness.doe.report import key_chart_metrics, write_outputs
from harness.doe.study import FACTOR_PARAMETERS, HEADLINE_SEAT, assemble_study
from harness.orders.model_orders import TrackedOrder
from harness.runup.settings import DEFAULT_SAMPLE_RATE
from reducer_fmu.model.units import RPM

from doe_helpers import FMU_PARAMS, MESH_ANGLE

ORDERS = (TrackedOrder(1.0, "pinion 1x", "shaft"), TrackedOrder(23.0, "mesh 1x", "mesh"),
          TrackedOrder(46.0, "mesh 2x", "mesh"))


def _study(n=32, directions="xyz", orders=ORDERS):
    factors = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    plan = metrics.sampling_plan(4400 * RPM, MESH_ANGLE, 2 * math.pi, 0.05, 46, DEFAULT_SAMPLE_RATE)
    channels = tuple(f"housing.{HEADLINE_SEAT}.a{d}" for d in directions) + ("dte",)
    units = {**{c: "m/s2" for c in channels[:-1]}, "dte": "m"}
    info = {"fmu_file": "none.fmu", "model_name": "synthetic",
            "settling": {"time_s": 0.05, "from_model_s": 0.05, "n_time_constants": 5.0, "given": False,
                         "cutoff_hz": 2e4, "step_s": plan.settle_step_s,
                         "slowest_mode": {"frequency_hz": 713.0, "zeta": 0.02}}}
    return assemble_study(worker.FmuSource("none.fmu", "0" * 64), {"model_hash": "m", "package_digest": "p"},
                          4400.0, 50.0, factors, n, 3, plan, channels, units, info, orders=orders)


def _rows(study):
    """A smooth nonlinear response per metric (the GP candidates are fitted), all runs ok."""
    rows = []
    for spec, x in zip(study.specs, 2.0 * study.unit_samples - 1.0):
        y = 2.0 + np.sin(2.0 * x[0]) + 0.5 * x[1] ** 2 + 0.3 * x[0] * x[2]
        vals = [(1.0 + 0.1 * j) * y + 0.05 * j * x[j % 3] ** 3 for j in range(len(study.metric_names))]
        rows.append({"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": "",
                     **dict(zip(study.metric_names, vals))})
    return rows


# ------------------------------------------------------------------ shared GP fits
def _minimize_calls(monkeypatch):
    import scipy.optimize

    calls = []
    real = scipy.optimize.minimize

    def counted(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(scipy.optimize, "minimize", counted)
    return calls


def test_the_final_analysis_reuses_the_batch_checks_gp_fits_and_gives_the_same_result(monkeypatch):
    """A metric analysed with the fits its batch check made equals the one fitted afresh, every number,
    and runs no likelihood optimisation for the GPs the check fitted."""
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (40, 3))
    y = 2.0 + np.sin(6 * x[:, 0]) + x[:, 1] ** 2 + 0.02 * rng.standard_normal(40)
    calls = _minimize_calls(monkeypatch)
    fresh = analyse_metric(x, y, list("abc"), seed=0)
    n_fresh = len(calls)
    with gp_fit.shared_fits() as made:
        analyse_metric(x, y, list("abc"), seed=0, indices=False)  # the check: stops at the first validated
    assert made, "the check fitted no GP: the test does not test the reuse"
    calls.clear()
    with gp_fit.shared_fits(made):
        reused = analyse_metric(x, y, list("abc"), seed=0)
    assert json.dumps(reused, sort_keys=True) == json.dumps(fresh, sort_keys=True)
    assert len(calls) == n_fresh - 3 * len(made)  # 1 + 2 restarts per GP fit, none for those reused


def test_a_fit_is_reused_only_for_the_same_runs_and_targets():
    x = np.linspace(0, 1, 24)[:, None] * np.ones((1, 2))
    x[:, 1] = np.cos(7 * x[:, 0])
    y = np.sin(4 * x[:, 0])
    args = (np.zeros(4), np.array([[-2, 2], [-3, 3], [-3, 3], [-20, -1.0]]), 1, 0)
    with gp_fit.shared_fits() as made:
        theta, _ = gp_fit.fit(x, y, *args)
    other_y, other_x = y + 0.3 * x[:, 1], x.copy()
    other_x[3, 1] += 0.1
    for xs, ys in ((x, other_y), (other_x, y)):
        with gp_fit.shared_fits(made) as new:
            gp_fit.fit(xs, ys, *args)
        assert new, "a fit of other data was served from the cache"
    with gp_fit.shared_fits(made) as new:
        again, _ = gp_fit.fit(x, y, *args)
    assert not new and np.array_equal(again, theta)
    assert not gp_fit._SHARED  # outside the contexts nothing is cached


def test_batch_check_fits_reach_the_final_analysis_unchanged(tmp_path, monkeypatch):
    """Through the job's own path: batch_check fills ``fits``, write_outputs uses them; contributions.json
    is the same as without them, with 3 optimisations (1 + 2 restarts) fewer per GP fit reused."""
    study = _study(24, "x", ())  # too few runs to validate: the check fits every candidate
    rows = _rows(study)
    calls = _minimize_calls(monkeypatch)
    files = {}
    for name in ("plain", "shared"):
        fits = {}
        if name == "shared":
            check = batch_check(study, rows, 24, fits=fits)
            assert len(fits) == 2 * len(check["best"]) == 4  # gp and gp_log of p2p and RMS
        calls.clear()
        (tmp_path / name).mkdir()
        write_outputs(tmp_path / name, study, rows, charts=None, fits=fits)
        files[name] = ((tmp_path / name / "contributions.json").read_text(), len(calls))
    assert files["shared"][0] == files["plain"][0]
    assert files["shared"][1] == files["plain"][1] - 3 * 4


# ------------------------------------------------------------------ --charts key
def test_key_charts_are_the_headline_p2p_rms_and_mesh_order_per_direction():
    study = _study(16)
    key = key_chart_metrics(study)
    assert key == [f"housing.{HEADLINE_SEAT}.a{d}.{s}_m_s2" for d in "xyz" for s in ("p2p", "rms", "o23_rms")]


@pytest.mark.slow  # quick tier: a whole 16-run analysis with its PNGs (3.1 CPU-s); the key-chart list test of this file stays quick
def test_charts_key_draws_the_key_pngs_and_writes_every_metric(tmp_path):
    study = _study(24, "x", ORDERS[:2])
    files = write_outputs(tmp_path, study, _rows(study), charts="key")
    pngs = sorted(p.name for p in files if p.suffix == ".png")
    assert pngs == sorted(["contribution_map.png"] + [f"contributions_{s}_housing_acceleration_output_right_x_m_s2.png"
                                                      for s in ("peak_to_peak", "rms", "order_23_rms_amplitude_mesh_1x")])
    res = json.loads((tmp_path / "contributions.json").read_text())
    assert set(res["metrics"]) == set(study.metric_names)  # the order-1 metric too, and the dynamic TE's
    html = (tmp_path / "doe_report.html").read_text()
    assert html.count("<img") == 4 and 'alt="contribution map"' in html


def test_the_job_offers_charts_key_by_default():
    import argparse

    from harness.doe import job

    p = argparse.ArgumentParser()
    job.add_arguments(p)
    assert p.parse_args([]).charts == "key" and p.parse_args(["--charts", "all"]).charts == "all"
    with pytest.raises(SystemExit):
        p.parse_args(["--charts", "some"])


# ------------------------------------------------------------------ modal table beside a cached FMU
def test_modal_table_is_kept_beside_a_cached_fmu_only(tmp_path, monkeypatch):
    from harness.runup import fmu_cache
    from reducer_fmu.model.schema import load_model

    model = load_model("models/ev_reducer.toml")
    calls = []

    def fake(m):
        calls.append(m.hash)
        return np.array([700.0, 900.0 + len(calls)]), ["mode a", "mode b"], np.array([0.02, 0.03])

    monkeypatch.setattr(doe_study, "modal_table", fake)
    monkeypatch.setattr(fmu_cache, "CACHE_DIR", tmp_path / "cache")
    fmu = tmp_path / "cache" / "abc" / "x.fmu"
    fmu.parent.mkdir(parents=True)
    fmu.write_bytes(b"")
    first = doe_study.study_modal_table(model, fmu)
    second = doe_study.study_modal_table(model, fmu)
    assert len(calls) == 1 and np.array_equal(first[0], second[0]) and list(second[1]) == ["mode a", "mode b"]
    assert np.array_equal(first[2], second[2])
    side = fmu.with_name(fmu.name + doe_study.MODES_SIDECAR.format(model.hash))
    side.write_bytes(b"torn")  # unreadable: recomputed and written again
    third = doe_study.study_modal_table(model, fmu)
    assert len(calls) == 2 and third[0][1] == 902.0 and doe_study.study_modal_table(model, fmu)[0][1] == 902.0
    own = tmp_path / "mine" / "x.fmu"  # --fmu outside the cache: nothing written beside it
    own.parent.mkdir()
    own.write_bytes(b"")
    doe_study.study_modal_table(model, own)
    assert len(calls) == 3 and sorted(p.name for p in own.parent.iterdir()) == ["x.fmu"]


# ------------------------------------------------------------------ phase split
def test_phases_add_wall_time_and_book_the_cpu_of_finished_children():
    ph = Phases()
    with ph.phase("runs"):
        subprocess.run([sys.executable, "-c", "s = 0\nfor i in range(3_000_000): s += i"], check=True)
    ph.add("runs", 1.0)
    ph.children_done("run workers")
    assert ph.wall["runs"] > 1.0 and ph.cpu["run workers"] > 0.05
    line = ph.line()
    assert line.startswith("phases (wall): runs ") and "run workers" in line and "this process" in line
    total = float(line.rsplit("all ", 1)[1].split(" s")[0])
    assert total == pytest.approx(sum(ph.cpu.values()) + sum(os.times()[:2]), abs=0.2)
