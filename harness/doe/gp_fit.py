"""Maximum-likelihood hyperparameters of the DOE's Gaussian process, and its closed-form downdates.

The kernel is :mod:`harness.doe.surrogates`' ``C * Matern(nu = 5/2, ARD) + White`` (plus
the fixed jitter ``alpha`` on the diagonal), parametrised as scikit-learn's kernel is:
``theta = log [C, l_1 .. l_k, noise]``, bounds in the same log space. :func:`fit` is
scikit-learn's ``GaussianProcessRegressor.fit`` with that kernel, restarts and random state
(L-BFGS-B from the initial ``theta``, then from ``n_restarts`` points drawn uniformly in the
log bounds by ``RandomState(seed)``; the best log marginal likelihood wins), with the
likelihood and its gradient written out for this one kernel: scikit-learn's generic kernel
gradient (an ``(n, n, k + 2)`` array built per evaluation) was ~70 % of a study's analysis.
tests/test_gp_fit.py checks the likelihood and gradient against scikit-learn's.

Likelihood (Rasmussen & Williams 2006, eq. 5.8-5.9), ``K = C M + (noise + alpha) I``::

    log p(y | theta) = -y^T K^-1 y / 2 - sum log diag L - n log(2 pi) / 2,   L L^T = K
    d/d theta_j      = tr((a a^T - K^-1) dK/d theta_j) / 2,                a = K^-1 y

Matern 5/2 with ``s = sum_j d_j^2 / l_j^2``, ``r = sqrt(s)``:
``M = (1 + sqrt(5) r + 5 s / 3) exp(-sqrt(5) r)`` and
``dM / d log l_j = 5/3 (1 + sqrt(5) r) exp(-sqrt(5) r) d_j^2 / l_j^2``.

:func:`delete_group_weights` is the exact GP of the same hyperparameters fitted without a
group of runs, from the full fit's ``K^-1`` (block inverse; no refit): the jackknife of
:mod:`harness.doe.contributions`.

:func:`shared_fits` lets a DOE study fit each GP once: inside it, :func:`fit` answers a call it
has seen (the same runs, targets, start, bounds, restarts, seed and jitter: the same
deterministic optimisation) with the stored optimum, and the context collects the new ones, so
the batch check's fits travel to the final analysis of the same runs (which fits every
candidate again) in another process.
"""
from __future__ import annotations

import hashlib
import math
from contextlib import contextmanager

import numpy as np

SQRT5 = math.sqrt(5.0)


def squared_differences(x) -> np.ndarray:
    """``(k, n, n)``: ``(x_ai - x_bi)^2`` per input ``i``."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return (x.T[:, :, None] - x.T[:, None, :]) ** 2


def log_marginal_likelihood(theta, d2, y, alpha: float = 1e-10, gradient: bool = True):
    """``(log p(y | theta), d/d theta)`` of the kernel (module docstring) at the runs whose
    :func:`squared_differences` are ``d2``; ``(-inf, 0)`` if ``K`` is not positive definite,
    as scikit-learn."""
    from scipy.linalg import lapack

    theta = np.asarray(theta, dtype=float)
    c, length, noise = math.exp(theta[0]), np.exp(theta[1:-1]), math.exp(theta[-1])
    n = len(y)
    # per input and added in input order: the same values as ``d2 / l^2[:, None, None]`` and
    # ``.sum(axis=0)``, which numpy reduces slowly over the short leading axis (~15x the adds)
    scaled = np.empty_like(d2)
    for j, l2 in enumerate(length**2):
        np.divide(d2[j], l2, out=scaled[j])
    s = scaled[0].copy()
    for j in range(1, len(scaled)):
        s += scaled[j]
    # the formulas' operations in their order, in place (the temporaries of these
    # (n, n) arrays cost as much as the arithmetic)
    r5 = np.sqrt(s)
    r5 *= SQRT5  # SQRT5 * sqrt(s)
    e = np.negative(r5)
    np.exp(e, out=e)  # exp(-r5)
    s *= 5.0
    s /= 3.0  # 5 s / 3 (s no longer needed)
    m = r5 + 1.0
    m += s  # (1 + r5) + 5 s / 3
    m *= e
    k = m * c
    k.flat[::n + 1] += noise + alpha
    # LAPACK's potrf/potrs as scipy.linalg.cholesky / cho_solve call them (same results),
    # without their argument handling (~10 % of an evaluation)
    chol, info = lapack.dpotrf(k, lower=1, clean=1)
    if info > 0:  # not positive definite: cholesky's LinAlgError
        return -math.inf, np.zeros_like(theta)
    a, _ = lapack.dpotrs(chol, y, lower=1)
    lml = -0.5 * float(y @ a) - float(np.log(np.diag(chol)).sum()) - 0.5 * n * math.log(2.0 * math.pi)
    if not gradient:
        return lml, None
    w = np.outer(a, a)
    w -= lapack.dpotrs(chol, np.eye(n).T, lower=1, overwrite_b=1)[0]  # K^-1 (eye.T: Fortran order, no copy)
    grad = np.empty_like(theta)
    grad[0] = 0.5 * c * float(np.sum(w * m))
    g = r5  # (5/3) (1 + r5) exp(-r5) w, r5 no longer needed
    g += 1.0
    g *= 5.0 / 3.0
    g *= e
    g *= w
    grad[1:-1] = 0.5 * c * np.einsum("jab,ab->j", scaled, g)
    grad[-1] = 0.5 * noise * float(np.trace(w))
    return lml, grad


def fit(x, y, theta0, bounds, n_restarts: int, seed: int, alpha: float = 1e-10):
    """Maximum-likelihood ``theta`` as scikit-learn fits it (module docstring).

    ``theta0`` (k + 2,) and ``bounds`` (k + 2, 2) in log space. Returns ``(theta, log marginal
    likelihood)``.
    """
    from scipy.optimize import minimize

    y = np.asarray(y, dtype=float)
    bounds = np.asarray(bounds, dtype=float)
    key = fit_key(x, y, theta0, bounds, n_restarts, seed, alpha) if _SHARED else None
    if key is not None and key in _SHARED[-1]:
        theta, lml = _SHARED[-1][key]
        return np.array(theta, dtype=float), lml
    d2 = squared_differences(x)

    def objective(th):
        lml, grad = log_marginal_likelihood(th, d2, y, alpha)
        return -lml, -grad

    rng = np.random.RandomState(seed)
    starts = [np.asarray(theta0, dtype=float)] + [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(n_restarts)]
    best = None
    for start in starts:
        res = minimize(objective, start, method="L-BFGS-B", jac=True, bounds=bounds)
        if best is None or res.fun < best.fun:
            best = res
    if key is not None:
        _SHARED[-1][key] = _NEW[-1][key] = (best.x.tolist(), -float(best.fun))
    return best.x, -float(best.fun)


def fit_key(x, y, theta0, bounds, n_restarts: int, seed: int, alpha: float) -> str:
    """Digest of everything :func:`fit`'s result depends on (arrays by their float64 bytes)."""
    h = hashlib.sha256()
    for a in (x, y, theta0, bounds):
        a = np.ascontiguousarray(a, dtype=float)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    h.update(repr((int(n_restarts), int(seed), float(alpha))).encode())
    return h.hexdigest()


_SHARED: list[dict] = []  # the fits known inside the innermost shared_fits()
_NEW: list[dict] = []  # ... and those made inside it


@contextmanager
def shared_fits(known: dict | None = None):
    """Inside: :func:`fit` reuses the optima in ``known`` (``{fit_key: (theta, lml)}``) and those
    it makes; yields the dict that collects the fits made inside (to pass on as ``known``)."""
    new: dict = {}
    _SHARED.append(dict(known or {}))
    _NEW.append(new)
    try:
        yield new
    finally:
        _SHARED.pop()
        _NEW.pop()


def at_bounds(theta, bounds, names) -> list[str]:
    """Names of the hyperparameters whose fitted value sits at a bound (scikit-learn's
    ``np.isclose`` test on the log values, as its ConvergenceWarning)."""
    close = np.isclose(np.asarray(bounds, float), np.asarray(theta, float)[:, None])
    return sorted({name for name, (lo, hi) in zip(names, close) if lo or hi})


def delete_group_weights(kinv, a, drop) -> np.ndarray:
    """Weights ``(K_RR)^-1 y_R`` of the GP fitted to the runs ``R`` left when the boolean mask
    ``drop`` is removed, from the full ``K^-1`` and ``a = K^-1 y``: ``a_R - [K^-1]_RS
    ([K^-1]_SS)^-1 a_S`` (block inverse, exact). Returns ``(n,)`` weights, zero on ``drop``,
    so that ``k(x*, X) @ weights`` is that GP's mean."""
    drop = np.asarray(drop, dtype=bool)
    keep = ~drop
    out = np.zeros(len(a))
    out[keep] = a[keep] - kinv[np.ix_(keep, drop)] @ np.linalg.solve(kinv[np.ix_(drop, drop)], a[drop])
    return out
