"""Time-varying mesh stiffness km: the slice method (method.md eqs. 18-20) and the ISO 6336-1 check.

km, like the single-slice stiffness it sums (:mod:`reducer_fmu.excitation.slice_stiffness`,
eqs. 9-17), is the stiffness along the transverse line of action (N/m), the direction of
the transmission error of eq. 21 and of the load ``P = T_in / rb1`` of eq. 22. A
structural model whose mesh spring acts along the flank normal ``n`` (eq. 31) needs
``k_n = km / cos(beta_b)**2`` (force and deflection both projected).

The single-slice curve is evaluated on a grid of the path of contact (approach and recess
apart: friction reverses at the pitch point), sampled for every slice of a contact grid
and summed into km (eq. 20); :func:`iso6336_c_gamma_alpha` is the ISO 6336-1 mean mesh
stiffness km is checked against.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import PairGeometry, contact_grid
from .slice_stiffness import pair_stiffness_signed

# ISO 6336-1 method B, q' coefficients C1..C9 (method.md section 1).
ISO_C = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188, 0.00529, 0.00182)

DEFAULT_N_PATH = 257


def path_positions(g: PairGeometry, n_path: int = DEFAULT_N_PATH) -> np.ndarray:
    """The path grid on which :func:`slice_stiffness_on_grid` evaluates the single-slice curve.

    ``n_path`` points from ``s_start`` to ``s_end`` (m), nearly uniform, with the pitch
    point ``s = 0`` (where friction reverses) as a node when it lies inside the path.
    Values of ``mu`` passed as an array to the grid functions are values at these nodes.
    """
    if n_path < 3:
        raise ValueError(f"n_path must be >= 3, got {n_path}")
    n_a, n_r = _split(g, n_path)
    if n_a == 0 or n_r == 0:
        return np.linspace(g.s_start, g.s_end, n_path)
    return np.concatenate([np.linspace(g.s_start, 0.0, n_a + 1),
                           np.linspace(0.0, g.s_end, n_r + 1)[1:]])


def _split(g, n_path):
    """Intervals of the path grid in approach and in recess (one of them 0 if the pitch
    point is outside the path)."""
    n_int = n_path - 1
    if g.s_start >= 0.0:
        return 0, n_int
    if g.s_end <= 0.0:
        return n_int, 0
    n_a = int(round(-g.s_start / g.path_length * n_int))
    n_a = min(max(n_a, 1), n_int - 1)
    return n_a, n_int - n_a


def _mu_on_path(mu_of_s, s_path):
    if mu_of_s is None:
        return np.zeros_like(s_path)
    if callable(mu_of_s):
        return np.broadcast_to(np.asarray(mu_of_s(s_path), dtype=float), s_path.shape).copy()
    mu = np.asarray(mu_of_s, dtype=float)
    if mu.ndim == 0:
        return np.full_like(s_path, float(mu))
    if mu.shape != s_path.shape:
        raise ValueError(f"mu_of_s given as values must have one value per path node "
                         f"({s_path.size}, see path_positions), got shape {mu.shape}")
    return mu


def slice_curve(g: PairGeometry, material, width: float, mu_of_s=None, n_quad: int = 24,
                n_path: int = DEFAULT_N_PATH):
    """Single-slice stiffness on the path grid, one-sided at the pitch point.

    Returns
    -------
    s_path : ndarray (n_path,)
        :func:`path_positions`.
    k_approach, k_recess : ndarray (n_path,)
        Eq. 17 (N/m) with the friction direction of approach (``zeta = +1``) and of
        recess (``zeta = -1``) at every node; the curve is ``k_approach`` for ``s < 0`` and
        ``k_recess`` for ``s >= 0``, so a friction jump at the pitch point is kept sharp.
    """
    s_path = path_positions(g, n_path)
    mu = _mu_on_path(mu_of_s, s_path)
    k_app = pair_stiffness_signed(g, material, s_path, width, +mu, n_quad)
    k_rec = pair_stiffness_signed(g, material, s_path, width, -mu, n_quad)
    return s_path, k_app, k_rec


@dataclass(frozen=True)
class SliceSampling:
    """Where each in-contact slice of a contact grid falls on the path grid.

    Depends on the geometry only, so it is computed once per grid and reused for every
    friction state. ``i`` and ``d`` hold, for the low and high end of each slice's span
    on the path (spur: the slice position twice), the path-grid segment index and the
    offset into it (m).
    """

    shape: tuple
    flat: np.ndarray  # flat indices of the in-contact slices in grid.s
    i: np.ndarray  # (2, n) segment index
    d: np.ndarray  # (2, n) offset from the segment start, m
    half: float  # half span of a slice's contact line along the path, m
    n_path: int


def _path_nodes(g: PairGeometry, n_path: int) -> np.ndarray:
    """Path grid with the pitch-point node doubled (left and right limit) when inside the path."""
    s_path = path_positions(g, n_path)
    n_a, n_r = _split(g, n_path)
    if n_a == 0 or n_r == 0:
        return s_path
    return np.concatenate([s_path[:n_a + 1], s_path[n_a:]])


def _curve_nodes(g: PairGeometry, n_path: int, k_app, k_rec) -> np.ndarray:
    """Node values matching :func:`_path_nodes`: approach side, then recess side."""
    n_a, n_r = _split(g, n_path)
    if n_a == 0:
        return k_rec
    if n_r == 0:
        return k_app
    return np.concatenate([k_app[:n_a + 1], k_rec[n_a:]])


def slice_sampling(g: PairGeometry, grid, n_path: int = DEFAULT_N_PATH) -> SliceSampling:
    """Precompute :class:`SliceSampling` for ``grid`` (see :func:`slice_stiffness_on_grid`)."""
    xs = _path_nodes(g, n_path)
    flat = np.flatnonzero(grid.in_contact)
    s = grid.s.ravel()[flat]
    half = 0.5 * grid.width * math.tan(g.beta_b)
    ends = np.stack([np.clip(s - half, g.s_start, g.s_end), np.clip(s + half, g.s_start, g.s_end)])
    i = np.clip(np.searchsorted(xs, ends, side="right") - 1, 0, len(xs) - 2)
    return SliceSampling(shape=grid.s.shape, flat=flat, i=i, d=ends - xs[i], half=half, n_path=n_path)


def slice_stiffness_on_grid(g: PairGeometry, material, grid, mu_of_s=None, n_quad: int = 24,
                            n_path: int = DEFAULT_N_PATH, sampling: SliceSampling | None = None) -> np.ndarray:
    """Eq. 17 for every slice of every candidate pair of a contact grid (N/m, like ``grid.s``).

    The single-slice curve is evaluated once on :func:`path_positions` (approach and
    recess separately, so the friction reversal at the pitch point stays a jump) and
    taken as piecewise linear. A helical slice's contact line spans
    ``width tan(beta_b)`` along the path; its stiffness is the mean of the curve over
    the part of that span on the path (exact integral of the piecewise-linear curve,
    times the fraction on the path), so slices enter and leave contact gradually and
    the mean km equals ``(n / pbt) int k ds`` at any slice count. A spur slice takes
    the curve's value at its position. Slices off the path get 0. With the default
    ``n_path`` the interpolation error is ~5e-6 relative.

    Parameters
    ----------
    g : PairGeometry
    material : object with ``E`` (Pa) and ``nu``
    grid : ContactGrid
        From :func:`reducer_fmu.excitation.geometry.contact_grid`; its slice width is used.
    mu_of_s : None, float, callable or ndarray
        Friction coefficient: None = no friction; a constant; a callable ``mu(s)``
        evaluated on the path grid; or the values on the path grid (``n_path`` values).
    n_quad, n_path : int
        Gauss-Legendre points; nodes of the path grid.
    sampling : SliceSampling, optional
        :func:`slice_sampling` of this grid, to reuse across operating points (the
        tables evaluate one grid at ~50 friction states).
    """
    if sampling is None:
        sampling = slice_sampling(g, grid, n_path)
    s_path, k_app, k_rec = slice_curve(g, material, grid.width, mu_of_s, n_quad, sampling.n_path)
    xs = _path_nodes(g, sampling.n_path)
    ks = _curve_nodes(g, sampling.n_path, k_app, k_rec)
    dx = np.diff(xs)
    slope = np.divide(np.diff(ks), dx, out=np.zeros_like(dx), where=dx > 0.0)
    i, d = sampling.i, sampling.d
    if sampling.half == 0.0:  # spur: the contact line is a point of the path
        vals = ks[i[1]] + slope[i[1]] * d[1]
    else:
        # a slice's contact line spans s +/- half along the path: its stiffness is the
        # mean of the single-slice curve over the part of that span on the path (exact
        # integral of the piecewise-linear curve), so the slices tile each contact line
        # and km has no slice-entry jumps
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (ks[1:] + ks[:-1]) * dx)])
        integral = cum[i] + ks[i] * d + 0.5 * slope[i] * d * d
        vals = (integral[1] - integral[0]) / (2.0 * sampling.half)
    out = np.zeros(sampling.shape)
    out.flat[sampling.flat] = vals
    return out


def mesh_stiffness(g: PairGeometry, material, phi, n_slices: int, mu_of_s=None,
                   n_quad: int = 24, n_path: int = DEFAULT_N_PATH):
    """Time-varying mesh stiffness km(phi), eq. 20 (slice method, eqs. 18-19).

    Parameters
    ----------
    g : PairGeometry
    material : object with ``E`` (Pa) and ``nu``
    phi : array_like
        Pinion angles (rad), convention of :func:`reducer_fmu.excitation.geometry.contact_grid`.
    n_slices : int
        Slices across the face width.
    mu_of_s, n_quad, n_path
        As in :func:`slice_stiffness_on_grid`.

    Returns
    -------
    km : ndarray (n_phi,)
        Sum over all slices of all pairs in contact (N/m), along the transverse line of
        action (module docstring).
    k_slices : ndarray (n_phi, n_pairs, n_slices)
        Stiffness of each slice (N/m), 0 where not in contact.
    grid : ContactGrid
    """
    grid = contact_grid(g, phi, n_slices)
    k_slices = slice_stiffness_on_grid(g, material, grid, mu_of_s, n_quad, n_path)
    return k_slices.sum(axis=(1, 2)), k_slices, grid


# ----------------------------------------------------------------- ISO 6336-1 check
def iso6336_single_stiffness(g: PairGeometry, pair) -> float:
    """Single stiffness c' of ISO 6336-1 method B (method.md section 1), N/m per m of face width.

    ``q' = C1 + C2/zn1 + C3/zn2 + C4 x1 + C5 x1/zn1 + C6 x2 + C7 x2/zn2 + C8 x1^2 + C9 x2^2``,
    ``zn = z / (cos^2(beta_b) cos(beta))``, ``c'_th = 1/q'`` (N/(mm um)),
    ``c' = c'_th CM CR CB cos(beta)`` with CM = 0.8, CR = 1 (solid blank) and
    ``CB = [1 + 0.5 (1.2 - hfP/mn)] [1 - 0.02 (20 deg - alpha_Pn)]`` (hfP/mn = dedendum
    coefficient, alpha_Pn = normal pressure angle in degrees).
    ``pair`` is the model's ``[pair]`` table (SI): ``hf``, ``alpha_n``, ``x1``, ``x2``.
    """
    zn_factor = math.cos(g.beta_b) ** 2 * math.cos(g.beta)
    zn1, zn2 = g.z1 / zn_factor, g.z2 / zn_factor
    x1, x2 = pair.x1, pair.x2
    c = ISO_C
    q = (c[0] + c[1] / zn1 + c[2] / zn2 + c[3] * x1 + c[4] * x1 / zn1 + c[5] * x2
         + c[6] * x2 / zn2 + c[7] * x1**2 + c[8] * x2**2)
    c_th = 1.0 / q  # N/(mm um)
    cb = (1.0 + 0.5 * (1.2 - pair.hf)) * (1.0 - 0.02 * (20.0 - math.degrees(pair.alpha_n)))
    c_prime = c_th * 0.8 * 1.0 * cb * math.cos(g.beta)
    return c_prime * 1e9  # N/(mm um) -> N/m per m


def iso6336_c_gamma_alpha(g: PairGeometry, pair) -> float:
    """ISO 6336-1 mean mesh stiffness for the face width, ``c_gamma_alpha b`` (N/m).

    ``c_gamma_alpha = c' (0.75 eps_alpha + 0.25)`` (:func:`iso6336_single_stiffness`),
    times the face width ``g.b``. Taken as a transverse-plane value, the direction of km.
    """
    return iso6336_single_stiffness(g, pair) * (0.75 * g.eps_alpha + 0.25) * g.b
