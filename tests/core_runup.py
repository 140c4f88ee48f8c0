"""A run-up of the FMU's physics on the compiled core (reducer_fmu/fmu/native), for tests that need
long in-process run-ups: :func:`harness.runup.ramp.simulate_in_process`'s record, stepped by the C
core instead of the numpy step (equal to 1e-12: tests/test_native_core.py; ~100x cheaper per step)."""
import numpy as np

from harness.runup.ramp import runup_record
from reducer_fmu.fmu.native import binding as native_core, resource as core_resource


def simulate_on_core(core_lib, dm, signal: np.ndarray, outputs=None) -> np.ndarray:
    """``simulate_in_process(dm, signal, outputs)`` on the core library ``core_lib`` (the session's)."""
    t = signal["time"]
    core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    try:
        times, y, _ = native_core.simulate(core, signal["motor_speed"][:-1], signal["motor_torque"][:-1],
                                           float(t[1] - t[0]))
    finally:
        core.close()
    return runup_record(dm, signal, times, y, outputs)
