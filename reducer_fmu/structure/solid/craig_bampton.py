"""Craig-Bampton and static (Guyan) reduction of a sparse structure onto boundary DOFs.

The boundary (interface) DOFs are the last ``n_b`` of ``K`` and ``M`` (:func:`.solid_fe.couple`
puts the master nodes' DOFs there); the others are interior (i).

* Constraint modes ``Psi_i = -K_ii^-1 K_ib``: the static shape for a unit motion of each
  boundary DOF with the others held (exact for any load on the boundary).
* Fixed-interface modes ``K_ii phi = w^2 M_ii phi`` (boundary held), mass-normalised, every
  one up to a cut-off ``w_c`` (shift-invert Lanczos, ``scipy.sparse.linalg.eigsh``, on the
  same factorisation of ``K_ii``).

``T = [[Psi_i, Phi_i], [I, 0]]``, coordinates ``[q_b, eta]``: ``K_r = T^T K T`` is block
diagonal, ``[[K_bb + K_bi Psi_i, 0], [0, diag(w^2)]]``; ``M_r = T^T M T`` couples the two.
Static reduction keeps only ``Psi`` (Guyan, the study's eq. 36). The reduced model's
natural frequencies are upper bounds of the full model's; with the fixed-interface modes
up to ``w_c`` the assembled modes well below ``w_c`` are close to exact
(``tests/test_craig_bampton.py``: within 1 % up to the cut-off on the housing).

Springs or masses attached only to boundary DOFs (mounts, bearings) may be added to the
reduced matrices after the reduction: the constraint and fixed-interface modes do not
depend on them, so this equals reducing the model with them inside.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


@dataclass(frozen=True, eq=False)
class Reduction:
    """Reduced ``K``, ``M`` (n_b + n_q), fixed-interface circular frequencies ``omega_fixed``
    (n_q,), the constraint modes ``psi`` (n_i, n_b) and fixed-interface modes ``phi`` (n_i, n_q)."""

    K: np.ndarray
    M: np.ndarray
    omega_fixed: np.ndarray
    psi: np.ndarray
    phi: np.ndarray

    @property
    def n_boundary(self) -> int:
        return self.psi.shape[1]


def _factor(A):
    try:
        return spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                         options={"SymmetricMode": True})
    except RuntimeError as exc:
        raise ValueError(f"K_ii is singular: the interface does not hold every rigid-body motion ({exc})") from None


def fixed_interface_modes(K_ii, M_ii, omega_cut: float, lu=None, first_guess: int = 40, max_modes: int = 1500):
    """All modes of ``(K_ii, M_ii)`` with ``w <= omega_cut`` (rad/s): ``(w (n,), phi (n_i, n))``.

    Asks ``eigsh`` for a number of modes, and if the highest is still below the cut-off,
    asks again for more, estimated from the count so far with ``n ~ w^2`` (between a
    plate's ``n ~ w`` and a solid's ``n ~ w^3``; thin-walled housings sit in between)
    and 15 % margin.
    """
    lu = _factor(K_ii) if lu is None else lu
    n_i = K_ii.shape[0]
    op = spla.LinearOperator((n_i, n_i), matvec=lu.solve, dtype=float)
    k = min(first_guess, n_i - 2)
    while True:
        w2, V = spla.eigsh(K_ii, k=k, M=M_ii, sigma=0.0, which="LM", OPinv=op, tol=1e-9)
        order = np.argsort(w2)
        w2, V = w2[order], V[:, order]
        w = np.sqrt(np.maximum(w2, 0.0))
        if w[-1] > omega_cut or k >= min(max_modes, n_i - 2):
            break
        k = min(int(math.ceil(k * max(1.3, 1.15 * (omega_cut / w[-1]) ** 2))), max_modes, n_i - 2)
    keep = w <= omega_cut
    V = V[:, keep]
    V = V / np.sqrt(np.einsum("ij,ij->j", V, M_ii @ V))
    return w[keep], V


def reduce(K, M, n_boundary: int, method: str = "craig_bampton", omega_cut: float | None = None,
           progress=None) -> Reduction:
    """Reduce sparse symmetric ``K``, ``M`` onto their last ``n_boundary`` DOFs (module docstring).

    ``method``: ``"craig_bampton"`` (needs ``omega_cut``, rad/s) or ``"static"``.
    """
    say = progress or (lambda s: None)
    K = sp.csr_matrix(K)
    M = sp.csr_matrix(M)
    n = K.shape[0]
    n_i = n - n_boundary
    if not 0 < n_boundary < n:
        raise ValueError(f"n_boundary must be in 1..{n - 1}, got {n_boundary}")
    i, b = slice(0, n_i), slice(n_i, n)
    K_ii, K_ib, K_bb = K[i, i], K[i, b].toarray(), K[b, b].toarray()
    M_ii, M_ib, M_bb = M[i, i], M[i, b].toarray(), M[b, b].toarray()
    lu = _factor(K_ii)
    say(f"factorised K_ii ({n_i} interior DOF, {lu.L.nnz + lu.U.nnz} factor entries)")
    psi = -lu.solve(K_ib)
    # one step of iterative refinement: K_ii is SPD but badly conditioned (kappa ~ 1e10), and
    # without it a rigid boundary motion left a residual of ~1e-6 in K_r (its rigid-body
    # content must be exact: the mass properties and the free-free null space)
    psi -= lu.solve(K_ii @ psi + K_ib)
    Kb = K_bb + K_ib.T @ psi
    MP = M_ii @ psi
    Mb = M_bb + M_ib.T @ psi + psi.T @ M_ib + psi.T @ MP
    if method == "static":
        w = np.zeros(0)
        phi = np.zeros((n_i, 0))
        Kr, Mr = Kb, Mb
    elif method == "craig_bampton":
        if omega_cut is None or not omega_cut > 0:
            raise ValueError("Craig-Bampton needs a positive cut-off frequency")
        w, phi = fixed_interface_modes(K_ii, M_ii, omega_cut, lu=lu)
        say(f"{w.size} fixed-interface modes up to {omega_cut / (2 * math.pi):.0f} Hz")
        Mbq = (M_ib.T + psi.T @ M_ii) @ phi
        nq = w.size
        Kr = np.zeros((n_boundary + nq, n_boundary + nq))
        Mr = np.zeros_like(Kr)
        Kr[:n_boundary, :n_boundary] = Kb
        Kr[n_boundary:, n_boundary:] = np.diag(w**2)
        Mr[:n_boundary, :n_boundary] = Mb
        Mr[:n_boundary, n_boundary:] = Mbq
        Mr[n_boundary:, :n_boundary] = Mbq.T
        Mr[n_boundary:, n_boundary:] = np.eye(nq)
    else:
        raise ValueError(f"reduction must be 'craig_bampton' or 'static', got {method!r}")
    return Reduction(K=0.5 * (Kr + Kr.T), M=0.5 * (Mr + Mr.T), omega_fixed=w, psi=psi, phi=phi)
