"""A low-level fmpy host for the reducer FMU: the calls a co-simulation master makes, one by one.

    python examples/fmpy_host.py dist/EVReducer.fmu --rpm-from 1000 --rpm-to 3000 --duration 0.5 \
        --out results/host.csv

What it shows, beyond ``fmpy.simulate_fmu``:

* the FMU's log messages reach the host (a logger callback prints them with their status);
* every call's status is checked: ``fmi2Discard`` (an input the model cannot take, e.g. a
  speed above the excitation tables; see README "The FMU") stops the run with the FMU's own
  message instead of silently (``simulate_fmu`` would return a shortened result);
* the last communication point is checked against the stop time;
* the instance is terminated and freed before the process ends.

``--bad-speed-at T`` sets the speed above the tables' top speed from time T on, to see the
discard handling. Exit status: 0 completed, 1 stopped early (discard or error).
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
RPM = 2.0 * math.pi / 60.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("fmu", nargs="?", default="dist/EVReducer.fmu", help="the FMU (python build_fmu.py makes it)")
    p.add_argument("--rpm-from", type=float, default=1000.0)
    p.add_argument("--rpm-to", type=float, default=3000.0)
    p.add_argument("--torque", type=float, default=50.0, help="N.m")
    p.add_argument("--duration", type=float, default=0.5, help="s")
    p.add_argument("--step", type=float, default=2e-5,
                   help="communication step, s (default 2e-5, the FMU's DefaultExperiment: 50 kHz, 20 000 ns)")
    p.add_argument("--out", default="results/host.csv", help="CSV of time, speed and the outputs")
    p.add_argument("--bad-speed-at", type=float, default=None, help="from this time on, a speed above the tables")
    a = p.parse_args(argv)
    if not os.path.exists(a.fmu):
        print(f"{a.fmu}: no such FMU; build it with: python build_fmu.py", file=sys.stderr)
        return 2

    md = read_model_description(a.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    # the Real outputs (the Integer ones, status and refused_steps, say what the status checks say)
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzipped = extract(a.fmu)

    def log(env, instance, status, category, message):
        print(f"[FMU {STATUS.get(status, status)}] {message.decode(errors='replace')}", file=sys.stderr)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)  # keep a reference: the FMU calls it later
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="reducer")
    n = int(round(a.duration / a.step))
    t = np.arange(n + 1) * a.step
    speed = (a.rpm_from + (a.rpm_to - a.rpm_from) * t / a.duration) * RPM
    if a.bad_speed_at is not None:
        speed[t >= a.bad_speed_at] = 20000.0 * RPM
    rows, status, t_last = [], 0, 0.0
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    try:
        fmu.setupExperiment(startTime=0.0, stopTime=a.duration)
        fmu.enterInitializationMode()
        fmu.setReal([vr["motor_speed"], vr["motor_torque"]], [float(speed[0]), a.torque])
        fmu.exitInitializationMode()
        out_vr = [vr[o] for o in outputs]
        for k in range(n):
            fmu.setReal([vr["motor_speed"], vr["motor_torque"]], [float(speed[k]), a.torque])
            try:
                fmu.doStep(t[k], a.step)
            except FMICallException as exc:  # fmpy raises for Discard, Error and Fatal
                status = int(exc.status)
                print(f"fmi2DoStep at t = {t[k]:.6g} s returned {STATUS.get(status, status)}: stopping "
                      f"(the FMU's message is above)", file=sys.stderr)
                break
            t_last = t[k + 1]
            rows.append([t_last, speed[k], *fmu.getReal(out_vr)])
        fmu.terminate()
    finally:
        fmu.freeInstance()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    np.savetxt(a.out, np.array(rows).reshape(-1, 2 + len(outputs)), delimiter=",",
               header=",".join(["time", "motor_speed_input", *outputs]), comments="")
    complete = status == 0 and abs(t_last - a.duration) <= 0.5 * a.step
    print(f"{'completed' if complete else 'STOPPED EARLY'}: last time {t_last:.6g} s of {a.duration:.6g} s, "
          f"{len(rows)} rows -> {a.out}")
    return 0 if complete else 1


if __name__ == "__main__":
    sys.exit(main())  # a normal exit: the FMU guards pythonfmu's exit path itself (docs/fmu.md)
