"""The run-up's result files of the time channels: runup.npz, runup.csv (``--csv``), runup.mf4 (``--mdf``)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .simulation import unit_of


def write_result_files(out: Path, res, args, model, nvh_files) -> list[Path]:
    """runup.npz (always), runup.csv (--csv) and runup.mf4 (--mdf): the time channels."""
    names = res.dtype.names
    # time and speed in double precision (the shaft angle integrates the speed); the
    # responses in float32 (7 significant digits, below any measurement's resolution)
    arrays = {n: (res[n] if n in ("time", "motor_speed") else res[n].astype(np.float32)) for n in names}
    np.savez_compressed(out / "runup.npz", **arrays, units=np.str_(json.dumps({n: unit_of(n) for n in names})))
    files = [out / "runup.npz"]
    if args.csv:
        import fmpy.util

        fmpy.util.write_csv(out / "runup.csv", res)
        files.append(out / "runup.csv")
    if args.mdf:
        chans = {n: (res[n], unit_of(n).replace("m/s2", "m/s^2"), n) for n in names if n != "time"}
        files.append(nvh_files.write_mdf(out / "runup.mf4", res["time"], chans,
                                         comment=f"reducer-fmu run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm at "
                                                 f"{args.torque:g} N.m, model {model.meta.name} ({model.hash})"))
    return files
