"""Product FMU speed: a 2-s 600 -> 6000 rpm run-up at 20 kHz through fmpy, against the null FMU.

Command: ``OMP_NUM_THREADS=1 python benchmarks/bench_fmu.py [MODEL] [--repeats N]``

First (issue 13), at 50 kHz through fmpy: the native FMU against a null native FMU (the
same FMU compiled with ``-DEVR_NULL_STEP``: interface and input checks, no step), the
native FMU against the pythonfmu FMU, the pythonfmu FMU against its null FMU, and the
native FMU's real-time factor in libcosim (0.5 s at 4400 rpm) at 50 kHz (20 000 ns) and
51.2 kHz (19 531 ns). Then the pythonfmu figures below.

Builds the reducer FMU (:func:`reducer_fmu.fmu_build.build_fmu`, timed) and the null FMU
(``benchmarks/null_fmu``: the same interface, ``do_step`` does nothing) into a temporary
folder. Then, in one fresh interpreter (pythonfmu reuses an already imported slave
module), runs ``fmpy.simulate_fmu`` on each with the same input signal (speed ramp 600 ->
6000 rpm over 2 s, 50 N.m), ``output_interval = 5e-5`` s (40 000 communication steps)
and the same 17 outputs recorded (the null FMU's set), alternating the two FMUs, best of
N runs. A run of one step is subtracted to quote the per-step cost without instantiation
(and, for the reducer, the ~0.1 s modal-model build of its initialisation).

Printed: the ratio reducer/null of the per-step cost (target <= 1.5), the per-step cost
(us) and the real-time factor (wall time / simulated time; < 1 is faster than real
time). Then where the reducer's time goes, on the same inputs in the same interpreter:
``dynamics.step`` alone in a Python loop, the slave's ``do_step`` called directly (no
FMI), and a cProfile of the ``dynamics.step`` loop (tottime per function). The FMI and
fmpy part is the null FMU's per-step cost. No test asserts these numbers.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RATE_HZ = 20_000.0
DURATION_S = 2.0
RPM_START, RPM_END, TORQUE_NM = 600.0, 6000.0, 50.0

_RUN = r'''
import cProfile, io, json, math, pstats, sys, time
import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
reducer, null, rate, duration, repeats = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
rpm0, rpm1, torque = float(sys.argv[6]), float(sys.argv[7]), float(sys.argv[8])
h = 1.0 / rate
rpm = 2.0 * math.pi / 60.0
sig = np.array([(0.0, rpm0 * rpm, torque), (duration, rpm1 * rpm, torque)],
               dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
outputs = [v.name for v in read_model_description(null).modelVariables if v.causality == "output"]
dirs = {f: extract(f) for f in (reducer, null)}

def run(fmu, stop):
    t0 = time.perf_counter()
    res = simulate_fmu(dirs[fmu], start_time=0.0, stop_time=stop, output_interval=h, input=sig,
                       output=outputs)
    return time.perf_counter() - t0, res

run(reducer, h); run(null, h)  # warm-up: imports, file cache
best = {reducer: [math.inf, None], null: [math.inf, None]}
for _ in range(repeats):
    for fmu in (null, reducer):
        dt, res = run(fmu, duration)
        if dt < best[fmu][0]:
            best[fmu] = [dt, res]
one = {f: min(run(f, h)[0] for _ in range(repeats)) for f in (reducer, null)}
steps = {f: len(best[f][1]) - 1 for f in best}
res = best[reducer][1]
out = {"total": {"reducer": best[reducer][0], "null": best[null][0]}, "one_step": {"reducer": one[reducer], "null": one[null]},
       "steps": {"reducer": steps[reducer], "null": steps[null]}, "end_time": float(res["time"][-1]),
       "outputs": len(outputs), "peak_acc": float(max(np.abs(res[n]).max() for n in outputs if n.startswith("housing.")))}

# where the reducer's time goes: the same inputs without FMI
from reducer_fmu import dynamics
from reducer_fmu.fmu_slave import EVReducer
slave = EVReducer(instance_name="bench", resources=str(dirs[reducer]) + "/resources")
n = steps[reducer]
t = np.arange(n) * h
speed = np.interp(t, [0.0, duration], [rpm0 * rpm, rpm1 * rpm])
slave.motor_speed, slave.motor_torque = float(speed[0]), torque
slave.setup_experiment(0.0)
slave.exit_initialization_mode()
dm, x0 = slave._dm, slave._x.copy()
prop = dynamics.propagator(dm, h)

def dyn_loop():
    x = x0
    for s in speed:
        x, y = dynamics.step(dm, prop, x, float(s), torque)

def slave_loop():
    for k in range(n):
        slave.motor_speed = float(speed[k])
        slave.do_step(k * h, h)
        slave.get_real(list(range(11, 28)))

timings = {}
for name, f in (("dynamics_step", dyn_loop), ("slave_do_step_and_get_real", slave_loop)):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
    timings[name] = min(ts) / n
out["in_process_per_step"] = timings
prof = cProfile.Profile()
prof.enable(); dyn_loop(); prof.disable()
stats = pstats.Stats(prof)
rows = []
for (file, line, func), (cc, nc, tt, ct, callers) in stats.stats.items():
    rows.append((tt / n, ct / n, f"{func} ({file.split('/')[-1]}:{line})"))
rows.sort(reverse=True)
out["profile"] = rows[:12]
out["modes"] = dm.n_modes
out["substeps"] = prop.m
print(json.dumps(out))
'''


_RUN_NATIVE = r'''
import json, math, sys, time
import numpy as np
from fmpy import read_model_description, simulate_fmu
fmus = json.loads(sys.argv[1]); rate, duration, repeats = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
h = 1.0 / rate
rpm = 2.0 * math.pi / 60.0
sig = np.array([(0.0, 600 * rpm, 50.0), (duration, 6000 * rpm, 50.0)],
               dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
outputs = [v.name for v in read_model_description(fmus["null_python"]).modelVariables if v.causality == "output"]
def run(f, stop):
    t0 = time.perf_counter()
    res = simulate_fmu(f, start_time=0.0, stop_time=stop, output_interval=h, input=sig, output=outputs)
    return time.perf_counter() - t0, len(res) - 1
for f in fmus.values():
    run(f, h)
best = {k: math.inf for k in fmus}
for _ in range(repeats):
    for k, f in fmus.items():
        best[k] = min(best[k], run(f, duration)[0])
one = {k: min(run(f, h)[0] for _ in range(repeats)) for k, f in fmus.items()}
steps = int(round(duration * rate))
per = {k: (best[k] - one[k]) / (steps - 1) for k in fmus}
# libcosim: native FMU alone, real-time factor (wall / simulated) at 50 kHz and 51.2 kHz
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
rtf = {}
for step_ns in (20000, 19531):
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmus["native_file"], instance_name="r"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ex.real_initial_value(idx, refs["motor_speed"], 4400 * rpm)
    ex.real_initial_value(idx, refs["motor_torque"], 50.0)
    n = int(0.5 / (step_ns * 1e-9))
    t0 = time.perf_counter(); ex.simulate_until(n * step_ns); rtf[step_ns] = (time.perf_counter() - t0) / (n * step_ns * 1e-9)
print(json.dumps({"per": per, "rtf": rtf}))
'''


def native_figures(model, tmp, repeats):
    """Native vs null native, native vs pythonfmu, pythonfmu vs null (fmpy), libcosim real-time factor."""
    import json
    import zipfile

    from build import build_null_fmu

    from reducer_fmu.fmu_build import build_fmu
    from reducer_fmu.fmu_native_build import build_native_fmu
    from reducer_fmu.native_core import FMI_SOURCES, compile_library

    tmp = Path(tmp)
    native = build_native_fmu(model, tmp / "native")
    python = build_fmu(model, tmp / "python")
    null_python = build_null_fmu(tmp / "null")
    null_native = tmp / "null_native"
    with zipfile.ZipFile(native) as z:
        z.extractall(null_native)
    compile_library(null_native / "binaries" / "linux64" / "EVReducer.so", FMI_SOURCES, null_native / "sources",
                    defines=("EVR_NULL_STEP",))
    fmus = {"native": str(native), "null_native": str(null_native), "python": str(python),
            "null_python": str(null_python)}
    arg = json.dumps(dict(fmus, native_file=str(native)))
    proc = subprocess.run([sys.executable, "-c", _RUN_NATIVE, arg, "50000", str(DURATION_S), str(repeats)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        sys.exit(proc.stderr)
    r = json.loads(proc.stdout.strip().splitlines()[-1])  # libcosim may log on stdout first
    per = r["per"]
    print(f"\nnative FMU (fmpy simulate_fmu, {DURATION_S:g} s run-up 600 -> 6000 rpm, 50 kHz, best of {repeats}):")
    for k in ("null_native", "native", "null_python", "python"):
        print(f"  {k:12s} per step {per[k] * 1e6:6.2f} us")
    print(f"  native / null native      {per['native'] / per['null_native']:.2f} (target <= 1.3)")
    print(f"  native / pythonfmu        {per['native'] / per['python']:.2f}")
    print(f"  pythonfmu / null          {per['python'] / per['null_python']:.2f} (target <= 1.5)")
    for ns, v in r["rtf"].items():
        print(f"  libcosim native real-time factor at {1e9 / int(ns) / 1e3:.4g} kHz ({ns} ns): {v:.3f} "
              f"(wall / simulated)")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="reducer FMU vs null FMU in fmpy")
    parser.add_argument("model", nargs="?", default=str(ROOT / "models" / "ev_reducer.toml"))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    import json

    sys.path.insert(0, str(HERE / "null_fmu"))
    from build import build_null_fmu

    from reducer_fmu.fmu_build import build_fmu

    with tempfile.TemporaryDirectory() as tmp:
        native_figures(args.model, tmp, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        stages = []
        reducer = build_fmu(args.model, Path(tmp) / "reducer", progress=stages.append)
        build_s = time.perf_counter() - t0
        null = build_null_fmu(Path(tmp) / "null")
        proc = subprocess.run([sys.executable, "-c", _RUN, str(reducer), str(null), str(RATE_HZ), str(DURATION_S),
                               str(args.repeats), str(RPM_START), str(RPM_END), str(TORQUE_NM)],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            sys.exit(proc.stderr)
        r = json.loads(proc.stdout)

    per = {k: (r["total"][k] - r["one_step"][k]) / (r["steps"][k] - 1) for k in ("reducer", "null")}
    ratio = per["reducer"] / per["null"]
    print(f"reducer FMU build: {build_s:.2f} s ({'; '.join(stages)})")
    print(f"fmpy simulate_fmu, {DURATION_S:g} s run-up {RPM_START:g} -> {RPM_END:g} rpm at {TORQUE_NM:g} N.m, "
          f"{RATE_HZ / 1e3:g} kHz ({r['steps']['reducer']} steps, {r['outputs']} outputs recorded), "
          f"best of {args.repeats}; {r['modes']} modes, {r['substeps']} sub-steps per step; "
          f"reached t = {r['end_time']:g} s, peak housing acceleration {r['peak_acc']:.3g} m/s2")
    for k in ("null", "reducer"):
        print(f"  {k:8s} total {r['total'][k]:.2f} s, instantiate+1 step {r['one_step'][k] * 1e3:.0f} ms, "
              f"per step {per[k] * 1e6:.1f} us, real-time factor {per[k] * RATE_HZ:.2f}")
    print(f"  ratio reducer/null per step: {ratio:.2f} (target <= 1.5: {'met' if ratio <= 1.5 else 'NOT met'})")
    ip = r["in_process_per_step"]
    print("where the reducer's per-step time goes:")
    print(f"  fmpy + FMI + pythonfmu (null FMU per step)      {per['null'] * 1e6:6.1f} us")
    print(f"  dynamics.step in a Python loop                  {ip['dynamics_step'] * 1e6:6.1f} us")
    print(f"  slave do_step + get_real(17), no FMI            {ip['slave_do_step_and_get_real'] * 1e6:6.1f} us")
    print(f"  unexplained (FMU - null - slave)                "
          f"{(per['reducer'] - per['null'] - ip['slave_do_step_and_get_real']) * 1e6:6.1f} us")
    print("  cProfile of the dynamics.step loop (per step; profiling inflates small calls):")
    print("      tottime us  cumtime us  function")
    for tt, ct, name in r["profile"]:
        print(f"      {tt * 1e6:10.2f}  {ct * 1e6:10.2f}  {name}")


if __name__ == "__main__":
    main()
