"""The assembled structural model both forms build, its DOF convention and the element scatter-add.

Each node has 6 DOF ``[x, y, z, thx, thy, thz]`` (m, rad; :data:`DOF_NAMES`), global DOF
``6 node + i``; DOFs that are not a 6-DOF node's (the reducer form's sensors, housing modes
and driveline) follow the nodes. An element gives its own ``M()``, ``K()``, ``C()`` and
``dof_map()`` (the convention of :mod:`.beam`); :func:`assemble` adds them into the global
matrices. The acceleration outputs start with the 4 bearing seats in :data:`SEAT_ORDER`.
SI throughout.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reducer_fmu.excitation.geometry import PairGeometry
from .mesh import MeshElement

DOF_NAMES = ("x", "y", "z", "thx", "thy", "thz")
SEAT_ORDER = ("input_left", "input_right", "output_left", "output_right")


@dataclass(frozen=True, eq=False)
class Structure:
    """The assembled structural model (SI).

    Attributes
    ----------
    M, K, C : (n_dof, n_dof) ndarray
        Mass (kg ...), stiffness including the mean mesh stiffness (N/m ...) and damping
        (Rayleigh on the structure plus mesh damping).
    K_mesh, C_mesh : (n_dof, n_dof) ndarray
        The mesh's contributions alone (already inside K and C): the mesh element's and, with
        ``mesh_coupling = "slices"``, its tilt residual's (:class:`.mesh.MeshTilt`; the dynamic
        mesh laws replace only ``mesh.k V V^T``).
    mesh : MeshElement
        With ``nodes`` = (pinion node, gear node) and ``V`` (12,).
    coordinates : (n_nodes, 3) ndarray
        Undeformed node positions (m).
    node_groups : dict name -> ndarray of node ids ("input shaft", "output shaft", "housing").
    pinion_node, gear_node : int
    seat_nodes, bearing_nodes : (4,) int arrays (housing master nodes, shaft bearing nodes),
        in :data:`SEAT_ORDER`.
    k_mesh_transverse : float, mean mesh stiffness along the transverse line of action (N/m).
    rayleigh : (alpha, beta), 1/s and s (NaN with modal damping).
    elements : tuple of every element (for inspection).
    geometry : PairGeometry.
    acc_outputs : ((name, (dof_x, dof_y, dof_z)), ...), the acceleration outputs: the 4
        seats in :data:`SEAT_ORDER`, then the sensors (reducer form).
    dof_groups : dict name -> global DOF ids of DOFs that are not 6-DOF nodes' (reducer
        form: "housing" = every superelement DOF, "housing modes", "sensors",
        "driveline").
    superelement : the placed :class:`.superelement.Superelement` (reducer form) or None.
    form : "study" or "reducer".
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    K_mesh: np.ndarray
    C_mesh: np.ndarray
    mesh: MeshElement
    coordinates: np.ndarray
    node_groups: dict
    pinion_node: int
    gear_node: int
    seat_nodes: np.ndarray
    bearing_nodes: np.ndarray
    k_mesh_transverse: float
    rayleigh: tuple
    elements: tuple = field(repr=False)
    geometry: PairGeometry = field(repr=False)
    acc_outputs: tuple = ()  # ((name, (dof_x, dof_y, dof_z)), ...): seats first, then sensors
    dof_groups: dict = field(default_factory=dict)  # extra DOF groups (reducer form): name -> DOF ids
    superelement: object = None  # the placed housing superelement (reducer form)
    form: str = "study"
    static: object = None  # reducer form: the .static_deflection.StaticModel (bearing loads, gear tilt)
    static_state: object = None  # its solution at [operating].input_torque_nm

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof(self, node: int, name: str) -> int:
        """Global DOF index of DOF ``name`` (one of :data:`DOF_NAMES`) at ``node``."""
        return 6 * int(node) + DOF_NAMES.index(name)


def assemble(elements, n_dof: int, damping: bool = True):
    """Scatter-add every element's ``M(), K(), C()`` into global (n_dof, n_dof) arrays
    (``C`` None without ``damping``: M and K are the same either way)."""
    M, K = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    C = np.zeros((n_dof, n_dof)) if damping else None
    for el in elements:
        idx = el.dof_map()
        ix = np.ix_(idx, idx)
        M[ix] += el.M()
        K[ix] += el.K()
        if damping:
            C[ix] += el.C()
    return M, K, C


def seat_outputs(seat_nodes) -> tuple:
    """``((name, (dof_x, dof_y, dof_z)), ...)`` of the 4 seats in :data:`SEAT_ORDER`."""
    return tuple((name, tuple(6 * int(node) + i for i in range(3))) for name, node in zip(SEAT_ORDER, seat_nodes))
