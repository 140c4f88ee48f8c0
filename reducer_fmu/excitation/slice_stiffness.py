"""Stiffness of one slice of one tooth pair: potential-energy method (method.md section 5, eqs. 9-17).

Every stiffness here is the stiffness **along the transverse line of action**: a force
``F_t`` (N) acting along the transverse line of action, per unit approach ``delta_t`` (m)
of the two flanks measured along that same line, i.e. the direction of the transmission
error of eq. 21 and of the load ``P = T_in / rb1`` of eq. 22. Each slice of axial width
``L`` is treated as a spur gear whose profile is the transverse profile (slice method,
eqs. 18-20). A structural model whose mesh spring acts along the flank normal ``n``
(eq. 31) needs ``k_n = km / cos(beta_b)**2`` (force and deflection both projected). The
slices are summed into km by :mod:`reducer_fmu.excitation.stiffness`.

Conventions are those of :mod:`reducer_fmu.excitation.geometry`: ``s`` is the position on the
transverse path (m), from the pitch point towards the pinion tip; ``s < 0`` is approach.
Member 1 is the driving pinion, member 2 the driven gear.

The tooth (one member) is a cantilever on its base; with ``a`` the angle of the point
where the tangent from the flank point touches the base circle (measured from the tooth
centre line, the contact is at ``a = -alpha_1``):

* half thickness ``h(a) = rb [sin a + (a2 - a) cos a]``,
* height along the centre line ``y(a) = rb [cos a - (a2 - a) sin a]``,
  ``dy = -rb (a2 - a) cos a da``,
* the contact force ``F`` along the line of action has components ``F_b`` normal to the
  centre line and ``F_a`` along it (compressive); with a friction force ``mu F`` along
  the flank, ``F_b / F = cos a1 - zeta mu sin a1`` and ``F_a / F = sin a1 + zeta mu cos a1``
  (method.md eqs. 13-15 text), ``zeta = +1`` in approach (``s < 0``) and ``-1`` in recess:
  on the driving pinion friction points away from the pitch line, on the driven gear
  towards it, which is towards the root of both in approach and towards the tip of both
  in recess; at the pitch point sliding, and friction, vanish (``zeta = 0``),
* the moment at a section ``M = F_b (y_c - y) - F_a h_c``,
* ``1/k_b = int M^2 / (F^2 E I) dy``, ``1/k_s = int 1.2 (F_b/F)^2 / (G A) dy``,
  ``1/k_a = int (F_a/F)^2 / (E A) dy`` with ``I = (2h)^3 L / 12``, ``A = 2 h L``,
  ``G = E / (2 (1 + nu))``. At ``mu = 0`` these are exactly eqs. 10-12.

Integration runs from the contact to the base of the tooth:

* root circle below the base circle (``rf < rb``, the pinion of the default model): the
  involute part down to the base circle, plus a straight segment of constant half
  thickness ``rb sin(a2)`` from the base circle (``y = rb cos a2``) down to where that
  flank line meets the root circle (``y = sqrt(rf^2 - (rb sin a2)^2)``), as method.md
  section 5 asks;
* root circle above the base circle (``rf > rb``, the gear of the default model): the
  cantilever starts at the root circle, so the involute part stops where the involute
  radius ``rb sqrt(1 + (a2 - a)^2)`` equals ``rf``.

The root fillet itself is not modelled as a variable section (its flexibility is in the
gear-body term of Sainsot et al. 2004, eq. 16, which is referred to the root circle).
Friction enters the tooth terms only; the gear-body term (eq. 16) and the Hertz term
(eq. 9) are those of the frictionless load.

Friction in approach unloads the bending arm (``F_b`` down, the opposing moment of ``F_a``
up), in recess it loads it: a slice is stiffer with friction in approach and softer in
recess, and the two nearly cancel in the mean (see the report of the tests).
"""
from __future__ import annotations

import math
import warnings
from functools import lru_cache

import numpy as np

from .geometry import PairGeometry, inv, load_angle

# Sainsot, Velex & Duverger (2004) coefficients of eq. 16, rows L*, M*, P*, Q*;
# columns A..F of X* = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F.
SAINSOT_COEFFICIENTS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])
# Range of the finite-element cases the coefficients were fitted on (h_f = r_f / r_int,
# theta_f in rad), as quoted with the formula in secondary sources; not re-checked against
# the 2004 paper itself. Outside it eq. 16 extrapolates.
SAINSOT_HF_RANGE = (1.4, 7.0)
SAINSOT_THETA_F_RANGE = (0.01, 0.12)


@lru_cache(maxsize=16)
def _gauss_legendre(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _member(g: PairGeometry, member: int):
    """(rb, alpha_2, rf, r_int) of member 1 (pinion) or 2 (gear)."""
    if member == 1:
        return g.rb1, g.alpha2_1, g.rf1, g.r_int1
    if member == 2:
        return g.rb2, g.alpha2_2, g.rf2, g.r_int2
    raise ValueError(f"member must be 1 or 2, got {member!r}")


def friction_sign(s):
    """zeta of the friction terms: +1 in approach (s < 0), -1 in recess (s > 0), 0 at the pitch point."""
    return -np.sign(np.asarray(s, dtype=float))


def _involute_end_angle(rb: float, a2: float, rf: float) -> float:
    """Tangent-point angle where the cantilever's involute part ends (base or root circle)."""
    if rf >= rb:
        return a2 - math.sqrt((rf / rb) ** 2 - 1.0)
    return a2


def _compliances(g, material, s, member, width, m_signed, n_quad):
    """Bending, shear, axial compliances (m/N) for signed friction ``m = zeta mu`` (arrays like s)."""
    rb, a2, rf, _ = _member(g, member)
    E, nu = material.E, material.nu
    G = E / (2.0 * (1.0 + nu))
    L = width
    a1 = np.asarray(load_angle(g, s, member), dtype=float)
    m = np.broadcast_to(np.asarray(m_signed, dtype=float), a1.shape)
    shape = a1.shape
    a1 = a1.ravel()
    m = m.ravel()
    ca1, sa1 = np.cos(a1), np.sin(a1)
    fb = ca1 - m * sa1  # F_b / F, normal to the centre line
    fa = sa1 + m * ca1  # F_a / F, along the centre line (compressive)
    # contact point (a = -alpha_1)
    hc = rb * (-sa1 + (a2 + a1) * ca1)
    yc = rb * (ca1 + (a2 + a1) * sa1)

    # involute part, a from -alpha_1 to the end angle, fixed Gauss-Legendre
    x, w = _gauss_legendre(int(n_quad))
    lo = -a1[:, None]
    hi = _involute_end_angle(rb, a2, rf)
    half = 0.5 * (hi - lo)
    a = lo + half * (x[None, :] + 1.0)
    wq = half * w[None, :]
    ca, sa = np.cos(a), np.sin(a)
    t = a2 - a
    h = rb * (sa + t * ca)
    y = rb * (ca - t * sa)
    jac = rb * t * ca  # |dy/da|
    moment = fb[:, None] * (yc[:, None] - y) - fa[:, None] * hc[:, None]
    bending = np.sum(wq * moment**2 * jac / (E * (2.0 / 3.0) * h**3 * L), axis=1)
    area_integral = np.sum(wq * jac / h, axis=1)  # int dy / h, shared by shear and axial
    shear = area_integral * 1.2 * fb**2 / (G * 2.0 * L)
    axial = area_integral * fa**2 / (E * 2.0 * L)

    if rf < rb:
        # straight root segment, constant half thickness hb, from y1 (base circle) down to y0
        hb = rb * math.sin(a2)
        y1 = rb * math.cos(a2)
        d = y1 - math.sqrt(rf**2 - hb**2)
        m1 = fb * (yc - y1) - fa * hc  # moment at the base circle; M = m1 + fb (y1 - y) below
        bending = bending + (m1**2 * d + m1 * fb * d**2 + fb**2 * d**3 / 3.0) / (
            E * (2.0 / 3.0) * hb**3 * L)
        shear = shear + 1.2 * fb**2 * d / (G * 2.0 * hb * L)
        axial = axial + fa**2 * d / (E * 2.0 * hb * L)
    return {"bending": bending.reshape(shape), "shear": shear.reshape(shape),
            "axial": axial.reshape(shape)}


def hertz_stiffness(material, width: float) -> float:
    """Hertz contact stiffness of one slice, eq. 9: ``k_h = pi E L / (4 (1 - nu^2))`` (N/m).

    Parameters
    ----------
    material : object with ``E`` (Pa) and ``nu``
    width : float
        Slice width ``L`` (m).
    """
    return math.pi * material.E * width / (4.0 * (1.0 - material.nu**2))


def tooth_compliances(g: PairGeometry, material, s, member: int, width: float, mu=0.0,
                      n_quad: int = 24) -> dict:
    """Bending, shear and axial-compression compliances of one tooth, eqs. 10-15 (m/N).

    Parameters
    ----------
    g : PairGeometry
    material : object with ``E`` (Pa) and ``nu``
    s : array_like
        Contact positions on the transverse path (m); meaningful in ``[s_start, s_end]``.
    member : {1, 2}
        1 = driving pinion, 2 = driven gear.
    width : float
        Slice width ``L`` (m).
    mu : float or array_like
        Friction coefficient at the contact, broadcast against ``s``; its direction
        (``zeta``) is set by the sign of ``s`` (see module docstring).
    n_quad : int
        Gauss-Legendre points on the involute part (the straight root segment of a tooth
        whose root circle is below its base circle is integrated in closed form).

    Returns
    -------
    dict with ``bending``, ``shear``, ``axial``: arrays shaped like ``s`` (m/N), the
    compliances of one tooth to a force along the transverse line of action.
    At ``mu = 0`` they are eqs. 10, 11, 12 (plus the straight root segment).
    """
    s = np.asarray(s, dtype=float)
    m_signed = friction_sign(s) * np.asarray(mu, dtype=float)
    return _compliances(g, material, s, member, width, m_signed, n_quad)


def sainsot_coefficients(h_f: float, theta_f: float):
    """Coefficients (L*, M*, P*, Q*) of eq. 16 at ``h_f = r_f / r_int`` and ``theta_f`` (rad).

    ``X* = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F`` with the table of
    method.md section 5 (Sainsot, Velex & Duverger 2004), ``SAINSOT_COEFFICIENTS``.
    """
    basis = np.array([1.0 / theta_f**2, h_f**2, h_f / theta_f, 1.0 / theta_f, h_f, 1.0])
    return tuple(float(v) for v in SAINSOT_COEFFICIENTS @ basis)


def body_parameters(g: PairGeometry, s, member: int) -> dict:
    """Parameters of the Sainsot-Velex gear-body formula (eq. 16) for one member.

    Returns
    -------
    dict with
        ``h_f`` = r_f / r_int; ``theta_f`` (rad), half tooth angle at the root circle:
        ``alpha_2 - inv(arccos(rb / rf))`` if ``rf >= rb``, else ``alpha_2`` (the flank
        below the base circle is the straight, constant-thickness segment of the
        cantilever model, so the half angle at the base circle is used);
        ``S_f = 2 r_f theta_f`` (m); ``u_f`` (array like ``s``, m) = ``rb / cos(alpha_1) - r_f``,
        the distance from the root circle to where the load line (tangent to the base
        circle) crosses the tooth centre line (Sainsot's definition);
        ``L``, ``M``, ``P``, ``Q``: the coefficients L*, M*, P*, Q*;
        ``in_range``: whether (h_f, theta_f) lie in the range the formula was fitted on.
    """
    rb, a2, rf, r_int = _member(g, member)
    h_f = rf / r_int
    theta_f = a2 - float(inv(math.acos(rb / rf))) if rf >= rb else a2
    coef_l, coef_m, coef_p, coef_q = sainsot_coefficients(h_f, theta_f)
    a1 = np.asarray(load_angle(g, s, member), dtype=float)
    u_f = rb / np.cos(a1) - rf
    in_range = (SAINSOT_HF_RANGE[0] <= h_f <= SAINSOT_HF_RANGE[1]
                and SAINSOT_THETA_F_RANGE[0] <= theta_f <= SAINSOT_THETA_F_RANGE[1])
    return {"h_f": h_f, "theta_f": theta_f, "S_f": 2.0 * rf * theta_f, "u_f": u_f,
            "L": coef_l, "M": coef_m, "P": coef_p, "Q": coef_q, "in_range": in_range}


def body_compliance(g: PairGeometry, material, s, member: int, width: float):
    """Gear-body (fillet-foundation) compliance of one member, eq. 16 (m/N, array like s).

    ``1/k_f = cos^2(a1) / (E L) [L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2(a1))]``
    with the quantities of :func:`body_parameters`. Friction is not included (eq. 16 has
    none). Warns (RuntimeWarning) when ``h_f`` or ``theta_f`` is outside the fitted range
    (``SAINSOT_HF_RANGE``, ``SAINSOT_THETA_F_RANGE``): the value is then an extrapolation.
    """
    p = body_parameters(g, s, member)
    if not p["in_range"]:
        warnings.warn(f"gear body of member {member}: h_f = {p['h_f']:.3f}, theta_f = "
                      f"{p['theta_f']:.4f} rad outside the range of Sainsot et al. (2004) "
                      f"(h_f {SAINSOT_HF_RANGE}, theta_f {SAINSOT_THETA_F_RANGE}); eq. 16 "
                      "extrapolates", RuntimeWarning, stacklevel=2)
    a1 = np.asarray(load_angle(g, s, member), dtype=float)
    ratio = p["u_f"] / p["S_f"]
    bracket = p["L"] * ratio**2 + p["M"] * ratio + p["P"] * (1.0 + p["Q"] * np.tan(a1) ** 2)
    return np.cos(a1) ** 2 / (material.E * width) * bracket


def pair_stiffness_signed(g, material, s, width, m_signed, n_quad):
    """Eq. 17 (N/m, like ``s``) for signed friction ``m_signed = zeta mu``, no contact mask."""
    comp = 1.0 / hertz_stiffness(material, width)
    for member in (1, 2):
        parts = _compliances(g, material, s, member, width, m_signed, n_quad)
        comp = comp + parts["bending"] + parts["shear"] + parts["axial"]
        comp = comp + body_compliance(g, material, s, member, width)
    return 1.0 / comp


def slice_pair_stiffness(g: PairGeometry, material, s, width: float, mu=0.0,
                         n_quad: int = 24):
    """Stiffness of one slice of one tooth pair, eq. 17 (N/m, array like ``s``).

    ``1/k = 1/k_h + sum over pinion and gear of (1/k_b + 1/k_s + 1/k_a + 1/k_f)``, along
    the transverse line of action, for a slice of axial width ``width`` (m). Zero outside
    the active path ``[s_start, s_end)``. ``mu`` (scalar or like ``s``) as in
    :func:`tooth_compliances`.
    """
    s = np.asarray(s, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), s.shape)
    k = np.zeros(s.shape)
    on = (s >= g.s_start) & (s < g.s_end)
    if np.any(on):
        k[on] = pair_stiffness_signed(g, material, s[on], width,
                                      friction_sign(s[on]) * mu[on], n_quad)
    return k
