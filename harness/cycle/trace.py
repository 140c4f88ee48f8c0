"""Drive-cycle traces: read a speed/torque time series CSV and resample it onto the FMU's grid.

Plain functions over plain arrays. SI inside: time in s, speed in rad/s, torque in N.m;
rpm only in the file's column name.

File layout (docs/cycle.md, README "Drive cycle")
--------------------------------------------------
A comma-separated text file (UTF-8)::

    # lines starting with '#' are comments, anywhere in the file; blank lines are skipped
    time_s,motor_speed_rpm,motor_torque_nm
    0.000,1500,40
    0.005,1510,42.5
    ...

* One header row naming the columns; the units are part of the names. Required:
  ``time_s`` (s), ``motor_speed_rpm`` (input-shaft speed, rpm, >= 0) and
  ``motor_torque_nm`` (input-shaft torque, N.m, either sign: > 0 drives the pinion's
  drive flank, < 0 is coast / regeneration). Names are matched after stripping blanks,
  case-insensitively; further columns are ignored; a name twice is an error.
* One row per sample, every field a finite number, time strictly increasing.
  At least 2 rows. The trace may start at any time; the FMU run starts at the first one.
* Gaps: a time step more than :data:`GAP_FACTOR` (10) times the trace's median step is
  refused as a hole in the data (a logger drop-out, two files joined): linear
  interpolation across it would invent a straight ramp the vehicle never drove. A trace
  with deliberately uneven steps sets ``gap_factor`` (``reducer cycle --gap-factor``),
  0 switching the check off.

Every error is a :class:`TraceError` (a ``ValueError``) whose message starts with
``<file>, line <n>:`` (lines counted from 1, comment and blank lines included, as an
editor shows them), and carries ``path`` and ``line``.

Resampling (:func:`resample`)
------------------------------
The FMU is driven on a uniform communication grid ``t_k = t_0 + k / fs`` from the first
trace time up to the last grid point not after the last trace time. Speed and torque at
``t_k`` are the linear interpolation between the two trace rows around it
(``numpy.interp``): the trace's own samples are kept, nothing overshoots between them,
and a ramp in the trace stays a ramp. The result is the structured array fmpy takes as
``input`` (fields ``time``, ``motor_speed`` rad/s, ``motor_torque`` N.m), one row per
communication point, so fmpy's own input interpolation has nothing left to decide.

Torque reversals (:func:`torque_reversals`)
--------------------------------------------
A tip-in (coast -> drive, the torque turns positive) or tip-out (drive -> coast /
regeneration) is a sign change of the trace torque between two rows at least
``band_nm`` (default :data:`REVERSAL_BAND_NM`, 1 N.m) away from zero on either side: a
hysteresis, so a logged torque dithering around zero is one reversal, not many, and a
torque that touches zero and returns is none. The event time is the last zero crossing
between those two rows (linear interpolation between the rows around it). Its window,
where the job reads the housing's peak response, is the event time +/-
``half_window_s`` (default :data:`EVENT_HALF_WINDOW_S`, 50 ms: the backlash traverse of a
torque ramp and >= 4 decay times of every mode the mesh order crosses, docs/cycle.md),
cut at the trace's ends and halfway to the neighbouring events so windows never overlap.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
COLUMNS = ("time_s", "motor_speed_rpm", "motor_torque_nm")
#: a time step above this many times the median step is a hole in the data (module docstring)
GAP_FACTOR = 10.0
REVERSAL_BAND_NM = 1.0  # torque hysteresis of a reversal (module docstring)
EVENT_HALF_WINDOW_S = 0.05


class TraceError(ValueError):
    """A drive trace that cannot be used; names the file and the line."""

    def __init__(self, path, line: int, message: str):
        super().__init__(f"{path}, line {line}: {message}")
        self.path, self.line = str(path), int(line)


class Trace(NamedTuple):
    """A drive trace in SI: ``time`` (n,) s, ``speed`` (n,) rad/s, ``torque`` (n,) N.m, and
    ``line`` (n,) the file line of each row (for messages about a row); ``path`` the file."""

    time: np.ndarray
    speed: np.ndarray
    torque: np.ndarray
    line: np.ndarray
    path: str


def _rows(path: Path):
    """(line number, fields) of every non-comment, non-blank line."""
    with open(path, newline="", encoding="utf-8-sig") as fh:
        for n, text in enumerate(fh, start=1):
            if not text.strip() or text.lstrip().startswith("#"):
                continue
            yield n, next(csv.reader([text]))


def read_trace(path, gap_factor: float = GAP_FACTOR) -> Trace:
    """Read and check a drive trace CSV (layout and rules: module docstring).

    Raises :class:`TraceError` naming the file and the line for a missing column, a field
    that is empty, missing or not a number, NaN/inf, time not strictly increasing, a gap
    above ``gap_factor`` times the median time step (0: no gap check), a negative speed, or
    fewer than 2 rows.
    """
    path = Path(path)
    try:
        rows = _rows(path)
        first = next(rows, None)
        if first is None:
            raise TraceError(path, 1, f"no header row; the file needs a header {','.join(COLUMNS)} and rows")
        head_line, header = first
        names = [h.strip().lower() for h in header]
        for name in names:
            if names.count(name) > 1 and name in COLUMNS:
                raise TraceError(path, head_line, f"column {name!r} appears twice in the header")
        missing = [c for c in COLUMNS if c not in names]
        if missing and len(header) == 1 and any(d in header[0] for d in ";\t"):
            raise TraceError(path, head_line, "the header is not comma-separated (';' or tab found): the layout "
                             f"is {','.join(COLUMNS)}")
        if missing:
            raise TraceError(path, head_line, f"missing column {', '.join(missing)} (the header has "
                             f"{', '.join(repr(h.strip()) for h in header)}; needed: {', '.join(COLUMNS)}, units "
                             f"in the names)")
        idx = [names.index(c) for c in COLUMNS]
        values, lines = [], []
        for n, fields in rows:
            row = []
            for c, i in zip(COLUMNS, idx):
                if i >= len(fields):
                    raise TraceError(path, n, f"missing field {c!r} (the row has {len(fields)} of the header's "
                                     f"{len(header)} fields)")
                text = fields[i].strip()
                if not text:
                    raise TraceError(path, n, f"empty field {c!r} (a gap in the data)")
                try:
                    v = float(text)
                except ValueError:
                    raise TraceError(path, n, f"{c} {text!r} is not a number") from None
                if not math.isfinite(v):
                    raise TraceError(path, n, f"{c} is {text!r}: every value must be finite")
                row.append(v)
            if row[1] < 0.0:
                raise TraceError(path, n, f"motor_speed_rpm {row[1]:g} is negative: reverse rotation is not modelled")
            if values and not row[0] > values[-1][0]:
                raise TraceError(path, n, f"time_s {row[0]:g} does not increase (previous row, line {lines[-1]}: "
                                 f"{values[-1][0]:g}); rows must be sorted by time, each time once")
            values.append(row)
            lines.append(n)
    except UnicodeDecodeError as exc:
        raise TraceError(path, 1, f"not a UTF-8 text file ({exc.reason})") from None
    if len(values) < 2:
        raise TraceError(path, lines[-1] if lines else head_line,
                         f"{len(values)} data row(s): a trace needs at least 2")
    data = np.array(values)
    line = np.array(lines)
    t = data[:, 0]
    dt = np.diff(t)
    if gap_factor and dt.size >= 2:
        typical = float(np.median(dt))
        k = int(np.argmax(dt))
        if dt[k] > gap_factor * typical:
            raise TraceError(path, line[k + 1], f"time gap of {dt[k]:g} s from {t[k]:g} s (line {line[k]}), "
                             f"{dt[k] / typical:.0f}x the trace's median step {typical:g} s (limit {gap_factor:g}x): "
                             f"missing rows? (--gap-factor 0 accepts it)")
    return Trace(t, data[:, 1] * RPM, data[:, 2], line, str(path))


def grid_times(t_start: float, t_end: float, sample_rate: float) -> np.ndarray:
    """The communication grid ``t_start + k / sample_rate`` up to the last point not after ``t_end``
    (a point within 1e-9 of a step of ``t_end`` counts as ``t_end``)."""
    if not sample_rate > 0:
        raise ValueError(f"sample_rate must be > 0 Hz, got {sample_rate}")
    n = int(math.floor((t_end - t_start) * sample_rate + 1e-9)) + 1
    return t_start + np.arange(n) / sample_rate


def resample(trace: Trace, sample_rate: float) -> np.ndarray:
    """fmpy input on the FMU's communication grid: structured array (``time`` s, ``motor_speed``
    rad/s, ``motor_torque`` N.m), linear interpolation of the trace (module docstring)."""
    t = grid_times(float(trace.time[0]), float(trace.time[-1]), sample_rate)
    sig = np.zeros(t.size, dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    sig["time"] = t
    sig["motor_speed"] = np.interp(t, trace.time, trace.speed)
    sig["motor_torque"] = np.interp(t, trace.time, trace.torque)
    return sig


def line_at(trace: Trace, time: float) -> int:
    """The file line of the trace row at or just before ``time`` (s): where a message about that
    time points the user."""
    k = int(np.searchsorted(trace.time, time, side="right")) - 1
    return int(trace.line[max(0, min(k, trace.line.size - 1))])


class Reversal(NamedTuple):
    """A torque reversal of the trace: ``kind`` "tip-in" or "tip-out", ``time`` (s) of the zero
    crossing, ``window`` (start, end) s where its response is read, ``line`` the file line of the
    row at or before the crossing."""

    kind: str
    time: float
    window: tuple
    line: int


def torque_reversals(trace: Trace, band_nm: float = REVERSAL_BAND_NM,
                     half_window_s: float = EVENT_HALF_WINDOW_S) -> list[Reversal]:
    """The tip-in and tip-out events of ``trace`` (rule: module docstring), in time order."""
    t, q = trace.time, trace.torque
    out_of_band = np.flatnonzero(np.abs(q) >= band_nm)
    sign = np.sign(q[out_of_band])
    changes = np.flatnonzero(sign[1:] != sign[:-1])
    times, kinds = [], []
    for c in changes:
        a, b = out_of_band[c], out_of_band[c + 1]
        new = sign[c + 1]
        # the last row before b still on the old side of zero (or at it): the crossing follows it
        j = a + int(np.flatnonzero(q[a:b] * new <= 0.0)[-1])
        tc = t[j] if q[j] == 0.0 else t[j] + (t[j + 1] - t[j]) * (-q[j]) / (q[j + 1] - q[j])
        times.append(float(tc))
        kinds.append("tip-in" if new > 0 else "tip-out")
    events = []
    for k, (tc, kind) in enumerate(zip(times, kinds)):
        lo = max(t[0], tc - half_window_s, 0.5 * (times[k - 1] + tc) if k else -math.inf)
        hi = min(t[-1], tc + half_window_s, 0.5 * (times[k + 1] + tc) if k + 1 < len(times) else math.inf)
        events.append(Reversal(kind, tc, (float(lo), float(hi)), line_at(trace, tc)))
    return events
