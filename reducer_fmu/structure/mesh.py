"""Gear-mesh element: a spring-damper along the contact normal joining pinion and gear nodes.

12 DOF: the pinion node's [x, y, z, thx, thy, thz] followed by the gear node's
(method.md section 7, eqs. 30-33).

Frame and sign conventions (global frame, both shaft axes along +z):

* The pinion rotates positively about +z (counter-clockwise seen from +z) and drives
  (geometry module docstring); the gear then turns negatively, theta2 = -theta1 z1/z2.
* ``e_c = (cos g, sin g, 0)`` points from the pinion centre to the gear centre, ``g``
  the *mounting angle* of the gear centre relative to the pinion (from +x about +z);
  ``e_t = e_z x e_c`` is the direction of the pinion's surface velocity at the pitch point.
* Transverse line of action of the driving flank (tangent to both base circles,
  passing the pitch point, running from the pinion's tangent point T1 to the gear's T2):
  ``n_t = cos(alpha_wt) e_t + sin(alpha_wt) e_c``. It carries the pinion's push on the
  gear: a positive tangential part (drives the gear) and a positive part along e_c
  (the separating force). This is the +s direction of the geometry module.
* Contact normal (unit, the direction of the normal tooth force on the gear):
  ``n = cos(beta_b) n_t + h sin(beta_b) e_z`` with h = -1 for a right-hand pinion and
  h = +1 for a left-hand one. (A right-hand helix turned positively about +z advances
  along +z like a right-hand screw; the gear, acting as the nut, pushes the pinion
  along +z, i.e. the force on the pinion, -F n, has +z part, so h = -1.)
* The mesh point is the pitch point on the gear plane, ``P = O1 + r_w1 e_c`` with the
  operating pitch radius r_w1 = a z1 / (z1 + z2); ``r_i = P - O_i``. With the slices' coupling
  (``[structure] mesh_coupling = "slices"``) the drive flank's V takes its arms at the slices'
  stiffness centroid instead, a point of the plane of action near P, and the tilt stiffness
  about it is the separate linear :class:`MeshTilt` (docs/structure.md).

* Coast flank (regeneration: the gear drives, the pinion still turns positively): the other
  common tangent, ``n_tc = -cos(alpha_wt) e_t + sin(alpha_wt) e_c``, and the contact normal
  ``m_c = cos(beta_b) n_tc - h sin(beta_b) e_z`` (the force of the coast flank on the gear,
  :func:`coast_contact_normal`); its mesh vector ``V_c`` uses the same mesh point P
  (:func:`coast_mesh_vector`, reducer_fmu/excitation/coast_flank.py for the rest of the coast frame).

Deflection (eq. 30): ``delta = V q`` with ``V = [n, r1 x n, -n, -(r2 x n)]`` (eq. 31's vector
form). ``V q = n . (u_P1 - u_P2)``, the approach of the pinion's material point at P
towards the gear's along n, u_Pi = u_i + theta_i x r_i: positive = the teeth press
together. A rigid rotation of the pair consistent with the ratio gives zero, and so
does any rigid motion of the two bodies together (both checked in the tests).

Stiffness (eq. 31): ``K_m = k_n V V^T``. :func:`reducer_fmu.excitation.stiffness.mesh_stiffness`
returns ``k_t``, the stiffness along the *transverse* line of action: the transverse
tooth force over the transverse deflection ``rb1 theta1 + rb2 theta2`` (eq. 21's TE).
For a torsional motion the normal approach is ``delta_n = cos(beta_b) delta_t`` (the
rotational part of V has e_z component r_w1 cos(alpha_wt) cos(beta_b) = rb1 cos(beta_b)),
and the transverse force is the transverse part of the normal force,
``F_t = cos(beta_b) F_n``. Equating ``F_t = k_t delta_t`` with ``F_n = k_n delta_n``:

    k_n = k_t / cos^2(beta_b)        (same strain energy: k_n delta_n^2 = k_t delta_t^2).

Damping (eq. 32): ``c = 2 zeta_m sqrt(k m1 m2 / (m1 + m2))`` with the equivalent masses of
the two gears along the transverse line of action, ``m_i = J_i / rb_i^2`` (the mass that,
moving along the line of action at the base-circle speed, has the gear's rotational
kinetic energy) and ``k = k_t``. This ``c_t`` is converted to the normal direction like
the stiffness, ``c_n = c_t / cos^2(beta_b)``, so that ``C_m = c_n V V^T`` damps the
torsional mesh mode with ratio zeta_m when the gears are otherwise free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def helix_sign(hand: str) -> int:
    """h of the contact normal: -1 for a right-hand pinion, +1 for a left-hand one (module docstring)."""
    if hand == "right":
        return -1
    if hand == "left":
        return 1
    raise ValueError(f"pinion hand must be 'right' or 'left', got {hand!r}")


def contact_normal(alpha_wt: float, beta_b: float, mounting_angle: float, hand: str = "right") -> np.ndarray:
    """Unit contact normal n (3,) in the global frame (module docstring).

    Parameters: operating transverse pressure angle ``alpha_wt``, base helix angle
    ``beta_b``, mounting angle of the gear centre relative to the pinion (rad), pinion
    helix ``hand``.
    """
    e_c = np.array([math.cos(mounting_angle), math.sin(mounting_angle), 0.0])
    e_z = np.array([0.0, 0.0, 1.0])
    e_t = np.cross(e_z, e_c)
    n_t = math.cos(alpha_wt) * e_t + math.sin(alpha_wt) * e_c
    return math.cos(beta_b) * n_t + helix_sign(hand) * math.sin(beta_b) * e_z


def coast_contact_normal(alpha_wt: float, beta_b: float, mounting_angle: float, hand: str = "right") -> np.ndarray:
    """Unit contact normal ``m_c`` (3,) of the coast flank (module docstring), global frame.

    ``m_c = cos(beta_b) n_tc - h sin(beta_b) e_z`` with the coast transverse line of action
    ``n_tc = -cos(alpha_wt) e_t + sin(alpha_wt) e_c``: the direction of the coast flank's normal
    force on the gear (it brakes the gear and still separates the centres; the thrust reverses).
    """
    e_c = np.array([math.cos(mounting_angle), math.sin(mounting_angle), 0.0])
    e_z = np.array([0.0, 0.0, 1.0])
    e_t = np.cross(e_z, e_c)
    n_tc = -math.cos(alpha_wt) * e_t + math.sin(alpha_wt) * e_c
    return math.cos(beta_b) * n_tc - helix_sign(hand) * math.sin(beta_b) * e_z


def coast_mesh_vector(g, mounting_angle: float, hand: str = "right", pinion_centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``V_c = [m_c, r1 x m_c, -m_c, -(r2 x m_c)]`` (12,) of pair ``g``: ``delta_c = V_c q`` (m).

    Same mesh point P as the drive flank's ``V``; ``delta_c > 0`` closes the coast flank. A
    rigid torsion of the pair gives ``V_c q = -V q``; an approach of the centres closes both.
    """
    lay = mesh_layout(g, mounting_angle, hand, pinion_centre)
    return mesh_vector(coast_contact_normal(g.alpha_wt, g.beta_b, mounting_angle, hand), lay.r1, lay.r2)


def mesh_vector(n, r1, r2) -> np.ndarray:
    """V = [n, r1 x n, -n, -(r2 x n)] (12,) of eqs. 30-31; delta = V q (m).

    Arms (or normals) given as rows (k, 3): one V per row, (k, 12), each the same numbers as
    the single-row call gives."""
    n, r1, r2 = (np.asarray(v, dtype=float) for v in (n, r1, r2))
    n = np.broadcast_to(n, np.broadcast_shapes(n.shape, r1.shape, r2.shape))
    return np.concatenate([n, np.cross(r1, n), -n, -np.cross(r2, n)], axis=-1)


@dataclass(frozen=True)
class MeshLayout:
    """Where the mesh sits: contact normal, mesh point and gear centres (m, global frame)."""

    n: np.ndarray  # (3,) unit contact normal
    point: np.ndarray  # (3,) mesh point (pitch point on the gear plane)
    pinion_centre: np.ndarray  # (3,)
    gear_centre: np.ndarray  # (3,)

    @property
    def r1(self) -> np.ndarray:
        return self.point - self.pinion_centre

    @property
    def r2(self) -> np.ndarray:
        return self.point - self.gear_centre


def mesh_layout(g, mounting_angle: float, hand: str = "right", pinion_centre=(0.0, 0.0, 0.0)) -> MeshLayout:
    """Mesh geometry of pair ``g`` (:class:`reducer_fmu.excitation.geometry.PairGeometry`), gear at ``mounting_angle``.

    The gear centre is ``pinion_centre + a e_c``; the mesh point is the operating pitch
    point on the common gear plane.
    """
    o1 = np.asarray(pinion_centre, dtype=float)
    e_c = np.array([math.cos(mounting_angle), math.sin(mounting_angle), 0.0])
    rw1 = g.a * g.z1 / (g.z1 + g.z2)
    return MeshLayout(n=contact_normal(g.alpha_wt, g.beta_b, mounting_angle, hand),
                      point=o1 + rw1 * e_c, pinion_centre=o1, gear_centre=o1 + g.a * e_c)


def normal_stiffness(k_transverse: float, beta_b: float) -> float:
    """k_n = k_t / cos^2(beta_b): normal-direction stiffness from the transverse one (N/m)."""
    return k_transverse / math.cos(beta_b) ** 2


def mesh_damping(k: float, m1: float, m2: float, zeta: float) -> float:
    """c = 2 zeta sqrt(k m1 m2 / (m1 + m2)) (eq. 32), N s/m for k in N/m and m in kg."""
    return 2.0 * zeta * math.sqrt(k * m1 * m2 / (m1 + m2))


@dataclass(frozen=True)
class MeshElement:
    """Spring-damper along V between ``nodes = (pinion_node, gear_node)``.

    Attributes: ``V`` (12,) (eq. 31 vector form, m and m/rad), ``k`` normal stiffness
    (N/m), ``c`` normal damping (N s/m), ``beta_b`` base helix angle (rad, to convert
    transverse quantities).
    """

    nodes: tuple[int, int]
    V: np.ndarray
    k: float
    c: float
    beta_b: float

    def K(self) -> np.ndarray:
        return self.k * np.outer(self.V, self.V)

    def C(self) -> np.ndarray:
        return self.c * np.outer(self.V, self.V)

    def M(self) -> np.ndarray:
        return np.zeros((12, 12))

    def dof_map(self) -> np.ndarray:
        return (6 * np.asarray(self.nodes)[:, None] + np.arange(6)[None, :]).ravel()

    def deflection(self, q_local) -> np.ndarray:
        """Normal mesh deflection delta = V q (eq. 30) for local 12-DOF vectors (..., 12), m."""
        return np.asarray(q_local) @ self.V

    def excitation(self, k_transverse, ste_transverse) -> np.ndarray:
        """Generalised mesh force (..., 12) of eq. 42 from transverse km(t) and STE(t).

        ``F = k_t STE_t V / cos(beta_b)``: the normal force k_n (cos(beta_b) STE_t),
        distributed by V (eq. 33). Units N and N m for N/m and m inputs.
        """
        f_n = np.asarray(k_transverse) * np.asarray(ste_transverse) / math.cos(self.beta_b)
        return np.asarray(f_n)[..., None] * self.V


@dataclass(frozen=True)
class MeshTilt:
    """The slices' tilt residual (:func:`.mesh_stiffness.centroid_split`) as a linear spring-damper.

    ``R`` (12, 12) on the mesh nodes' DOF, as :class:`MeshElement`; the damper is
    ``c_over_k R`` (the mesh damper distributed as the stiffness, eq. 32's ``c_n / k_n``). It carries
    no force along the contact normal and no torque: the contact law stays the rank-1 element's.
    """

    nodes: tuple[int, int]
    R: np.ndarray
    c_over_k: float

    def K(self) -> np.ndarray:
        return np.array(self.R)

    def C(self) -> np.ndarray:
        return self.c_over_k * np.array(self.R)

    def M(self) -> np.ndarray:
        return np.zeros((12, 12))

    def dof_map(self) -> np.ndarray:
        return (6 * np.asarray(self.nodes)[:, None] + np.arange(6)[None, :]).ravel()


def mesh_element(g, k_transverse: float, zeta: float, polar_inertias: tuple[float, float],
                 nodes: tuple[int, int], mounting_angle: float, hand: str = "right",
                 pinion_centre=(0.0, 0.0, 0.0), point=None) -> MeshElement:
    """The mesh element of pair ``g`` with mean transverse stiffness ``k_transverse`` (N/m).

    ``polar_inertias = (J1, J2)`` (kg m^2) give the equivalent masses J_i / rb_i^2 of the
    mesh damping (eq. 32, module docstring); ``zeta`` is the mesh damping ratio. ``point`` (3,), m:
    where V takes its arms, in place of the pitch point (the slices' stiffness centroid,
    :func:`.mesh_stiffness.centroid_split`).
    """
    lay = mesh_layout(g, mounting_angle, hand, pinion_centre)
    x = lay.point if point is None else np.asarray(point, dtype=float)
    V = mesh_vector(lay.n, x - lay.pinion_centre, x - lay.gear_centre)
    m1 = polar_inertias[0] / g.rb1**2
    m2 = polar_inertias[1] / g.rb2**2
    c_t = mesh_damping(k_transverse, m1, m2, zeta)
    cb2 = math.cos(g.beta_b) ** 2
    return MeshElement(nodes=(int(nodes[0]), int(nodes[1])), V=V, k=k_transverse / cb2,
                       c=c_t / cb2, beta_b=g.beta_b)
