"""The mean mesh stiffness the structural model carries (method.md eq. 39).

The mesh element (:mod:`.mesh`) holds the *mean* over one mesh cycle of the mesh stiffness
``km(phi)`` of :func:`reducer_fmu.excitation.stiffness.mesh_stiffness` at the model's slices;
its fluctuation is the excitation (the dynamic model's transmission-error channel). N/m,
along the transverse line of action; angles in rad.
"""
from __future__ import annotations

import numpy as np

from reducer_fmu.excitation import stiffness
from reducer_fmu.excitation.geometry import PairGeometry, pair_geometry
from .mesh import helix_sign, mesh_vector


def mesh_cycle_angles(g: PairGeometry, n_positions: int) -> np.ndarray:
    """``n_positions`` pinion angles evenly over one mesh cycle (end point excluded), rad."""
    return np.arange(n_positions) * g.mesh_angle / n_positions


def mean_mesh_stiffness(model, g: PairGeometry | None = None) -> float:
    """Mean of km(phi) over one mesh cycle (eq. 39's mean mesh stiffness), N/m, transverse.

    Uses :func:`reducer_fmu.excitation.stiffness.mesh_stiffness` at the model's slices, quadrature
    points and ``positions_per_mesh_cycle``, without friction (friction changes km by a
    few % with the same mean shape, section 5; the modal model is the unloaded mean).
    """
    g = pair_geometry(model.pair) if g is None else g
    phi = mesh_cycle_angles(g, model.numerics.positions_per_mesh_cycle)
    km, _, _ = stiffness.mesh_stiffness(g, model.material, phi, model.numerics.slices,
                                        n_quad=model.numerics.quadrature_points)
    return float(np.mean(km))


def _slices(g: PairGeometry, k_slices: np.ndarray, grid, layout, hand: str):
    """``(w, d, V)`` of the touching slices: cycle-mean normal stiffness weights ``k_n,i / n_phi`` (N/m),
    contact points from P ``d_i`` (m, (n, 3)) and mesh vectors ``V_i`` ((n, 12); :func:`slice_coupling`)."""
    h = helix_sign(hand)
    e_z = np.array([0.0, 0.0, 1.0])
    n = layout.n
    n_t = (n - h * np.sin(g.beta_b) * e_z) / np.cos(g.beta_b)
    zeta = np.broadcast_to(grid.z - 0.5 * g.b, grid.s.shape)
    on = k_slices > 0.0
    d = grid.s[on][:, None] * n_t + h * zeta[on][:, None] * e_z
    X = layout.point + d
    V = mesh_vector(n, X - layout.pinion_centre, X - layout.gear_centre)
    return k_slices[on] / np.cos(g.beta_b) ** 2 / k_slices.shape[0], d, V


def slice_coupling(g: PairGeometry, k_slices: np.ndarray, grid, layout, hand: str) -> np.ndarray:
    """Cycle-mean mesh stiffness matrix (12, 12) over the slices: ``mean_phi sum_i k_n,i V_i V_i^T``.

    ``k_slices`` (n_phi, n_pairs, n_slices): transverse slice stiffnesses
    (:func:`reducer_fmu.excitation.stiffness.mesh_stiffness`), ``grid`` their contact grid,
    ``layout`` the :class:`.mesh.MeshLayout`. Slice i touches at
    ``X_i = P + s_i n_t + h zeta_i e_z`` (``zeta`` from the middle of the face; the frame of
    :mod:`reducer_fmu.dynamics.mesh_forces`), ``V_i = [n, (X_i - O1) x n, -n, -(X_i - O2) x n]``
    and ``k_n,i = k_i / cos^2(beta_b)``. Its translational block is the rank-1 element's
    (``sum k_n,i = k_n``); the rotational blocks add the tilt stiffness ``sum k_i (...)^2`` and
    the stiffness centroid off the pitch point. One slice at the pitch point: the rank-1 ``k_n V V^T``.
    """
    w, _, V = _slices(g, k_slices, grid, layout, hand)
    return np.einsum("i,ia,ib->ab", w, V, V)


def centroid_split(g: PairGeometry, k_slices: np.ndarray, grid, layout, hand: str) -> tuple[np.ndarray, np.ndarray]:
    """``(X_c, R)``: the slices' matrix :func:`slice_coupling` split as ``k_n V_c V_c^T + R``.

    ``X_c = P + sum_i k_n,i d_i / k_n`` (m, global) is the cycle-mean stiffness centroid in the plane
    of action (``d_i = X_i - P``, mean over the cycle, ``k_n = sum k_n,i``), ``V_c`` the mesh vector
    at ``X_c`` (:func:`.mesh.mesh_vector` with arms ``X_c - O1``, ``X_c - O2``) and
    ``R = sum_i k_n,i (V_i - V_c)(V_i - V_c)^T`` (12, 12; N/m, N/rad, N m/rad) the residual: the
    mesh's tilt stiffness about the centroid. ``V_i - V_c = [0, (d_i - d_c) x n, 0, -(d_i - d_c) x n]``
    with ``d_i - d_c`` and ``n`` in the plane of action, so ``R`` has no translational rows and no
    rows about the shaft axes: it is a pure couple along the plane of action's normal ``e_r``, equal
    and opposite on the two gears, that carries no force along ``n`` and no torque. The whole normal
    force of the slices, ``sum_i k_n,i V_i q = k_n V_c q``, is the rank-1 part's. One slice
    anywhere: ``R = 0``.
    """
    w, d, V = _slices(g, k_slices, grid, layout, hand)
    x_c = layout.point + w @ d / w.sum()
    D = V - mesh_vector(layout.n, x_c - layout.pinion_centre, x_c - layout.gear_centre)
    D[:, [0, 1, 2, 5, 6, 7, 8, 11]] = 0.0  # exactly zero (n - n, and d x n has no e_z part): no rounding left
    return x_c, np.einsum("i,ia,ib->ab", w, D, D)


def _model_slices(model, g: PairGeometry | None):
    g = pair_geometry(model.pair) if g is None else g
    phi = mesh_cycle_angles(g, model.numerics.positions_per_mesh_cycle)
    km, k_slices, grid = stiffness.mesh_stiffness(g, model.material, phi, model.numerics.slices,
                                                  n_quad=model.numerics.quadrature_points)
    return g, float(np.mean(km)), k_slices, grid


def mesh_split(model, layout, g: PairGeometry | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """``(k_t, X_c, R)`` at the model's slices (friction-free, as :func:`mean_mesh_stiffness`): the mean
    transverse stiffness (N/m), the stiffness centroid and the tilt residual of :func:`centroid_split`."""
    g, k_t, k_slices, grid = _model_slices(model, g)
    return (k_t,) + centroid_split(g, k_slices, grid, layout, model.structure.pinion_hand)


def mean_mesh_coupling(model, layout, g: PairGeometry | None = None) -> tuple[float, np.ndarray]:
    """``(k_t, K12)``: the mean transverse mesh stiffness (N/m) and the slices' cycle-mean 12 x 12
    matrix (:func:`slice_coupling`) at the model's slices (friction-free, as :func:`mean_mesh_stiffness`)."""
    g, k_t, k_slices, grid = _model_slices(model, g)
    return k_t, slice_coupling(g, k_slices, grid, layout, model.structure.pinion_hand)
