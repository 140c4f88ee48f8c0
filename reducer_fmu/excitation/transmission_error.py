"""Loaded static transmission error: load sharing over slices with surface errors (eqs. 21-26).

At each mesh position the contacts (all slices of all tooth pairs in contact) act as
parallel springs ``k_i`` with initial separations ``eps_i`` (waviness; positive =
material missing, eq. 23). For an approach ``x`` along the transverse line of
action a contact carries ``k_i (x - eps_i)`` if ``x > eps_i`` and nothing
otherwise (eq. 24), and the loads balance the transmitted force ``P = T / rb1``
(eq. 25)::

    f(x) = sum_i k_i max(x - eps_i, 0) = P

``f`` is continuous, convex, piecewise linear and non-decreasing in ``x``, so the
root is found exactly by a Newton walk from the right that ends on the right linear
piece (:func:`solve_load_sharing`). The study's +/- step iteration is kept
as :func:`solve_load_sharing_stepping` for comparison.

The loaded STE is ``x`` itself (m, along the transverse line of action); with no
surface errors it is ``P / km`` (eq. 22).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def solve_approach(k, eps, load):
    """Exact approach ``x`` solving ``sum_i k_i max(x - eps_i, 0) = P`` at every position.

    Parameters
    ----------
    k : ndarray (n_pos, n_contacts)
        Contact stiffness along the transverse line of action, N/m (0 = not in contact).
    eps : ndarray (n_pos, n_contacts)
        Initial separation, m (positive = material missing).
    load : float or ndarray (n_pos,)
        Transmitted force P along the transverse line of action, N (> 0).

    Returns
    -------
    x : ndarray (n_pos,)
        Approach, m (the loaded STE).

    Notes
    -----
    ``f(x)`` is convex and piecewise linear, so Newton's method started to the right of
    the root walks left monotonically and lands exactly on the root once it is on the
    right linear piece (finite termination; each step can only drop contacts). The start
    ``x0 = (P + sum k eps) / sum k`` is the root if every contact stays loaded and is
    always to the right of it (``f(x0) >= sum k (x0 - eps) = P``), so a mesh without
    contact loss is solved in one step. Stops when no row changes its loaded set.
    """
    k = np.asarray(k, dtype=float)
    eps = np.asarray(eps, dtype=float)
    load = np.broadcast_to(np.asarray(load, dtype=float), k.shape[:1])
    if np.any(load <= 0.0):
        raise ValueError("load sharing needs a positive transmitted force")
    k_sum = k.sum(axis=1)
    if np.any(k_sum <= 0.0):
        raise ValueError("a mesh position has no tooth in contact")
    x = (load + (k * eps).sum(axis=1)) / k_sum
    active = (eps < x[:, None]) & (k > 0.0)
    rows = np.arange(len(x))
    for _ in range(k.shape[1] + 2):
        ka = np.where(active[rows], k[rows], 0.0)
        x_new = x.copy()
        x_new[rows] = (load[rows] + (ka * eps[rows]).sum(axis=1)) / ka.sum(axis=1)
        new_active = (eps[rows] < x_new[rows, None]) & (k[rows] > 0.0)
        changed = np.any(new_active != active[rows], axis=1)
        x = x_new
        active[rows] = new_active
        rows = rows[changed]
        if rows.size == 0:
            break
    else:  # pragma: no cover - bounded by the number of linear pieces
        raise RuntimeError("load-sharing Newton iteration did not terminate")
    return x


def contact_loads(k, eps, x):
    """Loads of every contact for approach ``x`` (eq. 24): ``k max(x - eps, 0)``, N."""
    return k * np.maximum(np.asarray(x)[:, None] - eps, 0.0)


def solve_load_sharing(k, eps, load):
    """Exact solve of eqs. 24-25 at every mesh position: ``(x, loads)``.

    ``x`` (n_pos,) is the loaded static transmission error (m, see :func:`solve_approach`
    for the arguments); ``loads`` (n_pos, n_contacts) the load of each contact in N, zero
    where the contact opens (delta < 0).
    """
    x = solve_approach(k, eps, load)
    return x, contact_loads(k, eps, x)


def contact_law(eps, k, in_contact):
    """The mesh's force law per position as sorted arrays: ``(law_eps, law_k)`` (n_pos, n_max).

    Row i holds the contacts in geometric contact at position i, sorted by ascending
    separation ``eps`` (m), with their stiffness ``k`` (N/m): the transverse mesh force at an
    approach ``x`` is ``sum_j law_k[i, j] max(x - law_eps[i, j], 0)`` (eq. 24-25's left side),
    piecewise linear with a kink at each ``law_eps``. Rows are padded at the end with
    ``eps`` = the row's largest separation and ``k = 0`` (they add nothing);
    ``n_max`` is the largest count over the positions.
    """
    eps = np.asarray(eps, dtype=float)
    k = np.asarray(k, dtype=float)
    in_contact = np.asarray(in_contact, dtype=bool)
    n_max = max(int(in_contact.sum(axis=1).max(initial=0)), 1)
    order = np.argsort(np.where(in_contact, eps, np.inf), axis=1, kind="stable")[:, :n_max]
    law_eps = np.take_along_axis(eps, order, axis=1)
    law_k = np.take_along_axis(np.where(in_contact, k, 0.0), order, axis=1)
    pad = ~np.take_along_axis(in_contact, order, axis=1)
    largest = np.max(np.where(pad, -np.inf, law_eps), axis=1, keepdims=True)
    law_eps = np.where(pad, np.broadcast_to(largest, law_eps.shape), law_eps)
    return law_eps, np.where(pad, 0.0, law_k)


def solve_load_sharing_stepping(k, eps, load, step, max_steps=10_000_000):
    """The study's solve: step the approach by +/- ``step`` until the load balance flips.

    Starts at the ideal TE0 = P / km (eq. 22) and walks each position (vectorised over
    positions) until ``f(x) - P`` changes sign; the result is within ``step`` of the
    exact root. Kept as the reference the exact solve is checked and timed against.

    Returns ``(x, n_iterations)``; raises ``RuntimeError`` if ``max_steps`` is reached.
    """
    k = np.asarray(k, dtype=float)
    eps = np.asarray(eps, dtype=float)
    load = np.broadcast_to(np.asarray(load, dtype=float), k.shape[:1])
    x = load / k.sum(axis=1)

    def residual(xv):
        return (k * np.maximum(xv[:, None] - eps, 0.0)).sum(axis=1) - load

    r = residual(x)
    direction = np.where(r > 0.0, -1.0, 1.0)
    active = np.ones(len(x), dtype=bool)
    n = 0
    while active.any():
        n += 1
        if n > max_steps:
            raise RuntimeError("step iteration did not converge")
        x_new = x + np.where(active, direction * step, 0.0)
        r_new = residual(x_new)
        flipped = active & ((np.sign(r_new) != np.sign(r)) | (r_new == 0.0))
        # stop at whichever side of the root is closer, as a +/- stepper would
        closer_new = np.abs(r_new) < np.abs(r)
        x = np.where(active & (~flipped | closer_new), x_new, x)
        r = np.where(active & (~flipped | closer_new), r_new, r)
        active &= ~flipped
    return x, n


def mean_relative_error(y_sim, y_exp):
    """MRE = (1/N) sum |(y_sim - y_exp) / y_exp| x 100 % (eq. 26).

    Raises ``ValueError`` if any ``y_exp`` is zero (the metric is undefined there).
    """
    y_sim = np.asarray(y_sim, dtype=float)
    y_exp = np.asarray(y_exp, dtype=float)
    if y_sim.shape != y_exp.shape:
        raise ValueError(f"MRE needs equal shapes, got {y_sim.shape} and {y_exp.shape}")
    if np.any(y_exp == 0.0):
        raise ValueError("MRE is undefined where the measured value is zero")
    return float(np.mean(np.abs((y_sim - y_exp) / y_exp)) * 100.0)


def load_te_csv(path, rb1: float | None = None):
    """Read a measured TE curve: columns ``pinion_angle_deg`` and ``te_um`` or ``te_urad``.

    ``te_um`` is TE along the line of action in micrometres; ``te_urad`` is angular TE
    of the pinion in microradians, turned into length with the base radius ``rb1`` (m),
    as the study does (section 6). Returns ``(angle_rad, te_m)``.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        cols = reader.fieldnames or []
        if "pinion_angle_deg" not in cols or not ({"te_um", "te_urad"} & set(cols)):
            raise ValueError(f"{path}: needs columns pinion_angle_deg and te_um or te_urad, "
                             f"got {', '.join(cols) or 'none'}")
        col = "te_um" if "te_um" in cols else "te_urad"
        if col == "te_urad" and rb1 is None:
            raise ValueError(f"{path}: angular TE (te_urad) needs the base radius rb1")
        ang, te = [], []
        for row_no, row in enumerate(reader, start=2):
            try:
                ang.append(float(row["pinion_angle_deg"]))
                te.append(float(row[col]))
            except (TypeError, ValueError):
                raise ValueError(f"{path}: row {row_no}: not a number in "
                                 f"pinion_angle_deg or {col}") from None
    if len(ang) < 2:
        raise ValueError(f"{path}: needs at least 2 rows of data")
    angle = np.radians(ang)
    te_m = np.asarray(te) * (1e-6 if col == "te_um" else 1e-6 * rb1)
    return angle, te_m


def mre_against_measurement(angle_sim, te_sim, period, angle_exp, te_exp):
    """MRE (eq. 26) of a simulated periodic TE curve against a measured one.

    The simulated curve (``angle_sim`` rad, ``te_sim`` m, repeating every ``period`` rad)
    is interpolated at the measured angles.
    """
    y = np.interp(np.mod(angle_exp, period), angle_sim, te_sim, period=period)
    return mean_relative_error(y, te_exp)
