"""The coast flank: contact grid, engagement phase and waviness of the flank loaded in regeneration.

On coast (regeneration, negative input torque) the gear drives the pinion. The pinion still
turns positively about ``+z``; the teeth touch on their other flanks, the coast flanks, along
the other common tangent of the base circles (docs/excitation.md, "Coast flank"). SI (m, rad).

Frame (global frame of :mod:`reducer_fmu.structure.mesh`; ``e_c`` pinion centre -> gear
centre, ``e_t = e_z x e_c``, ``a = alpha_wt``, ``h`` the helix sign):

* coast transverse line of action ``n_tc = -cos(a) e_t + sin(a) e_c``, from the pinion's
  coast tangent point ``T1c`` (``T1c - O1 = rb1 e_rc``, ``e_rc = e_z x n_tc``) to the gear's;
  it carries the transverse part of the pinion's push on the gear, which now brakes the gear;
* contact normal ``m_c = cos(beta_b) n_tc - h sin(beta_b) e_z`` (the axial thrust reverses
  with the torque);
* a contact sits at ``X = P + s n_tc + h zeta e_z``: ``s`` from the pitch point towards the
  pinion tip, as on the drive flank (pinion roll distance ``rho1 = rb1 tan(a) + s``, gear
  ``rho2 = rb2 tan(a) - s``; the stiffness and friction laws of the drive flank apply at the
  same ``s``), and ``zeta`` the same slice coordinate (the same face end enters first).

The contact runs along ``-s``: from the pinion tip (``s_end``, approach, ``s > 0``) to the
pinion root (``s_start``, recess). For pinion tooth ``k`` and slice ``z`` (the drive grid's
indices, :func:`reducer_fmu.excitation.geometry.contact_grid`) at pinion angle ``phi``::

    s = D - s_start - rb1 phi + k pbt + z tan(beta_b),   D = 2 rb1 (alpha2_1 - inv(alpha_wt))

``D`` (:func:`engagement_offset`) is the pinion's operating tooth thickness along the line of
action: on one tooth at one section, drive and coast positions add up to ``D`` (the two
flanks are involutes of one base circle, ``2 alpha2_1`` apart on it). The mesh is the
zero-backlash one (``pair_geometry`` takes ``alpha_wt`` from the no-backlash condition, and
``D1 + D2 = pbt`` there): the lead's nonlinear mesh adds the backlash separately. Pinion
tooth ``k``'s coast flank meets gear tooth ``-(k + 1)`` (the one between pinion teeth k and k+1).

Waviness on the coast flank. Each coast flank carries its own spectrum
(``model.surface.coast``), read in that flank's own coordinates, the mirror images of the
drive flank's: the half turn about the centre line of pinion tooth 0 (in the middle of the
face) maps each drive flank of the pinion onto a coast flank, the half turn about the middle
of the space between gear teeth 0 and -1 does so for the gear, and both reverse the axial
coordinate. Thus

    pinion coast flank of tooth k:        u = -k pbt + rho1,              z' = b - z
    gear coast flank of tooth t = -(k+1): u = -(t + 1) pbt + rho2 = k pbt + rho2,   z' = b - z

in :func:`reducer_fmu.excitation.waviness.waviness` with the parameters given for that flank (``theta``
positive in the sense of that flank's contact lines: at ``theta = beta_b`` a coast contact
line lies on a crest). The drive flank's ``u`` runs from tooth to tooth in the order the
teeth enter the mesh, the coast flank's against it: the coast flanks' involutes unwind the
other way round the base circle, so this is the closed curve of the coast flanks.

Symmetry (a test checks it). With the same parameters on both flanks the toothing is
invariant under the half turn R about the line of centres at the instant ``phi_m / 2``
(pinion tooth 0 centred on it), which maps the drive flanks onto the coast flanks; the
static problem is also invariant under time reversal. So for every dry (frictionless) table

    coast_X(phi_m - phi) = X(phi),  phi_m = (D - 2 s_start + b tan(beta_b)) / rb1  (:func:`mirror_angle`)

with the sign of the mapped quantity: ``+`` for km, km_loaded, ste, lc_path (R keeps ``s``),
``-`` for lc_face (R reverses ``zeta``). Friction is not time-reversal invariant: the
friction magnitude maps, its direction relative to the profile does not (below), so with
friction the friction-corrected stiffness and what follows differ at O(mu).

Friction. The pinion's slip against the gear is ``(w1 + w2) s e_rc``; the friction force on
the pinion is ``-mu F sign(s) e_rc``: towards the pinion root in approach (``s > 0``), towards
its tip in recess, i.e. towards the pitch line on the pinion, now driven, and away from it
on the driving gear. As on the drive flank, with ``sgn = -1`` in approach and ``+1`` in
recess (here ``sgn = -sign(s)``) the force on the pinion is ``mu F sgn e_rc``. Relative to
the profile at a given ``s`` it is reversed against the drive flank: the friction terms of
the slice stiffness (eqs. 13-15) are taken with ``-mu``. The friction coefficient magnitude
is the drive flank's law at the same ``s`` (same rolling and sliding speeds, same curvature)
with the coast flank's ``Ra``.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .geometry import ContactGrid, PairGeometry, contact_grid, inv, roll_distances
from .waviness import member_field


def engagement_offset(g: PairGeometry) -> float:
    """``D = 2 rb1 (alpha2_1 - inv(alpha_wt))`` (m): drive plus coast path position of one pinion tooth."""
    return 2.0 * g.rb1 * (g.alpha2_1 - float(inv(g.alpha_wt)))


def coast_phase(g: PairGeometry) -> float:
    """Pinion angle (rad) by which the coast flank's contact pattern lags the drive flank's.

    The coast grid at ``phi`` is the drive grid's pattern (with the path reversed) at
    ``phi - coast_phase``: ``rb1 coast_phase = D - s_start - s_end``.
    """
    return (engagement_offset(g) - g.s_start - g.s_end) / g.rb1


def mirror_angle(g: PairGeometry) -> float:
    """``phi_m`` (rad): the coast flank at ``phi_m - phi`` is the mirror image of the drive flank at ``phi``."""
    return (engagement_offset(g) - 2.0 * g.s_start + g.helix_shift) / g.rb1


def coast_grid(g: PairGeometry, phi, n_slices: int) -> ContactGrid:
    """Every slice of every tooth pair that can touch on the coast flank at pinion angles ``phi``.

    Same layout as :func:`reducer_fmu.excitation.geometry.contact_grid` (``pair_index`` = pinion tooth
    k, slices ``z`` from the face end entering first, ``weight`` the share of the slice's
    contact line on the path), with ``s`` in the coast frame (module docstring) and ``u1``,
    ``u2`` the coast flanks' whole-gear coordinates (read at ``z' = b - z``: :func:`separation`).
    """
    # the coast contact moves along -s: run the drive grid on the reversed path, s_c = -s
    reversed_path = replace(g, s_start=-g.s_end, s_end=-g.s_start)
    grid = contact_grid(reversed_path, np.asarray(phi, dtype=float) - coast_phase(g), n_slices)
    s = -grid.s
    k = grid.pair_index[:, :, None]
    rho1, rho2 = roll_distances(g, s)
    return replace(grid, phi=np.atleast_1d(np.asarray(phi, dtype=float)), s=s,
                   u1=-k * g.pbt + rho1, u2=k * g.pbt + rho2)


def separation(g: PairGeometry, grid: ContactGrid, coast_surface) -> np.ndarray:
    """Initial separation (m, > 0 gap) of every coast contact of ``grid`` (:func:`coast_grid`).

    ``coast_surface`` is the coast flank's surface (``model.surface.coast``): its
    ``pinion`` and ``gear`` spectra in the coast flanks' coordinates (module docstring).
    """
    z = np.broadcast_to(g.b - grid.z, grid.s.shape)
    return (member_field(g, grid.u1, z, coast_surface.pinion, 1)
            + member_field(g, grid.u2, z, coast_surface.gear, 2))
