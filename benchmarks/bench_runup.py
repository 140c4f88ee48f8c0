"""The main job's cost in one run: its split, the host loop's per-step cost against a null FMU, output size, memory.

Command: ``OMP_NUM_THREADS=1 python benchmarks/bench_runup.py [MODEL] [--rpm-from R --rpm-to R] [--steps N]``

1. **Per-step cost** through the jobs' host loop (:func:`harness.runup.simulation.simulate`,
   :mod:`harness.runup.host_loop`): the native FMU, a **null native FMU** (the same FMU with its
   binary recompiled with ``-DEVR_NULL_STEP``: same modelDescription, FMI layer, input checks
   and output copy, ``evr_core_step`` returns before stepping) and the pythonfmu FMU (and the
   two native ones again through the Python loop the compiled one replaces, and the native one
   through ``fmpy.simulate_fmu``, the host before), each on
   the run-up's input at 50 kHz for ``--steps`` steps, each in a fresh process, alternating,
   best of ``--repeats``, timed from the first to the last step (instantiation and
   initialisation left out).
   The null FMU is the floor of the loop (Python + ctypes + FMI); native - null is the step.
2. **The main job** (``reducer runup MODEL --out TMP --quiet``, the default options, or the
   given speed range) under ``/usr/bin/time -v``: wall time, the job's own split from
   resonances.json (FMU build, simulation, analysis, files = plots + result files + report),
   peak memory (maximum resident set) and the size of everything it wrote.

The load average (``os.getloadavg``) is printed before and after. No test asserts these numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RATE_HZ = 50000.0


def null_native(native_fmu: Path, tmp: Path) -> Path:
    """The native FMU with its binary recompiled with ``-DEVR_NULL_STEP``, zipped again."""
    from reducer_fmu.fmu.native.binding import FMI_SOURCES, compile_library

    d = tmp / "null_native"
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(d)
    compile_library(d / "binaries" / "linux64" / "EVReducer.so", FMI_SOURCES, d / "sources", defines=("EVR_NULL_STEP",))
    out = tmp / "null_native.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(d.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(d).as_posix())
    return out


def _loop_cost(fmu_path: str, steps: int, outputs, python_loop: bool = False) -> float:
    """Seconds per step of :func:`harness.runup.host_loop.run_fmu` on ``fmu_path``, from the first to
    the last step (instantiation, initialisation and extraction left out); ``python_loop``: the
    Python loop the compiled one replaces."""
    from harness.runup import host_loop
    from harness.runup.host_loop import run_fmu
    from harness.runup.ramp import input_signal

    if python_loop:
        host_loop._C_LOOP[:] = [None, None]

    duration = steps / RATE_HZ
    sig = input_signal(2400.0, 2400.0 + 600.0 * duration, duration, 50.0, RATE_HZ)
    marks = []
    run_fmu(fmu_path, sig["motor_speed"], sig["motor_torque"], 1.0 / RATE_HZ, outputs,
            progress=lambda t, stop: marks.append((t, time.perf_counter())))
    (t0, w0), (t1, w1) = marks[0], marks[-1]
    return (w1 - w0) / ((t1 - t0) * RATE_HZ)


def _fmpy_cost(fmu_path: str, steps: int, outputs) -> float:
    """Seconds per step of ``fmpy.simulate_fmu`` (the jobs' host before issue 24) on the same input,
    from the first to the last step."""
    from fmpy import simulate_fmu

    from harness.runup.ramp import input_signal

    duration = steps / RATE_HZ
    sig = input_signal(2400.0, 2400.0 + 600.0 * duration, duration, 50.0, RATE_HZ)
    marks = []

    def mark(t, recorder):
        marks.append((t, time.perf_counter()))
        return True

    simulate_fmu(fmu_path, stop_time=duration, output_interval=1.0 / RATE_HZ, input=sig, output=list(outputs),
                 step_finished=mark)
    (t0, w0), (t1, w1) = marks[0], marks[-1]
    return (w1 - w0) / ((t1 - t0) * RATE_HZ)


def per_step(fmus: dict, model, steps: int, repeats: int) -> dict:
    """Best-of-``repeats`` cost per step (s) of each FMU through the jobs' host loop, each run in a
    fresh process (a pythonfmu FMU must not share the module cache of a builder)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from harness.runup.ramp import model_channels
    from harness.runup.simulation import fmu_outputs

    outputs = [n for n in fmu_outputs(model_channels(model)) if n != "motor_speed"]
    best = {k: float("inf") for k in fmus}
    ctx = multiprocessing.get_context("spawn")
    for _ in range(repeats):
        for k, f in fmus.items():
            with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
                job = (_fmpy_cost, str(f), steps, outputs) if k.endswith("simulate_fmu") else \
                    (_loop_cost, str(f), steps, outputs, k.endswith("Python loop"))
                best[k] = min(best[k], pool.submit(*job).result())
    return best


def main_job(model_path: str, extra: list[str], tmp: Path) -> dict:
    out = tmp / "runup"
    cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "harness.cli", "runup", model_path, "--out", str(out),
           "--quiet", *extra]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"the main job failed (exit {p.returncode}):\n{p.stderr[-4000:]}")
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1)) * 1024
    # user + system of the job and its workers (the figure that compares across loads on a shared machine)
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([\d.]+)", p.stderr).group(1)) for k in ("User", "System"))
    s = json.loads((out / "resonances.json").read_text())
    files = {f.relative_to(out).as_posix(): f.stat().st_size for f in out.rglob("*") if f.is_file()}
    return {"wall": wall, "cpu": cpu, "rss": rss, "summary": s, "files": files, "command": " ".join(cmd[2:])}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="the main job's split, per-step cost, output size and memory")
    parser.add_argument("model", nargs="?", default=str(ROOT / "models" / "ev_reducer.toml"))
    parser.add_argument("--rpm-from", type=float, default=None)
    parser.add_argument("--rpm-to", type=float, default=None)
    parser.add_argument("--steps", type=int, default=20000, help="steps of the per-step measurement")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-job", action="store_true", help="the per-step measurement only")
    args = parser.parse_args(argv)

    from harness.runup.fmu_cache import cached_fmu
    from reducer_fmu.model.schema import load_model

    load0 = os.getloadavg()
    model = load_model(args.model)
    with tempfile.TemporaryDirectory(prefix="bench_runup_") as tmp:
        tmp = Path(tmp)
        fmus = {"native": cached_fmu(args.model, kind="native", quiet=True)}
        null = null_native(fmus["native"], tmp)
        fmus = {"null native": null, **fmus, "pythonfmu": cached_fmu(args.model, kind="python", quiet=True),
                "null native, Python loop": null, "native, Python loop": fmus["native"],
                "native, fmpy simulate_fmu": fmus["native"]}
        cost = per_step(fmus, model, args.steps, args.repeats)
        job = None
        if not args.no_job:
            extra = [*(["--rpm-from", f"{args.rpm_from:g}"] if args.rpm_from else []),
                     *(["--rpm-to", f"{args.rpm_to:g}"] if args.rpm_to else [])]
            job = main_job(args.model, extra, tmp)
        shutil.rmtree(tmp / "null_native", ignore_errors=True)
    load1 = os.getloadavg()

    print(f"load average at the start {load0[0]:.1f} (1 min), {load0[1]:.1f} (5 min); at the end {load1[0]:.1f}")
    print(f"host loop (harness.runup.host_loop), {args.steps} steps at {RATE_HZ / 1e3:g} kHz, best of {args.repeats}:")
    floor = cost["null native"]
    for k, c in cost.items():
        print(f"  {k:26s} {c * 1e6:7.2f} us/step  ({c / floor:5.2f} x the null native FMU)")
    print(f"  native step alone (native - null) {1e6 * (cost['native'] - floor):.2f} us; "
          f"pythonfmu / native {cost['pythonfmu'] / cost['native']:.2f}")
    if job is None:
        return
    s = job["summary"]
    n_steps = int(round(s["duration_s"] * s["sample_rate_hz"]))
    print(f"main job: {job['command']}")
    print(f"  ramp {s['rpm_from']:g} -> {s['rpm_to']:g} rpm, {s['ramp']}, {s['duration_s']:.2f} s, {n_steps} steps")
    rest = job["wall"] - sum(s[k] for k in ("fmu_build_seconds", "simulation_seconds", "analysis_seconds",
                                            "files_seconds"))
    print(f"  wall {job['wall']:.1f} s: FMU build {s['fmu_build_seconds']:.1f} s, simulation "
          f"{s['simulation_seconds']:.1f} s ({1e6 * s['simulation_seconds'] / n_steps:.1f} us/step), analysis "
          f"{s['analysis_seconds']:.1f} s, files {s['files_seconds']:.1f} s (plots, result files, report), "
          f"the rest (start-up, model, the FMU's modal model, the ramp) {rest:.1f} s; CPU (user + system, "
          f"with the workers) {job['cpu']:.1f} s")
    total = sum(job["files"].values())
    top = sorted(job["files"].items(), key=lambda kv: -kv[1])[:5]
    print(f"  output {total / 1e6:.1f} MB in {len(job['files'])} files ("
          + ", ".join(f"{n} {b / 1e6:.1f} MB" for n, b in top) + ")")
    print(f"  peak memory {job['rss'] / 1e9:.2f} GB (maximum resident set)")
    worst = next(x for x in s["orders"] if x["order"] == s["order"])["steady_state_comparison"]
    print(f"  order {s['order']:g}: {worst['n_peaks_matched']} peaks against the steady state, largest difference "
          f"{100 * (worst['worst_ratio'] - 1):+.2f} %")


if __name__ == "__main__":
    main()
