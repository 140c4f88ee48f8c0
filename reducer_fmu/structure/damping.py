"""Structural damping: modal ratios per mode (default of the reducer form) or Rayleigh (eq. 29).

Modal damping (``[damping].model = "modal"``): every mode of the assembled, mounted
model with natural frequency ``f_i`` gets the ratio ``zeta(f_i)``: ``modal_ratio``, or the
ratio of the band of ``[damping.bands]`` that holds ``f_i`` (band ``j`` is
``upper_{j-1} < f <= upper_j``; above the last edge the last band's ratio). It is
applied exactly: with ``K Phi = M Phi Omega^2`` and ``Phi^T M Phi = I`` (all modes of the
model) the structural damping matrix is ``C_s = M Phi diag(2 zeta_i w_i) Phi^T M``, so
``Phi^T C_s Phi = diag(2 zeta_i w_i)``: each mode decays with exactly its ratio, and
nothing is assumed about how damping varies with frequency. The mesh damper (eq. 32)
adds its own ``C_m`` on top (not proportional; its diagonal modal share is what the
time integration keeps, :func:`reducer_fmu.dynamics.forced_response.modal_damping_ratios`).

Rayleigh (``model = "rayleigh"``, the study's eq. 29): ``C_s = alpha M + beta K_s``,
with alpha, beta given or solved from two target ratios (:func:`rayleigh_coefficients`);
the ratio then varies as
``alpha / (2 w) + beta w / 2`` (below 1.5 % between the two target frequencies of the
study model, ~9 % at 20 kHz).

:func:`structural_damping` gives either for a model's ``[damping]`` table; both forms'
assemblies add the mesh damper's ``C_m`` to it.
"""
from __future__ import annotations

import numpy as np

from .eigen import generalized_eigh


def modal_ratios(damping, frequencies_hz) -> np.ndarray:
    """Requested modal damping ratio at each frequency (Hz) of a ``model = "modal"`` table."""
    f = np.asarray(frequencies_hz, dtype=float)
    if damping.bands is None:
        return np.full(f.shape, float(damping.modal_ratio))
    up = np.asarray(damping.bands.upper)
    ratio = np.asarray(damping.bands.ratio)
    return ratio[np.minimum(np.searchsorted(up, f, side="left"), ratio.size - 1)]


def modal_damping_matrix(K, M, damping, rigid_tol: float = 1e-10):
    """``(C_s, omega, zeta)``: the exact modal damping matrix of (K, M) (module docstring)."""
    w2, Phi = generalized_eigh(K, M)
    rigid = np.abs(w2) < rigid_tol * np.abs(w2).max()
    w = np.sqrt(np.where(rigid, 0.0, np.maximum(w2, 0.0)))
    zeta = np.where(rigid, 0.0, modal_ratios(damping, w / (2 * np.pi)))
    MP = M @ Phi
    C = (MP * (2.0 * zeta * w)) @ MP.T
    return 0.5 * (C + C.T), w, zeta


def rayleigh_coefficients(zeta1: float, omega1: float, zeta2: float, omega2: float) -> tuple[float, float]:
    """alpha (1/s), beta (s) with zeta(w) = alpha / (2 w) + beta w / 2 = zeta_i at w_i (rad/s)."""
    A = np.array([[1.0 / (2.0 * omega1), omega1 / 2.0], [1.0 / (2.0 * omega2), omega2 / 2.0]])
    alpha, beta = np.linalg.solve(A, [zeta1, zeta2])
    return float(alpha), float(beta)


def structural_damping(model, M, K_s, K_mesh):
    """``(C_s, (alpha, beta))``: Rayleigh (eq. 29) or the exact modal damping matrix of (K_s + K_mesh, M)."""
    d = model.damping
    if d.model == "modal":
        C, _, _ = modal_damping_matrix(K_s + K_mesh, M, d)
        return C, (float("nan"), float("nan"))
    if d.rayleigh_from == "coefficients":
        alpha, beta = d.alpha, d.beta
    else:
        alpha, beta = rayleigh_coefficients(d.ratio_1, d.omega_1, d.ratio_2, d.omega_2)
    return alpha * M + beta * K_s, (float(alpha), float(beta))
