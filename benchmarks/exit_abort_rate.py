"""How many of N runs of the exit reproducer host abort, with or without the exit guard.

usage: ``python benchmarks/exit_abort_rate.py FMU [--runs N] [--jobs 2] [--no-guard]
[--stop-time 0.002]``

Runs ``examples/lowlevel_host.py`` on the pythonfmu FMU ``FMU`` exactly as
``tests/test_fmu_exit.py`` does (bad samples alternating nan_torque / neg_speed, two hosts at a
time) and prints the exit codes' counts and the abort rate. ``--no-guard`` sets
``REDUCER_FMU_NO_EXIT_GUARD=1``: the host then runs into pythonfmu 0.7.0's exit fault
(docs/fmu.md, "The exit bug"); the rate is what sizes the test's number of hosts.
"""
from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HOST = ROOT / "examples" / "lowlevel_host.py"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("fmu")
    p.add_argument("--runs", type=int, default=60)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--no-guard", action="store_true")
    p.add_argument("--stop-time", default="0.002")
    args = p.parse_args(argv)
    env = dict(os.environ)
    if args.no_guard:
        env["REDUCER_FMU_NO_EXIT_GUARD"] = "1"
    cases = [("nan_torque", "neg_speed")[k % 2] for k in range(args.runs)]

    def host(bad):
        return subprocess.run([sys.executable, str(HOST), args.fmu, "--bad", bad, "--stop-time", args.stop_time],
                              capture_output=True, text=True, env=env, cwd=ROOT).returncode

    t0, r0 = time.time(), os.times()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        codes = list(pool.map(host, cases))
    r1 = os.times()
    aborts = sum(c in (-6, 134) for c in codes)
    print(f"guard {'off' if args.no_guard else 'on'}: {aborts} aborts of {args.runs} "
          f"({100.0 * aborts / args.runs:.0f} %); exit codes {dict(collections.Counter(codes))}; "
          f"{time.time() - t0:.0f} s wall, {r1.children_user + r1.children_system - r0.children_user - r0.children_system:.1f} "
          f"CPU-s; load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
