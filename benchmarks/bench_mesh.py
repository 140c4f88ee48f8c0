"""Cost per communication step of the nonlinear mesh against the linear mesh, in every FMU kind.

Command: ``OMP_NUM_THREADS=1 python benchmarks/bench_mesh.py [MODEL] [--repeats N] [--duration S]``

Builds, into a temporary folder, the pythonfmu FMU (its slave steps in the compiled core),
the same FMU without ``resources/libevr_core.so`` (its slave steps in numpy,
:mod:`reducer_fmu.dynamics.mesh_step`) and the native FMU. Then, in one fresh interpreter,
``fmpy.simulate_fmu`` runs each of the three with ``nonlinear_mesh`` false and true at
3000 rpm, 50 N.m held, at the FMUs' default rate 50 kHz (20 us) for ``--duration`` s,
recording every Real output; the six runs alternate, best of N; a run of one step is
subtracted to quote the per-step cost without instantiation and initialisation. In the same
interpreter, without FMI: :func:`reducer_fmu.dynamics.forced_response.step` (numpy) and the C core's step
through ctypes, each in a Python loop, linear and nonlinear.

Printed: per-step costs (us) and the ratio nonlinear / linear per kind (issue 12's target
<= 3). No test asserts these numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RATE_HZ = 50_000.0
RPM, TORQUE_NM = 3000.0, 50.0
DURATION_S = 0.05
TARGET = 3.0

_RUN = r'''
import json, math, sys, time
import numpy as np
from fmpy import read_model_description, simulate_fmu
dirs, out_file = json.loads(sys.argv[1]), sys.argv[2]
rate, duration, repeats, rpm, torque = (float(a) for a in sys.argv[3:8])
repeats = int(repeats)
h, speed = 1.0 / rate, rpm * 2.0 * math.pi / 60.0
outputs = [v.name for v in read_model_description(dirs["native"]).modelVariables
           if v.causality == "output" and v.type == "Real"]

def run(d, nonlinear, stop):
    t0 = time.perf_counter()
    res = simulate_fmu(d, start_time=0.0, stop_time=stop, output_interval=h, output=outputs,
                       start_values={"motor_speed": speed, "motor_torque": torque, "nonlinear_mesh": nonlinear})
    return time.perf_counter() - t0, res

cases = [(k, nl) for k in dirs for nl in (False, True)]
for k, nl in cases:
    run(dirs[k], nl, h)  # warm-up: imports, file cache, the first load of each library
best, one, end = {}, {}, {}
for _ in range(repeats):
    for k, nl in cases:
        key = f"{k}|{'nonlinear' if nl else 'linear'}"
        dt, res = run(dirs[k], nl, duration)
        best[key] = min(best.get(key, math.inf), dt)
        end[key] = float(res["time"][-1])
        steps = len(res) - 1
        one[key] = min(one.get(key, math.inf), run(dirs[k], nl, h)[0])
per = {k: (best[k] - one[k]) / (steps - 1) for k in best}

# without FMI: numpy's step and the C core's step in a Python loop
from reducer_fmu import dynamics, excitation
from reducer_fmu.fmu.native import binding as native_core, resource as core_resource
from reducer_fmu.model.schema import load_model
res_dir = dirs["python"] + "/resources"
info = json.load(open(res_dir + "/build_info.json"))
model = load_model(res_dir + "/" + info["model_file"])
tables = excitation.load_tables(res_dir + "/" + info["tables_file"])
n = steps
inproc = {}
for mode in ("linear", "nonlinear"):
    dm = dynamics.build_dynamic_model(model, tables, mesh_model=mode)
    prop = dynamics.propagator(dm, h)
    core = native_core.Core(res_dir + "/libevr_core.so", core_resource.write_core_resource(dm))

    def numpy_loop():
        x = dynamics.initial_state(dm, speed, torque)
        for _ in range(n):
            x, y = dynamics.step(dm, prop, x, speed, torque)

    def core_loop():
        core.init(speed, torque)
        for _ in range(n):
            core.step(h, speed, torque)

    for name, f in (("numpy", numpy_loop), ("core", core_loop)):
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
        inproc[f"{name}|{mode}"] = min(ts) / n
    inproc["modes"] = int(dm.n_modes)
    inproc["substeps"] = int(prop.m)
json.dump({"per": per, "total": best, "one_step": one, "steps": steps, "end_time": end, "outputs": len(outputs),
           "in_process": inproc}, open(out_file, "w"))
'''


def build_all(model, tmp: Path) -> dict:
    """The three FMUs extracted in ``tmp``: ``{kind: dir}``."""
    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.fmu.build import build_fmu
    from reducer_fmu.fmu.native_build import build_native_fmu
    from reducer_fmu.model.schema import load_model

    tables = excitation.build_tables(load_model(model))
    files = {"python": build_fmu(model, tmp / "python", tables=tables),
             "native": build_native_fmu(model, tmp / "native", tables=tables)}
    dirs = {}
    for k, f in files.items():
        dirs[k] = tmp / f"{k}_x"
        with zipfile.ZipFile(f) as z:
            z.extractall(dirs[k])
    dirs["python_numpy"] = tmp / "python_numpy_x"  # the slave's numpy path: no compiled core in the FMU
    with zipfile.ZipFile(files["python"]) as z:
        z.extractall(dirs["python_numpy"])
    (dirs["python_numpy"] / "resources" / "libevr_core.so").unlink()
    return {k: str(dirs[k]) for k in ("python_numpy", "python", "native")}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="nonlinear against linear mesh, per FMU kind, in fmpy")
    parser.add_argument("model", nargs="?", default=str(ROOT / "models" / "ev_reducer.toml"))
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--duration", type=float, default=DURATION_S, help="simulated time per run, s")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_mesh_") as tmp:
        tmp = Path(tmp)
        dirs = build_all(args.model, tmp)
        proc = subprocess.run([sys.executable, "-c", _RUN, json.dumps(dirs), str(tmp / "r.json"), str(RATE_HZ),
                               str(args.duration), str(args.repeats), str(RPM), str(TORQUE_NM)],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            sys.exit(f"benchmark interpreter failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
        r = json.loads((tmp / "r.json").read_text())
    per, ip = r["per"], r["in_process"]
    labels = {"python_numpy": "pythonfmu, numpy core", "python": "pythonfmu, compiled core", "native": "native FMU"}
    print(f"fmpy simulate_fmu, {args.duration:g} s at {RPM:g} rpm, {TORQUE_NM:g} N.m, {RATE_HZ / 1e3:g} kHz "
          f"({r['steps']} steps, {r['outputs']} outputs recorded), best of {args.repeats}; {ip['modes']} modes, "
          f"{ip['substeps']} sub-step(s) per step")
    for k, label in labels.items():
        lin, nl = per[f"{k}|linear"], per[f"{k}|nonlinear"]
        verdict = "met" if nl / lin <= TARGET else "NOT met"
        print(f"  {label:26s} linear {lin * 1e6:8.2f} us, nonlinear {nl * 1e6:8.2f} us per step: "
              f"ratio {nl / lin:5.2f} (target <= {TARGET:g}: {verdict}); reached t = "
              f"{r['end_time'][f'{k}|nonlinear']:g} s")
    print("without FMI (Python loop):")
    for k, label in (("numpy", "dynamics.step (numpy)"), ("core", "C core step through ctypes")):
        lin, nl = ip[f"{k}|linear"], ip[f"{k}|nonlinear"]
        print(f"  {label:26s} linear {lin * 1e6:8.2f} us, nonlinear {nl * 1e6:8.2f} us: ratio {nl / lin:5.2f}")


if __name__ == "__main__":
    main()
