"""Result files that NVH tools open: universal file (UFF) type 58 and ASAM MDF4.

Simcenter Testlab, ME'scope and HEAD ArtemiS read both. The writers are thin layers over
maintained libraries (:mod:`pyuff`, :mod:`asammdf`); the readers use the same libraries
and exist for the round-trip tests and for scripts.

UFF type 58 (function at nodal DOF), one function per (curve, channel):

* the response node is the position of the channel's location (bearing seat, sensor)
  in the channel list, 1-based, the direction 1/2/3 = +X/+Y/+Z, the entity name
  "HOUSING"; ID line 1 says what the curve is, line 2 the channel name, line 3 the
  model, line 4 the date, line 5 the amplitude convention;
* order cuts (``order_cuts.uff``, ASCII): function type 0 (general; pyuff writes no
  order-function type), abscissa rpm (specific data type 19, uneven: the block-centre
  speeds), ordinate acceleration (type 12) in m/s^2, RMS or peak as ID line 5 says. The
  steady-state reference of each order follows its run-up cut, marked in ID line 1.
  (Binary 58b is not used here: pyuff 2.5 writes a wrong byte count in the 58b header of
  uneven-abscissa functions.)
* spectra (``spectra.uff``, binary 58b, even abscissa): the RMS amplitude spectrum of
  each channel over consecutive segments of the run-up (a waterfall), function type 0,
  abscissa frequency (type 18) in Hz, the segment's centre speed in the z-axis value
  (z-axis specific data type 19, rpm).

MDF4 (``runup.mf4``): every time channel of the run-up as one channel group with the
time master (s), each channel with its unit and a comment; float32 samples (7
significant digits) unless asked otherwise, deflate-compressed.
"""
from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

UFF_RESPONSE_ENTITY = "HOUSING"
_DIRECTION = {"x": 1, "y": 2, "z": 3}
# fields pyuff needs for a complete record 6 and records 8-11 (unit exponents: SI length = 1)
_COMMON = dict(ver_num=0, load_case_id=0, ref_ent_name="NONE", ref_node=0, ref_dir=0,
               abscissa_len_unit_exp=0, abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0,
               ordinate_len_unit_exp=1, ordinate_force_unit_exp=0, ordinate_temp_unit_exp=0,
               orddenom_spec_data_type=0, orddenom_len_unit_exp=0, orddenom_force_unit_exp=0,
               orddenom_temp_unit_exp=0, orddenom_axis_units_lab="NONE",
               z_axis_len_unit_exp=0, z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0)
ACCELERATION = 12  # UFF specific data types
FREQUENCY = 18
RPM_TYPE = 19


def channel_dof(names) -> list[tuple[int, int]]:
    """``(node, direction)`` of each channel name ``<group>.<location>.a<x|y|z>``.

    Nodes number the locations in their order of first appearance (1-based); the
    direction is 1, 2, 3 for x, y, z.
    """
    nodes: dict[str, int] = {}
    out = []
    for name in names:
        parts = str(name).split(".")
        loc, axis = ".".join(parts[:-1]), parts[-1][-1].lower()
        if axis not in _DIRECTION:
            raise ValueError(f"channel {name!r}: the last part must end in x, y or z")
        nodes.setdefault(loc, len(nodes) + 1)
        out.append((nodes[loc], _DIRECTION[axis]))
    return out


def _uff_set(x, y, id1, name, node, direction, meta, even, abscissa_type, abscissa_unit, z=0.0,
             z_type=0, z_unit="NONE"):
    import pyuff

    return pyuff.prepare_58(
        binary=1 if even else 0, func_type=0, id1=id1[:80], id2=str(name)[:80], id3=meta.get("model", "")[:80],
        id4=meta.get("date", datetime.datetime.now().isoformat(timespec="seconds"))[:80],
        id5=meta.get("convention", "")[:80], rsp_ent_name=UFF_RESPONSE_ENTITY, rsp_node=int(node),
        rsp_dir=int(direction), abscissa_spacing=1 if even else 0, abscissa_spec_data_type=abscissa_type,
        abscissa_axis_units_lab=abscissa_unit, ordinate_spec_data_type=ACCELERATION,
        ordinate_axis_units_lab="m/s^2", z_axis_value=float(z), z_axis_spec_data_type=z_type,
        z_axis_axis_units_lab=z_unit, data=np.asarray(y, dtype=float), x=np.asarray(x, dtype=float), **_COMMON)


def _write(path: Path, sets: list[dict]) -> Path:
    """Write the sets one by one into a scratch file and append its bytes to ``path``.

    pyuff 2.x re-scans the whole file after every set it writes (``UFF._write_set`` ends in
    ``refresh()``), so writing n sets into one growing file costs O(n^2): 3600 spectra took
    165 s against 9.7 s for 900. A scratch file of one set keeps it linear; the bytes are
    pyuff's own.
    """
    import pyuff

    path = Path(path)
    scratch = path.with_name(path.name + ".set")
    try:
        with open(path, "wb") as out:
            for dset in sets:
                # "add" to an empty file: pyuff's "overwrite" truncates a binary set after its header
                scratch.unlink(missing_ok=True)
                pyuff.UFF(str(scratch)).write_sets(dset, mode="add")
                out.write(scratch.read_bytes())
    finally:
        scratch.unlink(missing_ok=True)
    return path


def write_order_cuts_uff(path, rpm, amplitude, orders, labels, channel_names, meta: dict,
                         steady_rpm=None, steady_amplitude=None) -> Path:
    """Order cuts (and their steady-state references) as UFF 58, one function per order and channel.

    Parameters
    ----------
    rpm : (n_blocks,) block-centre speeds, rpm. amplitude : (n_blocks, n_orders, n_channels), m/s2.
    orders, labels : the tracked orders and their labels (:class:`harness.orders.model_orders.TrackedOrder`).
    channel_names : n_channels names ``housing.<location>.a<x|y|z>``.
    meta : ``model``, ``convention`` (e.g. "RMS amplitude, m/s^2"), optional ``date``.
    steady_rpm, steady_amplitude : the steady-state reference (n_ss,), (n_ss, n_orders, n_channels).
    """
    dofs = channel_dof(channel_names)
    a = np.asarray(amplitude, dtype=float)
    sets = []
    for k, (o, lab) in enumerate(zip(orders, labels)):
        for c, (name, (node, d)) in enumerate(zip(channel_names, dofs)):
            sets.append(_uff_set(rpm, a[:, k, c], f"order {o:g} ({lab}) run-up cut", name, node, d, meta, False,
                                 RPM_TYPE, "rpm"))
            if steady_amplitude is not None:
                sets.append(_uff_set(steady_rpm, np.asarray(steady_amplitude)[:, k, c],
                                     f"order {o:g} ({lab}) steady state", name, node, d, meta, False, RPM_TYPE, "rpm"))
    return _write(path, sets)


def write_spectra_uff(path, frequency_hz, rpm, amplitude, channel_names, meta: dict) -> Path:
    """Spectra of a run-up (a waterfall) as binary UFF 58: one function per segment and channel.

    ``frequency_hz`` (n_freq,) evenly spaced from 0; ``rpm`` (n_segments,) centre speeds;
    ``amplitude`` (n_freq, n_segments, n_channels), m/s2 (RMS or peak per ``meta``).
    """
    f = np.asarray(frequency_hz, dtype=float)
    if f.size < 2 or np.ptp(np.diff(f)) > 1e-9 * f[1]:
        raise ValueError("spectra need an evenly spaced frequency axis")
    a = np.asarray(amplitude, dtype=float)
    dofs = channel_dof(channel_names)
    sets = [_uff_set(f, a[:, s, c], f"spectrum at {r:.1f} rpm", name, node, d, meta, True, FREQUENCY, "Hz",
                     z=r, z_type=RPM_TYPE, z_unit="rpm")
            for s, r in enumerate(rpm) for c, (name, (node, d)) in enumerate(zip(channel_names, dofs))]
    return _write(path, sets)


def read_uff(path) -> list[dict]:
    """Every data set of a UFF file (pyuff dictionaries: ``x``, ``data``, ``id1`` ... ``z_axis_value``)."""
    import pyuff

    sets = pyuff.UFF(str(path)).read_sets()
    return sets if isinstance(sets, list) else [sets]


def write_mdf(path, time_s, channels: dict, comment: str = "", float32: bool = True) -> Path:
    """Time channels as ASAM MDF 4.10 (:mod:`asammdf`), deflate-compressed.

    ``channels``: name -> (samples (n,), unit, comment). ``time_s`` (n,) is the master.
    """
    from asammdf import MDF, Signal

    t = np.asarray(time_s, dtype=float)
    dtype = np.float32 if float32 else np.float64
    sigs = [Signal(samples=np.asarray(v, dtype=dtype), timestamps=t, name=name, unit=unit, comment=text)
            for name, (v, unit, text) in channels.items()]
    mdf = MDF(version="4.10")
    mdf.append(sigs, comment=comment)
    path = Path(path)
    mdf.save(str(path), overwrite=True, compression=2)
    mdf.close()
    return path


def read_mdf(path, names=None) -> dict:
    """``name -> (timestamps, samples, unit)`` of the channels of an MDF file (all, or ``names``)."""
    from asammdf import MDF

    with MDF(str(path)) as mdf:
        if names is None:
            names = [ch.name for group in mdf.groups for ch in group.channels if ch.name != "time"]
        out = {}
        for n in names:
            s = mdf.get(n)
            out[n] = (np.asarray(s.timestamps), np.asarray(s.samples), s.unit)
    return out


def write_csv(path, result) -> Path:
    """``result`` (a structured array, as fmpy returns) as CSV, the text ``fmpy.util.write_csv`` writes:
    the quoted field names, then one line per row, each value ``str()`` of its NumPy scalar (a
    sub-array field: its values ``%.16g``, space-separated). fmpy reads cell by cell through the
    row's record; here a float64 column goes through Python floats, whose ``repr`` is the text of
    ``str(np.float64)``: a 0.25 s cycle's 12501 x 32 values in 0.37 CPU-s instead of 1.11."""
    names = result.dtype.names
    cols = []
    for name in names:
        col = result[name]
        if col.ndim > 1:
            cols.append([" ".join(f"{v:.16g}" for v in row.flatten()) for row in col])
        elif col.dtype == np.float64:
            cols.append([repr(v) for v in col.tolist()])
        else:
            cols.append([str(v) for v in col])
    path = Path(path)
    with open(path, "w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        f.writelines(",".join(row) + "\n" for row in zip(*cols))
    return path

