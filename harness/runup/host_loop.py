"""The FMI host loop of the jobs: one FMU instance driven step by step at the FMI floor.

``fmpy.simulate_fmu`` spends 20-90 us of Python per communication step (its input
interpolation, recorder and argument conversion). Here fmpy's low-level
:class:`fmpy.fmi2.FMU2Slave` instantiates and initialises the FMU once, and each step is three
calls straight into the FMU's library: one ``fmi2SetReal`` of both inputs, ``fmi2DoStep``, one
``fmi2GetReal`` of every recorded output written directly into its row of a preallocated
``(n_steps + 1, n_outputs)`` float array. The steps run in a small compiled loop
(``host_loop.c``, built once with the C compiler the native FMU uses) called through ctypes for
a 200th of the run at a time, between which the progress is drawn; without a compiler, the
same calls from Python through ctypes prototypes on preallocated arrays (a few us per step
more; benchmarks/bench_runup.py measures the loop against a null FMU).

The FMI calls are those ``simulate_fmu`` makes for the same input (inputs set in
initialisation mode at the start time and before each step at the step's start, step ``k``
from ``k h``), so both give the same outputs; row 0 is the initial state.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import zipfile

import numpy as np

INPUTS = ("motor_speed", "motor_torque")


def is_pythonfmu(fmu_path) -> bool:
    """True for a pythonfmu FMU (it carries its slave's module list), False for the native one."""
    with zipfile.ZipFile(fmu_path) as z:
        return "resources/slavemodule.txt" in z.namelist()


def _raw(fmu, name: str, *argtypes):
    """The FMU library's ``name`` as a ctypes prototype of ``argtypes`` (addresses as integers)."""
    addr = ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value
    return ctypes.CFUNCTYPE(ctypes.c_int, *argtypes)(addr)


def run_fmu(fmu_path, speed, torque, step: float, outputs, progress=None, out=None, booleans=None, times=None,
            stop_time=None, logger=None, instance_name="reducer"):
    """Drive ``fmu_path`` through ``len(speed) - 1`` steps of ``step`` s and record ``outputs``.

    Parameters
    ----------
    speed, torque : (n,) arrays, the inputs ``motor_speed`` (rad/s) and ``motor_torque``
        (N.m) at ``k step``; step ``k`` holds the values at its start.
    outputs : names of the FMU variables to read after every step (outputs or inputs).
    progress : optional ``callable(t, stop)`` called about 200 times.
    out : optional (n, len(outputs)) float64 array to fill, rows any stride apart, each row's
        values adjacent (e.g. a view of a structured array's fields): no second copy of the run.
    booleans : optional ``{name: bool}`` of Boolean parameters set before initialisation
        (e.g. ``nonlinear_mesh``).
    times : optional (n,) communication points: row ``k`` at ``times[k]``, step ``k`` from
        ``times[k]`` for ``times[k + 1] - times[k]`` (:func:`fmpy_points`); default ``k step``.
    stop_time : the experiment's stop time (default: the last row's time).
    logger : optional fmpy logger ``(env, instance, status, category, message)``: the FMU is
        instantiated with it and with its debug logging on (as ``simulate_fmu(debug_logging=True,
        logger=...)``).
    instance_name : the FMU instance's name (the FMU puts it in its messages; fmpy names an
        instance after its model identifier).

    Returns
    -------
    values : ``out`` or a new (n, len(outputs)) float array, row ``k`` at time ``k step`` (row 0
        after initialisation).
    reached : time (s) of the last row computed: below the last row's time when the FMU
        returned fmi2Discard or an error (the rows after it are NaN).
    """
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    speed = np.ascontiguousarray(speed, dtype=float)
    torque = np.broadcast_to(np.asarray(torque, dtype=float), speed.shape)
    n = speed.size
    md = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    booleans = dict(booleans or {})
    missing = [name for name in (*INPUTS, *outputs, *booleans) if name not in refs]
    if missing:
        raise ValueError(f"{fmu_path}: no variable {', '.join(missing)}")
    tmp = tempfile.mkdtemp(prefix="reducer_fmu_run_")
    try:
        with zipfile.ZipFile(fmu_path) as z:
            z.extractall(tmp)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=tmp, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=instance_name)
        if logger is None:
            fmu.instantiate()
        else:
            fmu.instantiate(callbacks=_callbacks(logger), loggingOn=True)
        try:
            if booleans:  # parameters: set in the instantiated state, before initialisation
                fmu.setBoolean([refs[k] for k in booleans], [bool(v) for v in booleans.values()])
            if times is not None:
                times = np.ascontiguousarray(times, dtype=float)
                if times.shape != (n,):
                    raise ValueError(f"times must have one point per row ({n}), got {times.shape}")
            return _loop(fmu, refs, speed, torque, float(step), tuple(outputs), progress, n, out, times, stop_time)
        finally:
            fmu.terminate()
            fmu.freeInstance()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _callbacks(logger):
    """fmi2CallbackFunctions with ``logger``, as ``fmpy.simulate_fmu`` makes them for its ``logger``
    (its proxy formats the FMU's printf-style message before ``logger`` sees it)."""
    import fmpy
    from fmpy import fmi2
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2.fmi2CallbackFunctions()
    callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks


def fmpy_points(start: float, stop: float, interval: float) -> np.ndarray:
    """The communication points ``fmpy.simulate_fmu`` steps a co-simulation FMU that handles variable
    step sizes through, from ``start`` to ``stop`` at ``output_interval = interval``, with an input
    that has no time events (its fmpy.simulation.simulateCS loop, the same float operations): each
    regular point ``start + (k + 1) interval``, the last one cut to ``stop``."""
    from math import isclose

    points, t, k = [start], start, 0
    while not (t > stop or isclose(t, stop)):
        nxt = start + (k + 1) * interval
        if nxt > stop and not isclose(nxt, stop):
            nxt = stop
        t = nxt
        points.append(t)
        k += 1
    return np.array(points)


def fmpy_inputs(signal, times, names) -> dict:
    """The continuous Real inputs ``names`` of ``signal`` (structured array, ``time`` first) at ``times``
    as ``fmpy.simulate_fmu``'s Input interpolates them (fmpy.simulation.Input.interpolate: hold
    outside, linear between samples, the same float operations). ``ValueError`` when the signal has
    time events (two samples whose times fmpy takes as equal): fmpy steps to those, not this grid."""
    from math import isclose

    t = np.asarray(signal[signal.dtype.names[0]], dtype=float)
    if any(isclose(a, b) for a, b in zip(t[:-1].tolist(), t[1:].tolist())):
        raise ValueError("the signal has time events (repeated sample times)")
    times = np.asarray(times, dtype=float)
    i0 = np.searchsorted(t, times)
    inner = (i0 > 0) & (i0 < t.size)
    lo = np.clip(i0 - 1, 0, t.size - 2)
    t0, t1 = t[lo], t[lo + 1]
    w0 = (t1 - times) / (t1 - t0)
    w1 = 1 - w0
    out = {}
    for name in names:
        v = np.asarray(signal[name], dtype=float)
        lin = w0 * v[lo] + w1 * v[lo + 1]
        out[name] = np.where(inner, lin, np.where(i0 == 0, v[0], v[-1]))
    return out


_C_LOOP: list = []


def c_loop(at: bool = False):
    """The compiled loop (``host_loop.c``) as a ctypes function, built once per source under
    build/host-loop; None when no C compiler works (the Python loop then runs the same calls).
    ``at``: the loop at given communication points (``evr_host_steps_at``)."""
    if _C_LOOP:
        return _C_LOOP[int(at)]
    import hashlib
    from pathlib import Path

    src = Path(__file__).with_suffix(".c")
    fn = None
    try:
        lib = Path("build") / "host-loop" / f"host_loop-{hashlib.sha256(src.read_bytes()).hexdigest()[:16]}.so"
        if not lib.exists():
            from reducer_fmu.fmu.native.binding import compile_library

            tmp = lib.with_name(f"{lib.stem}.{os.getpid()}.so")
            compile_library(tmp, sources=[src.name], source_dir=src.parent)
            tmp.replace(lib)
        dll = ctypes.CDLL(str(lib.resolve()))
        c_void, c_size, c_long = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_long
        fn, fn_at = dll.evr_host_steps, dll.evr_host_steps_at
        fn.argtypes = [c_void] * 8 + [c_size, c_void, c_size, ctypes.c_double, c_long, c_long]
        fn_at.argtypes = [c_void] * 8 + [c_size, c_void, c_size, c_void, c_long, c_long]
        fn.restype = fn_at.restype = c_long
    except Exception:  # no compiler, or a read-only tree: the Python loop
        fn = fn_at = None
    _C_LOOP.extend((fn, fn_at))
    return _C_LOOP[int(at)]


def _loop(fmu, refs, speed, torque, h, outputs, progress, n, values=None, times=None, stop_time=None):
    c_void, c_size, c_double = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_double
    set_real = _raw(fmu, "fmi2SetReal", c_void, c_void, c_size, c_void)
    get_real = _raw(fmu, "fmi2GetReal", c_void, c_void, c_size, c_void)
    do_step = _raw(fmu, "fmi2DoStep", c_void, c_double, c_double, ctypes.c_int)
    vr_in = np.array([refs[name] for name in INPUTS], dtype=np.uint32)
    vr_out = np.array([refs[name] for name in outputs], dtype=np.uint32)
    inputs = np.empty(2)
    if values is None:
        values = np.empty((n, len(outputs)))
    if values.shape != (n, len(outputs)) or values.dtype != np.float64 or values.strides[1] != 8:
        raise ValueError(f"out must be a ({n}, {len(outputs)}) float64 array with adjacent values in a row")
    values.fill(np.nan)
    comp = fmu.component
    a_vr_in, a_in, a_vr_out = vr_in.ctypes.data, inputs.ctypes.data, vr_out.ctypes.data
    base, stride, n_out = values.ctypes.data, values.strides[0], vr_out.size
    t_at = (lambda k: k * h) if times is None else (lambda k: float(times[k]))
    stop = t_at(n - 1)
    fmu.setupExperiment(startTime=t_at(0), stopTime=stop if stop_time is None else float(stop_time))
    fmu.enterInitializationMode()
    inputs[:] = speed[0], torque[0]
    set_real(comp, a_vr_in, 2, a_in)
    fmu.exitInitializationMode()
    get_real(comp, a_vr_out, n_out, base)
    every = max(1, (n - 1) // 200)
    steps = c_loop(at=times is not None)
    if steps is not None:
        speed, torque = np.ascontiguousarray(speed), np.ascontiguousarray(torque)
        fns = [ctypes.cast(getattr(fmu.dll, f), ctypes.c_void_p).value
               for f in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")]
        clock = h if times is None else times.ctypes.data
        for k0 in range(0, n - 1, every):
            k1 = min(n - 1, k0 + every)
            done = steps(*fns, comp, a_vr_in, speed.ctypes.data, torque.ctypes.data, a_vr_out, n_out, base,
                         stride // 8, clock, k0, k1)
            if done < k1:  # step `done` refused: row `done` is the last one
                return values, t_at(done)
            if progress is not None:
                progress(t_at(k1), stop)
        return values, stop if n > 1 else t_at(0)
    w, tq = speed.tolist(), torque.tolist()
    tk = None if times is None else times.tolist()
    for k in range(n - 1):
        inputs[0] = w[k]
        inputs[1] = tq[k]
        t, dt = (k * h, h) if tk is None else (tk[k], tk[k + 1] - tk[k])
        # an input refused (fmi2Discard or worse, e.g. out of the model's range) or a step refused:
        # row k is the last one
        if set_real(comp, a_vr_in, 2, a_in) > 1 or do_step(comp, t, dt, 1) > 1:
            return values, t
        get_real(comp, a_vr_out, n_out, base + (k + 1) * stride)
        if progress is not None and k % every == 0:
            progress(t + dt, stop)
    if progress is not None:
        progress(stop, stop)
    return values, stop if n > 1 else t_at(0)
