"""Execution backends of a DOE study: where :func:`harness.doe.worker.simulate_run` runs.

* :class:`DaskBackend`: a ``dask.distributed`` ``LocalCluster`` of worker processes with
  one thread each, or an existing scheduler (``--scheduler tcp://host:port``: the FMU's
  bytes reach every worker, present or joining later, by a worker plugin the scheduler
  keeps, so workers need the ``harness`` package but not a shared file system). A worker
  that dies mid-run has its run rescheduled on the others by the scheduler
  (``distributed.scheduler.allowed-failures``), and a run the cluster cancels is
  submitted again; the study records each run once, when its result comes back.
* :class:`ProcessBackend`: one spawned worker process, runs one after another (the
  serial mode, ``--workers 0``).
* :class:`InlineBackend`: in the calling process (tests and debugging only).

A backend has ``description``, ``results(fn, fmu, specs)`` yielding ``(spec, result or
exception)`` as runs finish (any order), and ``close()``.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator, Mapping

from .design import StudyError
from .worker import FmuSource, RunSpec


class InlineBackend:
    """Runs in the calling process, one after another (tests and debugging only: a
    pythonfmu FMU would share this process's ``reducer_fmu``)."""

    description = "inline (this process)"

    def results(self, fn, fmu: FmuSource, specs) -> Iterator[tuple[RunSpec, object]]:
        for spec in specs:
            try:
                yield spec, fn(fmu, spec)
            except Exception as exc:  # noqa: BLE001
                yield spec, exc

    def close(self) -> None:
        pass


#: Environment of every worker process. One BLAS thread per process: the FMU's linear
#: algebra is small, and multi-threaded OpenBLAS made an initialisation 2.5x slower on
#: the 2-core machine (2.0 s against 0.8 s); dask sets the same three by default.
WORKER_ENVIRON = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def environ(values: Mapping[str, str | None]):
    """Set (None: unset) environment variables for processes started inside the block."""
    def apply(items):
        for k, v in items.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    saved = {k: os.environ.get(k) for k in values}
    try:
        apply(values)
        yield
    finally:
        apply(saved)


class ProcessBackend:
    """Serial mode: one spawned worker process runs the runs one after another.

    One run is in flight at a time; a worker that dies (the run is recorded as failed)
    is replaced by a new one for the next run. The worker gets :data:`WORKER_ENVIRON`,
    as dask workers do.
    """

    description = "serial (one worker process)"

    def __init__(self):
        self._pool = None

    def _executor(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            with environ(WORKER_ENVIRON):
                self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
                self._pool.submit(os.getpid).result()  # start the process inside the environment
        return self._pool

    def results(self, fn, fmu: FmuSource, specs):
        from concurrent.futures.process import BrokenProcessPool

        for spec in specs:
            try:
                yield spec, self._executor().submit(fn, fmu, spec).result()
            except BrokenProcessPool as exc:
                self._pool = None
                yield spec, RuntimeError(f"the worker process died during the run ({exc})")
            except Exception as exc:  # noqa: BLE001
                yield spec, exc

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _fmu_plugin_class():
    """:class:`FmuPlugin`, defined once per process on first use."""
    if "FmuPlugin" in globals():
        return globals()["FmuPlugin"]
    from distributed.diagnostics.plugin import WorkerPlugin

    class FmuPlugin(WorkerPlugin):
        """Dask worker plugin carrying the FMU's bytes (:func:`harness.doe.worker.provide_fmu`).

        The scheduler keeps a registered plugin and runs :meth:`setup` on every worker that
        is there or joins later, so no worker depends on data held by another one (scattered
        data lives on workers: dask's replica reduction may leave one copy, and killing its
        worker cancelled every run that needed it).
        """

        def __init__(self, fmu: FmuSource, data: bytes):
            self.fmu, self.data = fmu, data
            self.name = f"reducer-doe-fmu-{fmu.sha256[:16]}"

        def setup(self, worker=None) -> None:
            from .worker import provide_fmu

            provide_fmu(self.fmu, self.data)

        def teardown(self, worker=None) -> None:
            from .worker import forget_fmu

            forget_fmu(self.fmu)

    # pickled by reference (module and name), as a class defined at module level
    FmuPlugin.__module__, FmuPlugin.__qualname__ = __name__, "FmuPlugin"
    globals()["FmuPlugin"] = FmuPlugin
    return FmuPlugin


def __getattr__(name):
    # FmuPlugin subclasses dask's WorkerPlugin: built on first use so that importing this
    # module (``reducer doe --help``) does not import distributed
    if name == "FmuPlugin":
        return _fmu_plugin_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Times a run whose future was cancelled by the cluster (not by a result of the run) is
#: submitted again before the study stops on it.
RESUBMITS = 3


class DaskBackend:
    """Runs on a ``dask.distributed`` cluster.

    ``scheduler``: address of an existing scheduler (``tcp://host:8786``); otherwise a
    ``LocalCluster`` of ``workers`` processes with one thread each is started here and
    closed by :meth:`close`. The FMU's bytes reach every worker by :class:`FmuPlugin`;
    the tasks depend on no data held by a worker.

    Losing a worker loses no run: the scheduler reschedules the run it was doing (up to
    ``distributed.scheduler.allowed-failures`` times per run: beyond that the run is
    recorded as failed with dask's ``KilledWorker``, as a run that kills its worker every
    time does); a run whose future the cluster cancels is submitted again (up to
    :data:`RESUBMITS` times). A run still cancelled after that is not recorded: the study
    stops with :class:`harness.doe.design.StudyError` once the other runs are in, and the
    same command resumes it.
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None):
        import logging

        from distributed import Client, LocalCluster

        self._plugins: list[str] = []
        if scheduler:
            self.cluster = None
            self.client = Client(scheduler)
            self.description = f"dask scheduler {scheduler}"
        else:
            import dask

            if workers < 1:
                raise StudyError(f"a local dask cluster needs >= 1 worker, got {workers}")
            # dask's default MALLOC_TRIM_THRESHOLD_=65536 makes glibc hand every large
            # temporary back to the OS: the FMU's table rebuild then took 1.3-1.6 s instead
            # of 0.8 s (page faults, sys time x5). Unset it; keep one BLAS thread per worker.
            # The workers' statistical profiler samples the task thread every 10 ms and
            # competes for the GIL with the FMU's Python code (initialisation 1.07 s instead
            # of 0.75 s): off.
            env = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                   **{f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_ENVIRON.items()},
                   "distributed.worker.profile.enabled": False}
            with dask.config.set(env):
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.description = f"dask LocalCluster, {workers} worker processes x 1 thread"

    def _provide(self, fmu: FmuSource) -> None:
        import hashlib

        data = Path(fmu.path).read_bytes()
        if hashlib.sha256(data).hexdigest() != fmu.sha256:
            raise StudyError(f"the FMU {fmu.path} changed since the study started (SHA-256 differs)")
        plugin = _fmu_plugin_class()(fmu, data)
        if plugin.name not in self._plugins:
            self.client.register_plugin(plugin)
            self._plugins.append(plugin.name)

    def _submit(self, fn, fmu, spec):
        return self.client.submit(fn, fmu, spec, key=f"doe-run-{spec.run_id}-{os.urandom(4).hex()}", pure=False)

    def results(self, fn, fmu: FmuSource, specs):
        from distributed import as_completed

        specs = list(specs)
        if not specs:
            return
        self._provide(fmu)
        futures = {self._submit(fn, fmu, spec): spec for spec in specs}
        resubmits = dict.fromkeys((s.run_id for s in specs), 0)
        lost = []
        pending = as_completed(list(futures))
        try:
            for fut in pending:
                spec = futures.pop(fut)
                if fut.cancelled():
                    # not a result of the run: the cluster dropped it (connection, lost data)
                    fut.release()
                    if resubmits[spec.run_id] < RESUBMITS:
                        resubmits[spec.run_id] += 1
                        new = self._submit(fn, fmu, spec)
                        futures[new] = spec
                        pending.add(new)
                    else:
                        lost.append(spec.run_id)
                    continue
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: recorded, the study goes on
                    res = exc
                fut.release()
                yield spec, res
        finally:
            if futures:
                self.client.cancel(list(futures))
        if lost:
            raise StudyError(f"the dask cluster cancelled run(s) {', '.join(lost)} {RESUBMITS + 1} times; "
                             f"the other runs are recorded: run the same command again to resume")

    def close(self) -> None:
        try:
            for name in self._plugins:  # a shared scheduler should not keep the FMU
                with contextlib.suppress(Exception):
                    self.client.unregister_worker_plugin(name)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()


def make_backend(workers: int = 2, scheduler: str | None = None):
    """``scheduler`` -> :class:`DaskBackend` on it; ``workers`` >= 1 -> local dask cluster;
    ``workers == 0`` -> :class:`ProcessBackend` (serial)."""
    if scheduler:
        return DaskBackend(scheduler=scheduler)
    if workers == 0:
        return ProcessBackend()
    if workers < 0:
        raise StudyError(f"--workers must be >= 0, got {workers}")
    return DaskBackend(workers=workers)




class LazyBackend:
    """A backend started by ``factory()`` at its first run and kept across calls (the
    batches of an adaptive study share one cluster); :meth:`close` closes it if started.

    :meth:`start_soon` starts it in a thread now (a local cluster's worker processes then spawn
    and import while the caller prepares the study: ~3 s of a 128-run study's wall on 2 cores),
    :meth:`close_soon` closes it in a thread (after a study's last runs, while their analysis
    runs); the first run, :meth:`close` and :attr:`started` wait for such a thread, and an
    error of the start is raised at the first run, as without it."""

    def __init__(self, factory):
        self._factory, self._backend = factory, None
        self._thread, self._error = None, None

    def _in_thread(self, target) -> None:
        import threading

        self._wait()

        def call():
            try:
                target()
            except BaseException as exc:  # noqa: BLE001 - raised in the caller by _wait
                self._error = exc

        self._thread = threading.Thread(target=call, name="reducer-doe-backend", daemon=True)
        self._thread.start()

    def _wait(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._error is not None:
            exc, self._error = self._error, None
            raise exc

    def start_soon(self) -> None:
        if self._backend is None and self._thread is None:
            def start():
                self._backend = self._factory()
            self._in_thread(start)

    def close_soon(self) -> None:
        self._wait()
        backend, self._backend = self._backend, None
        if backend is not None:
            self._in_thread(backend.close)

    @property
    def started(self) -> bool:
        self._wait()
        return self._backend is not None

    @property
    def description(self) -> str:
        return self._backend.description if self._backend is not None else "(not started)"

    def results(self, fn, fmu, specs):
        self._wait()
        if self._backend is None:
            self._backend = self._factory()
        return self._backend.results(fn, fmu, specs)

    def close(self) -> None:
        try:
            self._wait()
        finally:
            if self._backend is not None:
                backend, self._backend = self._backend, None
                backend.close()
