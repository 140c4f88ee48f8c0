"""The compiled C core in the pythonfmu FMU: the bundled ``libevr_core.so``, loaded and started.

The slave steps in the core when it loads (same numbers as numpy to 1e-12) and in numpy
otherwise; :func:`start_core` says which. The core is the native FMU's numerics
(:mod:`reducer_fmu.fmu.native.binding`), fed the resource of the slave's DynamicModel.
"""
from __future__ import annotations

from pathlib import Path

from reducer_fmu.fmu import bundle as fmu_bundle
from reducer_fmu.fmu.native import resource as core_resource


def load_core(resources: Path):
    """The compiled core's ctypes library bundled in the FMU, or (None, why not)."""
    path = resources / fmu_bundle.CORE_LIBRARY
    if not path.is_file():
        return None, "no compiled core in the FMU"
    try:
        from reducer_fmu.fmu.native import binding as native_core

        return native_core.load_library(path), None
    except OSError as exc:
        return None, f"the compiled core does not load here ({exc})"


def start_core(resources: Path, dm, speed: float, torque: float, start_time: float):
    """``(core or None, what steps)``: the core initialised at the inputs (rad/s, N.m) and time (s)."""
    lib, why = load_core(resources)
    if lib is None:
        return None, f"numerical core: numpy ({why})"
    from reducer_fmu.fmu.native import binding as native_core

    core = native_core.Core(lib, core_resource.write_core_resource(dm))
    core.init(speed, torque, 0.0, start_time)
    return core, "numerical core: compiled C (libevr_core.so)"
