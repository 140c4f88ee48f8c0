"""The excitation tables in the modal model's layout, and reading them at a step's angles.

Layout (:class:`reducer_fmu.dynamics.modal_model.DynamicModel`): one row per (torque, speed)
column of the tables, the angle along the row, padded with the first angles repeated
(:func:`padded_rows`) so that the window of angles one communication step spans, starting
inside the period, never wraps; a step spans at most :data:`MAX_WINDOW` table increments.

Reading (``dm`` a :class:`reducer_fmu.dynamics.modal_model.DynamicModel`): periodic-linear
in angle, bilinear in (torque, speed) between the 4 columns around the operating point
(:func:`_columns`); one window for a step's sub-step angles (:func:`_table_at`,
:func:`_all_windows` for every column at once), or one angle (:func:`_scalar_at`,
:func:`_extra_at`). Units those of the tables (STE m, loss W, further columns their own).
"""
from __future__ import annotations

import bisect
import math

import numpy as np

MAX_WINDOW = 4096  # table increments one communication step may span (forced_response.propagator)


def padded_rows(a, n_angle: int, nts: int) -> np.ndarray:
    """A table (n_angle, n_torque, n_speed) as rows per (torque, speed) column, padded with its first
    angles repeated (module docstring): (n_torque * n_speed, n_angle + MAX_WINDOW + 2)."""
    pad = MAX_WINDOW + 2
    a = np.asarray(a, dtype=float).reshape(n_angle, nts).T
    reps = int(math.ceil((n_angle + pad) / n_angle))
    return np.ascontiguousarray(np.tile(a, (1, reps))[:, :n_angle + pad])


def _axis_weights(axis: tuple, value: float) -> tuple[int, float]:
    """Index and weight of linear interpolation on a sorted axis, clamped at its ends."""
    if len(axis) == 1 or value <= axis[0]:
        return 0, 0.0
    if value >= axis[-1]:
        return len(axis) - 2, 1.0
    i = bisect.bisect_right(axis, value) - 1
    return i, (value - axis[i]) / (axis[i + 1] - axis[i])


def _columns(dm, torque: float, speed: float):
    """Rows (of the transposed tables) of the 4 (torque, speed) columns around the point, and their
    bilinear weights."""
    it, wt = _axis_weights(dm.torque_axis, torque)
    isp, ws = _axis_weights(dm.speed_axis, speed)
    ns = len(dm.speed_axis)
    i1, s1 = min(it + 1, len(dm.torque_axis) - 1), min(isp + 1, ns - 1)
    rows = np.array([it * ns + isp, it * ns + s1, i1 * ns + isp, i1 * ns + s1])
    return rows, np.array([(1 - wt) * (1 - ws), (1 - wt) * ws, wt * (1 - ws), wt * ws])


def _axis_weights_of(axis: tuple, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_axis_weights` of each of ``values``."""
    v = np.asarray(values, dtype=float)
    if len(axis) == 1:
        return np.zeros(v.shape, dtype=np.intp), np.zeros(v.shape)
    a = np.asarray(axis, dtype=float)
    i = np.clip(np.searchsorted(a, v, side="right") - 1, 0, len(a) - 2)
    w = (v - a[i]) / (a[i + 1] - a[i])
    below, above = v <= a[0], v >= a[-1]
    return np.where(below, 0, np.where(above, len(a) - 2, i)), np.where(below, 0.0, np.where(above, 1.0, w))


def _columns_of(dm, torque: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_columns` of each operating point: rows and weights, (n, 4) each."""
    it, wt = _axis_weights_of(dm.torque_axis, torque)
    isp, ws = _axis_weights_of(dm.speed_axis, speed)
    ns = len(dm.speed_axis)
    i1, s1 = np.minimum(it + 1, len(dm.torque_axis) - 1), np.minimum(isp + 1, ns - 1)
    rows = np.stack([it * ns + isp, it * ns + s1, i1 * ns + isp, i1 * ns + s1], axis=1)
    return rows, np.stack([(1 - wt) * (1 - ws), (1 - wt) * ws, wt * (1 - ws), wt * ws], axis=1)


def _table_at(dm, table_t: np.ndarray, angles: np.ndarray, cols, weights) -> np.ndarray:
    """Table value at ``angles`` (increasing from ``angles[0]``): periodic-linear in angle,
    bilinear in (torque, speed).

    ``table_t`` is (n_columns, n_angle + pad) with the first angles repeated at the end,
    so the window of angles of one step, starting inside the period, never wraps: the 4
    columns are cut to that window, blended, and interpolated in angle.
    """
    a0 = math.fmod(float(angles[0]), dm.period) / dm.d_angle
    i0 = int(a0)
    rel = (angles - angles[0]) / dm.d_angle + (a0 - i0)
    n = int(rel[-1]) + 2
    window = weights @ table_t[cols, i0:i0 + n]
    return np.interp(rel, dm.window_x[:n], window)


def _all_windows(dm, angles: np.ndarray, cols, weights, x_t=None) -> np.ndarray:
    """:func:`_table_at` for the STE and every further column at once: (1 + n_x, len(angles)).

    ``x_t``: a table block in the layout of ``dm.x_t`` (default ``dm.x_t``; the coast flank's)."""
    a0 = math.fmod(float(angles[0]), dm.period) / dm.d_angle
    i0 = int(a0)
    rel = (angles - angles[0]) / dm.d_angle + (a0 - i0)
    n = int(rel[-1]) + 2
    block = (dm.x_t if x_t is None else x_t)[cols, :, i0:i0 + n]  # (4 columns, 1 + n_x, n): blended in one product
    window = (weights @ block.reshape(len(cols), -1)).reshape(-1, n)
    j = rel.astype(np.intp)
    lo = window[:, j]
    return lo + (rel - j) * (window[:, j + 1] - lo)


def _extra_at(dm, angle: float, cols, weights) -> np.ndarray:
    """Every further column's fluctuation at one angle (n_x,)."""
    return _all_windows(dm, np.array([float(angle)]), cols, weights)[1:, 0]


def _scalar_at(dm, table_t: np.ndarray, angle: float, cols, weights) -> float:
    """:func:`_table_at` at one angle with scalar arithmetic (cheaper than arrays for one point)."""
    a0 = math.fmod(angle, dm.period) / dm.d_angle
    i0 = int(a0)
    v0, v1 = weights @ table_t[cols, i0:i0 + 2]
    return float(v0 + (a0 - i0) * (v1 - v0))
