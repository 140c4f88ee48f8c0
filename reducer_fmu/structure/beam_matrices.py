"""Mass and stiffness of 3-D Timoshenko beams, and their transformation to the global frame.

Local frame of a beam: ``e3`` is the element axis (node i -> node j); ``e1`` is the
``reference`` vector made orthogonal to ``e3`` (local x); ``e2 = e3 x e1`` (local y).
For the shafts (axis = global z, reference = global x) local and global coincide.
The local DOF order is the same ``[u, v, w, thx, thy, thz]`` per node with ``w`` axial.

Physics per element (hollow circular section, :mod:`.beam_section`):

* Bending in the two planes: Timoshenko beam with shear deformation and rotary
  inertia, ``phi = 12 E I / (kappa G A L^2)``; stiffness and consistent mass from the
  exact static (cubic/quadratic) Timoshenko interpolation, as in Przemieniecki
  (Theory of Matrix Structural Analysis, 1968) and Friswell, Penny, Garvey, Lees,
  Dynamics of Rotating Machines (2010), section 5.4: translational mass with the
  ``phi`` and ``phi^2`` terms plus the rotary-inertia matrix ``rho I`` (same form).
* Axial (``E A``) and torsion (``G J``) with linear interpolation and consistent mass
  (``rho A``, ``rho J``).

Vectorised: the matrices of many beams at once (the frame housing assembles all its
members in one call); :class:`.beam.BeamElement` uses them one element at a time.
"""
from __future__ import annotations

import numpy as np


def _bending_blocks(L, phi):
    """Stiffness shape (times EI), translational mass (times rho A) and rotary mass
    (times rho I) of one bending plane, DOF [w1, th1, w2, th2] with th = dw/dz.
    Arrays of shape (..., 4, 4)."""
    L = np.asarray(L, dtype=float)
    phi = np.asarray(phi, dtype=float)
    z = np.zeros(np.broadcast(L, phi).shape)
    L = L + z
    p = phi + z
    L2 = L * L
    c = 1.0 / (1.0 + p)
    c2 = c * c

    def sym(a11, a12, a13, a14, a22, a23, a24, a33, a34, a44):
        return np.stack([np.stack([a11, a12, a13, a14], -1),
                         np.stack([a12, a22, a23, a24], -1),
                         np.stack([a13, a23, a33, a34], -1),
                         np.stack([a14, a24, a34, a44], -1)], -2)

    kc = c / L**3
    Kb = sym(12 * kc, 6 * L * kc, -12 * kc, 6 * L * kc,
             (4 + p) * L2 * kc, -6 * L * kc, (2 - p) * L2 * kc,
             12 * kc, -6 * L * kc, (4 + p) * L2 * kc)

    m1 = 13 / 35 + 7 * p / 10 + p**2 / 3
    m2 = 11 / 210 + 11 * p / 120 + p**2 / 24
    m3 = 9 / 70 + 3 * p / 10 + p**2 / 6
    m4 = 13 / 420 + 3 * p / 40 + p**2 / 24
    m5 = 1 / 105 + p / 60 + p**2 / 120
    m6 = 1 / 140 + p / 60 + p**2 / 120
    t = L * c2
    MT = sym(m1 * t, m2 * L * t, m3 * t, -m4 * L * t,
             m5 * L2 * t, m4 * L * t, -m6 * L2 * t,
             m1 * t, -m2 * L * t, m5 * L2 * t)

    m7 = 6 / 5 + 0 * p
    m8 = 1 / 10 - p / 2
    m9 = 2 / 15 + p / 6 + p**2 / 3
    m10 = 1 / 30 + p / 6 - p**2 / 6
    r = c2 / L
    MR = sym(m7 * r, m8 * L * r, -m7 * r, m8 * L * r,
             m9 * L2 * r, -m8 * L * r, -m10 * L2 * r,
             m7 * r, -m8 * L * r, m9 * L2 * r)
    return Kb, MT, MR


# local DOF of the two bending planes and the sign that maps them to th = dw/dz
_XZ = np.array([0, 4, 6, 10])
_YZ = np.array([1, 3, 7, 9])
_YZ_SIGN = np.array([1.0, -1.0, 1.0, -1.0])  # dv/dz = -thx
_AX = np.array([2, 8])
_TOR = np.array([5, 11])


def local_matrices(length, A, I, J, E, G, rho, kappa):
    """Mass and stiffness of 3-D Timoshenko beams in their local frame.

    All arguments broadcast against each other (scalars or arrays of shape (n,)).

    Parameters
    ----------
    length : element length L (m)
    A, I, J : area (m^2), transverse and polar second moments (m^4)
    E, G : Young's and shear moduli (Pa)
    rho : density (kg/m^3)
    kappa : shear coefficient (-); ``np.inf`` gives the Euler-Bernoulli stiffness
        (phi = 0) with rotary inertia kept.

    Returns
    -------
    M, K : ndarray, shape (..., 12, 12)
        Local DOF order ``[u1 v1 w1 thx1 thy1 thz1 u2 v2 w2 thx2 thy2 thz2]``, w axial.
        Units: kg, kg.m, kg.m^2 and N/m, N/rad, N.m/rad.
    """
    L, A, I, J, E, G, rho, kappa = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (length, A, I, J, E, G, rho, kappa)))
    phi = 12.0 * E * I / (kappa * G * A * L**2)
    Kb, MT, MR = _bending_blocks(L, phi)
    EI = (E * I)[..., None, None]
    Kb = EI * Kb
    Mb = (rho * A)[..., None, None] * MT + (rho * I)[..., None, None] * MR

    shape = L.shape + (12, 12)
    K = np.zeros(shape)
    M = np.zeros(shape)
    for idx, sign in ((_XZ, np.ones(4)), (_YZ, _YZ_SIGN)):
        s = np.outer(sign, sign)
        K[..., idx[:, None], idx[None, :]] = Kb * s
        M[..., idx[:, None], idx[None, :]] = Mb * s
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    cons = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    K[..., _AX[:, None], _AX[None, :]] = (E * A / L)[..., None, None] * bar
    K[..., _TOR[:, None], _TOR[None, :]] = (G * J / L)[..., None, None] * bar
    M[..., _AX[:, None], _AX[None, :]] = (rho * A * L)[..., None, None] * cons
    M[..., _TOR[:, None], _TOR[None, :]] = (rho * J * L)[..., None, None] * cons
    return M, K


def rotation_matrix(axis, reference=None):
    """Rotation R (3 x 3) from global to local components, rows = local axes (e1, e2, e3).

    Parameters
    ----------
    axis : (3,) array_like
        Element axis direction (any length > 0), becomes local z (e3).
    reference : (3,) array_like or None
        Fixes the local x axis: e1 is ``reference`` minus its component along the axis,
        normalised; e2 = e3 x e1. ``None`` picks the global axis least aligned with
        ``axis`` (global x for a beam along z).

    Raises
    ------
    ValueError
        if ``axis`` is zero or ``reference`` is parallel to it.
    """
    e3 = np.asarray(axis, dtype=float).reshape(3)
    n = np.linalg.norm(e3)
    if not (n > 0.0 and np.isfinite(n)):
        raise ValueError(f"beam axis must be a finite non-zero vector, got {axis!r}")
    e3 = e3 / n
    if reference is None:
        ref = np.eye(3)[int(np.argmin(np.abs(e3)))]
    else:
        ref = np.asarray(reference, dtype=float).reshape(3)
    e1 = ref - (ref @ e3) * e3
    n1 = np.linalg.norm(e1)
    if not n1 > 1e-6 * max(np.linalg.norm(ref), 1e-300):
        raise ValueError(f"reference {reference!r} is parallel to the beam axis {axis!r}")
    e1 = e1 / n1
    # e2 = e3 x e1 written out: np.cross's own products and differences, without its per-call
    # axis handling (a parametric housing makes ~250 of these per build)
    e2 = np.array([e3[1] * e1[2] - e3[2] * e1[1], e3[2] * e1[0] - e3[0] * e1[2], e3[0] * e1[1] - e3[1] * e1[0]])
    return np.array([e1, e2, e3])


def _transform(R):
    """12 x 12 (or batched) block-diagonal transformation from global to local DOF."""
    R = np.asarray(R)
    T = np.zeros(R.shape[:-2] + (12, 12))
    for k in range(4):
        T[..., 3 * k:3 * k + 3, 3 * k:3 * k + 3] = R
    return T


def to_global(Ml, R):
    """``T^T Ml T`` with T the block-diagonal of R (shapes (..., 12, 12) and (..., 3, 3))."""
    T = _transform(R)
    return np.swapaxes(T, -1, -2) @ Ml @ T
