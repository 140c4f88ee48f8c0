"""Speed of the two reducer FMUs against null FMUs of their interface, all in one run.

Command: ``OMP_NUM_THREADS=1 python benchmarks/bench_fmu.py [MODEL] [--repeats N] [--duration S]``

Builds, into a temporary folder:

* the native FMU (:func:`reducer_fmu.fmu.native_build.build_native_fmu`) and a **null native
  FMU**: the same FMU with its binary recompiled with ``-DEVR_NULL_STEP`` (same
  modelDescription, resource file, FMI layer and input checks; ``evr_core_step`` returns
  before stepping);
* the pythonfmu FMU (:func:`reducer_fmu.fmu.build.build_fmu`, timed; its slave steps in
  the compiled core) and its **null FMU** (``benchmarks/null_fmu``: pythonfmu, the
  product's inputs and 17 Real outputs, ``do_step`` does nothing).

Then, in one fresh interpreter, ``fmpy.simulate_fmu`` runs each extracted FMU on the same
input (speed ramp 600 -> 6000 rpm over ``--duration`` s, 50 N.m) at the FMUs' default
communication rate, 50 kHz (20 us), recording the same 17 outputs (the null pythonfmu
FMU's set), the four FMUs alternating, best of N. A run of one step is subtracted to quote
the per-step cost without instantiation and initialisation. In the same interpreter, where
the per-step time goes without FMI: the C core's step called through ctypes in a Python
loop, and the pythonfmu slave's ``do_step`` + ``get_real`` called directly.

Then, in another fresh interpreter, the native FMU alone in libcosim (libcosimpy): 0.5 s at
4400 rpm, 50 N.m, at 50 kHz (20 000 ns, the default) and at 51.2 kHz (19 531 ns, the
former rate): real-time factor = wall time / simulated time (< 1: faster than real time).

Printed: per-step costs (us), the ratios native / null native (target <= 1.3), native /
pythonfmu, pythonfmu / null (target <= 1.5), and the libcosim real-time factors. The
results travel from the interpreters as JSON files (libcosim logs on standard output).
No test asserts these numbers.
"""
from __future__ import annotations

import argparse
import json
import os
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
# the run-up's rate = the FMUs' DefaultExperiment step (20 us); libcosim at it and at 51.2 kHz
from harness.runup.settings import DEFAULT_SAMPLE_RATE as RATE_HZ  # noqa: E402
DURATION_S = 2.0
RPM_START, RPM_END, TORQUE_NM = 600.0, 6000.0, 50.0
LIBCOSIM_STEPS_NS = (round(1e9 / RATE_HZ), 19_531)
LIBCOSIM_SIMULATED_S, LIBCOSIM_RPM = 0.5, 4400.0
TARGETS = {"native_vs_null": 1.3, "python_vs_null": 1.5}

_FMPY_RUN = r'''
import json, math, sys, time
import numpy as np
from fmpy import read_model_description, simulate_fmu
dirs, out_file = json.loads(sys.argv[1]), sys.argv[2]
rate, duration, repeats, rpm0, rpm1, torque = (float(a) for a in sys.argv[3:9])
repeats = int(repeats)
h = 1.0 / rate
rpm = 2.0 * math.pi / 60.0
sig = np.array([(0.0, rpm0 * rpm, torque), (duration, rpm1 * rpm, torque)],
               dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
outputs = [v.name for v in read_model_description(dirs["null_python"]).modelVariables if v.causality == "output"]

def run(d, stop):
    t0 = time.perf_counter()
    res = simulate_fmu(d, start_time=0.0, stop_time=stop, output_interval=h, input=sig, output=outputs)
    return time.perf_counter() - t0, res

for d in dirs.values():
    run(d, h)  # warm-up: imports, file cache, the first load of each library
best = {k: math.inf for k in dirs}
end = {}
for _ in range(repeats):
    for k, d in dirs.items():
        dt, res = run(d, duration)
        best[k] = min(best[k], dt)
        end[k] = float(res["time"][-1])
        steps = len(res) - 1
one = {k: min(run(d, h)[0] for _ in range(repeats)) for k, d in dirs.items()}
per = {k: (best[k] - one[k]) / (steps - 1) for k in dirs}

# where the time goes without FMI: the C core through ctypes, the pythonfmu slave directly
from reducer_fmu.fmu.native import binding as native_core, resource as core_resource
from reducer_fmu.fmu.slave import EVReducer
n = steps
speed = np.interp(np.arange(n) * h, [0.0, duration], [rpm0 * rpm, rpm1 * rpm])
slave = EVReducer(instance_name="bench", resources=dirs["python"] + "/resources")
slave.motor_speed, slave.motor_torque = float(speed[0]), torque
slave.setup_experiment(0.0)
slave.exit_initialization_mode()
core_lib = dirs["python"] + "/resources/libevr_core.so"
core = native_core.Core(core_lib, core_resource.write_core_resource(slave._dm))
out_vrs = [v.valueReference for v in read_model_description(dirs["python"]).modelVariables if v.name in outputs]

def core_loop():
    core.init(float(speed[0]), torque)
    for s in speed:
        core.step(h, float(s), torque)

def slave_loop():
    for k in range(n):
        slave.motor_speed = float(speed[k])
        slave.do_step(k * h, h)
        slave.get_real(out_vrs)

inproc = {}
for name, f in (("core_step_ctypes", core_loop), ("slave_do_step_get_real", slave_loop)):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
    inproc[name] = min(ts) / n
json.dump({"per": per, "total": best, "one_step": one, "steps": steps, "end_time": end, "outputs": len(outputs),
           "in_process": inproc, "modes": int(slave._dm.n_modes)}, open(out_file, "w"))
'''

_LIBCOSIM_RUN = r'''
import json, math, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimSlave import CosimLocalSlave
fmu, out_file, seconds, rpm_value, torque = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
steps_ns, repeats = json.loads(sys.argv[6]), int(sys.argv[7])
log_output_level(CosimLogLevel.WARNING)
rtf = {}
for step_ns in steps_ns:
    best = math.inf
    for _ in range(repeats):
        ex = CosimExecution.from_step_size(step_size=step_ns)
        idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="reducer"))
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
        ex.real_initial_value(idx, refs["motor_speed"], rpm_value * 2.0 * math.pi / 60.0)
        ex.real_initial_value(idx, refs["motor_torque"], torque)
        n = int(round(seconds / (step_ns * 1e-9)))
        t0 = time.perf_counter()
        ok = ex.simulate_until(n * step_ns)
        best = min(best, (time.perf_counter() - t0) / (n * step_ns * 1e-9))
        assert ok, f"libcosim failed at {step_ns} ns"
    rtf[str(step_ns)] = best
json.dump(rtf, open(out_file, "w"))
'''


def _run(script: str, *args) -> None:
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        sys.exit(f"benchmark interpreter failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")


def build_all(model, tmp: Path) -> tuple[dict, dict]:
    """The four FMUs extracted in ``tmp`` (``{kind: dir}``) and the build times (s)."""
    sys.path.insert(0, str(HERE / "null_fmu"))
    from build import build_null_fmu

    from reducer_fmu.fmu.build import build_fmu
    from reducer_fmu.fmu.native_build import build_native_fmu
    from reducer_fmu.fmu.native.binding import FMI_SOURCES, compile_library

    times = {}
    t0 = time.perf_counter()
    files = {"python": build_fmu(model, tmp / "python")}
    times["pythonfmu FMU"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    files["native"] = build_native_fmu(model, tmp / "native")
    times["native FMU"] = time.perf_counter() - t0
    files["null_python"] = build_null_fmu(tmp / "null_python")
    dirs = {}
    for k, f in files.items():
        dirs[k] = tmp / f"{k}_x"
        with zipfile.ZipFile(f) as z:
            z.extractall(dirs[k])
    dirs["null_native"] = tmp / "null_native_x"
    with zipfile.ZipFile(files["native"]) as z:
        z.extractall(dirs["null_native"])
    compile_library(dirs["null_native"] / "binaries" / "linux64" / "EVReducer.so", FMI_SOURCES,
                    dirs["null_native"] / "sources", defines=("EVR_NULL_STEP",))
    order = ("null_native", "native", "null_python", "python")
    return {k: str(dirs[k]) for k in order}, dict(times, native_file=str(files["native"]))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="the reducer FMUs against null FMUs in fmpy, and in libcosim")
    parser.add_argument("model", nargs="?", default=str(ROOT / "models" / "ev_reducer.toml"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=DURATION_S, help="fmpy run-up duration, s")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        tmp = Path(tmp)
        dirs, built = build_all(args.model, tmp)
        native_file = built.pop("native_file")
        _run(_FMPY_RUN, json.dumps(dirs), tmp / "fmpy.json", RATE_HZ, args.duration, args.repeats, RPM_START,
             RPM_END, TORQUE_NM)
        r = json.loads((tmp / "fmpy.json").read_text())
        _run(_LIBCOSIM_RUN, native_file, tmp / "libcosim.json", LIBCOSIM_SIMULATED_S, LIBCOSIM_RPM, TORQUE_NM,
             json.dumps(LIBCOSIM_STEPS_NS), args.repeats)
        rtf = json.loads((tmp / "libcosim.json").read_text())

    per = r["per"]
    ratios = {"native_vs_null": per["native"] / per["null_native"], "native_vs_python": per["native"] / per["python"],
              "python_vs_null": per["python"] / per["null_python"]}

    def verdict(key):
        return f"target <= {TARGETS[key]:g}: {'met' if ratios[key] <= TARGETS[key] else 'NOT met'}"

    print(f"builds: {', '.join(f'{k} {v:.2f} s' for k, v in built.items())}")
    print(f"fmpy simulate_fmu, {args.duration:g} s run-up {RPM_START:g} -> {RPM_END:g} rpm at {TORQUE_NM:g} N.m, "
          f"{RATE_HZ / 1e3:g} kHz ({r['steps']} steps, {r['outputs']} outputs recorded), best of {args.repeats}; "
          f"{r['modes']} modes")
    for k in dirs:
        print(f"  {k:12s} total {r['total'][k]:6.2f} s, instantiate + 1 step {r['one_step'][k] * 1e3:5.0f} ms, "
              f"per step {per[k] * 1e6:6.2f} us (real-time factor {per[k] * RATE_HZ:.2f}), "
              f"reached t = {r['end_time'][k]:g} s")
    print(f"  native / null native   {ratios['native_vs_null']:.3f} ({verdict('native_vs_null')})")
    print(f"  native / pythonfmu     {ratios['native_vs_python']:.3f}")
    print(f"  pythonfmu / null       {ratios['python_vs_null']:.3f} ({verdict('python_vs_null')})")
    ip = r["in_process"]
    print("where the per-step time goes, without FMI:")
    print(f"  C core step through ctypes, Python loop       {ip['core_step_ctypes'] * 1e6:6.2f} us")
    print(f"  pythonfmu slave do_step + get_real, no FMI    {ip['slave_do_step_get_real'] * 1e6:6.2f} us")
    print(f"  fmpy + FMI + pythonfmu (null pythonfmu FMU)   {per['null_python'] * 1e6:6.2f} us")
    print(f"  fmpy + FMI (null native FMU)                  {per['null_native'] * 1e6:6.2f} us")
    print(f"libcosim, native FMU alone, {LIBCOSIM_SIMULATED_S:g} s at {LIBCOSIM_RPM:g} rpm, best of {args.repeats}:")
    for ns in LIBCOSIM_STEPS_NS:
        print(f"  {1e9 / ns / 1e3:.4g} kHz ({ns} ns): real-time factor {rtf[str(ns)]:.3f} (wall / simulated)")


if __name__ == "__main__":
    main()
