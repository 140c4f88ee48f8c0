"""Sections of the hollow circular beams: area, second moments (eq. 28) and the shear coefficient.

* Section (eq. 28): ``A = pi (D^2 - d^2)/4``, ``I = pi (D^4 - d^4)/64`` about each
  transverse axis, ``J = pi (D^4 - d^4)/32`` (polar; equals the torsion constant of a
  circular tube). D outer, d inner diameter (m).
* Shear coefficient ``kappa`` of a hollow circle: Hutchinson (2001, J. Appl. Mech. 68,
  87-92; equal to Stephen and Levinson's), the default, or Cowper (1966) on request.

Used by the beam elements (:mod:`.beam`) and the frame housing's members.
"""
from __future__ import annotations

import math

import numpy as np

SHEAR_MODELS = ("hutchinson", "cowper")


def section_properties(outer_diameter, inner_diameter):
    """Area and second moments of a hollow circular section (eq. 28).

    Parameters
    ----------
    outer_diameter, inner_diameter : float or array_like
        D and d (m), ``0 <= d < D``.

    Returns
    -------
    A : area (m^2), ``pi (D^2 - d^2) / 4``
    I : second moment about a transverse axis (m^4), ``pi (D^4 - d^4) / 64``
    J : polar second moment (m^4), ``pi (D^4 - d^4) / 32``
    """
    D = np.asarray(outer_diameter, dtype=float)
    d = np.asarray(inner_diameter, dtype=float)
    A = math.pi * (D**2 - d**2) / 4.0
    I = math.pi * (D**4 - d**4) / 64.0
    return A, I, 2.0 * I


def shear_coefficient(outer_diameter, inner_diameter, nu, model="hutchinson"):
    """Timoshenko shear coefficient kappa of a hollow circular section.

    Parameters
    ----------
    outer_diameter, inner_diameter : float or array_like
        D and d (m).
    nu : float
        Poisson's ratio.
    model : {"hutchinson", "cowper"}
        ``"hutchinson"`` (Hutchinson 2001; with a = D/2, b = d/2)::

            6 (a^2+b^2)^2 (1+nu)^2 / [7a^4 + 34a^2b^2 + 7b^4
                + nu (12a^4 + 48a^2b^2 + 12b^4) + nu^2 (4a^4 + 16a^2b^2 + 4b^4)]

        solid limit ``6 (1+nu)^2 / (7 + 12 nu + 4 nu^2)`` (Timoshenko's value), thin
        tube ``(1+nu)/(2+nu)``. ``"cowper"`` (Cowper 1966; m = d/D)::

            6 (1+nu)(1+m^2)^2 / [(7+6nu)(1+m^2)^2 + (20+12nu) m^2]

        solid ``6(1+nu)/(7+6nu)``, thin tube ``2(1+nu)/(4+3nu)``.

    Returns
    -------
    kappa : float or ndarray (dimensionless)
    """
    a = 0.5 * np.asarray(outer_diameter, dtype=float)
    b = 0.5 * np.asarray(inner_diameter, dtype=float)
    if model == "hutchinson":
        a2, b2 = a * a, b * b
        a4, b4, ab = a2 * a2, b2 * b2, a2 * b2
        num = 6.0 * (a2 + b2) ** 2 * (1.0 + nu) ** 2
        den = (7 * a4 + 34 * ab + 7 * b4 + nu * (12 * a4 + 48 * ab + 12 * b4)
               + nu**2 * (4 * a4 + 16 * ab + 4 * b4))
        return num / den
    if model == "cowper":
        m2 = (b / a) ** 2
        return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)
    raise ValueError(f"shear model must be one of {SHEAR_MODELS}, got {model!r}")
