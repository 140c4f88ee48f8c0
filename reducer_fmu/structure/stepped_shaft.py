"""A stepped shaft as beam elements: node positions that include every required point, and the
elements between them (method.md section 7: 13 nodes per shaft in the study).

Positions are axial, shaft-local, in m; the elements are :class:`.beam.ShaftElement` along
global z, each with the section (outer and inner diameter) of the shaft step it lies in.
"""
from __future__ import annotations

import heapq

import numpy as np

from .beam import ShaftElement

_TOL_M = 1e-9  # positions closer than 1 nm are the same point


def node_positions(length, required_positions=(), n_nodes=13):
    """Axial node positions on a shaft that include every required position exactly.

    Parameters
    ----------
    length : float
        Shaft length (m); nodes span [0, length].
    required_positions : array_like
        Positions (m) that must be nodes (bearing and gear centres, section steps).
        Values within 1 nm of each other or of an end are merged.
    n_nodes : int
        Total number of nodes (13 per shaft in the study, section 7).

    Returns
    -------
    z : ndarray, shape (n_nodes,)
        Strictly increasing, ``z[0] = 0``, ``z[-1] = length``. The free nodes are
        shared among the gaps between fixed points so that the longest element is as
        short as possible (greedy allocation, optimal for this min-max problem), and
        are evenly spaced inside each gap.

    Raises
    ------
    ValueError
        if a required position lies outside [0, length] or there are more fixed
        points than ``n_nodes``.
    """
    length = float(length)
    if not (np.isfinite(length) and length > 0):
        raise ValueError(f"shaft length must be > 0, got {length!r}")
    req = np.atleast_1d(np.asarray(required_positions, dtype=float)).ravel()
    bad = req[~((req >= -_TOL_M) & (req <= length + _TOL_M))]
    if bad.size:
        raise ValueError(f"required node positions {bad.tolist()} m lie outside the shaft "
                         f"[0, {length}] m")
    pts = np.sort(np.concatenate([[0.0, length], np.clip(req, 0.0, length)]))
    fixed = pts[np.concatenate([[True], np.diff(pts) > _TOL_M])]
    fixed[-1] = length  # a required point within 1 nm of the end is the end
    n_free = int(n_nodes) - fixed.size
    if n_free < 0:
        raise ValueError(f"{fixed.size} distinct required node positions (including both ends) "
                         f"do not fit in n_nodes={n_nodes}")
    gaps = np.diff(fixed)
    extra = np.zeros(gaps.size, dtype=int)
    heap = [(-g, k) for k, g in enumerate(gaps)]
    heapq.heapify(heap)
    for _ in range(n_free):
        _, k = heapq.heappop(heap)
        extra[k] += 1
        heapq.heappush(heap, (-gaps[k] / (extra[k] + 1), k))
    parts = [fixed[k] + gaps[k] * np.arange(extra[k] + 1) / (extra[k] + 1) for k in range(gaps.size)]
    return np.concatenate(parts + [[length]])


def shaft_mesh(sections, node_positions, E, nu, rho, first_node=0, shear_model="hutchinson"):
    """Shaft elements between consecutive nodes of a stepped shaft.

    Parameters
    ----------
    sections : sequence of (z_start, z_end, D, d)
        Stepped-shaft sections (m): axial extent, outer and inner diameter. They must
        not overlap; together they must cover every element.
    node_positions : (n,) array_like
        Strictly increasing axial node positions (m), e.g. from :func:`node_positions`.
    E, nu, rho : float
        Material (Pa, -, kg/m^3).
    first_node : int
        Global id of the node at ``node_positions[0]``; node k gets ``first_node + k``.
    shear_model : str
        See :func:`shear_coefficient`.

    Returns
    -------
    list of ShaftElement
        ``n - 1`` elements; element k joins nodes ``first_node + k`` and
        ``first_node + k + 1`` and takes the section containing its midpoint.

    Raises
    ------
    ValueError
        if the sections overlap or leave part of an element uncovered, or if a change
        of diameter falls strictly inside an element (the message names the position
        where a node is needed).
    """
    z = np.asarray(node_positions, dtype=float).ravel()
    if z.size < 2 or not np.all(np.isfinite(z)) or np.any(np.diff(z) <= _TOL_M):
        raise ValueError("node_positions must be at least two strictly increasing finite values (m)")
    sec = np.asarray(sections, dtype=float).reshape(-1, 4)
    if sec.shape[0] == 0:
        raise ValueError("no shaft sections given")
    sec = sec[np.argsort(sec[:, 0])]
    z0, z1, D, d = sec.T
    if np.any(z1 - z0 <= _TOL_M) or np.any(~(D > d)) or np.any(d < 0):
        raise ValueError("each section needs z_end > z_start and 0 <= d < D (m)")
    if np.any(z0[1:] < z1[:-1] - _TOL_M):
        k = int(np.argmax(z0[1:] < z1[:-1] - _TOL_M))
        raise ValueError(f"shaft sections overlap at z = {z0[k + 1]:.6g} m")

    za, zb = z[:-1], z[1:]
    # overlap length of every element (rows) with every section (columns)
    ov = np.clip(np.minimum(zb[:, None], z1[None, :]) - np.maximum(za[:, None], z0[None, :]), 0, None)
    inside = ov > _TOL_M
    covered = ov.sum(axis=1)
    gap = covered < (zb - za) - _TOL_M
    if np.any(gap):
        k = int(np.argmax(gap))
        raise ValueError(f"shaft element between z = {za[k]:.6g} m and {zb[k]:.6g} m is not "
                         f"fully covered by the sections")
    elements = []
    for k in range(za.size):
        js = np.flatnonzero(inside[k])
        geo = {(D[j], d[j]) for j in js}
        if len(geo) > 1:
            steps = [z1[j] for j in js[:-1] if (D[j], d[j]) != (D[j + 1], d[j + 1])]
            raise ValueError(f"shaft element between z = {za[k]:.6g} m and {zb[k]:.6g} m spans a "
                             f"diameter step at z = {steps[0]:.6g} m: put a node there")
        j = js[0]
        elements.append(ShaftElement((first_node + k, first_node + k + 1), float(zb[k] - za[k]),
                                     float(D[j]), float(d[j]), E, nu, rho, shear_model=shear_model))
    return elements
