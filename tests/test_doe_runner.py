"""DOE study runner (issue 6): steady-state sampling, metrics, factors, runs.csv, resume, dask.

References are closed forms computed here (time constants, revolution and mesh periods,
RMS of sampled sines, variance shares of a known linear response), independent reruns
and the serial path against the dask cluster. The slow tests run the real FMU, built
once per module; its simulations run in spawned worker processes, never in pytest's.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness import doe_runner as runner
from harness.doe_job import FACTOR_PARAMETERS, HEADLINE_SEAT, assemble_study, write_outputs
from reducer_fmu.model import RPM

from conftest import DEFAULT_MODEL, ROOT

FMU_PARAMS = {"Ra": "Real", "waviness_pp": "Real", "waviness_angle": "Real", "waviness_waves_per_rev": "Integer",
              "mesh_damping_ratio": "Real", "cutoff_frequency": "Real"}
Z1 = 23
MESH_ANGLE = 2 * math.pi / Z1


# ------------------------------------------------------------------ metrics
def test_metrics_of_known_sines():
    a, offset, n_per, periods = 3.7, 1.25, 80, 5  # 80 samples per period: samples hit the crests
    k = np.arange(n_per * periods)
    y = offset + a * np.sin(2 * math.pi * k / n_per)
    p2p, rms = runner.signal_metrics(y)
    assert p2p == pytest.approx(2 * a, rel=1e-12)
    assert rms == pytest.approx(a / math.sqrt(2), rel=1e-12)  # AC RMS: the offset is not counted
    # two harmonics over whole periods: RMS^2 = (a1^2 + a2^2) / 2 (orthogonality), columns independent
    a1, a2 = 2.0, 0.5
    y2 = a1 * np.sin(2 * math.pi * k / n_per) + a2 * np.cos(2 * math.pi * 3 * k / n_per + 0.3)
    p2p, rms = runner.signal_metrics(np.column_stack([y, y2]))
    assert rms[0] == pytest.approx(a / math.sqrt(2), rel=1e-12)
    assert rms[1] == pytest.approx(math.sqrt((a1**2 + a2**2) / 2), rel=1e-12)
    assert p2p[1] == pytest.approx(np.max(y2) - np.min(y2), rel=0)


# ------------------------------------------------------------------ steady state
def test_settling_time_is_n_time_constants_of_the_slowest_integrated_mode():
    f = np.array([713.0, 2000.0, 30000.0])
    zeta = np.array([0.02, 0.02, 1e-5])
    tau = 1.0 / (zeta * 2 * math.pi * f)
    assert runner.settling_time(f, zeta, 5.0, cutoff_hz=20000.0) == pytest.approx(5 * tau[0], rel=1e-14)
    # above the cut-off the FMU has no transient; without a cut-off the 30 kHz mode rules
    assert runner.settling_time(f, zeta, 5.0) == pytest.approx(5 * tau[2], rel=1e-14)
    # the slowest decay, not the lowest frequency
    zeta2 = np.array([0.02, 0.001, 0.02])
    assert runner.settling_time(f, zeta2, 3.0, 20000.0) == pytest.approx(3 / (0.001 * 2 * math.pi * 2000), rel=1e-14)
    with pytest.raises(ValueError, match="no damping"):
        runner.settling_time(f, np.array([0.02, 0.0, 0.02]), 5.0, 20000.0)


@pytest.mark.parametrize("rpm, period_cycles, n_periods, m",
                         [(4400.0, 23, 2, 12), (8000.0, 23, 2, 7), (4400.0, 1, 46, 12)])
def test_sampling_plan_covers_whole_periods(rpm, period_cycles, n_periods, m):
    speed = rpm * RPM
    period = period_cycles * MESH_ANGLE  # 23 mesh cycles = one pinion revolution
    plan = runner.sampling_plan(speed, MESH_ANGLE, period, settling_s=0.0558, min_mesh_cycles=46,
                                min_sample_rate=20000.0)
    t_rev = 60.0 / rpm
    f_mesh = Z1 * rpm / 60.0
    assert plan.n_periods == n_periods and plan.mesh_cycles == n_periods * period_cycles >= 46
    assert plan.samples_per_mesh_cycle == m == math.ceil(20000.0 / f_mesh)
    assert plan.sample_rate_hz >= 20000.0
    assert plan.sample_rate_hz == pytest.approx(m * f_mesh, rel=1e-12)
    assert plan.n_window == n_periods * period_cycles * m
    assert plan.window_s == pytest.approx(n_periods * period_cycles / Z1 * t_rev, rel=1e-12)
    assert 0.0558 <= plan.settle_s < 0.0558 + plan.step_s
    with pytest.raises(ValueError, match="whole number of mesh"):
        runner.sampling_plan(speed, MESH_ANGLE, 1.5 * MESH_ANGLE, 0.01)


# ------------------------------------------------------------------ factors
def test_factors_map_to_fmu_parameters_in_si():
    f = runner.resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter) for x in f] == [("ra_um", "Ra"), ("waviness_pp_um", "waviness_pp"),
                                                  ("waviness_angle_deg", "waviness_angle")]
    assert (f[0].low, f[0].high, f[1].low, f[1].high, f[2].low, f[2].high) == (0.4, 1.6, 2.5, 10.0, 10.0, 40.0)
    plan = runner.SamplingPlan(1e-4, 3, 4, 1, 1, 4)
    point = {"run_id": "abc", "ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}
    spec = runner.build_specs(f, [point], 400.0, 50.0, plan, ("dte",))[0]
    params = dict(spec.parameters)
    assert params["Ra"] == pytest.approx(0.8e-6, rel=1e-15)
    assert params["waviness_pp"] == pytest.approx(5e-6, rel=1e-15)
    assert params["waviness_angle"] == pytest.approx(math.pi / 6, rel=1e-15)
    assert dict(spec.record) == {"ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}

    f = runner.resolve_factors(["ra_um=0.5:1.0", "mesh_damping_ratio=0.03:0.1"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.low, x.high, x.scale) for x in f][::3] == [("ra_um", 0.5, 1.0, 1e-6),
                                                               ("mesh_damping_ratio", 0.03, 0.1, 1.0)]
    # a raw SI name replaces the default factor that sets the same parameter, in its place
    f = runner.resolve_factors(["Ra=4e-7:1.6e-6"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter, x.scale) for x in f][0] == ("Ra", "Ra", 1.0) and len(f) == 3
    for bad, msg in [(["Ra=4e-7:1.6e-6", "ra_um=0.4:1"], "both set"), (["nope=1:2"], "unknown"),
                     (["waviness_waves_per_rev=10:80"], "Integer"), (["ra_um=1:2", "ra_um=1:3"], "twice"),
                     (["ra_um=2:1"], "low")]:
        with pytest.raises(runner.StudyError, match=msg):
            runner.resolve_factors(bad, FMU_PARAMS, FACTOR_PARAMETERS)
    with pytest.raises(runner.StudyError, match="does not have"):
        runner.resolve_factors([], {"Ra": "Real"}, FACTOR_PARAMETERS)


# ------------------------------------------------------------------ runs.csv
COLUMNS = runner.csv_columns(["x1", "x2"], ["dte.p2p_m", "dte.rms_m"])


def test_csv_lines_round_trip_and_a_partial_last_line_is_dropped(tmp_path):
    path = tmp_path / "runs.csv"
    runner.write_runs(path, COLUMNS, [])
    rows = [{"run_id": "a1", "x1": 0.1 + 0.2, "x2": 1e-7 / 3, "dte.p2p_m": 1.234567890123e-6, "dte.rms_m": math.nan,
             "status": "ok", "error": "", "wall_time_s": 0.5, "fmu_init_s": 0.25, "fmu_steps_s": 0.125,
             "worker": "h:1"},
            {"run_id": "b2", "x1": 2.0, "x2": 3.0, "status": "failed",
             "error": 'line one\nline "two", with a comma', "worker": "h:2"}]
    for r in rows:
        runner.append_line(path, runner.format_row(COLUMNS, r))
    with open(path, "ab") as fh:  # a kill in the middle of a write
        fh.write(runner.format_row(COLUMNS, {**rows[0], "run_id": "c3"}).encode()[:25])
    got = runner.read_runs(path, COLUMNS)
    assert got.partial and not got.bad_lines and [r["run_id"] for r in got.rows] == ["a1", "b2"]
    assert got.rows[0]["x1"] == 0.1 + 0.2 and got.rows[0]["x2"] == 1e-7 / 3  # full precision
    assert math.isnan(got.rows[0]["dte.rms_m"]) and math.isnan(got.rows[1]["dte.p2p_m"])
    assert got.rows[1]["error"] == 'line one | line "two", with a comma'
    with pytest.raises(runner.StudyError, match="columns differ"):
        runner.read_runs(path, COLUMNS[:-1])


def _specs(n):
    plan = runner.SamplingPlan(1e-4, 0, 8, 1, 1, 8)
    pts = [{"run_id": f"r{i:02d}", "x1": float(i), "x2": float(i * i)} for i in range(n)]
    facs = [runner.Factor("x1", 0.0, 10.0, "p1", 1.0), runner.Factor("x2", 0.0, 100.0, "p2", 1.0)]
    return runner.build_specs(facs, pts, 100.0, 50.0, plan, ("dte",))


class FakeRuns:
    """Stands in for simulate_run: metrics from the spec; some run ids fail, one raises."""

    def __init__(self, fail=(), raise_on=()):
        self.calls, self.fail, self.raise_on = [], set(fail), set(raise_on)

    def __call__(self, fmu, spec):
        self.calls.append(spec.run_id)
        if spec.run_id in self.raise_on:
            raise RuntimeError("worker lost")
        x1 = dict(spec.record)["x1"]
        if spec.run_id in self.fail:
            return {"run_id": spec.run_id, "status": "failed", "error": "fmi2Discard: bad input",
                    "wall_time_s": 0.0, "fmu_init_s": math.nan, "fmu_steps_s": math.nan, "worker": "w"}
        return {"run_id": spec.run_id, "status": "ok", "error": "", "p2p": [2.0 * x1], "rms": [x1 / 3.0],
                "wall_time_s": 0.1, "fmu_init_s": 0.05, "fmu_steps_s": 0.04, "worker": "w"}


def test_resume_runs_every_run_exactly_once(tmp_path):
    specs, fmu = _specs(10), runner.FmuSource("none.fmu", "0" * 64)
    path = tmp_path / "runs.csv"
    metrics = ["dte.p2p_m", "dte.rms_m"]
    fake = FakeRuns(fail={"r03"}, raise_on={"r05"})
    first = runner.run_study(specs, fmu, path, COLUMNS, metrics, runner.InlineBackend(), max_runs=4, run_fn=fake)
    assert (first.ran, first.failed, first.pending) == (4, 1, 6)
    with open(path, "ab") as fh:  # killed while writing the next line
        fh.write(b"r04,4.0,16.0,8.0")
    fake.calls.clear()
    second = runner.run_study(specs, fmu, path, COLUMNS, metrics, lambda: runner.InlineBackend(), run_fn=fake)
    assert second.dropped_lines == 1 and second.skipped == 4 and second.ran == 6 and second.pending == 0
    assert fake.calls == [f"r{i:02d}" for i in range(4, 10)]  # the failed r03 is not retried
    rows = runner.read_runs(path, COLUMNS).rows
    assert sorted(r["run_id"] for r in rows) == [s.run_id for s in specs]
    by = {r["run_id"]: r for r in rows}
    assert by["r03"]["status"] == "failed" and "bad input" in by["r03"]["error"]
    assert by["r05"]["status"] == "failed" and by["r05"]["error"] == "RuntimeError: worker lost"
    for i in (0, 1, 2, 4, 6, 9):
        assert by[f"r{i:02d}"]["dte.p2p_m"] == 2.0 * i and by[f"r{i:02d}"]["dte.rms_m"] == i / 3.0
    # nothing left: no backend is even started
    third = runner.run_study(specs, fmu, path, COLUMNS, metrics, lambda: pytest.fail("backend started"), run_fn=fake)
    assert third.ran == 0 and third.skipped == 10
    # --retry-failed: the two failed runs again, still once each
    fake = FakeRuns()
    fourth = runner.run_study(specs, fmu, path, COLUMNS, metrics, runner.InlineBackend(), retry_failed=True,
                              run_fn=fake)
    assert sorted(fake.calls) == ["r03", "r05"] and fourth.failed == 0
    rows = runner.read_runs(path, COLUMNS).rows
    assert sorted(r["run_id"] for r in rows) == [s.run_id for s in specs]
    assert all(r["status"] == "ok" for r in rows)


def test_another_study_in_the_folder_is_refused(tmp_path):
    ident = {"rpm": 4400.0, "samples": 10, "factors": [["ra_um", 0.4, 1.6, "Ra", 1e-6]]}
    runner.write_json(tmp_path / "study.json", {"identity": ident, "notes": "x"})
    runner.check_study_file(tmp_path / "study.json", json.loads(json.dumps(ident)))
    with pytest.raises(runner.StudyError, match="rpm"):
        runner.check_study_file(tmp_path / "study.json", {**ident, "rpm": 8000.0})
    specs = _specs(3)
    runner.write_runs(tmp_path / "runs.csv", COLUMNS, [{"run_id": "zz", "status": "ok"}])
    with pytest.raises(runner.StudyError, match="not in this design"):
        runner.run_study(specs, runner.FmuSource("x", "0"), tmp_path / "runs.csv", COLUMNS,
                         ["dte.p2p_m", "dte.rms_m"], runner.InlineBackend(), run_fn=FakeRuns())


# ------------------------------------------------------------------ analysis wiring
def _synthetic_study(n=14, seed=3):
    factors = runner.resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    plan = runner.sampling_plan(4400 * RPM, MESH_ANGLE, 2 * math.pi, 0.05)
    channels = (f"housing.{HEADLINE_SEAT}.ax", "dte", "housing.input_left.ax")
    units = {channels[0]: "m/s2", "dte": "m", channels[2]: "m/s2"}
    info = {"fmu_file": "none.fmu", "model_name": "synthetic",
            "settling": {"time_s": 0.05, "from_model_s": 0.05, "n_time_constants": 5.0, "given": False,
                         "cutoff_hz": 2e4, "slowest_mode": {"frequency_hz": 713.0, "zeta": 0.02}}}
    return assemble_study(runner.FmuSource("none.fmu", "0" * 64), {"model_hash": "m", "package_digest": "p"},
                          4400.0, 50.0, factors, n, seed, plan, channels, units, info)


def test_contributions_use_the_design_point_of_each_run(tmp_path):
    """y = 3 x_ra + x_pp on coded inputs: shares 90 / 10 / 0 % exactly (V_i = b_i^2 / 3)."""
    study = _synthetic_study()
    coded = 2.0 * study.design.unit_samples - 1.0
    rows = []
    for spec, x in zip(study.specs, coded):
        y = 5.0 + 3.0 * x[0] + 1.0 * x[1]
        row = {"run_id": spec.run_id, **dict(spec.record), "status": "ok", "error": ""}
        row.update(dict(zip(study.metric_names, [y, 0.5 * y, 2 * y, y * y, y, y])))
        rows.append(row)
    rows[4] = {**rows[4], "status": "failed", "error": "x", **{m: math.nan for m in study.metric_names}}
    rows = rows[::-1]  # completion order is not design order
    files = write_outputs(tmp_path, study, rows, sobol=False)
    res = json.loads((tmp_path / "contributions.json").read_text())
    head = res["metrics"][f"housing.{HEADLINE_SEAT}.ax.p2p_m_s2"]
    assert head["definition"] == res["definition"] and "variance" in head["definition"]
    assert head["n_runs"] == 13 and head["n_excluded"] == 1
    shares = head["contributions_pct"]
    assert shares["ra_um"] == pytest.approx(90.0, abs=1e-8)
    assert shares["waviness_pp_um"] == pytest.approx(10.0, abs=1e-8)
    assert shares["waviness_angle_deg"] == pytest.approx(0.0, abs=1e-8)
    assert set(res["metrics"]) == set(study.metric_names)
    pngs = sorted(p.name for p in files if p.suffix == ".png")
    assert len(pngs) == 4 and all(p.startswith("pareto_") for p in pngs)  # 2 headline channels x p2p, rms
    html = (tmp_path / "doe_report.html").read_text()
    assert all(s.run_id in html for s in study.specs) and "Contribution = share" in html


# ------------------------------------------------------------------ the real FMU (slow)
@pytest.fixture(scope="module")
def fmu_file(tmp_path_factory):
    from reducer_fmu.fmu_build import build_fmu

    return build_fmu(DEFAULT_MODEL, tmp_path_factory.mktemp("doe_fmu"))


def _study(fmu_file, samples, seed=1, **kw):
    from harness.doe_job import prepare_study

    return prepare_study(fmu_path=fmu_file, samples=samples, seed=seed, **kw)


def _sorted_rows(path, study):
    return sorted(runner.read_runs(path, study.columns).rows, key=lambda r: r["run_id"])


@pytest.mark.slow
def test_dask_two_workers_give_the_serial_values(fmu_file, tmp_path):
    """Serial worker process against a 2-worker dask cluster reached by its scheduler address
    (the --scheduler path; the CLI's own LocalCluster path runs in the kill test)."""
    from distributed import LocalCluster

    study = _study(fmu_file, 8, settling_time=0.01)
    out = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for name, make in (("serial", runner.ProcessBackend),
                           ("dask", lambda: runner.DaskBackend(scheduler=cluster.scheduler_address))):
            path = tmp_path / name / "runs.csv"
            path.parent.mkdir()
            res = runner.run_study(study.specs, study.fmu, path, study.columns, study.metric_names, make)
            assert res.ran == 8 and res.failed == 0
            out[name] = _sorted_rows(path, study)
    assert [r["run_id"] for r in out["serial"]] == [r["run_id"] for r in out["dask"]] == sorted(
        s.run_id for s in study.specs)
    a = np.array([[r[m] for m in study.metric_names] for r in out["serial"]])
    b = np.array([[r[m] for m in study.metric_names] for r in out["dask"]])
    assert np.all(np.isfinite(a)) and np.all(a[:, 1::2] > 0)
    # same FMU, same inputs, same BLAS threads: equal up to round-off; any mix-up of runs,
    # parameters or state left over by fmi2Reset is orders of magnitude larger
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=0)
    assert len({r["worker"] for r in out["dask"]}) == 2 and len({r["worker"] for r in out["serial"]}) == 1
    # the runs differ from each other: the factors reach the FMU
    assert np.ptp(a[:, study.metric_names.index(f"housing.{HEADLINE_SEAT}.ax.rms_m_s2")]) > 0


@pytest.mark.slow
def test_window_holds_the_periodic_steady_state_and_reset_leaves_nothing(fmu_file):
    """Settled per the model (5 time constants), 2 revolutions: the 2nd revolution alone has the
    same p2p/RMS (periodicity; the residual transient is ~e^-5 of the start's); a run repeated
    after another one in the same instance (fmi2Reset) is bit-identical."""
    study = _study(fmu_file, 2)
    a = study.specs[0]
    half = a.n_window // 2
    b = runner.RunSpec(a.run_id, a.record, a.parameters, a.motor_speed, a.motor_torque, a.step_s,
                       a.n_settle + half, half, a.channels)
    unsettled = runner.RunSpec(a.run_id, a.record, a.parameters, a.motor_speed, a.motor_torque, a.step_s,
                               0, a.n_window, a.channels)
    backend = runner.ProcessBackend()
    try:
        res = [r for _, r in backend.results(runner.simulate_run, study.fmu, [a, study.specs[1], a, b, unsettled])]
    finally:
        backend.close()
    assert all(r["status"] == "ok" for r in res), [r["error"] for r in res]
    ra, rb = np.array([res[0]["p2p"], res[0]["rms"]]), np.array([res[3]["p2p"], res[3]["rms"]])
    np.testing.assert_array_equal(np.array([res[2]["p2p"], res[2]["rms"]]), ra)
    assert not np.allclose(np.array([res[1]["p2p"], res[1]["rms"]]), ra)  # another point differs
    np.testing.assert_allclose(rb, ra, rtol=1e-2)  # measured: 5e-5
    # without the settling the start transient is in the window: the check can see it, i.e. it
    # moves a metric by several times the periodicity tolerance above (measured: 96 % with the
    # transmission-error channel alone, 5.6 % with the load-centre and friction channels on: the
    # transient is as large pointwise, but it moves the window's p2p and RMS less)
    assert np.max(np.abs(np.array([res[4]["p2p"], res[4]["rms"]]) / ra - 1)) > 3e-2


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "harness.cli", "doe", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kw)


@pytest.mark.slow
def test_killed_study_resumes_with_every_run_once(fmu_file, tmp_path):
    from harness.cli import main

    out = tmp_path / "study"
    args = ["--fmu", fmu_file, "--samples", 11, "--seed", 4, "--out", out, "--settling-time", 0.005, "--quiet"]
    proc = _cli([*args, "--workers", 2])
    csv_path, t0 = out / "runs.csv", time.monotonic()
    try:
        while time.monotonic() - t0 < 180:
            if csv_path.exists() and csv_path.read_bytes().count(b"\n") >= 3:  # header + 2 runs
                break
            if proc.poll() is not None:
                pytest.fail(f"the study ended before it was killed: {proc.communicate()[1].decode()[-2000:]}")
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the study, its scheduler and dask workers
    finally:
        proc.wait(timeout=30)
    before = csv_path.read_text().splitlines()
    assert 3 <= len(before) < 12, "the kill must come mid-study"
    assert main(["doe", *map(str, args), "--workers", "0"]) == 0
    after = csv_path.read_text().splitlines()
    assert after[:len(before)] == before  # finished runs are kept as they were
    study = _study(fmu_file, 11, seed=4, settling_time=0.005)
    rows = runner.read_runs(csv_path, study.columns).rows
    assert len(rows) == len(after) - 1 == 11
    assert sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in study.specs)
    assert all(r["status"] == "ok" for r in rows)
    assert (out / "contributions.json").exists() and (out / "doe_report.html").exists()


@pytest.mark.slow
def test_failing_runs_are_recorded_and_the_study_completes(fmu_file, tmp_path, capsys):
    """mesh_damping_ratio over 0-0.06 with 16 LHS runs (the fewest a 4-factor study takes): the 8
    strata below the model's minimum 0.03 (eq. 32 range) fail at initialisation, the other 8 run."""
    from harness.cli import main

    out = tmp_path / "fail"
    args = ["doe", "--fmu", str(fmu_file), "--samples", "16", "--out", str(out), "--workers", "0",
            "--settling-time", "0.005", "--factor", "mesh_damping_ratio=0.0:0.06", "--quiet"]
    assert main(args) == 0
    assert "runs outside it will fail" in capsys.readouterr().err
    study = _study(fmu_file, 16, seed=0, settling_time=0.005, factor_specs=["mesh_damping_ratio=0.0:0.06"])
    rows = runner.read_runs(out / "runs.csv", study.columns).rows
    assert len(rows) == 16
    for r in rows:
        if r["mesh_damping_ratio"] < 0.03:
            assert r["status"] == "failed" and "mesh_damping_ratio" in r["error"], r
            assert math.isnan(r[study.metric_names[0]])
        else:
            assert r["status"] == "ok" and all(math.isfinite(r[m]) for m in study.metric_names)
    assert sum(r["status"] == "failed" for r in rows) == 8
    res = json.loads((out / "contributions.json").read_text())
    assert all("error" in m and m["definition"] for m in res["metrics"].values())  # 8 ok runs < 15 terms
    assert (out / "doe_report.html").exists()
    # resume: failed runs are kept, not re-run; --retry-failed runs them again (they fail again)
    before = (out / "runs.csv").read_text()
    assert main(args) == 0 and (out / "runs.csv").read_text() == before
    assert main(args + ["--retry-failed"]) == 0
    rows = runner.read_runs(out / "runs.csv", study.columns).rows
    assert sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in study.specs)
    assert sum(r["status"] == "failed" for r in rows) == 8
