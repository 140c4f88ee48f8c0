"""The reducer FMU in an OSP/libcosim co-simulation (libcosimpy): a speed ramp in, housing accelerations out.

    python examples/libcosim_host.py dist/EVReducer.fmu --rpm-from 1000 --rpm-to 3000 --duration 0.5 \
        --out results/libcosim.csv

libcosim counts time in integer nanoseconds: the communication step is rounded to whole ns
(the default 2e-5 s is exactly 20 000 ns; 1/51200 s would become 19531 ns and shift the
results ~2 %) and the run's stop time to whole steps. The inputs go in through an
override manipulator before each step, the outputs come out of a last-value observer after
it; a failed step (the FMU discarded it, e.g. an input out of range; libcosim shows the
FMU's message in its debug log, ``--fmu-log``) stops the run, and the last simulated time
is checked against the stop.
Exit status: 0 completed, 1 stopped early.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

RPM = 2.0 * math.pi / 60.0


def main(argv=None) -> int:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("fmu", nargs="?", default="dist/EVReducer.fmu")
    p.add_argument("--rpm-from", type=float, default=1000.0)
    p.add_argument("--rpm-to", type=float, default=3000.0)
    p.add_argument("--torque", type=float, default=50.0, help="N.m")
    p.add_argument("--duration", type=float, default=0.5, help="s")
    p.add_argument("--step", type=float, default=2e-5,
                   help="communication step, s (default 2e-5, the FMU's DefaultExperiment: 50 kHz, 20 000 ns)")
    p.add_argument("--out", default="results/libcosim.csv")
    p.add_argument("--bad-speed-at", type=float, default=None, help="from this time on, a speed above the tables")
    p.add_argument("--fmu-log", action="store_true", help="show the FMU's messages (libcosim's debug log)")
    a = p.parse_args(argv)
    if not os.path.exists(a.fmu):
        print(f"{a.fmu}: no such FMU; build it with: python build_fmu.py", file=sys.stderr)
        return 2
    # libcosim passes the FMU's own messages on only at its debug level (with the FMI
    # library's call trace): --fmu-log shows them
    log_output_level(CosimLogLevel.DEBUG if a.fmu_log else CosimLogLevel.WARNING)
    step_ns = int(round(a.step * 1e9))
    n = int(round(a.duration * 1e9 / step_ns))
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=os.path.abspath(a.fmu), instance_name="reducer"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    # 2: output, 0: Real (the Integer ones, status and refused_steps, say what the step status says)
    outputs = [v.name.decode() for v in ex.slave_variables(idx) if v.causality == 2 and v.type == 0]
    manip = CosimManipulator.create_override()
    obs = CosimObserver.create_last_value()
    ex.add_manipulator(manip)
    ex.add_observer(obs)

    def speed_at(t):
        if a.bad_speed_at is not None and t >= a.bad_speed_at:
            return 20000.0 * RPM
        return (a.rpm_from + (a.rpm_to - a.rpm_from) * t / a.duration) * RPM

    ex.real_initial_value(idx, refs["motor_speed"], speed_at(0.0))
    ex.real_initial_value(idx, refs["motor_torque"], a.torque)
    rows, t_last, ok = [], 0.0, True
    for k in range(n):
        t = k * step_ns * 1e-9
        manip.slave_real_values(idx, [refs["motor_speed"], refs["motor_torque"]], [speed_at(t), a.torque])
        if not ex.step():
            print(f"libcosim step at t = {t:.6g} s failed: stopping (the FMU discarded it; its message is in "
                  f"libcosim's debug log: --fmu-log)", file=sys.stderr)
            ok = False
            break
        t_last = ex.status().current_time * 1e-9
        rows.append([t_last, speed_at(t), *obs.last_real_values(idx, [refs[o] for o in outputs])])
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    np.savetxt(a.out, np.array(rows).reshape(-1, 2 + len(outputs)), delimiter=",",
               header=",".join(["time", "motor_speed_input", *outputs]), comments="")
    stop = n * step_ns * 1e-9
    complete = ok and abs(t_last - stop) <= 0.5e-9
    print(f"{'completed' if complete else 'STOPPED EARLY'}: last time {t_last:.9g} s of {stop:.9g} s, "
          f"{len(rows)} rows -> {a.out}")
    return 0 if complete else 1


if __name__ == "__main__":
    sys.exit(main())  # a normal exit: the FMU guards pythonfmu's exit path itself (docs/fmu.md)
