"""`reducer orders ...` split into its phases: imports, excitation tables (cached), modal model, solve, PNGs + files.

Command: ``python benchmarks/orders_phases.py orders models/ev_reducer.toml --out DIR`` (any
``reducer`` arguments). Runs the command unchanged with wall-clock timers around each phase's
function and prints ``PHASES {...}`` (seconds) on standard error at the end. With
``--cprofile`` first, the same split from :mod:`cProfile`'s cumulative times instead (the
profiler's overhead inflates the Python-heavy phases, matplotlib most: about 2x; the PNGs, drawn in forked
workers, are not in it). The PNGs and the data files overlap: one phase, the wall time of the workers' block.
Figures: benchmarks/README.md ("reducer orders (issue 24)").
"""
import cProfile
import pstats
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

T0 = time.perf_counter()

import harness.jobs.orders as job  # noqa: E402
from harness.cli import main  # noqa: E402
from reducer_fmu.dynamics import forced_response  # noqa: E402
from harness.runup import fmu_cache  # noqa: E402

from timing import time_phase  # noqa: E402  (benchmarks/timing.py)

PHASES = defaultdict(float)
PHASES["imports"] = time.perf_counter() - T0
FUNCTIONS = [(fmu_cache, "cached_tables", "excitation tables (cached)"), (forced_response, "build_dynamic_model", "modal model"),
             (job, "steady_state_study", "solve + peaks"), (job, "savez", "npz")]


def _timed(module, name, phase):
    time_phase(module, name, phase, PHASES)


SOLVED = []  # when steady_state_study returned


def _time_workers():
    """The PNGs are drawn by forked workers (harness.output.workers) while the job writes its data files:
    "PNGs + files" is the wall time from the solve's end (the workers, started before the solve, have made
    their grids of panels meanwhile) to the last PNG (the end of the ``with`` block)."""
    from harness.output import workers

    enter, leave = workers.Workers.__enter__, workers.Workers.__exit__
    study = job.steady_state_study

    def _study(*a, **k):
        try:
            return study(*a, **k)
        finally:
            SOLVED.append(time.perf_counter())

    def _enter(self):
        self._t0 = time.perf_counter()
        return enter(self)

    def _exit(self, *a):
        try:
            return leave(self, *a)
        finally:
            PHASES["PNGs (workers) + data files"] += time.perf_counter() - max([self._t0, *SOLVED])
    workers.Workers.__enter__, workers.Workers.__exit__ = _enter, _exit
    job.steady_state_study = _study


if __name__ == "__main__":
    argv = sys.argv[1:]
    profile = argv[:1] == ["--cprofile"]
    if profile:
        argv = argv[1:]
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        code = prof.runcall(main, argv)
        PHASES["command"] = time.perf_counter() - t0
        stats = pstats.Stats(prof).stats  # {(file, line, name): (cc, nc, tt, ct, callers)}
        for module, name, phase in FUNCTIONS:
            src = getattr(getattr(getattr(module, name), "__code__", None), "co_filename", "")
            PHASES[phase] = max((v[3] for (f, _, n), v in stats.items() if n == name and f == src), default=0.0)
    else:
        for module, name, phase in FUNCTIONS:
            _timed(module, name, phase)
        _time_workers()
        t0 = time.perf_counter()
        code = main(argv)
        PHASES["command"] = time.perf_counter() - t0
    PHASES["total"] = time.perf_counter() - T0
    print("PHASES", {k: round(v, 1) for k, v in PHASES.items()}, file=sys.stderr)
    sys.exit(code)
