"""`reducer doe ...` with timers around its phases: prepare, runs, batch checks, contributions, charts.

Command: ``/usr/bin/time -v python benchmarks/doe_phases.py doe MODEL --rpm 4400 --workers 2 --out DIR``
(any ``reducer`` arguments). Prints ``PHASES {...}`` (wall seconds per phase) on standard error
at the end; the command itself runs unchanged. Figures: benchmarks/README.md (issue 24).
Since ``reducer doe`` prints its own phase split (:mod:`harness.doe.phases`) this script is for
the code before it; with the current code the Pareto/Sobol PNGs are drawn in the analysis
processes (inside "contributions"), and "charts" is the contribution map alone.
"""
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import harness.doe.adaptive as adaptive  # noqa: E402
import harness.doe.job as job  # noqa: E402
import harness.doe.plots as plots  # noqa: E402
import harness.doe.records as records  # noqa: E402
import harness.doe.report as report  # noqa: E402

from timing import time_phase  # noqa: E402  (benchmarks/timing.py)

PHASES = defaultdict(float)


def _timed(module, name, phase):
    time_phase(module, name, phase, PHASES)


_timed(job, "prepare_study", "prepare")
_timed(records, "run_study", "runs")
_timed(adaptive, "batch_check", "batch_checks")
_timed(report, "analyse", "contributions")
_timed(plots, "plot_pareto_charts", "charts")
_timed(plots, "plot_contribution_map", "charts")

if __name__ == "__main__":  # spawned analysis processes import this module again: run nothing there
    from harness.cli import main

    t0 = time.perf_counter()
    code = main(sys.argv[1:])
    PHASES["total"] = time.perf_counter() - t0
    print("PHASES", {k: round(v, 1) for k, v in PHASES.items()}, file=sys.stderr)
    sys.exit(code)
