"""The condensed housing of the study form: 24 x 24 K, M on the 4 bearing seats, an element (eq. 36).

The housing enters the structural model as a 24 x 24 stiffness ``K_h`` and mass
``M_h`` on 4 master nodes, the bearing seats, in this order::

    0 input shaft, left seat     1 input shaft, right seat
    2 output shaft, left seat    3 output shaft, right seat

and, node by node, DOF ``[x, y, z, thx, thy, thz]`` in the global frame (m, rad;
"left" = smaller z, the shafts run along global z), i.e. row ``6 k + i`` is DOF i of
seat k. **This is the order and the unit system (SI: N/m, N/rad, N.m/rad, kg, kg.m,
kg.m^2) a user must export from an FE tool** (for example a Craig-Bampton / Guyan
reduction with the 4 seat centres as retained nodes, each tied to its bore by an
RBE2/RBE3-type coupling) to use :func:`.housing_files.load_housing_matrices`.

Mounts: the condensed housing is free-free (6 rigid-body modes). The assembly grounds
it through mount springs acting on the master nodes (the simplest contract: there are
no other housing DOF left after condensation); the built-in frame housing
(:func:`.frame_housing.parametric_housing`) does not add mounts.

Where the matrices come from: an FE tool's export (:mod:`.housing_files`) or the built-in
frame housing (:mod:`.frame_housing`), condensed onto the seats by static condensation
(:mod:`.condensation`, eq. 36).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_MASTER_NODES = 4
N_MASTER_DOF = 6 * N_MASTER_NODES
SEAT_NAMES = ("input left", "input right", "output left", "output right")


@dataclass(frozen=True, eq=False)
class HousingSuperelement:
    """Condensed housing on the 4 bearing-seat master nodes (eq. 36).

    Parameters
    ----------
    nodes : tuple of 4 int
        Global node ids of the seats, in the order input left, input right,
        output left, output right (module docstring).
    K_h, M_h : (24, 24) ndarray
        Stiffness and mass, DOF node by node ``[x y z thx thy thz]`` (SI).
    C_h : (24, 24) ndarray or None
        Own damping of the housing (N.s/m ...); None gives zeros (then only the global
        Rayleigh damping, eq. 29, acts).
    """

    nodes: tuple
    K_h: np.ndarray
    M_h: np.ndarray
    C_h: np.ndarray | None = None

    def __post_init__(self):
        nodes = tuple(int(n) for n in self.nodes)
        if len(nodes) != N_MASTER_NODES or len(set(nodes)) != N_MASTER_NODES or min(nodes) < 0:
            raise ValueError(f"the housing needs 4 distinct non-negative seat node ids, got {self.nodes!r}")
        object.__setattr__(self, "nodes", nodes)
        for name in ("K_h", "M_h", "C_h"):
            a = getattr(self, name)
            if a is None:
                continue
            a = np.array(a, dtype=float)
            if a.shape != (N_MASTER_DOF, N_MASTER_DOF) or not np.all(np.isfinite(a)):
                raise ValueError(f"housing {name} must be a finite 24 x 24 matrix, got shape {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def M(self) -> np.ndarray:
        """Mass, 24 x 24 (kg, kg.m, kg.m^2)."""
        return self.M_h.copy()

    def K(self) -> np.ndarray:
        """Stiffness, 24 x 24 (N/m, N/rad, N.m/rad)."""
        return self.K_h.copy()

    def C(self) -> np.ndarray:
        """Own damping, 24 x 24 (zeros when none was given)."""
        return np.zeros((N_MASTER_DOF, N_MASTER_DOF)) if self.C_h is None else self.C_h.copy()

    def dof_map(self) -> np.ndarray:
        """Global DOF indices ``6 n + i``, shape (24,)."""
        return (6 * np.asarray(self.nodes)[:, None] + np.arange(6)).ravel()
