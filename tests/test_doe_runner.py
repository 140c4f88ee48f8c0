"""DOE study runner: steady-state sampling, metrics, factors, runs.csv, resume, adaptive
batches, the FMU's operating-point tables, dask (harness.doe_* modules).

References are closed forms computed here (time constants, revolution and mesh periods,
RMS of sampled sines, order amplitudes of synthetic signals, variance shares of a known
linear response), the run-up's order estimator, independent reruns and the serial path
against the dask cluster. The slow tests run the real FMU, built once per module; its
simulations run in spawned worker processes, never in pytest's.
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

from harness.doe import backends as backends
from harness.doe import metrics as metrics
from harness.doe import records as records
from harness.doe import worker as worker
from harness.doe.design import Factor, StudyError, resolve_factors
from harness.doe.worker import RunSpec
from harness.doe.adaptive import adaptive_study
from harness.doe.study import FACTOR_PARAMETERS, HEADLINE_SEAT, assemble_study
from harness.doe.report import write_outputs
from harness.runup.settings import DEFAULT_SAMPLE_RATE
from reducer_fmu.model.schema import DEG, RPM, UM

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
    p2p, rms = metrics.signal_metrics(y)
    assert p2p == pytest.approx(2 * a, rel=1e-12)
    assert rms == pytest.approx(a / math.sqrt(2), rel=1e-12)  # AC RMS: the offset is not counted
    # two harmonics over whole periods: RMS^2 = (a1^2 + a2^2) / 2 (orthogonality), columns independent
    a1, a2 = 2.0, 0.5
    y2 = a1 * np.sin(2 * math.pi * k / n_per) + a2 * np.cos(2 * math.pi * 3 * k / n_per + 0.3)
    p2p, rms = metrics.signal_metrics(np.column_stack([y, y2]))
    assert rms[0] == pytest.approx(a / math.sqrt(2), rel=1e-12)
    assert rms[1] == pytest.approx(math.sqrt((a1**2 + a2**2) / 2), rel=1e-12)
    assert p2p[1] == pytest.approx(np.max(y2) - np.min(y2), rel=0)


# ------------------------------------------------------------------ steady state
def test_settling_time_is_n_time_constants_of_the_slowest_integrated_mode():
    f = np.array([713.0, 2000.0, 30000.0])
    zeta = np.array([0.02, 0.02, 1e-5])
    tau = 1.0 / (zeta * 2 * math.pi * f)
    assert metrics.settling_time(f, zeta, 5.0, cutoff_hz=20000.0) == pytest.approx(5 * tau[0], rel=1e-14)
    # above the cut-off the FMU has no transient; without a cut-off the 30 kHz mode rules
    assert metrics.settling_time(f, zeta, 5.0) == pytest.approx(5 * tau[2], rel=1e-14)
    # the slowest decay, not the lowest frequency
    zeta2 = np.array([0.02, 0.001, 0.02])
    assert metrics.settling_time(f, zeta2, 3.0, 20000.0) == pytest.approx(3 / (0.001 * 2 * math.pi * 2000), rel=1e-14)
    with pytest.raises(ValueError, match="no damping"):
        metrics.settling_time(f, np.array([0.02, 0.0, 0.02]), 5.0, 20000.0)


@pytest.mark.parametrize("rpm, period_cycles, n_periods, m",
                         [(4400.0, 23, 2, 12), (8000.0, 23, 2, 7), (4400.0, 1, 46, 12)])
def test_sampling_plan_covers_whole_periods(rpm, period_cycles, n_periods, m):
    speed = rpm * RPM
    period = period_cycles * MESH_ANGLE  # 23 mesh cycles = one pinion revolution
    plan = metrics.sampling_plan(speed, MESH_ANGLE, period, settling_s=0.0558, min_mesh_cycles=46,
                                 min_sample_rate=20000.0)
    t_rev = 60.0 / rpm
    f_mesh = Z1 * rpm / 60.0
    assert plan.n_periods == n_periods and plan.mesh_cycles == n_periods * period_cycles >= 46
    assert plan.samples_per_mesh_cycle == m == math.ceil(20000.0 / f_mesh)
    assert plan.sample_rate_hz >= 20000.0
    assert plan.sample_rate_hz == pytest.approx(m * f_mesh, rel=1e-12)
    assert plan.n_window == n_periods * period_cycles * m
    assert plan.window_s == pytest.approx(n_periods * period_cycles / Z1 * t_rev, rel=1e-12)
    # settling in steps of one mesh cycle (no output needed there)
    assert plan.settle_step_s == pytest.approx(m * plan.step_s, rel=1e-12) == pytest.approx(1 / f_mesh, rel=1e-12)
    assert 0.0558 <= plan.settle_s < 0.0558 + plan.settle_step_s
    assert plan.samples_per_rev == Z1 * m and plan.window_revolutions == n_periods * period_cycles / Z1
    with pytest.raises(ValueError, match="whole number of mesh"):
        metrics.sampling_plan(speed, MESH_ANGLE, 1.5 * MESH_ANGLE, 0.01, 46, DEFAULT_SAMPLE_RATE)


# ------------------------------------------------------------------ factors
def test_factors_map_to_fmu_parameters_in_si():
    f = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter) for x in f] == [("ra_um", "Ra"), ("waviness_pp_um", "waviness_pp"),
                                                  ("waviness_angle_deg", "waviness_angle")]
    assert (f[0].low, f[0].high, f[1].low, f[1].high, f[2].low, f[2].high) == (0.4, 1.6, 2.5, 10.0, 10.0, 40.0)
    plan = metrics.SamplingPlan(1e-4, 3, 4, 1, 1, 4)
    point = {"run_id": "abc", "ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}
    spec = worker.build_specs(f, [point], 400.0, 50.0, plan, ("dte",))[0]
    params = dict(spec.parameters)
    assert params["Ra"] == pytest.approx(0.8e-6, rel=1e-15)
    assert params["waviness_pp"] == pytest.approx(5e-6, rel=1e-15)
    assert params["waviness_angle"] == pytest.approx(math.pi / 6, rel=1e-15)
    assert dict(spec.record) == {"ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}

    f = resolve_factors(["ra_um=0.5:1.0", "mesh_damping_ratio=0.03:0.1"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.low, x.high, x.scale) for x in f][::3] == [("ra_um", 0.5, 1.0, 1e-6),
                                                               ("mesh_damping_ratio", 0.03, 0.1, 1.0)]
    # a raw SI name replaces the default factor that sets the same parameter, in its place
    f = resolve_factors(["Ra=4e-7:1.6e-6"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter, x.scale) for x in f][0] == ("Ra", "Ra", 1.0) and len(f) == 3
    for bad, msg in [(["Ra=4e-7:1.6e-6", "ra_um=0.4:1"], "both set"), (["nope=1:2"], "unknown"),
                     (["waviness_waves_per_rev=10:80"], "Integer"), (["ra_um=1:2", "ra_um=1:3"], "twice"),
                     (["ra_um=2:1"], "low")]:
        with pytest.raises(StudyError, match=msg):
            resolve_factors(bad, FMU_PARAMS, FACTOR_PARAMETERS)
    with pytest.raises(StudyError, match="does not have"):
        resolve_factors([], {"Ra": "Real"}, FACTOR_PARAMETERS)


# ------------------------------------------------------------------ runs.csv
COLUMNS = records.csv_columns(["x1", "x2"], ["dte.p2p_m", "dte.rms_m"])


def test_csv_lines_round_trip_and_a_partial_last_line_is_dropped(tmp_path):
    path = tmp_path / "runs.csv"
    records.write_runs(path, COLUMNS, [])
    rows = [{"run_id": "a1", "x1": 0.1 + 0.2, "x2": 1e-7 / 3, "dte.p2p_m": 1.234567890123e-6, "dte.rms_m": math.nan,
             "status": "ok", "error": "", "wall_time_s": 0.5, "fmu_init_s": 0.25, "fmu_steps_s": 0.125,
             "worker": "h:1"},
            {"run_id": "b2", "x1": 2.0, "x2": 3.0, "status": "failed",
             "error": 'line one\nline "two", with a comma', "worker": "h:2"}]
    for r in rows:
        records.append_line(path, records.format_row(COLUMNS, r))
    with open(path, "ab") as fh:  # a kill in the middle of a write
        fh.write(records.format_row(COLUMNS, {**rows[0], "run_id": "c3"}).encode()[:25])
    got = records.read_runs(path, COLUMNS)
    assert got.partial and not got.bad_lines and [r["run_id"] for r in got.rows] == ["a1", "b2"]
    assert got.rows[0]["x1"] == 0.1 + 0.2 and got.rows[0]["x2"] == 1e-7 / 3  # full precision
    assert math.isnan(got.rows[0]["dte.rms_m"]) and math.isnan(got.rows[1]["dte.p2p_m"])
    assert got.rows[1]["error"] == 'line one | line "two", with a comma'
    with pytest.raises(StudyError, match="columns differ"):
        records.read_runs(path, COLUMNS[:-1])


def _specs(n):
    plan = metrics.SamplingPlan(1e-4, 0, 8, 1, 1, 8)
    pts = [{"run_id": f"r{i:02d}", "x1": float(i), "x2": float(i * i)} for i in range(n)]
    facs = [Factor("x1", 0.0, 10.0, "p1", 1.0), Factor("x2", 0.0, 100.0, "p2", 1.0)]
    return worker.build_specs(facs, pts, 100.0, 50.0, plan, ("dte",))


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
        return {"run_id": spec.run_id, "status": "ok", "error": "", "metrics": [2.0 * x1, x1 / 3.0],
                "wall_time_s": 0.1, "fmu_init_s": 0.05, "fmu_steps_s": 0.04, "worker": "w"}


def test_resume_runs_every_run_exactly_once(tmp_path):
    specs, fmu = _specs(10), worker.FmuSource("none.fmu", "0" * 64)
    path = tmp_path / "runs.csv"
    metrics = ["dte.p2p_m", "dte.rms_m"]
    fake = FakeRuns(fail={"r03"}, raise_on={"r05"})
    first = records.run_study(specs, fmu, path, COLUMNS, metrics, backends.InlineBackend(), max_runs=4, run_fn=fake)
    assert (first.ran, first.failed, first.pending) == (4, 1, 6)
    with open(path, "ab") as fh:  # killed while writing the next line
        fh.write(b"r04,4.0,16.0,8.0")
    fake.calls.clear()
    second = records.run_study(specs, fmu, path, COLUMNS, metrics, lambda: backends.InlineBackend(), run_fn=fake)
    assert second.dropped_lines == 1 and second.skipped == 4 and second.ran == 6 and second.pending == 0
    assert fake.calls == [f"r{i:02d}" for i in range(4, 10)]  # the failed r03 is not retried
    rows = records.read_runs(path, COLUMNS).rows
    assert sorted(r["run_id"] for r in rows) == [s.run_id for s in specs]
    by = {r["run_id"]: r for r in rows}
    assert by["r03"]["status"] == "failed" and "bad input" in by["r03"]["error"]
    assert by["r05"]["status"] == "failed" and by["r05"]["error"] == "RuntimeError: worker lost"
    for i in (0, 1, 2, 4, 6, 9):
        assert by[f"r{i:02d}"]["dte.p2p_m"] == 2.0 * i and by[f"r{i:02d}"]["dte.rms_m"] == i / 3.0
    # nothing left: no backend is even started
    third = records.run_study(specs, fmu, path, COLUMNS, metrics, lambda: pytest.fail("backend started"), run_fn=fake)
    assert third.ran == 0 and third.skipped == 10
    # --retry-failed: the two failed runs again, still once each
    fake = FakeRuns()
    fourth = records.run_study(specs, fmu, path, COLUMNS, metrics, backends.InlineBackend(), retry_failed=True,
                              run_fn=fake)
    assert sorted(fake.calls) == ["r03", "r05"] and fourth.failed == 0
    rows = records.read_runs(path, COLUMNS).rows
    assert sorted(r["run_id"] for r in rows) == [s.run_id for s in specs]
    assert all(r["status"] == "ok" for r in rows)


class FakeClock:
    """A clock the fake runs and backend advance: the progress test times nothing real."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_resumed_study_estimates_the_time_left_from_this_sessions_runs(tmp_path):
    """6 of 10 runs are in runs.csv; the resumed call starts its backend in 5 s and takes 2 s a
    run: after its first run 3 runs are left, ~6 s, not 0 (elapsed / all done x left, counting
    the 6 found finished) and not 21 s (counting the backend start in the rate)."""
    import io

    from harness.output.progress import Progress

    specs, fmu = _specs(10), worker.FmuSource("none.fmu", "0" * 64)
    path = tmp_path / "runs.csv"
    names = ["dte.p2p_m", "dte.rms_m"]
    records.run_study(specs, fmu, path, COLUMNS, names, backends.InlineBackend(), max_runs=6, run_fn=FakeRuns())
    clock, fake = FakeClock(), FakeRuns()

    def run_2s(fmu, spec):
        clock.t += 2.0
        return fake(fmu, spec)

    def start_5s():
        clock.t += 5.0
        return backends.InlineBackend()

    stream = io.StringIO()
    bar = Progress("doe", "runs", stream=stream, clock=clock)
    res = records.run_study(specs, fmu, path, COLUMNS, names, start_5s, progress=bar, run_fn=run_2s)
    assert (res.skipped, res.ran) == (6, 4)
    lines = stream.getvalue().splitlines()
    assert [line.split("] ")[1].split(" runs")[0] for line in lines] == ["6/10", "7/10", "8/10", "9/10", "10/10"]
    assert "time left unknown" in lines[0]
    assert [line.rsplit(", ", 1)[1].strip() for line in lines[1:]] == ["~6 s left", "~4 s left", "~2 s left",
                                                                        "~0 s left"]
    # under a second with runs left: "<1 s", never "0 s"
    quick = Progress("doe", "runs", stream=io.StringIO(), clock=clock)
    quick(0, 100)
    clock.t += 0.1
    quick(50, 100)
    assert quick.stream.getvalue().rstrip().endswith("<1 s left")


def cancelled_until(fmu, spec):
    """Dask task: the first ``cancels`` attempts of the run cancel their own future (as the
    cluster does when a run's data is lost), then it returns. Attempts are counted by files
    next to ``fmu.path``."""
    from distributed import Future, get_client, get_worker

    folder = Path(fmu.path).parent
    attempt = len(list(folder.glob(f"{spec.run_id}.*")))
    (folder / f"{spec.run_id}.{attempt}").touch()
    if attempt < dict(spec.record)["cancels"]:
        client = get_client()
        client.cancel([Future(get_worker().get_current_task(), client)], force=True)
        time.sleep(0.2)
    return {"run_id": spec.run_id, "attempt": attempt}


def test_runs_the_cluster_cancels_are_submitted_again(tmp_path):
    """A cancelled future is not a result: the run is submitted again and yielded once; one
    cancelled more than RESUBMITS times is not yielded, and the study stops with a StudyError
    after the other runs are in (nothing is written for it: a resume runs it)."""
    from distributed import LocalCluster

    (tmp_path / "x.fmu").write_bytes(b"not an FMU: the task does not open it")
    fmu = worker.FmuSource.of(tmp_path / "x.fmu")
    spec = RunSpec("r", (), (), 0.0, 0.0, 1e-3, 1, 1, ())
    once, always = spec.replace(run_id="once", record=(("cancels", 1),)), spec.replace(
        run_id="always", record=(("cancels", 99),))
    fine = spec.replace(run_id="fine", record=(("cancels", 0),))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        be = backends.DaskBackend(scheduler=cluster.scheduler_address)
        try:
            got = {}
            with pytest.raises(StudyError, match=r"cancelled run\(s\) always 4 times"):
                for sp, res in be.results(cancelled_until, fmu, [once, always, fine]):
                    assert sp.run_id not in got
                    got[sp.run_id] = res
        finally:
            be.close()
    assert got == {"once": {"run_id": "once", "attempt": 1}, "fine": {"run_id": "fine", "attempt": 0}}
    assert len(list(tmp_path.glob("always.*"))) == backends.RESUBMITS + 1


def test_another_study_in_the_folder_is_refused(tmp_path):
    ident = {"rpm": 4400.0, "samples": 10, "factors": [["ra_um", 0.4, 1.6, "Ra", 1e-6]]}
    records.write_json(tmp_path / "study.json", {"identity": ident, "notes": "x"})
    records.check_study_file(tmp_path / "study.json", json.loads(json.dumps(ident)))
    with pytest.raises(StudyError, match="rpm"):
        records.check_study_file(tmp_path / "study.json", {**ident, "rpm": 8000.0})
    specs = _specs(3)
    records.write_runs(tmp_path / "runs.csv", COLUMNS, [{"run_id": "zz", "status": "ok"}])
    with pytest.raises(StudyError, match="not in this design"):
        records.run_study(specs, worker.FmuSource("x", "0"), tmp_path / "runs.csv", COLUMNS,
                         ["dte.p2p_m", "dte.rms_m"], backends.InlineBackend(), run_fn=FakeRuns())


# ------------------------------------------------------------------ order metrics
def test_order_amplitudes_of_a_synthetic_signal():
    """Sines at orders 23, 46, 70 and 1 (and a DC offset) over 2 revolutions sampled
    synchronously: each reads its RMS exactly; an order that is not on a bin of the
    window is refused; the run-up's windowed order spectrum (harness.orders) agrees."""
    from harness.orders import order_spectra

    spr, revs = 23 * 12, 2
    theta = 2 * math.pi * np.arange(spr * revs) / spr
    amps = {23: 3.0, 46: 0.7, 70: 1.3, 1: 0.2}
    y = 5.0 + sum(a * np.sin(o * theta + 0.3 * o) for o, a in amps.items())
    y2 = np.column_stack([y, 2 * y])
    got = metrics.order_amplitudes(y2, spr, [23, 46, 70, 1, 47])
    for i, (o, a) in enumerate(amps.items()):
        assert got[i, 0] == pytest.approx(a / math.sqrt(2), rel=1e-12) and got[i, 1] == pytest.approx(2 * got[i, 0])
    assert got[4, 0] < 1e-12  # nothing at order 47
    peak = metrics.order_amplitudes(y, spr, [23], scaling="peak")
    assert peak[0] == pytest.approx(3.0, rel=1e-12)
    with pytest.raises(ValueError, match="not on a DFT bin"):
        metrics.order_amplitudes(y, spr, [23.25])
    with pytest.raises(ValueError, match="Nyquist"):
        metrics.order_amplitudes(y, spr, [spr / 2])
    # the run-up's estimator: Hann-windowed spectra of whole revolutions, RMS scaling
    orders_axis, _, spec = order_spectra(theta, y, spr, revs_per_block=2, overlap=0.0)
    for o, a in amps.items():
        k = int(np.argmin(np.abs(orders_axis - o)))
        assert spec[0, k] == pytest.approx(a / math.sqrt(2), rel=1e-9)
    # every metric of a run in column order: p2p, rms, then the orders, channel by channel
    row = metrics.run_metrics(y2, spr, [23, 70])
    assert row.tolist() == pytest.approx([np.ptp(y), np.std(y), got[0, 0], got[2, 0],
                                          2 * np.ptp(y), 2 * np.std(y), got[0, 1], got[2, 1]], rel=1e-12)
    assert metrics.metric_columns(["dte"], {"dte": "m"}, [23, 12.5]) == [
        "dte.p2p_m", "dte.rms_m", "dte.o23_rms_m", "dte.o12p5_rms_m"]


def test_tracked_orders_of_the_default_model():
    """The DOE tracks the run-up's orders (CONTRACTS.md C2): the same tracked_orders call with the
    same default top order. The default model (z1 = 23, pinion q = 70) gives the mesh orders
    23 k up to 4 x 23 and the waviness order 70 with its sidebands |23 k +/- 70| up to 70 + 23.
    A model without waviness of its own gets the orders of the waviness its runs will have."""
    from harness.doe.study import study_orders
    from harness.orders.model_orders import tracked_orders
    from reducer_fmu.model.schema import load_model, with_overrides

    model = load_model(DEFAULT_MODEL)
    factors = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    got = study_orders(model, factors)
    assert got == tracked_orders(model)
    top = 70 + 23
    expected = {23.0 * k for k in range(1, 5)} | {70.0} | {float(abs(23 * k + s * 70)) for k in range(1, 5)
                                                            for s in (-1, 1)}
    assert [o.order for o in got] == sorted(o for o in expected if 0 < o <= top)
    assert [o.order for o in got if o.kind == "mesh"] == [23.0, 46.0, 69.0, 92.0]
    assert study_orders(model, factors, 3.5 * 23) == tracked_orders(model, 3.5 * 23)  # --max-order
    ideal = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0})
    assert [o.kind for o in tracked_orders(ideal)] == ["mesh"] * 3
    assert study_orders(ideal, factors) == tracked_orders(model)  # the waviness_pp factor brings q = 70 in


def test_every_waviness_component_and_ra_are_factors_and_the_orders_follow_them():
    """Issue 10 in the DOE: any Real field of any waviness component of either member is a factor
    (display units, or the raw FMU parameter in SI), reaching the FMU in SI; the study's orders and
    period are those of the model with each varied amplitude at the top of its range."""
    from harness.doe.study import factor_aliases, study_orders, wavy_model
    from harness.orders.model_orders import tracked_orders
    from reducer_fmu.fmu.variables import parameters_for
    from reducer_fmu.model.schema import load_model, with_overrides
    from reducer_fmu.excitation.surface import excitation_period
    from reducer_fmu.excitation.geometry import pair_geometry

    base = load_model(DEFAULT_MODEL)
    model = with_overrides(base, **{"surface.pinion.components": [{"pp_um": 0.0, "waves_per_rev": 31,
                                                                   "angle_deg": 0.0, "phase_deg": 0.0}],
                                    "surface.gear.waviness_waves_per_rev": 37})
    params = {p.name: "Integer" if p.integer else "Boolean" if p.boolean else "Real" for p in parameters_for(model)}
    aliases = factor_aliases(model)
    assert aliases["waviness_2_pp_um"] == ("waviness_2_pp", UM) and aliases["gear_waviness_angle_deg"][1] == DEG
    assert "waviness_2_waves_per_rev" not in aliases  # Integer: not a continuous factor
    specs = ["waviness_2_pp_um=0:4", "waviness_2_phase_deg=0:90", "gear_waviness_pp_um=0:2", "ra_um=0.4:1.6"]
    f = resolve_factors(specs, params, aliases)
    assert [x.parameter for x in f] == ["Ra", "waviness_pp", "waviness_angle", "waviness_2_pp", "waviness_2_phase",
                                        "gear_waviness_pp"]
    plan = metrics.SamplingPlan(1e-4, 3, 4, 1, 1, 4)
    point = {"run_id": "abc", "ra_um": 1.2, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0,
             "waviness_2_pp_um": 3.0, "waviness_2_phase_deg": 45.0, "gear_waviness_pp_um": 1.5}
    got = dict(worker.build_specs(f, [point], 400.0, 50.0, plan, ("dte",))[0].parameters)
    assert got["waviness_2_pp"] == pytest.approx(3e-6, rel=1e-15) and got["Ra"] == pytest.approx(1.2e-6, rel=1e-15)
    assert got["waviness_2_phase"] == pytest.approx(math.pi / 4, rel=1e-15)
    assert got["gear_waviness_pp"] == pytest.approx(1.5e-6, rel=1e-15)
    with pytest.raises(StudyError, match="Integer"):
        resolve_factors(["waviness_2_waves_per_rev=10:80"], params, aliases)
    # orders and period: every varied amplitude at its top (the model itself has them at 0)
    wavy = with_overrides(model, **{"surface.pinion.waviness_pp_um": 10.0, "surface.pinion.components.0.pp_um": 4.0,
                                    "surface.gear.waviness_pp_um": 2.0})
    assert wavy_model(model, f).hash == wavy.hash
    orders = [o.order for o in study_orders(model, f)]
    assert orders == [o.order for o in tracked_orders(wavy)]
    assert {31.0, 70.0, 23.0 + 31.0, 23.0 * 2 - 31.0} <= set(orders)
    assert 31.0 not in [o.order for o in tracked_orders(model)]  # the model itself has no second component
    assert any(abs(o - 37 * 23 / base.pair.z2) < 1e-9 for o in orders)  # the gear's, in pinion orders
    g = pair_geometry(model.pair)
    assert excitation_period(g, wavy_model(model, f).surface) == excitation_period(g, wavy.surface)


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


# ------------------------------------------------------------------ the real FMU (slow)
@pytest.fixture(scope="module")
def fmu_file(tmp_path_factory):
    from reducer_fmu.fmu.build import build_fmu

    return build_fmu(DEFAULT_MODEL, tmp_path_factory.mktemp("doe_fmu"))


def _study(fmu_file, samples, seed=1, **kw):
    from harness.doe.study import prepare_study

    return prepare_study(fmu_path=fmu_file, samples=samples, seed=seed, **kw)


def _sorted_rows(path, study):
    return sorted(records.read_runs(path, study.columns).rows, key=lambda r: r["run_id"])


@pytest.mark.slow
def test_dask_two_workers_give_the_serial_values(fmu_file, tmp_path):
    """Serial worker process against a 2-worker dask cluster reached by its scheduler address
    (the --scheduler path; the CLI's own LocalCluster path runs in the kill test)."""
    from distributed import LocalCluster

    study = _study(fmu_file, 8, settling_time=0.01, max_samples=8)
    out = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for name, make in (("serial", backends.ProcessBackend),
                           ("dask", lambda: backends.DaskBackend(scheduler=cluster.scheduler_address))):
            path = tmp_path / name / "runs.csv"
            path.parent.mkdir()
            res = records.run_study(study.specs, study.fmu, path, study.columns, study.metric_names, make)
            assert res.ran == 8 and res.failed == 0
            out[name] = _sorted_rows(path, study)
    assert [r["run_id"] for r in out["serial"]] == [r["run_id"] for r in out["dask"]] == sorted(
        s.run_id for s in study.specs)
    a = np.array([[r[m] for m in study.metric_names] for r in out["serial"]])
    b = np.array([[r[m] for m in study.metric_names] for r in out["dask"]])
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    # same FMU, same inputs, same BLAS threads: equal up to round-off; any mix-up of runs,
    # parameters or state left over by fmi2Reset is orders of magnitude larger
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=0)
    assert len({r["worker"] for r in out["dask"]}) == 2 and len({r["worker"] for r in out["serial"]}) == 1
    # the runs differ from each other: the factors reach the FMU
    assert np.ptp(a[:, study.metric_names.index(f"housing.{HEADLINE_SEAT}.ax.rms_m_s2")]) > 0


def _metrics(res):
    return np.array(res["metrics"])


def _close_per_channel(got, ref, n_per_channel, tol):
    """|got - ref| <= tol x the channel's RMS, for every metric of every channel: order
    amplitudes far below the channel's RMS are at the simulation's periodicity floor
    (measured 3e-5 - 7e-5 of the RMS between one and two revolutions, whatever the
    settling), so a relative check on them would test round-off, not the physics."""
    g, r = got.reshape(-1, n_per_channel), ref.reshape(-1, n_per_channel)
    err = np.abs(g - r) / r[:, 1:2]
    assert np.max(err) <= tol, np.max(err)


def step_outside_the_tables(fmu, spec):
    """Worker task: initialise as ``spec`` does, then step at 50 % more speed."""
    from fmpy.fmi1 import FMICallException

    inst = worker._instance(fmu, None)
    short = spec.replace(n_settle=1, n_window=1)
    inst.run(short)
    s = inst.slave
    s.setReal([inst.vr["motor_speed"]], [spec.motor_speed * 1.5])  # 6600 rpm: above the 4000-6000 rpm columns
    try:
        s.doStep(spec.step_s * 3, spec.step_s)
    except FMICallException as exc:
        return {"status": int(exc.status), "log": inst.problems(1)}
    return {"status": 0, "log": inst.problems(1)}


@pytest.mark.slow
def test_window_holds_the_periodic_steady_state_and_the_fast_paths_change_nothing(fmu_file):
    """Settled per the model (5 time constants), 2 revolutions: the 2nd revolution alone has the
    same p2p/RMS/orders (periodicity; the residual transient is ~e^-5 of the start's); a run
    repeated after another one in the same instance (fmi2Reset) is bit-identical; the FMU's
    operating-point tables give bit-identical metrics to its full tables; settling in steps of
    one mesh cycle agrees with settling at the output rate; the tables refuse other inputs."""
    study = _study(fmu_file, 2, max_samples=2)
    a = study.specs[0]
    assert ("operating_point_tables", True) in a.parameters
    m = study.plan.samples_per_mesh_cycle
    half = a.n_window // 2
    b = a.replace(n_settle=a.n_settle + half // m, n_window=half)  # skip one revolution of settle steps
    unsettled = a.replace(n_settle=0)
    full = a.replace(parameters=tuple(p for p in a.parameters if p[0] != "operating_point_tables"))
    fine = a.replace(settle_step_s=a.step_s, n_settle=a.n_settle * m)
    backend = backends.ProcessBackend()
    try:
        res = [r for _, r in backend.results(worker.simulate_run, study.fmu,
                                             [a, study.specs[1], a, b, unsettled, full, fine])]
        outside = next(backend.results(step_outside_the_tables, study.fmu, [a]))[1]
    finally:
        backend.close()
    assert all(r["status"] == "ok" for r in res), [r["error"] for r in res]
    ra = _metrics(res[0])
    np.testing.assert_array_equal(_metrics(res[2]), ra)
    assert not np.allclose(_metrics(res[1]), ra)  # another point differs
    k = 2 + len(study.orders)
    _close_per_channel(_metrics(res[3]), ra, k, 1e-3)  # measured: 3e-5
    # without the settling the start transient is in the window: the check can see it, i.e. it
    # moves a metric by several times the periodicity tolerance above (measured: 96 % with the
    # transmission-error channel alone, 5.6 % of p2p/RMS with the load-centre and friction channels
    # on: the transient is as large pointwise, but it moves the window's p2p and RMS less)
    assert np.max(np.abs(_metrics(res[4]) / ra - 1)) > 3e-2
    np.testing.assert_array_equal(_metrics(res[5]), ra)  # full tables: the same numbers
    assert res[0]["fmu_init_s"] < res[5]["fmu_init_s"]
    _close_per_channel(_metrics(res[6]), ra, k, 1e-3)
    assert outside["status"] == 2 and "operating_point_tables" in outside["log"], outside


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "harness.cli", "doe", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kw)


@pytest.mark.slow
def test_killed_study_resumes_with_every_run_once(fmu_file, tmp_path):
    from harness.cli import main

    out = tmp_path / "study"
    args = ["--fmu", fmu_file, "--samples", 11, "--max-samples", 11, "--seed", 4, "--out", out, "--settling-time",
            0.005, "--quiet", "--no-charts"]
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
    assert main(["doe", *map(str, args), "--workers", "0", "--no-analysis"]) == 0
    after = csv_path.read_text().splitlines()
    assert after[:len(before)] == before  # finished runs are kept as they were
    study = _study(fmu_file, 11, seed=4, settling_time=0.005, max_samples=11)
    rows = records.read_runs(csv_path, study.columns).rows
    assert len(rows) == len(after) - 1 == 11
    assert sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in study.specs)
    assert all(r["status"] == "ok" for r in rows)


@pytest.mark.slow
def test_failing_runs_are_recorded_and_the_study_completes(fmu_file, tmp_path, capsys):
    """mesh_damping_ratio over 0-0.06 with 16 runs (a stratified batch, the fewest a 4-factor study
    takes): the 8 strata below the model's minimum 0.03 (eq. 32 range) fail at initialisation, the
    other 8 run."""
    from harness.cli import main

    out = tmp_path / "fail"
    args = ["doe", "--fmu", str(fmu_file), "--samples", "16", "--max-samples", "16", "--out", str(out), "--workers", "0",
            "--settling-time", "0.005", "--factor", "mesh_damping_ratio=0.0:0.06", "--quiet", "--no-charts"]
    assert main(args) == 0
    assert "runs outside it will fail" in capsys.readouterr().err
    study = _study(fmu_file, 16, seed=0, settling_time=0.005, factor_specs=["mesh_damping_ratio=0.0:0.06"],
                   max_samples=16)
    rows = records.read_runs(out / "runs.csv", study.columns).rows
    assert len(rows) == 16
    for r in rows:
        if r["mesh_damping_ratio"] < 0.03:
            assert r["status"] == "failed" and "mesh_damping_ratio" in r["error"], r
            assert math.isnan(r[study.metric_names[0]])
        else:
            assert r["status"] == "ok" and all(math.isfinite(r[m]) for m in study.metric_names)
    assert sum(r["status"] == "failed" for r in rows) == 8
    res = json.loads((out / "contributions.json").read_text())
    # 8 ok runs: no quadratic (15 terms), a GP that does not validate; nothing headlined
    assert all(("error" in m or not m["validated"]) and m["definition"] for m in res["metrics"].values())
    assert json.loads((out / "study.json").read_text())["adaptive"]["stopped"] == "budget"
    assert (out / "doe_report.html").exists()
    # resume: failed runs are kept, not re-run; --retry-failed runs them again (they fail again)
    before = (out / "runs.csv").read_text()
    assert main(args + ["--no-analysis"]) == 0 and (out / "runs.csv").read_text() == before
    assert main(args + ["--retry-failed", "--no-analysis"]) == 0
    rows = records.read_runs(out / "runs.csv", study.columns).rows
    assert sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in study.specs)
    assert sum(r["status"] == "failed" for r in rows) == 8


def _wait_for(predicate, timeout, what, procs=()):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return
        for p in procs:
            if p.poll() is not None:
                pytest.fail(f"{what}: a process ended early: {p.args} -> {p.returncode}")
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


@pytest.mark.slow
def test_real_cluster_with_killed_workers(fmu_file, tmp_path):
    """`dask scheduler` and two `dask worker` processes from the command line on localhost tcp
    (OS-assigned ports), a study through --scheduler. Mid-study one worker is SIGKILLed (the
    scheduler reschedules its run on the other), then the other one too, and a third worker
    joins the empty cluster: every run is recorded exactly once and ok. The third worker gets
    the FMU from the scheduler's worker plugin; data held only by the killed workers (a
    scattered FMU) would be lost and its runs cancelled."""
    dask_cli = str(Path(sys.executable).with_name("dask"))
    env = {**os.environ, **backends.WORKER_ENVIRON}
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    sched_file = tmp_path / "scheduler.json"
    logs = []

    def start(args, name):
        log = open(tmp_path / f"{name}.log", "wb")
        logs.append(log)
        return subprocess.Popen([dask_cli, *args], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)

    def start_worker(k):
        return start(["worker", "--scheduler-file", str(sched_file), "--nthreads", "1", "--no-nanny",
                      "--no-dashboard", "--name", f"w{k}", "--local-directory", str(tmp_path / f"w{k}")],
                     f"worker{k}")

    def kill(victim):
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)

    n = 12
    csv_path = tmp_path / "study" / "runs.csv"

    def recorded():
        return csv_path.read_bytes().count(b"\n") - 1 if csv_path.exists() else 0

    procs = [start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(sched_file)], "scheduler")]
    try:
        _wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 60, "the scheduler file", procs)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:") and not address.endswith(":8786")
        procs += [start_worker(0), start_worker(1)]
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
            pids = {names[a]: pid for a, pid in client.run(os.getpid).items()}
        assert sorted(pids) == ["w0", "w1"] and sorted(pids.values()) == sorted(p.pid for p in procs[1:])
        study = _study(fmu_file, n, seed=5, settling_time=0.005, max_samples=n)
        cli = _cli(["--fmu", fmu_file, "--samples", n, "--max-samples", n, "--seed", 5, "--out", csv_path.parent,
                    "--settling-time", 0.005, "--scheduler", address, "--quiet", "--no-analysis"], env=env)
        _wait_for(lambda: recorded() >= 2, 300, "two finished runs", [cli])
        kill(procs[1])  # w0, whatever it was doing
        at_first_kill = recorded()
        _wait_for(lambda: recorded() > at_first_kill, 300, "a run after the first kill", [cli])
        kill(procs[2])  # w1: no worker left
        at_second_kill = recorded()
        assert at_second_kill < n, "the second kill must come mid-study"
        procs.append(start_worker(2))
        stdout, stderr = cli.communicate(timeout=600)
        assert cli.returncode == 0, stderr.decode()[-3000:]
        rows = records.read_runs(csv_path, study.columns).rows
        ids = [r["run_id"] for r in rows]
        assert len(ids) == len(set(ids)) == n and set(ids) == {s.run_id for s in study.specs}
        assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows if r["error"]]
        host = os.uname().nodename
        late = {f"{host}:{procs[3].pid}"}
        assert {r["worker"] for r in rows} <= {f"{host}:{p.pid}" for p in procs[1:]}
        # the runs recorded after the second kill ran on the late worker, but for at most one
        # result each killed worker had already sent
        on_late = sum(r["worker"] in late for r in rows)
        assert n - at_second_kill - 2 <= on_late <= n - at_second_kill, (on_late, at_second_kill)
        assert {r["worker"] for r in rows[at_second_kill + 2:]} <= late
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        for log in logs:
            log.close()
