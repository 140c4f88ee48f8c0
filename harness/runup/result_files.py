"""The run-up's result files of the time channels: runup.npz, runup.csv (``--csv``), runup.mf4 (``--mdf``)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .simulation import unit_of


def decimation_factor(sample_rate: float, record_rate: float) -> int:
    """The whole factor from the communication rate to ``record_rate`` (Hz; 0: 1, every step).

    Raises ValueError unless ``record_rate`` divides ``sample_rate`` into a whole number (a
    resampled, not decimated, record would no longer sit on the FMU's own steps).
    """
    if record_rate == 0:
        return 1
    q = sample_rate / record_rate
    if not (record_rate > 0 and q >= 1 and abs(q - round(q)) < 1e-9):
        raise ValueError(f"--record-rate {record_rate:g} Hz must divide --sample-rate {sample_rate:g} Hz into a "
                         f"whole factor >= 1 (e.g. {sample_rate / 2:g}), or be 0 (every step)")
    return int(round(q))


def decimated(res, q: int, names=None):
    """The fields ``names`` (default: all) of ``res`` (structured array of the time channels) at every
    ``q``-th step, as a new array of those fields only.

    time and the speeds (smooth) are taken at those steps; every other channel is low-pass
    filtered first (scipy.signal.decimate: FIR, zero phase, cut-off 0.8 x the new Nyquist), so
    nothing above it folds into the kept band.
    """
    names = res.dtype.names if names is None else tuple(names)
    if q == 1 and names == res.dtype.names:
        return res
    from scipy.signal import decimate

    kept = np.empty(len(res[::q]), dtype=[(n, res.dtype[n]) for n in names])
    for n in names:
        x = res[n]
        kept[n] = x[::q] if q == 1 or n in ("time", "motor_speed", "output_speed") else \
            decimate(x, q, ftype="fir", zero_phase=True)
    return kept


def recorded_channels(names, all_outputs: bool = False) -> tuple:
    """The channels of ``names`` (a run-up result's fields) the result files keep: time, motor_speed and
    the housing accelerations (what an order analysis of the run needs); with ``all_outputs`` every one
    (the FMU's scalar outputs too: ``--all-outputs``)."""
    return tuple(n for n in names if all_outputs or n in ("time", "motor_speed") or n.startswith("housing."))


def savez(path: Path, compresslevel: int = 1, stored=(), **arrays) -> Path:
    """``np.savez_compressed`` at zlib level ``compresslevel`` (the same .npz, read by ``np.load``); the
    members named in ``stored`` (``True``: every one) are written without compression.

    Level 1 instead of numpy's 6: float32 accelerations (their noise does not compress) come out
    the same size within 0.5 %, the smooth channels as small or smaller, in a quarter to a half of
    the time (benchmarks/README.md). Stored: for arrays whose float digits deflate by a few per cent
    only (the steady-state curves: 3 %), a tenth of a second of zlib per 4 MB saved."""
    import zipfile

    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=compresslevel,
                         allowZip64=True) as z:
        for name, value in arrays.items():
            member = name + ".npy"
            if stored is True or name in stored:  # as zipfile names it, but not deflated
                member = zipfile.ZipInfo(member)
                member.compress_type = zipfile.ZIP_STORED
            with z.open(member, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    tmp.replace(path)
    return path


def write_result_files(out: Path, res, args, model, nvh_files) -> list[Path]:
    """runup.npz (always), runup.csv (--csv) and runup.mf4 (--mdf): the time channels at ``--record-rate``
    (:func:`recorded_channels`)."""
    q = decimation_factor(args.sample_rate, getattr(args, "record_rate", 0.0))
    res = decimated(res, q, recorded_channels(res.dtype.names, getattr(args, "all_outputs", False)))
    names = res.dtype.names
    # time and speed in double precision (the shaft angle integrates the speed); the
    # responses in float32 (7 significant digits, below any measurement's resolution)
    arrays = {n: (res[n] if n in ("time", "motor_speed") else res[n].astype(np.float32)) for n in names}
    savez(out / "runup.npz", **arrays, units=np.str_(json.dumps({n: unit_of(n) for n in names})),
          sample_rate_hz=np.float64(args.sample_rate / q))
    files = [out / "runup.npz"]
    if args.csv:
        nvh_files.write_csv(out / "runup.csv", res)  # fmpy.util.write_csv's text, at a third of its CPU
        files.append(out / "runup.csv")
    if args.mdf:
        chans = {n: (res[n], unit_of(n).replace("m/s2", "m/s^2"), n) for n in names if n != "time"}
        files.append(nvh_files.write_mdf(out / "runup.mf4", res["time"], chans,
                                         comment=f"reducer-fmu run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm at "
                                                 f"{args.torque:g} N.m, model {model.meta.name} ({model.hash})"))
    return files
