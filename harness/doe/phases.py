"""The phase split ``reducer doe`` prints at the end: wall time per phase, CPU time per kind of process.

:class:`Phases` adds up the wall time of named phases (``with phases.phase("runs"): ...``)
and, at :meth:`Phases.children_done`, the CPU time (user + system) of the child processes
that ended since the last call (``getrusage(RUSAGE_CHILDREN)`` counts a child once it has
been waited for: the dask workers when the cluster closes, the analysis processes when their
pool does). :meth:`Phases.line` is the terminal line; benchmarks/README.md quotes it.
"""
from __future__ import annotations

import resource
import time
from contextlib import contextmanager


def _cpu(who) -> float:
    u = resource.getrusage(who)
    return u.ru_utime + u.ru_stime


class Phases:
    """Wall seconds per phase (in the order first seen) and CPU seconds per group of processes."""

    def __init__(self):
        self.t0 = time.perf_counter()
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._children = _cpu(resource.RUSAGE_CHILDREN)

    @contextmanager
    def phase(self, name: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t)

    def add(self, name: str, seconds: float) -> None:
        self.wall[name] = self.wall.get(name, 0.0) + seconds

    def children_done(self, group: str) -> None:
        """Book the CPU of the child processes waited for since the last call under ``group``."""
        now = _cpu(resource.RUSAGE_CHILDREN)
        self.cpu[group] = self.cpu.get(group, 0.0) + now - self._children
        self._children = now

    def line(self) -> str:
        """``phases (wall): a 1.0 s, b 2.0 s, total 3.0 s; CPU: this process 1.2 s, ...``."""
        walls = ", ".join(f"{k} {v:.1f} s" for k, v in self.wall.items())
        cpu = {"this process": _cpu(resource.RUSAGE_SELF), **self.cpu}
        cpus = ", ".join(f"{k} {v:.1f} s" for k, v in cpu.items() if v >= 0.05 or k == "this process")
        return (f"phases (wall): {walls}, total {time.perf_counter() - self.t0:.1f} s; "
                f"CPU (user + sys): {cpus}, all {sum(cpu.values()):.1f} s")
