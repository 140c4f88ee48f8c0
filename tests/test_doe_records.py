"""DOE study runner: runs.csv (round trip, a partial last line), resume (every run exactly once,
the time left), runs a dask cluster cancels, another study in the folder.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

from harness.doe import backends as backends
from harness.doe import metrics as metrics
from harness.doe import records as records
from harness.doe import worker as worker
from harness.doe.design import Factor, StudyError
from harness.doe.worker import RunSpec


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


def test_a_backend_started_or_closed_in_a_thread_is_waited_for():
    """LazyBackend.start_soon runs the factory in a thread: the first run waits for it (one backend,
    made once), an error of the start reaches the first run; close_soon closes in a thread and close
    waits for it (reducer doe starts its cluster while it prepares the study, closes it during the
    last check)."""
    import threading

    go, log = threading.Event(), []

    class Slow:
        description = "slow"

        def __init__(self):
            go.wait(5)  # the start takes a while: the first run must wait for it, not make another
            log.append("made")

        def results(self, fn, fmu, specs):
            return [(s, fn(fmu, s)) for s in specs]

        def close(self):
            go.wait(5)
            log.append("closed")

    lazy = backends.LazyBackend(Slow)
    lazy.start_soon()
    lazy.start_soon()  # already starting: nothing more
    threading.Timer(0.2, go.set).start()
    assert lazy.results(lambda fmu, s: s * 2, None, [1, 2]) == [(1, 2), (2, 4)]
    assert log == ["made"] and lazy.started
    go.clear()
    lazy.close_soon()
    assert log == ["made"]  # handed to the thread, which waits for go
    threading.Timer(0.2, go.set).start()
    lazy.close()
    assert log == ["made", "closed"] and not lazy.started

    def broken():
        raise StudyError("no cluster")

    lazy = backends.LazyBackend(broken)
    lazy.start_soon()
    with pytest.raises(StudyError, match="no cluster"):
        lazy.results(lambda fmu, s: s, None, [1])
    lazy.close()  # the error was raised once: nothing left to close
