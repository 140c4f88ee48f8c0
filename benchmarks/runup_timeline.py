"""The main job's timeline: which process does what when, with each piece's wall and CPU time.

Command: ``python benchmarks/runup_timeline.py runup models/ev_reducer.toml --out DIR --quiet``
(any ``reducer`` arguments; the command runs unchanged). It wraps the main process' phases
(model, FMU cache, modal model, ramp, simulation, analysis and its order tracking, order map and
Campbell pieces, the figures' submission, the result files, the UFF files, waiting for the
workers, the report) and every piece a forked worker
runs (:mod:`harness.output.workers`: the excitation figures, the steady-state reference, each
PNG) with wall-clock and CPU timers (``time.process_time``: that process' own CPU), and prints,
on standard error at the end, one line per piece sorted by start: process, start and end (s
from the command's start), wall, CPU, name; then the CPU of each process and the critical
path's end (the main process' last piece). A piece whose wall is much above its CPU waited for
a core (load) or for another process (``workers.wait``). ``--json FILE`` first also writes the
rows. Figures: benchmarks/README.md ("The main job's timeline").
"""
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

T0 = time.perf_counter()
import harness.orders.spectra as spectra  # noqa: E402
import harness.output.workers as workers  # noqa: E402
import harness.runup.analysis as analysis  # noqa: E402
import harness.runup.job as job  # noqa: E402
import harness.runup.report as report  # noqa: E402
from harness.cli import main  # noqa: E402

ROWS = []  # main process: (pid, start, end, cpu, name)
LOG = os.environ.get("RUNUP_TIMELINE_LOG") or f"/tmp/runup_timeline_{os.getpid()}.jsonl"
MAIN = os.getpid()


def _record(name, t_start, c_start):
    row = {"pid": os.getpid(), "start": t_start - T0, "end": time.perf_counter() - T0,
           "cpu": time.process_time() - c_start, "name": name}
    if os.getpid() == MAIN:
        ROWS.append(row)
    else:  # a worker: one line appended per piece (O_APPEND: whole lines)
        with open(LOG, "a") as f:
            f.write(json.dumps(row) + "\n")


def _wrap(module, name, label=None):
    f = getattr(module, name)

    def wrapper(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return f(*a, **k)
        finally:
            _record(label or name, t, c)
    setattr(module, name, wrapper)


def _piece_name(function, args):
    name = getattr(function, "__name__", str(function))
    if name == "order_plot" and args:  # report.order_plot("plot_order_cuts", path, ...)
        return f"{args[0]} {Path(str(args[1])).name}"
    return name


_call = workers._call


def _timed_call(function, args, kwargs):
    t, c = time.perf_counter(), time.process_time()
    try:
        return _call(function, args, kwargs)
    finally:
        _record(_piece_name(function, args), t, c)


if __name__ == "__main__":
    argv = sys.argv[1:]
    out_json = None
    if argv[:1] == ["--json"]:
        out_json, argv = argv[1], argv[2:]
    if os.path.exists(LOG):
        os.remove(LOG)
    workers._call = _timed_call  # the forked workers inherit it
    for module, name in [(job, "model_and_fmu"), (job, "_build"), (job, "fmu_dynamic_model"), (job, "_ramp"),
                         (job, "simulate"), (job, "analyse"), (job, "write_result_files"),
                         (report, "write_plots"), (report, "write_uff"), (report, "write_report"),
                         (workers.Workers, "wait")]:
        _wrap(module, name, f"{name} (submit)" if name == "write_plots" else None)
    # inside the analysis (nested rows: their time is also in "analyse")
    for module, name in [(spectra, "track_orders"), (spectra, "order_map"), (analysis, "campbell"),
                         (analysis, "sensor_band")]:
        _wrap(module, name, f"  analyse: {name}")
    load0 = os.getloadavg()
    c0 = time.process_time()
    ROWS.append({"pid": MAIN, "start": 0.0, "end": time.perf_counter() - T0, "cpu": time.process_time(),
                 "name": "imports"})
    code = main(argv)
    total = time.perf_counter() - T0
    ROWS.append({"pid": MAIN, "start": 0.0, "end": total, "cpu": time.process_time(), "name": "main process, all"})
    rows = list(ROWS)
    if os.path.exists(LOG):
        rows += [json.loads(line) for line in Path(LOG).read_text().splitlines() if line.strip()]
        os.remove(LOG)
    rows.sort(key=lambda r: (r["start"], -r["end"]))
    tags = {MAIN: "main"}
    for r in rows:
        tags.setdefault(r["pid"], f"worker {len(tags)}")
    children = os.times()
    err = sys.stderr
    print(f"TIMELINE load average at start {load0[0]:.2f}, at end {os.getloadavg()[0]:.2f}", file=err)
    print(f"{'process':9s} {'start':>7s} {'end':>7s} {'wall':>6s} {'CPU':>6s}  piece", file=err)
    for r in rows:
        print(f"{tags[r['pid']]:9s} {r['start']:7.2f} {r['end']:7.2f} {r['end'] - r['start']:6.2f} {r['cpu']:6.2f}  "
              f"{r['name']}", file=err)
    per = {}
    for r in rows:
        if r["pid"] != MAIN:
            per[tags[r["pid"]]] = per.get(tags[r["pid"]], 0.0) + r["cpu"]
    print("CPU per process (s): main %.2f, " % (children.user + children.system)
          + ", ".join(f"{k} {v:.2f} (its pieces)" for k, v in per.items())
          + f"; children reaped {children.children_user + children.children_system:.2f}", file=err)
    print(f"wall {total:.2f} s", file=err)
    if out_json:
        Path(out_json).write_text(json.dumps({"load": load0, "rows": rows, "tags": {str(k): v for k, v in tags.items()}},
                                             indent=1))
    sys.exit(code)
