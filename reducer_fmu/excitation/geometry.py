"""Involute helical gear pair: radii, transverse quantities, path and ratios of contact.

Conventions (used by every module downstream):

* Pinion (member 1) drives, gear (member 2) is driven.
* ``s`` is the position on the transverse line of action (m), measured from the
  pitch point towards the pinion tip (method.md section 3). Contact starts at
  ``s_start < 0`` (pinion root, gear tip: approach) and ends at ``s_end > 0``
  (pinion tip: recess).
* Roll distances ``rho1 = rb1 tan(alpha_wt) + s`` and ``rho2 = rb2 tan(alpha_wt) - s``
  are the transverse radii of curvature of the flanks at the contact point.
* The pinion angle ``phi`` (rad) advances the contact along +s at ``rb1`` per radian.
  Tooth pair ``k`` (pinion tooth ``k mod z1``, gear tooth ``-k mod z2``), slice at
  axial position ``z`` (0..b) sits at ``s = s_start + rb1 phi - k pbt - z tan(beta_b)``
  (slice method: each slice is the transverse profile shifted by the helix, eq. 18-19).
* ``u1 = k pbt + rho1`` and ``u2 = rho2 - k pbt`` are coordinates of a flank point
  unwrapped around the whole base circle (length ``z pbt``): a material point keeps
  its ``u`` as the gear turns, so a field periodic in ``u`` is continuous from tooth
  to tooth (the whole-gear waviness of eqs. 4-7 lives on it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def inv(alpha):
    """Involute function inv(a) = tan(a) - a."""
    return np.tan(alpha) - alpha


def inv_inverse(value: float) -> float:
    """Angle whose involute is ``value`` (Newton iteration, |value| < 1)."""
    a = (3.0 * value) ** (1.0 / 3.0) if value > 0 else 0.0
    for _ in range(50):
        f = math.tan(a) - a - value
        a -= f / math.tan(a) ** 2 if a != 0.0 else f
        if abs(f) < 1e-15:
            break
    return a


@dataclass(frozen=True)
class PairGeometry:
    """Derived geometry of a helical pair, SI (m, rad). See module docstring for conventions."""

    z1: int
    z2: int
    mn: float
    b: float
    alpha_n: float
    beta: float
    mt: float  # transverse module
    alpha_t: float  # transverse pressure angle (reference)
    alpha_wt: float  # operating transverse pressure angle
    beta_b: float  # base helix angle
    a: float  # operating centre distance
    r1: float
    r2: float  # reference radii
    rb1: float
    rb2: float  # base radii
    ra1: float
    ra2: float  # tip radii
    rf1: float
    rf2: float  # root radii
    pbt: float  # transverse base pitch
    s_start: float  # start of active path (approach), < 0
    s_end: float  # end of active path (recess), > 0
    eps_alpha: float  # transverse contact ratio
    eps_beta: float  # overlap ratio
    alpha2_1: float  # half tooth angle on the base circle, pinion (eq. 10's alpha_2)
    alpha2_2: float  # same, gear
    rho_f1: float  # root fillet radius, pinion
    rho_f2: float
    r_int1: float  # inner (bore) radius of the gear body, pinion (eq. 16)
    r_int2: float

    @property
    def eps_gamma(self) -> float:
        return self.eps_alpha + self.eps_beta

    @property
    def path_length(self) -> float:
        return self.s_end - self.s_start

    @property
    def ratio(self) -> float:
        return self.z2 / self.z1

    @property
    def mesh_angle(self) -> float:
        """Pinion rotation of one mesh cycle (one base pitch), rad."""
        return 2.0 * math.pi / self.z1

    @property
    def helix_shift(self) -> float:
        """Shift of the contact along the transverse path across the face width, b tan(beta_b)."""
        return self.b * math.tan(self.beta_b)


def pair_geometry(pair) -> PairGeometry:
    """Derived geometry from the ``[pair]`` table of a model (SI dataclass).

    ISO 21771 relations; profile shift handled through the operating pressure angle.
    """
    z1, z2, mn, b = pair.z1, pair.z2, pair.mn, pair.b
    alpha_n, beta = pair.alpha_n, pair.beta
    mt = mn / math.cos(beta)
    alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
    beta_b = math.atan(math.tan(beta) * math.cos(alpha_t))
    r1, r2 = mt * z1 / 2.0, mt * z2 / 2.0
    rb1, rb2 = r1 * math.cos(alpha_t), r2 * math.cos(alpha_t)
    inv_wt = float(inv(alpha_t)) + 2.0 * (pair.x1 + pair.x2) * math.tan(alpha_n) / (z1 + z2)
    alpha_wt = inv_inverse(inv_wt)
    a = (rb1 + rb2) / math.cos(alpha_wt)
    ra1 = r1 + (pair.ha + pair.x1) * mn
    ra2 = r2 + (pair.ha + pair.x2) * mn
    rf1 = r1 - (pair.hf - pair.x1) * mn
    rf2 = r2 - (pair.hf - pair.x2) * mn
    pbt = math.pi * mt * math.cos(alpha_t)
    s_end = math.sqrt(ra1**2 - rb1**2) - rb1 * math.tan(alpha_wt)
    s_start = -(math.sqrt(ra2**2 - rb2**2) - rb2 * math.tan(alpha_wt))
    eps_alpha = (s_end - s_start) / pbt
    eps_beta = b * math.sin(beta) / (math.pi * mn)
    # half tooth angle on the base circle: pi/(2z) + inv(alpha_t) + shift term (ISO 21771 s_b)
    alpha2_1 = math.pi / (2 * z1) + float(inv(alpha_t)) + 2 * pair.x1 * math.tan(alpha_n) / z1
    alpha2_2 = math.pi / (2 * z2) + float(inv(alpha_t)) + 2 * pair.x2 * math.tan(alpha_n) / z2
    return PairGeometry(z1=z1, z2=z2, mn=mn, b=b, alpha_n=alpha_n, beta=beta, mt=mt,
                        alpha_t=alpha_t, alpha_wt=alpha_wt, beta_b=beta_b, a=a, r1=r1, r2=r2,
                        rb1=rb1, rb2=rb2, ra1=ra1, ra2=ra2, rf1=rf1, rf2=rf2, pbt=pbt,
                        s_start=s_start, s_end=s_end, eps_alpha=eps_alpha, eps_beta=eps_beta,
                        alpha2_1=alpha2_1, alpha2_2=alpha2_2,
                        rho_f1=pair.rho_f * mn, rho_f2=pair.rho_f * mn,
                        r_int1=pair.r_int1, r_int2=pair.r_int2)


def roll_distances(g: PairGeometry, s):
    """Transverse flank radii of curvature (rho1, rho2) at path position ``s`` (m)."""
    s = np.asarray(s, dtype=float)
    return g.rb1 * math.tan(g.alpha_wt) + s, g.rb2 * math.tan(g.alpha_wt) - s


def roll_angle(g: PairGeometry, s, member: int = 1):
    """Roll angle (rad) of the contact point on member 1 (pinion) or 2 (gear): rho / rb."""
    rho1, rho2 = roll_distances(g, s)
    return rho1 / g.rb1 if member == 1 else rho2 / g.rb2


def load_angle(g: PairGeometry, s, member: int = 1):
    """Angle alpha_1 of eqs. 10-16: load line vs the normal to the tooth centre line.

    alpha_1 = rho / rb - alpha_2 (roll angle minus the half tooth angle on the base circle).
    """
    alpha2 = g.alpha2_1 if member == 1 else g.alpha2_2
    return roll_angle(g, s, member) - alpha2


def is_approach(s):
    """True where the contact is before the pitch point (pinion dedendum, gear addendum)."""
    return np.asarray(s) < 0.0


@dataclass(frozen=True)
class ContactGrid:
    """Every slice of every tooth pair that can be in contact, at each pinion angle.

    Arrays have shape ``(n_phi, n_pairs, n_slices)`` unless said otherwise.
    """

    phi: np.ndarray  # (n_phi,) pinion angle, rad
    z: np.ndarray  # (n_slices,) axial slice centres, m
    width: float  # slice width, m
    pair_index: np.ndarray  # (n_phi, n_pairs) tooth-pair number k
    s: np.ndarray  # path position of the slice centre, m
    weight: np.ndarray  # fraction of the slice's contact line inside the path, 0..1
    in_contact: np.ndarray  # bool, weight > 0
    u1: np.ndarray  # unwrapped pinion flank coordinate, m
    u2: np.ndarray  # unwrapped gear flank coordinate, m


def contact_grid(g: PairGeometry, phi, n_slices: int) -> ContactGrid:
    """Path positions of all slices of all candidate tooth pairs at pinion angles ``phi``.

    Candidate pairs at each angle are the ``ceil((path + b tan beta_b) / pbt) + 1``
    pairs that can touch the path somewhere across the face width; the rest of the
    gear carries no load.

    A slice's contact line spans ``width tan(beta_b)`` along the path; ``weight`` is the
    fraction of it inside ``[s_start, s_end]``, so a slice enters and leaves contact
    gradually and the slice sum integrates the contact length exactly (eqs. 18-19) at
    any number of slices instead of jumping by whole slices. For a spur pair
    (beta_b = 0) the weight is 1 inside the half-open path ``[s_start, s_end)``, else 0.
    """
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    width = g.b / n_slices
    z = (np.arange(n_slices) + 0.5) * width
    n_pairs = int(math.ceil((g.path_length + g.helix_shift) / g.pbt)) + 1
    k0 = np.floor(g.rb1 * phi / g.pbt).astype(np.int64)
    k = k0[:, None] - np.arange(n_pairs)[None, :]
    s = (g.s_start + g.rb1 * phi[:, None, None] - k[:, :, None] * g.pbt
         - z[None, None, :] * math.tan(g.beta_b))
    half = 0.5 * width * math.tan(g.beta_b)
    if half > 0.0:
        inside = np.minimum(s + half, g.s_end) - np.maximum(s - half, g.s_start)
        weight = np.clip(inside / (2.0 * half), 0.0, 1.0)
    else:
        weight = ((s >= g.s_start) & (s < g.s_end)).astype(float)
    in_contact = weight > 0.0
    rho1, rho2 = roll_distances(g, s)
    u1 = k[:, :, None] * g.pbt + rho1
    u2 = rho2 - k[:, :, None] * g.pbt
    return ContactGrid(phi=phi, z=z, width=width, pair_index=k, s=s, weight=weight,
                       in_contact=in_contact, u1=u1, u2=u2)
