"""DOE study runner on the real FMU (slow): dask against the serial path, the steady-state
window and the fast paths (fmi2Reset, the operating-point tables, settling in mesh cycles),
a killed study resumed, failing runs recorded, a real cluster with killed workers.

The FMU is the session's (built once per test run); its simulations run in worker processes,
never in pytest's: the module's serial worker (:func:`doe_worker`, also under the jobs' ``--workers
0``), the module's command-line cluster (:func:`cli_cluster`, the dask and killed-workers tests) and
the killed study's own LocalCluster. A worker's start, imports and first FMU run cost ~2 CPU-s.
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
from harness.doe import records as records
from harness.doe import worker as worker
from harness.doe.study import HEADLINE_SEAT

from conftest import ROOT, seed_fmu_cache
from doe_helpers import doe_modal_table, read_modal_table, seed_modal_table  # noqa: F401 - a fixture


# ------------------------------------------------------------------ the real FMU (slow)
@pytest.fixture(scope="module")
def fmu_file(pythonfmu_fmu):
    """The default model's pythonfmu FMU (the session's: built once per test run)."""
    return pythonfmu_fmu


@pytest.fixture(scope="module", autouse=True)
def modal_tables_once(doe_modal_table):
    """prepare_study's modal table (the settling bound: a structure build and modal analysis of
    the least damped model, 9.5 CPU-s) once per model content in this process: the tests here
    prepare 9 studies in-process (the CLI's calls and the tests' own). The table is a function of
    the model alone (keyed by :attr:`Model.hash`, which damping overrides change); the session's
    model's is the run's one (doe_helpers.doe_modal_table), another's the real code's first call."""
    from harness.doe import study

    memo = {doe_modal_table[0]: read_modal_table(doe_modal_table)}

    def modal_table(model):
        if model.hash not in memo:
            memo[model.hash] = real(model)
        return tuple(v.copy() if isinstance(v, np.ndarray) else list(v) for v in memo[model.hash])

    real = study.modal_table
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study, "modal_table", modal_table)
        yield


def _study(fmu_file, samples, seed=1, **kw):
    from harness.doe.study import prepare_study

    return prepare_study(fmu_path=fmu_file, samples=samples, seed=seed, **kw)


def _sorted_rows(path, study):
    return sorted(records.read_runs(path, study.columns).rows, key=lambda r: r["run_id"])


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


def _cli(args, cwd=ROOT, **kw):
    return subprocess.Popen([sys.executable, "-m", "harness.cli", "doe", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kw)


def _cached_fmu(tmp_path, fmu_cache, doe_modal_table):
    """The session's pythonfmu FMU in a job FMU cache of ``tmp_path`` (``build/fmu-cache``: a ``reducer
    doe`` run with ``cwd=tmp_path`` takes it for a cached one) with the study's modal table beside it,
    as an earlier study leaves it: the subprocess does not compute it again (9.5 CPU-s)."""
    cache = tmp_path / "build" / "fmu-cache"
    seed_fmu_cache(fmu_cache, cache, kinds=("python",))
    seed_modal_table(doe_modal_table, cache)
    return next(cache.glob("*/EVReducer.fmu"))


# ------------------------------------------------------------------ one serial worker for the module
@pytest.fixture(scope="module")
def doe_worker():
    """One spawned DOE worker process (:class:`harness.doe.backends.ProcessBackend`) for the module's
    serial runs (the jobs' ``--workers 0`` runs through :func:`jobs_on_the_module_worker`, the dask
    test's serial reference, the window test), as a study's worker: the FMU is instantiated and its
    process caches (structure, modes, tables) built once, the later runs reuse the instance with
    fmi2Reset (a state one test's runs left in it would show in the later comparisons too). A worker's
    start and first run cost ~2 CPU-s. Its CPU is booked when it is waited for, at the module's end."""
    be = backends.ProcessBackend()
    yield be
    be.close()


class _Borrowed:
    """A job's serial backend that is the module's worker: the job's ``close`` leaves it running."""

    def __init__(self, backend):
        self._backend = backend
        self.description = backend.description

    def results(self, fn, fmu, specs):
        return self._backend.results(fn, fmu, specs)

    def close(self) -> None:
        pass


@pytest.fixture
def jobs_on_the_module_worker(doe_worker, monkeypatch):
    """``reducer doe --workers 0`` (harness.cli.main in this process) runs on the module's worker
    instead of a worker process of its own (the spawn, the imports and the FMU's first run once for
    the module, not once per job); the other backends are the job's own."""
    from harness.doe import job

    real = job.make_backend

    def make_backend(workers=2, scheduler=None):
        return _Borrowed(doe_worker) if workers == 0 and not scheduler else real(workers, scheduler)

    monkeypatch.setattr(job, "make_backend", make_backend)
    return doe_worker


@pytest.mark.slow
def test_killed_study_resumes_with_every_run_once(fmu_file, tmp_path, fmu_cache, doe_modal_table,
                                                  jobs_on_the_module_worker):
    """``reducer doe --workers 2`` (its own LocalCluster) SIGKILLed with its cluster after 2 of 11 runs;
    the same command with ``--workers 0`` (on the module's worker) resumes it: the finished runs kept
    as they were, every run of the design once, all ok."""
    from harness.cli import main

    out = tmp_path / "study"
    args = ["--fmu", _cached_fmu(tmp_path, fmu_cache, doe_modal_table), "--samples", 11, "--max-samples", 11,
            "--seed", 4, "--out", out, "--settling-time", 0.005, "--quiet", "--no-charts"]
    proc = _cli([*args, "--workers", 2], cwd=tmp_path)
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
def test_failing_runs_are_recorded_and_the_study_completes(fmu_file, tmp_path, capsys, jobs_on_the_module_worker):
    """ra_um over -1.6-1.6 um with 16 runs (a stratified batch): the 8 strata below the model's
    bound Ra > 0 fail at initialisation, the other 8 run. The mesh order alone is tracked (--max-order
    23: 12 analysed metrics, not 48): what is checked of the analysis is that it copes with the failed
    runs, in every metric. (A surface factor: each run with another mesh_damping_ratio, the failing
    factor before, rebuilt the structure and its static solve in the worker, 20 of this test's 35 CPU-s.)
    The job's runs are on the module's worker (:func:`jobs_on_the_module_worker`)."""
    from harness.cli import main

    out = tmp_path / "fail"
    args = ["doe", "--fmu", str(fmu_file), "--samples", "16", "--max-samples", "16", "--out", str(out), "--workers", "0",
            "--settling-time", "0.005", "--factor", "ra_um=-1.6:1.6", "--max-order", "23", "--quiet",
            "--no-charts"]
    assert main(args) == 0
    assert "runs outside it will fail" in capsys.readouterr().err
    study = _study(fmu_file, 16, seed=0, settling_time=0.005, factor_specs=["ra_um=-1.6:1.6"],
                   max_samples=16, max_order=23)
    assert study.orders and all(o.order == 23 for o in study.orders)
    rows = records.read_runs(out / "runs.csv", study.columns).rows
    assert len(rows) == 16
    for r in rows:
        if r["ra_um"] <= 0.0:
            assert r["status"] == "failed" and "invalid parameter value (Ra=" in r["error"], r
            assert math.isnan(r[study.metric_names[0]])
        else:
            assert r["status"] == "ok" and all(math.isfinite(r[m]) for m in study.metric_names)
    assert sum(r["status"] == "failed" for r in rows) == 8
    res = json.loads((out / "contributions.json").read_text())
    # 8 ok runs: no quadratic (10 terms), a GP that does not validate; nothing headlined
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


# ------------------------------------------------------------------ a cluster from the command line
class CliCluster:
    """`dask scheduler` and `dask worker` processes from the command line on localhost tcp (OS-assigned
    ports), as a user starts a cluster: the workers with :data:`harness.doe.backends.WORKER_ENVIRON`,
    no nanny, named ``w<k>``, each a process group of its own."""

    def __init__(self, folder: Path):
        self.folder, self.procs, self.workers, self._logs = folder, [], {}, []
        self.env = {**os.environ, **backends.WORKER_ENVIRON}
        self.env.pop("MALLOC_TRIM_THRESHOLD_", None)
        sched_file = folder / "scheduler.json"
        self.sched_file = sched_file
        self.scheduler = self._start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                      "--scheduler-file", str(sched_file)], "scheduler")
        _wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 60, "the scheduler file",
                  [self.scheduler])
        time.sleep(0.2)
        self.address = json.loads(sched_file.read_text())["address"]

    def _start(self, args, name):
        log = open(self.folder / f"{name}.log", "wb")
        self._logs.append(log)
        p = subprocess.Popen([str(Path(sys.executable).with_name("dask")), *args], cwd=ROOT, env=self.env,
                             stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(p)
        return p

    def start_worker(self, k: int):
        self.workers[f"w{k}"] = self._start(["worker", "--scheduler-file", str(self.sched_file), "--nthreads", "1",
                                             "--no-nanny", "--no-dashboard", "--name", f"w{k}", "--local-directory",
                                             str(self.folder / f"w{k}")], f"worker{k}")
        return self.workers[f"w{k}"]

    def live_workers(self, n: int) -> dict:
        """``{name: process}`` of ``n`` running workers, started if fewer run (a test before may have
        killed some), each seen by the scheduler under its name and pid."""
        from distributed import Client

        live = {k: p for k, p in self.workers.items() if p.poll() is None}
        while len(live) < n:
            k = len(self.workers)
            live[f"w{k}"] = self.start_worker(k)
        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(n, timeout=120)
            names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
            pids = {names[a]: pid for a, pid in client.run(os.getpid).items()}
        assert pids == {k: p.pid for k, p in live.items()}, (pids, live)
        return live

    def close(self) -> None:
        # the workers before their scheduler: a dask worker whose scheduler is gone may outlast the 30 s
        # below in its reconnect (the SIGKILL path; likely the 5.8 CPU-s a suite profile booked to the
        # next test that started a process, tests/test_doe_job_phases.py's phase split)
        for p in self.procs[:0:-1] + self.procs[:1]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                # reaped here: a Popen dropped unwaited is reaped by the next Popen of this process
                # (subprocess._cleanup), which then books this test's CPU to another test
                p.wait(timeout=30)
        for log in self._logs:
            log.close()


@pytest.fixture(scope="module")
def cli_cluster(tmp_path_factory):
    """One command-line cluster (:class:`CliCluster`) for the dask test and the killed-workers test, the
    file's last: the dask test's two workers are those the other test then kills (each a worker start,
    its imports and the FMU's first run, ~2.5 CPU-s, fewer than with a cluster of its own). Its CPU is
    booked when its processes are waited for, at the module's end."""
    cluster = CliCluster(tmp_path_factory.mktemp("cli-cluster"))
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.mark.slow
def test_dask_two_workers_give_the_serial_values(fmu_file, tmp_path, doe_worker, cli_cluster):
    """Serial worker process (the module's, shared with the window test below) against a 2-worker
    dask cluster reached by its scheduler address (the --scheduler path: the module's command-line
    cluster, whose workers the killed-workers test kills afterwards; the CLI's own LocalCluster path
    runs in the killed-study test). 4 runs on 2
    workers, so at least one instance runs twice (the cost is the workers' start, not the runs): a
    mix-up of runs between the paths, of parameters, or state left over by fmi2Reset in an
    instance's second run still moves the metrics by orders of magnitude more than the 1e-9 below
    (no reset planted: 168 of 672 metrics off); the 4 points of the Latin hypercube differ in every
    factor, so the spread check still sees the factors reach the FMU."""
    study = _study(fmu_file, 4, settling_time=0.005, max_samples=4)
    dask_pids = {p.pid for p in cli_cluster.live_workers(2).values()}
    out = {}
    for name, make in (("serial", doe_worker), ("dask", lambda: backends.DaskBackend(scheduler=cli_cluster.address))):
        path = tmp_path / name / "runs.csv"
        path.parent.mkdir()
        res = records.run_study(study.specs, study.fmu, path, study.columns, study.metric_names, make)
        assert res.ran == 4 and res.failed == 0
        out[name] = _sorted_rows(path, study)
    assert [r["run_id"] for r in out["serial"]] == [r["run_id"] for r in out["dask"]] == sorted(
        s.run_id for s in study.specs)
    a = np.array([[r[m] for m in study.metric_names] for r in out["serial"]])
    b = np.array([[r[m] for m in study.metric_names] for r in out["dask"]])
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    # same FMU, same inputs, same BLAS threads: equal up to round-off; any mix-up of runs,
    # parameters or state left over by fmi2Reset is orders of magnitude larger
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=0)
    host = os.uname().nodename
    assert {r["worker"] for r in out["dask"]} == {f"{host}:{pid}" for pid in dask_pids}
    assert len({r["worker"] for r in out["serial"]}) == 1
    # the runs differ from each other: the factors reach the FMU
    assert np.ptp(a[:, study.metric_names.index(f"housing.{HEADLINE_SEAT}.ax.rms_m_s2")]) > 0


@pytest.mark.slow
def test_window_holds_the_periodic_steady_state_and_the_fast_paths_change_nothing(fmu_file, doe_worker):
    """Settled per the model (5 time constants), 2 revolutions: the 2nd revolution alone has the
    same p2p/RMS/orders (periodicity; the residual transient is ~e^-5 of the start's); a run
    repeated after another one in the same instance (fmi2Reset) is bit-identical; the FMU's
    operating-point tables give bit-identical metrics to its full tables; settling in steps of
    one mesh cycle agrees with settling at the output rate; the tables refuse other inputs."""
    study = _study(fmu_file, 2, max_samples=2, start="settle")  # the periodic start: tests/test_doe_periodic.py
    a = study.specs[0]
    assert ("operating_point_tables", True) in a.parameters
    m = study.plan.samples_per_mesh_cycle
    half = a.n_window // 2
    b = a.replace(n_settle=a.n_settle + half // m, n_window=half)  # skip one revolution of settle steps
    unsettled = a.replace(n_settle=0)
    full = a.replace(parameters=tuple(p for p in a.parameters if p[0] != "operating_point_tables"))
    fine = a.replace(settle_step_s=a.step_s, n_settle=a.n_settle * m)
    backend = doe_worker  # the module's worker: its instance ran the dask test's serial runs before
    res = [r for _, r in backend.results(worker.simulate_run, study.fmu,
                                         [a, study.specs[1], a, b, unsettled, full, fine])]
    outside = next(backend.results(step_outside_the_tables, study.fmu, [a]))[1]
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


class _Running:
    """A job run in a thread of this process, polled as a process is (:func:`_wait_for`)."""

    def __init__(self, target, args):
        import threading

        self.args, self.returncode, self.error = args, None, None

        def call():
            try:
                self.returncode = target(args)
            except BaseException as exc:  # noqa: BLE001 - re-raised by the test
                self.error = exc
                self.returncode = -1

        self._thread = threading.Thread(target=call, name="reducer-doe-study", daemon=True)
        self._thread.start()

    def poll(self):
        return None if self._thread.is_alive() else self.returncode

    def wait(self, timeout):
        self._thread.join(timeout)
        if self._thread.is_alive():
            pytest.fail(f"{self.args} still running after {timeout} s")
        if self.error is not None:
            raise self.error
        return self.returncode


@pytest.mark.slow
def test_real_cluster_with_killed_workers(fmu_file, tmp_path, cli_cluster, capsys):
    """`dask scheduler` and two `dask worker` processes from the command line on localhost tcp
    (OS-assigned ports; the module's cluster, whose workers ran the dask test's runs before), a study
    through --scheduler. Mid-study one worker is SIGKILLed (the scheduler reschedules its run on the
    other), then the other one too, and a third worker joins the empty cluster: every run is recorded
    exactly once and ok. The third worker gets the FMU from the scheduler's worker plugin; data held
    only by the killed workers (a scattered FMU) would be lost and its runs cancelled. The study is the
    command's entry point (harness.cli.main) in a thread of this process, which has imported what it
    imports (a ``python -m harness.cli`` of its own cost ~2 CPU-s more); its runs are the cluster's."""
    from harness.cli import main

    def kill(victim):
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)

    n = 12
    csv_path = tmp_path / "study" / "runs.csv"

    def recorded():
        return csv_path.read_bytes().count(b"\n") - 1 if csv_path.exists() else 0

    address = cli_cluster.address
    assert address.startswith("tcp://127.0.0.1:") and not address.endswith(":8786")
    first = list(cli_cluster.live_workers(2).values())
    study = _study(fmu_file, n, seed=5, settling_time=0.005, max_samples=n)
    job = _Running(main, ["doe", "--fmu", str(fmu_file), "--samples", str(n), "--max-samples", str(n), "--seed", "5",
                          "--out", str(csv_path.parent), "--settling-time", "0.005", "--scheduler", address,
                          "--quiet", "--no-analysis"])
    _wait_for(lambda: recorded() >= 2, 300, "two finished runs", [job])
    kill(first[0])  # whatever it was doing
    at_first_kill = recorded()
    _wait_for(lambda: recorded() > at_first_kill, 300, "a run after the first kill", [job])
    kill(first[1])  # no worker left
    at_second_kill = recorded()
    assert at_second_kill < n, "the second kill must come mid-study"
    late_worker = cli_cluster.start_worker(len(cli_cluster.workers))
    assert job.wait(timeout=600) == 0, capsys.readouterr().err[-3000:]
    rows = records.read_runs(csv_path, study.columns).rows
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == n and set(ids) == {s.run_id for s in study.specs}
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows if r["error"]]
    host = os.uname().nodename
    late = {f"{host}:{late_worker.pid}"}
    assert {r["worker"] for r in rows} <= {f"{host}:{p.pid}" for p in (*first, late_worker)}
    # the runs recorded after the second kill ran on the late worker, but for at most one
    # result each killed worker had already sent
    on_late = sum(r["worker"] in late for r in rows)
    assert n - at_second_kill - 2 <= on_late <= n - at_second_kill, (on_late, at_second_kill)
    assert {r["worker"] for r in rows[at_second_kill + 2:]} <= late
