"""The run-up's FMU run: the variables it records and their units, and fmpy in a worker process."""
from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from harness.output.progress import Progress
from .ramp import CHANNELS

SCALAR_CHANNELS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss")
OUTPUTS = ("motor_speed", *CHANNELS, *SCALAR_CHANNELS)  # of a model without sensors: see fmu_outputs
UNITS = {"time": "s", "motor_speed": "rad/s", "dte": "m", "mesh_force": "N", "output_speed": "rad/s",
         "output_torque": "N.m", "mesh_power_loss": "W"}


def fmu_outputs(channels=CHANNELS) -> tuple:
    """The FMU variables a run-up records: the speed, the housing ``channels`` (a model's seats
    and sensors, :func:`harness.runup.ramp.model_channels`) and the scalar outputs."""
    return ("motor_speed", *channels, *SCALAR_CHANNELS)


def unit_of(name: str) -> str:
    return "m/s2" if name.startswith("housing.") else UNITS.get(name, "")


def _simulate_worker(fmu_path: str, signal: np.ndarray, stop_time: float, output_interval: float,
                     show_progress: bool, outputs=OUTPUTS):
    """Run fmpy in a fresh process: a pythonfmu FMU must not share the module cache of a builder."""
    import fmpy

    bar = Progress("run-up", "s simulated", enabled=show_progress, fmt=".2f")
    last = [-math.inf]

    def step_finished(t, recorder):
        if show_progress and t - last[0] >= stop_time / 200:
            last[0] = t
            bar(min(t, stop_time), stop_time)
        return True

    res = fmpy.simulate_fmu(fmu_path, start_time=0.0, stop_time=stop_time, output_interval=output_interval,
                            input=signal, output=list(outputs), step_finished=step_finished,
                            fmi_type="CoSimulation")
    if show_progress:
        bar(float(res["time"][-1]), stop_time)
    return res


def simulate(fmu_path, signal: np.ndarray, output_interval: float, show_progress: bool = True,
             outputs=OUTPUTS, alongside=None):
    """fmpy.simulate_fmu of ``fmu_path`` with ``signal`` in a worker process, recording ``outputs``
    (:func:`fmu_outputs`); checks it ran to the end.

    ``alongside``: ``(function, args)`` run in a second worker process at the same time;
    then ``(result, its result)`` is returned.
    """
    stop = float(signal["time"][-1])
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2 if alongside else 1, mp_context=ctx) as pool:
        other = pool.submit(alongside[0], *alongside[1]) if alongside else None
        res = pool.submit(_simulate_worker, str(fmu_path), signal, stop, output_interval, show_progress,
                          tuple(outputs)).result()
        extra = other.result() if other else None
    if res["time"][-1] < stop - 0.5 * output_interval:
        raise RuntimeError(f"the FMU stopped at t = {res['time'][-1]:.6g} s of {stop:.6g} s "
                           f"(fmi2Discard: see the FMU log; an input left the model's range?)")
    return (res, extra) if alongside else res
