"""Static condensation (Guyan, method.md eq. 36) and the Improved Reduced System onto master DOF.

Guyan: with masters m and slaves s, ``T = [I; -K_ss^-1 K_sm]``, ``K_r = T^T K T = K_mm -
K_ms K_ss^-1 K_sm``, ``M_r = T^T M T``. It is exact for loads on the masters (statics) and
a Ritz approximation dynamically: every reduced natural frequency is an upper bound of
the full model's of the same rank. IRS (O'Callahan 1989) corrects the Guyan shapes for
the slaves' inertia on the same masters. K and M dense or scipy.sparse, any consistent
units; the reduced matrices are dense and symmetrised.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _split(K, M, master_dofs):
    """Validated master and slave index arrays and a solver ``X -> K_ss^-1 X``."""
    n = K.shape[0]
    if K.shape != (n, n) or M.shape != (n, n):
        raise ValueError(f"K and M must be square and of equal size, got {K.shape} and {M.shape}")
    m = np.asarray(master_dofs).ravel()
    if m.size == 0 or not np.issubdtype(m.dtype, np.integer):
        raise ValueError("master_dofs must be a non-empty sequence of integers")
    if np.unique(m).size != m.size or m.min() < 0 or m.max() >= n:
        raise ValueError(f"master_dofs must be distinct indices in [0, {n})")
    s = np.setdiff1d(np.arange(n), m)
    if s.size == 0:
        return m, s, lambda X: X
    if sp.issparse(K):
        Kc = sp.csc_matrix(K)
        try:
            lu = spla.splu(Kc[s][:, s].tocsc())
        except RuntimeError as exc:
            raise ValueError(f"K_ss is singular: the masters do not restrain every slave DOF ({exc})") from None
        return m, s, lu.solve
    K = np.asarray(K, dtype=float)
    try:
        cf = sla.cho_factor(K[np.ix_(s, s)])
    except sla.LinAlgError:
        raise ValueError("K_ss is not positive definite: the masters do not restrain "
                         "every slave DOF (mechanism) or K is indefinite") from None
    return m, s, lambda X: sla.cho_solve(cf, X)


def _project(K, M, T):
    """Symmetrised ``T^T K T`` and ``T^T M T`` (K, M dense or sparse, T dense)."""
    K_r = T.T @ (K @ T)
    M_r = T.T @ (M @ T)
    return 0.5 * (K_r + K_r.T), 0.5 * (M_r + M_r.T)


def guyan_reduce(K, M, master_dofs):
    """Static (Guyan) condensation of K and M onto master DOFs (eq. 36).

    Parameters
    ----------
    K, M : (n, n) ndarray or scipy.sparse matrix
        Symmetric stiffness and mass of the full model (any consistent units).
    master_dofs : (m,) array_like of int
        Retained DOF indices, distinct; the reduced matrices follow this order.

    Returns
    -------
    K_r, M_r : (m, m) ndarray
        Condensed stiffness ``K_mm - K_ms K_ss^-1 K_sm`` and mass ``T^T M T``
        (symmetrised).
    T : (n, m) ndarray
        Full displacements from master displacements, ``q = T q_m``; identity on the
        master rows, ``-K_ss^-1 K_sm`` on the slave rows.

    Raises
    ------
    ValueError
        if the master set is invalid or ``K_ss`` is not positive definite (the slave
        DOF are not restrained by the masters: a mechanism).
    """
    m, s, solve = _split(K, M, master_dofs)
    T = np.zeros((K.shape[0], m.size))
    T[m, np.arange(m.size)] = 1.0
    if s.size:
        if sp.issparse(K):
            Ksm = sp.csr_matrix(K)[s][:, m].toarray()
        else:
            Ksm = np.asarray(K, dtype=float)[np.ix_(s, m)]
        T[s] = -solve(Ksm)
    return (*_project(K, M, T), T)


def irs_reduce(K, M, master_dofs):
    """Improved Reduced System (O'Callahan 1989) on the same masters as Guyan.

    Not the study's method (eq. 36 is plain static condensation): an option that keeps
    the 24 x 24 size but corrects the Guyan shapes for the slaves' inertia,
    ``T_IRS = T_G + S M T_G M_G^-1 K_G`` with ``S = diag(0, K_ss^-1)``; then
    ``K_r = T^T K T``, ``M_r = T^T M T``. Rigid-body modes and the total mass are kept
    (``K_G`` annihilates rigid master motion), reduced frequencies remain upper bounds,
    but the static response at the masters is no longer exact.

    Parameters and returns as :func:`guyan_reduce` (T is ``T_IRS``).
    """
    m, s, solve = _split(K, M, master_dofs)
    K_g, M_g, T_g = guyan_reduce(K, M, m)
    T = T_g.copy()
    if s.size:
        MT = M @ T_g
        T[s] += solve(MT[s]) @ np.linalg.solve(M_g, K_g)
    return (*_project(K, M, T), T)
