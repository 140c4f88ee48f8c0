"""A hand-written fmpy host, as an integration engineer writes one: low-level FMI 2.0 calls,
logging on, a few bad input samples in the middle of the run, then terminate, free and a
normal interpreter exit (no ``os._exit``).

usage: ``python examples/lowlevel_host.py FMU [--bad nan_torque|neg_speed|none]
[--stop-time S] [--rate HZ]`` (FMU: the ``.fmu`` file, or a folder it was extracted to, as
``fmpy.simulate_fmu`` takes)

Prints every FMU log message, the count of each step status and the outputs after the
bad samples; exits 0 when the host ran to its end. With pythonfmu 0.7.0 this very host
used to abort *after* its last line ("corrupted double-linked list", exit 134) in many
runs: the exit-path fault is described in docs/fmu.md. The tests run it repeatedly
(``tests/test_fmu_exit.py``).

After a refused step (fmi2Discard/fmi2Error) the host moves on to the next communication
point, as many hosts do; the FMU accepts the jump in time with a logged warning.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("fmu", help="the FMU, or a folder it was extracted to")
    p.add_argument("--bad", choices=("nan_torque", "neg_speed", "none"), default="nan_torque")
    p.add_argument("--stop-time", type=float, default=0.02, help="s (default 0.02)")
    p.add_argument("--rate", type=float, default=50000.0, help="communication rate, Hz (default 50000, the FMU's)")
    p.add_argument("--bad-samples", type=int, default=5)
    args = p.parse_args(argv)

    h = 1.0 / args.rate
    good = (4400.0 * 2.0 * math.pi / 60.0, 50.0)
    bad = {"nan_torque": (good[0], math.nan), "neg_speed": (-100.0, good[1]), "none": good}[args.bad]
    md = read_model_description(args.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = args.fmu if os.path.isdir(args.fmu) else extract(args.fmu)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="host")
    fmu.instantiate(loggingOn=True)  # fmpy's default logger prints every message
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n_steps = int(round(args.stop_time / h))
    first_bad = n_steps // 2
    counts: dict[str, int] = {}
    for k in range(n_steps):
        is_bad = first_bad <= k < first_bad + args.bad_samples
        fmu.setReal([vr["motor_speed"], vr["motor_torque"]], list(bad if is_bad else good))
        try:
            fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            status = 0
        except FMICallException as exc:
            status = int(exc.status)
        counts[STATUS[status]] = counts.get(STATUS[status], 0) + 1
        if status and not is_bad:
            print(f"unexpected status {STATUS[status]} on good input at t = {k * h:.6f} s", flush=True)
            break
    after = fmu.getReal([vr["mesh_force"]])[0]
    print(f"step statuses: {counts}; after the bad samples mesh_force = {after:.6g} N", flush=True)
    fmu.terminate()
    fmu.freeInstance()
    print("freed the instance, host exiting normally", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
