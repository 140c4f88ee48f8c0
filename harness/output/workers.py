"""Worker processes for a job's independent pieces (figures, the steady-state reference) beside its main line.

matplotlib holds the GIL while it draws, so the figures of a job are drawn in processes: the
run-up's order cuts, map, Campbell diagram and excitation figures cost 1-2 s of CPU each, and on
a 2-core machine two workers draw them while the job itself writes its data files. The workers are
forked (Linux: nothing is imported again, no start-up cost); where fork is not the platform's way
(macOS, Windows), or with ``workers <= 1``, every piece runs in the calling process when it is
submitted, in the same order, with the same results.

Fork copies only the calling thread: a :class:`Workers` starts its processes at its first
:meth:`~Workers.submit`, before the job has started any thread of its own. Objects given as
``shared`` (a model, a modal model: large, or not picklable) reach the workers through the fork,
not by pickling: a piece names them with :class:`Shared`.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import Future, ProcessPoolExecutor


def default_workers() -> int:
    """Worker processes for a job on this machine: one per core the process may run on, at most 2
    (the jobs' pieces beside the main line are few and each one is serial)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


_SHARED: dict = {}  # the ``shared`` objects of the latest Workers, inherited by its forked processes


class Shared:
    """An argument of :meth:`Workers.submit` that stands for ``shared[name]`` of its :class:`Workers`."""

    def __init__(self, name: str):
        self.name = name


def _resolve(value):
    return _SHARED[value.name] if isinstance(value, Shared) else value


def _call(function, args, kwargs):
    return function(*(_resolve(a) for a in args), **{k: _resolve(v) for k, v in kwargs.items()})


class Workers:
    """Run ``function(*args, **kwargs)`` pieces in ``workers`` forked processes (or here, see the module).

    ``with Workers(n) as w: f = w.submit(fn, ...)``; ``f.result()`` gives the value (or raises the
    piece's exception); leaving the block waits for every piece and raises the first failure.
    Arguments and results cross the process boundary by pickling: pass the arrays a piece needs,
    not whole results; ``shared`` objects by :class:`Shared` name.
    """

    def __init__(self, workers: int | None = None, shared: dict | None = None):
        self.workers = default_workers() if workers is None else int(workers)
        _SHARED.clear()
        _SHARED.update(shared or {})
        fork = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
        self._pool = None
        if self.workers > 1 and fork:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("fork"))
        self._futures: list[Future] = []

    @property
    def parallel(self) -> bool:
        return self._pool is not None

    def submit(self, function, *args, **kwargs) -> Future:
        if self._pool is not None:
            f = self._pool.submit(_call, function, args, kwargs)
        else:
            f = Future()
            try:
                f.set_result(_call(function, args, kwargs))
            except Exception as exc:  # noqa: BLE001 - kept for .result(), as a pool would
                f.set_exception(exc)
        self._futures.append(f)
        return f

    def wait(self) -> None:
        """Wait for every piece submitted so far; raise the first one's exception, if any failed."""
        for f in self._futures:
            f.result()

    def close(self, cancel: bool = False) -> None:
        """Stop the processes once the pieces running are done; ``cancel``: drop the ones not started."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None
        _SHARED.clear()  # no reference kept to the shared objects (e.g. a run-up's record) past the job

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        try:
            if kind is None:
                self.wait()
        finally:
            self.close(cancel=kind is not None)
        return False
