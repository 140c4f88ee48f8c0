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
