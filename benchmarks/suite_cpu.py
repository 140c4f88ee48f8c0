"""CPU time of the test suite per test, per file and per tier (issue 24, suite part).

A pytest plugin and its report in one file. Run the suite with it, then summarise::

    SUITE_CPU_OUT=/tmp/cpu PYTHONPATH=benchmarks python -m pytest -n 2 -q -p suite_cpu
    python benchmarks/suite_cpu.py /tmp/cpu [--top 30]

Each process (the xdist workers, or the one process without ``-n``) writes one TSV line per
test: node id, ``slow`` marker (1/0), CPU seconds (user + system of the process and of the
children it waited for: hosts, compilers, spawned workers), wall seconds. The hook wraps the
whole protocol of a test, setup and teardown included, so a session or module fixture's cost
lands on its first user. The xdist controller's own CPU (collection, scheduling) is not in the
lines: the report prints their sum, to be set against `/usr/bin/time` of the whole command.
"""
from __future__ import annotations

import argparse
import os
import resource
import time
from collections import defaultdict
from pathlib import Path

import pytest


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    out = os.environ.get("SUITE_CPU_OUT")
    cpu0, wall0 = _cpu_s(), time.perf_counter()
    yield
    if not out:
        return
    slow = 1 if item.get_closest_marker("slow") else 0
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    Path(out).mkdir(parents=True, exist_ok=True)
    with open(Path(out) / f"{worker}.tsv", "a", encoding="utf-8") as f:
        f.write(f"{item.nodeid}\t{slow}\t{_cpu_s() - cpu0:.3f}\t{time.perf_counter() - wall0:.3f}\n")


def read_lines(folder: Path) -> list[tuple[str, bool, float, float]]:
    """Every recorded test as (node id, slow, CPU s, wall s)."""
    rows = []
    for path in sorted(Path(folder).glob("*.tsv")):
        for line in path.read_text(encoding="utf-8").splitlines():
            node, slow, cpu, wall = line.split("\t")
            rows.append((node, slow == "1", float(cpu), float(wall)))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the SUITE_CPU_OUT folder of a run")
    parser.add_argument("--top", type=int, default=30, help="how many tests and files to list")
    args = parser.parse_args(argv)
    rows = read_lines(args.folder)
    if not rows:
        raise SystemExit(f"no suite_cpu lines in {args.folder}")
    total = sum(r[2] for r in rows)
    quick = sum(r[2] for r in rows if not r[1])
    print(f"{len(rows)} tests: {total:.1f} CPU-s in all ({total / 60:.2f} CPU-min); "
          f"quick tier ({sum(not r[1] for r in rows)} tests) {quick:.1f} CPU-s, "
          f"slow ({sum(r[1] for r in rows)} tests) {total - quick:.1f} CPU-s")
    by_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
    for node, slow, cpu, _ in rows:
        by_file[node.split("::")[0]][1 if slow else 0] += cpu
    print(f"\nfiles by CPU-s (quick + slow), top {args.top}:")
    for name, (q, s) in sorted(by_file.items(), key=lambda kv: -sum(kv[1]))[: args.top]:
        print(f"  {q + s:7.1f}  ({q:6.1f} + {s:6.1f})  {name}")
    print(f"\ntests by CPU-s, top {args.top}:")
    for node, slow, cpu, wall in sorted(rows, key=lambda r: -r[2])[: args.top]:
        print(f"  {cpu:7.1f}  wall {wall:6.1f}  {'slow ' if slow else 'quick'}  {node}")


if __name__ == "__main__":
    main()
