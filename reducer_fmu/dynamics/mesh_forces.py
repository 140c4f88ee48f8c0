"""Generalised mesh forces of the excitation channels beyond the transmission error.

The excitation tables (:mod:`reducer_fmu.excitation.tables`) give, per mesh position, sums over
the contacts in the plane-of-action frame; here they become generalised forces on the
12 DOF of the mesh element's two nodes (pinion node, gear node: ``[x, y, z, thx, thy,
thz]`` each, global frame of :mod:`reducer_fmu.structure.mesh`). Each channel is a list
of *columns*: a scalar table ``u(angle, torque, speed)`` (its fluctuation about the angle
mean: the mean deflects the structure, it does not vibrate it) times a fixed 12-vector.

Frame (:mod:`reducer_fmu.structure.mesh`): ``n_t`` the transverse line of action (from
the pinion's base-circle tangent point T1 to the gear's T2; the +s direction), ``e_z``
the shaft axis, ``n = cos(beta_b) n_t + h sin(beta_b) e_z`` the contact normal (``h = -1``
right-hand pinion, +1 left-hand), ``e_r = n_t x e_z`` the normal of the plane of action
(``T1 - O1 = rb1 e_r``, ``T2 - O2 = -rb2 e_r``), P the pitch point on the gear plane.

Contact points. A contact at path position ``s`` and face position ``zeta`` (from the
middle of the face, slice coordinate) sits at ``X = P + s n_t + h zeta e_z``: the contact
lines of a helical pair lie in the plane of action perpendicular to ``n`` (the grid has
``ds/dzeta = -tan(beta_b)``, so ``dX/dzeta = -tan(beta_b) n_t + h e_z``, and
``n . dX/dzeta = 0`` needs the factor h). The face is centred on the gear plane.

Load centre (channel ``load_centre``, one column). The static mesh force ``F_c n`` acts
at the contacts, not at P; the TE channel applies it at P. The difference is a moment
``M = sum F_c (X_c - P) x n``. Both the lever arm and the force lie in the plane of
action, so M is along its normal: ``M = h (sin(beta_b) lc_path - cos(beta_b) lc_face) e_r``
(``n_t x n = h sin(beta_b) e_r``, ``e_z x n = -cos(beta_b) e_r``). In the global frame it has
components about both transverse axes (x and y), equal and opposite on the two gears:
the contact force on the pinion is ``-F n`` (moment ``-M``), on the gear ``+F n`` (``+M``).
Column: ``u = sin(beta_b) lc_path - cos(beta_b) lc_face`` (N.m), vector
``h [0, -e_r, 0, +e_r]``. There is no force term (the total force is P/cos(beta_b) at
every position) and no torque about the shaft axes (the force moves along itself).

Friction (channel ``friction``, three columns). The friction force on the pinion at a
contact is ``f e_r``, ``f = mu F sign(s)`` (towards the pinion root in approach, towards
its tip in recess: it opposes the pinion's slip ``v1 - v2 = -(w1 + w2) s e_r``; the sign
reverses at the pitch point); the gear takes ``-f e_r``. With ``X - O1 = rb1 e_r + rho1
n_t + h zeta e_z``, ``X - O2 = -rb2 e_r - rho2 n_t + h zeta e_z``, ``rho1 = rb1 tan(a_wt) + s``,
``rho2 = rb2 tan(a_wt) - s`` the moments are ``f (-rho1 e_z + h zeta n_t)`` on the pinion and
``f (-rho2 e_z - h zeta n_t)`` on the gear; summed over the contacts:

===================  =====================================================================
column (table)       12-vector per unit
===================  =====================================================================
``friction_force``   ``[e_r, -rb1 tan(a_wt) e_z, -e_r, -rb2 tan(a_wt) e_z]`` (per N)
``friction_arm``     ``[0, -e_z, 0, +e_z]`` (per N.m; ``sum mu F |s|``)
``friction_tilt``    ``h [0, n_t, 0, -n_t]`` (per N.m; ``sum mu F sign(s) zeta``)
===================  =====================================================================

Check (a test): the power of these forces in the rigid rotation of the pair (pinion
``w1 e_z``, gear ``-w2 e_z``, ``rb1 w1 = rb2 w2``) is ``-(w1 + w2) friction_arm``, minus
the sliding power loss.

Coast flank (``flank="coast"``, reducer_fmu/excitation/coast_flank.py). The same construction in the
coast plane-of-action frame: ``n_t -> n_tc = -cos(a_wt) e_t + sin(a_wt) e_c``, ``n -> m_c =
cos(beta_b) n_tc - h sin(beta_b) e_z``, ``e_r -> e_rc = e_z x n_tc`` (``T1c - O1 = rb1 e_rc``),
contacts at ``X = P + s n_tc + h zeta e_z`` (``s`` towards the pinion tip; approach is
``s > 0`` there), the friction force on the pinion ``mu F sgn e_rc`` with the coast sliding
sense ``sgn = -sign(s)``, read from the ``coast_`` tables. With ``sigma = +1`` on the drive
flank and ``-1`` on the coast flank (``e_r = sigma n_t x e_z``) every column is

===================  =====================================================================
``load_centre``      ``u = sin(beta_b) lc_path - sigma cos(beta_b) lc_face``, ``h [0, -e_r, 0, +e_r]``
``friction_force``   ``[e_r, -sigma rb1 tan(a_wt) e_z, -e_r, -sigma rb2 tan(a_wt) e_z]``
``friction_arm``     ``[0, -e_z, 0, +e_z]``
``friction_tilt``    ``sigma h [0, n_t, 0, -n_t]``
===================  =====================================================================

(``n_t x n = h sin(beta_b) e_r`` and ``e_z x n = -sigma cos(beta_b) e_r``; the pinion's
friction moment is ``sigma f (-rho1 e_z + h zeta n_t)``, and ``sum f s = sigma friction_arm``.)
The coast columns are named with the suffix ``_coast``; the power check holds as on the
drive flank (a test).

Left out (second order in the fluctuations, or structure rather than excitation): the
moments of the *dynamic* mesh-force fluctuation about the moving load centre, the
tilting stiffness of the distributed contact, and the change of the normal load by the
friction torques (the load sharing balances ``T / rb1``).

On a structure (:func:`flank_columns`): a flank's columns whose channel is on, as
generalised forces on the structure's DOF, with their tables as fluctuations about the
angle mean (the modal model's further columns, both flanks).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reducer_fmu.excitation.geometry import PairGeometry
from reducer_fmu.structure.mesh import coast_contact_normal, helix_sign, mesh_layout

FLANKS = ("drive", "coast")

CHANNELS = ("te", "load_centre", "friction")
EXTRA_CHANNELS = CHANNELS[1:]


@dataclass(frozen=True)
class Frame:
    """Unit vectors of the plane-of-action frame and the signs/arms the columns need (global frame)."""

    n: np.ndarray
    n_t: np.ndarray
    e_r: np.ndarray
    e_z: np.ndarray
    point: np.ndarray  # pitch point P, m
    pinion_centre: np.ndarray
    gear_centre: np.ndarray
    h: int
    beta_b: float
    rho1_pitch: float  # rb1 tan(alpha_wt), m
    rho2_pitch: float  # rb2 tan(alpha_wt), m
    flank: str = "drive"

    @property
    def sigma(self) -> int:
        """+1 on the drive flank, -1 on the coast flank (module docstring)."""
        return 1 if self.flank == "drive" else -1

    def contact_point(self, s, zeta) -> np.ndarray:
        """Global position(s) (..., 3) of contacts at path position ``s`` and face position ``zeta`` (m)."""
        s = np.asarray(s, dtype=float)[..., None]
        zeta = np.asarray(zeta, dtype=float)[..., None]
        return self.point + s * self.n_t + self.h * zeta * self.e_z


def frame(g: PairGeometry, mounting_angle: float, hand: str, pinion_centre=(0.0, 0.0, 0.0),
          flank: str = "drive") -> Frame:
    """:class:`Frame` of pair ``g`` mounted as in :func:`reducer_fmu.structure.mesh.mesh_layout`,
    for the drive or the coast flank's plane of action (module docstring)."""
    if flank not in FLANKS:
        raise ValueError(f"flank must be one of {', '.join(FLANKS)}, got {flank!r}")
    lay = mesh_layout(g, mounting_angle, hand, pinion_centre)
    h = helix_sign(hand)
    sigma = 1 if flank == "drive" else -1
    n = lay.n if flank == "drive" else coast_contact_normal(g.alpha_wt, g.beta_b, mounting_angle, hand)
    e_z = np.array([0.0, 0.0, 1.0])
    n_t = (n - sigma * h * math.sin(g.beta_b) * e_z) / math.cos(g.beta_b)
    e_r = sigma * np.cross(n_t, e_z)
    t = math.tan(g.alpha_wt)
    return Frame(n=n, n_t=n_t, e_r=e_r, e_z=e_z, point=lay.point, pinion_centre=lay.pinion_centre,
                 gear_centre=lay.gear_centre, h=h, beta_b=g.beta_b, rho1_pitch=g.rb1 * t, rho2_pitch=g.rb2 * t,
                 flank=flank)


@dataclass(frozen=True)
class Column:
    """One excitation column: ``u`` (n_angle, n_torque, n_speed) in ``unit`` times ``vector`` (12,)."""

    channel: str
    name: str
    unit: str
    u: np.ndarray
    vector: np.ndarray


def _vec(pinion_force, pinion_moment, gear_force, gear_moment) -> np.ndarray:
    return np.concatenate([pinion_force, pinion_moment, gear_force, gear_moment])


def columns(tables: dict, fr: Frame, flank: str = "drive") -> list[Column]:
    """The columns of the load-centre and friction channels (module docstring) from ``tables``.

    ``flank="coast"`` reads the ``coast_`` tables with the coast frame ``fr`` (``frame(...,
    flank="coast")``); its column names end in ``_coast``. Returns [] for tables without the
    channel arrays (built with ``channels=False`` or by an older version).
    """
    if flank != fr.flank:
        raise ValueError(f"columns of the {flank} flank need the {flank} flank's frame, got the {fr.flank} one")
    pre, suf = ("", "") if flank == "drive" else ("coast_", "_coast")
    names = ("lc_path", "lc_face", "friction_force", "friction_arm", "friction_tilt")
    if any(pre + k not in tables for k in names):
        return []
    u = {k: np.asarray(tables[pre + k], dtype=float) for k in names}
    z3 = np.zeros(3)
    sb, cb, sigma = math.sin(fr.beta_b), math.cos(fr.beta_b), fr.sigma
    lc = sb * u["lc_path"] - sigma * cb * u["lc_face"]
    return [
        Column("load_centre", "load_centre_moment" + suf, "N.m", lc, fr.h * _vec(z3, -fr.e_r, z3, fr.e_r)),
        Column("friction", "friction_force" + suf, "N", u["friction_force"],
               _vec(fr.e_r, -sigma * fr.rho1_pitch * fr.e_z, -fr.e_r, -sigma * fr.rho2_pitch * fr.e_z)),
        Column("friction", "friction_arm" + suf, "N.m", u["friction_arm"], _vec(z3, -fr.e_z, z3, fr.e_z)),
        Column("friction", "friction_tilt" + suf, "N.m", u["friction_tilt"],
               sigma * fr.h * _vec(z3, fr.n_t, z3, -fr.n_t)),
    ]


def flank_columns(model, st, tables, wanted, n_angle: int, nts: int, flank: str = "drive"):
    """The further excitation columns of ``flank`` whose channel is in ``wanted`` (module docstring).

    Returns ``(cols, Q, du, mean)``: the :class:`Column` list, their
    generalised forces ``Q`` (n_dof, n_x), their tables as fluctuations about the angle mean
    ``du`` (n_x, n_angle, n_torque * n_speed) and the means (n_x, n_torque * n_speed); the last
    three None when no column is on.
    """
    cols = []
    if wanted:
        fr = frame(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                   pinion_centre=st.coordinates[st.pinion_node], flank=flank)
        cols = [c for c in columns(tables, fr, flank=flank) if c.channel in wanted]
    if not cols:
        return cols, None, None, None
    Q = np.zeros((st.n_dof, len(cols)))
    for c, col in enumerate(cols):
        Q[st.mesh.dof_map(), c] = col.vector
    u = np.stack([np.asarray(col.u, dtype=float).reshape(n_angle, nts) for col in cols])
    mean = u.mean(axis=1)
    return cols, Q, u - mean[:, None, :], mean
