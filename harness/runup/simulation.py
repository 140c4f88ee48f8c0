"""The run-up's FMU run: the variables it records and their units, and fmpy in a worker process."""
from __future__ import annotations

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


def record_dtype(outputs=OUTPUTS) -> np.dtype:
    """The record's fields: ``time``, then ``outputs`` (float64)."""
    return np.dtype([("time", float)] + [(n, float) for n in outputs])


def shared_record(n: int, outputs=OUTPUTS) -> np.ndarray:
    """An empty record of ``n`` rows in shared anonymous memory: processes forked after this call see what
    the FMU run writes into it (:func:`harness.runup.analysis.analyse`'s workers track channels from it)."""
    import mmap

    dtype = record_dtype(outputs)
    buf = mmap.mmap(-1, max(1, n * dtype.itemsize))  # MAP_SHARED | MAP_ANONYMOUS
    return np.frombuffer(buf, dtype=dtype, count=n)


def _simulate_worker(fmu_path: str, signal: np.ndarray, show_progress: bool, outputs=OUTPUTS, booleans=None,
                     record=None):
    """The run through :func:`harness.runup.host_loop.run_fmu`: a structured array like fmpy's
    (``time``, then ``outputs`` as the FMU returns them after each step: ``motor_speed`` is the
    input the step that ended at the row held, as fmpy records it) and the time reached."""
    from .host_loop import run_fmu

    t = signal["time"]
    h = float(t[1] - t[0])
    bar = Progress("run-up", "s simulated", enabled=show_progress, fmt=".2f")
    res = np.empty(t.size, dtype=record_dtype(outputs)) if record is None else record
    # the FMU writes each row's outputs straight into the record (its fields after time are adjacent)
    rows = res.view(np.float64).reshape(t.size, 1 + len(outputs))[:, 1:]
    _, reached = run_fmu(fmu_path, signal["motor_speed"], signal["motor_torque"], h, list(outputs),
                         progress=bar if show_progress else None, out=rows, booleans=booleans)
    res["time"] = t
    return res, reached


def simulate(fmu_path, signal: np.ndarray, output_interval: float, show_progress: bool = True,
             outputs=OUTPUTS, booleans=None, record=None):
    """Run ``fmu_path`` on ``signal`` (time, motor_speed, motor_torque at the communication points,
    ``output_interval`` apart) through the tight host loop (:mod:`harness.runup.host_loop`),
    recording ``outputs`` (:func:`fmu_outputs`); checks it ran to the end.

    A pythonfmu FMU runs in a worker process (it must not share the module cache of a builder),
    the native one in this process. ``booleans``: Boolean
    parameters set before initialisation (:func:`harness.runup.host_loop.run_fmu`). ``record``: the
    array to fill (:func:`shared_record`, of ``len(signal)`` rows and these ``outputs``) when the FMU
    runs in this process; ignored for a pythonfmu FMU (its record comes back from its process).
    """
    from .host_loop import is_pythonfmu

    stop = float(signal["time"][-1])
    if abs(float(signal["time"][1] - signal["time"][0]) - output_interval) > 1e-9 * output_interval:
        raise ValueError("the signal's time step must be the output interval (one row per communication step)")
    if is_pythonfmu(fmu_path):
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            res, reached = pool.submit(_simulate_worker, str(fmu_path), signal, show_progress,
                                       tuple(outputs), booleans).result()
    else:
        res, reached = _simulate_worker(str(fmu_path), signal, show_progress, tuple(outputs), booleans, record)
    if reached < stop - 0.5 * output_interval:
        raise RuntimeError(f"the FMU stopped at t = {reached:.6g} s of {stop:.6g} s "
                           f"(fmi2Discard: see the FMU log; an input left the model's range?)")
    return res
