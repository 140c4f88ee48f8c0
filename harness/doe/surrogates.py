"""Surrogates of a DOE response, their cross-validated Q2 and their posterior realizations.

Inputs are coded ``x in [-1, 1]^k`` (:func:`harness.doe.design.code_inputs`); every
candidate is fitted to the finished runs ``(x_i, y_i)`` and offers

* ``predict(x)``: the surrogate's best estimate of ``y`` (m, k) -> (m,);
* ``q2``: the leave-one-out predictive coefficient ``Q2 = 1 - sum (y_i - yhat_(-i))^2 /
  sum (y_i - mean y)^2``, always on the scale of ``y`` (so candidates fitted to
  ``log y`` are compared on the same footing), in closed form;
* ``realizations(x, n, rng)``: ``n`` functions drawn from the surrogate's own posterior,
  evaluated at ``x`` (m, n): the uncertainty the limited number of runs leaves, which
  :mod:`harness.doe.contributions` turns into intervals on the Sobol indices.

Candidates (:data:`CANDIDATES`)
-------------------------------
``quadratic``
    The study's full quadratic by least squares. LOO from the hat matrix (PRESS,
    ``e_i / (1 - h_ii)``, exact). Posterior: the coefficients' Gaussian
    ``N(b, s^2 (A^T A)^-1)``, ``s^2 = RSS / (n - p)`` (Bayesian regression, flat prior).
``quadratic_log``
    The same on ``log y`` (``y > 0``), back-transformed ``exp``: a response that is a
    product of factor effects (the housing vibration scales with the waviness amplitude
    times an angle factor) is additive in ``log y``. LOO: exact PRESS residuals on the
    log scale, back-transformed.
``gp``
    Gaussian process regression (scikit-learn ``GaussianProcessRegressor``) on
    standardised ``y``: kernel ``C * Matern(nu = 5/2, one length scale per factor) +
    White``, hyperparameters by maximum marginal likelihood (L-BFGS-B with restarts, as
    scikit-learn fits it; the likelihood written out in :mod:`harness.doe.gp_fit`).
    LOO in closed form for the fitted hyperparameters (Rasmussen & Williams 2006,
    eq. 5.12; slightly optimistic, the hyperparameters saw every run). Posterior
    realizations of the latent function by pathwise conditioning (Wilson et al. 2020,
    "Efficiently sampling functions from Gaussian process posteriors"): a prior draw from
    random Fourier features of the Matern kernel (its spectral density is a Student-t
    with ``2 nu`` degrees of freedom scaled by ``1 / length``) plus the exact kernel
    update ``k(x, X) (K + s^2 I)^-1 (y - f_prior(X) - eps)``; the mean is exact, the
    covariance up to the feature approximation (``~1/sqrt(n_features)``). The posterior
    spread is then scaled by the leave-one-out calibration of Bachoc (2013): the mean of
    ``(y_i - yhat_(-i))^2 / var_(-i)``, 1 if the kernel's variance is right (the ML
    kernel's posterior is often overconfident; without it the intervals were too narrow
    to hold the true indices of the Ishigami function).
``gp_log``
    The GP on ``log y``, back-transformed ``exp`` (``y > 0``).

:func:`fit_candidates` fits those that apply; :func:`choose` takes the one with the
highest Q2. A surrogate is *validated* if its Q2 >= :data:`Q2_TARGET` (0.9) on at least
:data:`MIN_RUNS_PER_FACTOR` (10) runs per factor.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations
from typing import Callable

import numpy as np

#: Q2 a surrogate needs before its contributions are reported as the study's answer.
Q2_TARGET = 0.9
#: ... and runs per factor: leave-one-out on a handful of runs says nothing (4 runs in 4
#: factors gave a GP Q2 > 0.9 by chance). 10 per factor is the rule of Loeppky, Sacks and
#: Welch (2009), "Choosing the sample size of a computer experiment", Technometrics 51.
MIN_RUNS_PER_FACTOR = 10
CANDIDATES = ("quadratic", "quadratic_log", "gp", "gp_log")
DESCRIPTIONS = {
    "quadratic": "full quadratic response surface (least squares), the study's definition",
    "quadratic_log": "full quadratic on log(y), back-transformed exp",
    "gp": "Gaussian process, Matern 5/2 ARD kernel + white noise (scikit-learn, ML hyperparameters)",
    "gp_log": "Gaussian process on log(y), back-transformed exp",
}


# ------------------------------------------------------------------ quadratic basis
def quadratic_terms(names) -> list[str]:
    """Labels of the full quadratic basis, in the column order of :func:`quadratic_basis`."""
    names = list(names)
    return (["1"] + names + [f"{n}^2" for n in names]
            + [f"{a}:{b}" for a, b in combinations(names, 2)])


def quadratic_basis(x) -> np.ndarray:
    """Design matrix (n, 1 + 2k + k(k-1)/2) of the full quadratic on coded inputs x (n, k)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    i, j = np.triu_indices(x.shape[1], k=1)
    return np.hstack([np.ones((x.shape[0], 1)), x, x**2, x[:, i] * x[:, j]])


@dataclass(frozen=True)
class QuadraticFit:
    """Least-squares quadratic surface on coded inputs.

    coef : coefficients in the order of :func:`quadratic_terms`
    r2 : coefficient of determination 1 - SS_res/SS_tot
    q2 : leave-one-out predictive R^2, 1 - PRESS/SS_tot (nan if a point has leverage 1)
    leverage : diagonal of the hat matrix (n,)
    loo_residuals : ``e_i / (1 - h_ii)`` (n,)
    coef_cov : ``s^2 (A^T A)^-1``, ``s^2 = RSS / (n - p)``
    """

    coef: np.ndarray
    r2: float
    q2: float
    leverage: np.ndarray
    loo_residuals: np.ndarray
    coef_cov: np.ndarray

    def __call__(self, x) -> np.ndarray:
        return quadratic_basis(x) @ self.coef


def fit_quadratic(x, y) -> QuadraticFit:
    """Least-squares fit of the full quadratic on coded inputs x (n, k) to y (n,).

    Q^2 uses the closed-form leave-one-out residual ``e_i / (1 - h_ii)``, exact for
    linear least squares (PRESS statistic), ``h`` the hat-matrix diagonal.
    Raises ValueError if n <= number of terms or the basis is rank deficient.
    """
    from scipy import linalg  # not at import: `reducer doe` checks --samples with quadratic_terms first

    a = quadratic_basis(x)
    y = np.asarray(y, dtype=float)
    n, p = a.shape
    if n <= p:
        raise ValueError(f"full quadratic has {p} terms: need more than {p} runs, got {n}")
    q, r = np.linalg.qr(a)
    d = np.abs(np.diag(r))
    if d.min() <= 1e-10 * d.max():
        raise ValueError("design is degenerate for a full quadratic (rank-deficient basis)")
    coef = linalg.solve_triangular(r, q.T @ y)
    resid = y - a @ coef
    h = np.sum(q**2, axis=1)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else math.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        loo = resid / (1.0 - h)
    q2 = math.nan if np.any(h > 1.0 - 1e-10) or not ss_tot > 0 else 1.0 - float(np.sum(loo**2)) / ss_tot
    rinv = linalg.solve_triangular(r, np.eye(p))
    cov = float(resid @ resid) / (n - p) * (rinv @ rinv.T)
    return QuadraticFit(coef, r2, q2, h, loo, cov)


def q2_score(y, y_loo) -> float:
    """``1 - sum (y - y_loo)^2 / sum (y - mean y)^2``."""
    y, y_loo = np.asarray(y, float), np.asarray(y_loo, float)
    ss = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - y_loo) ** 2)) / ss if ss > 0 else math.nan


# ------------------------------------------------------------------ surrogate
@dataclass
class Surrogate:
    """A fitted candidate (module docstring): ``name``, ``q2``, ``r2``, ``predict``,
    ``realizations`` and JSON-able ``info`` (coefficients, kernel, ...)."""

    name: str
    q2: float
    r2: float
    predict: Callable[[np.ndarray], np.ndarray]
    realizations: Callable[[np.ndarray, int, np.random.Generator], np.ndarray]
    info: dict = field(default_factory=dict)
    n_runs: int = 0
    n_factors: int = 1
    #: refit(x, y) -> predict: the same structure (basis, kernel hyperparameters) fitted anew
    #: to a subset of the runs
    refit: Callable | None = None
    #: refit_without(drop) -> predict: the same fitted to the runs left when the boolean mask
    #: ``drop`` is removed (the jackknife of :mod:`harness.doe.contributions`; the GP's in
    #: closed form, :func:`harness.doe.gp_fit.delete_group_weights`)
    refit_without: Callable | None = None

    @property
    def description(self) -> str:
        return DESCRIPTIONS[self.name]

    @property
    def validated(self) -> bool:
        return bool(np.isfinite(self.q2) and self.q2 >= Q2_TARGET
                    and self.n_runs >= MIN_RUNS_PER_FACTOR * self.n_factors)


def _quadratic_surrogate(x, y, log: bool) -> Surrogate:
    t = np.log(y) if log else y
    fit = fit_quadratic(x, t)
    back = np.exp if log else (lambda v: v)
    y_loo = back(t - fit.loo_residuals)
    q2 = q2_score(y, y_loo) if np.all(np.isfinite(y_loo)) else math.nan
    r2 = q2_score(y, back(fit(x)))
    chol = np.linalg.cholesky(fit.coef_cov + 1e-300 * np.eye(len(fit.coef)))

    def realizations(xp, n, rng):
        coefs = fit.coef[:, None] + chol @ rng.standard_normal((len(fit.coef), n))
        return back(quadratic_basis(xp) @ coefs)

    info = {"inputs": "coded x in [-1, 1]", "response": "log(y)" if log else "y",
            "coefficients": fit.coef.tolist(), "R2_fit_scale": fit.r2}
    def refit(xs, ys):
        f = fit_quadratic(xs, np.log(ys) if log else ys)
        return lambda xp: back(f(xp))

    return Surrogate("quadratic_log" if log else "quadratic", q2, r2,
                     lambda xp: back(fit(xp)), realizations, info, refit=refit,
                     refit_without=lambda drop: refit(x[~drop], y[~drop]))


# ------------------------------------------------------------------ Gaussian process
def _matern_features(length, nu: float, n_features: int, rng):
    """Random Fourier features of a unit-variance Matern-nu kernel with ARD ``length``:
    frequencies (F, k) and phases (F,), ``phi(x) = sqrt(2/F) cos(x w^T + b)``."""
    k = len(length)
    z = rng.standard_normal((n_features, k))
    u = rng.chisquare(2.0 * nu, size=(n_features, 1))
    w = z / np.asarray(length)[None, :] * np.sqrt(2.0 * nu / u)
    b = rng.uniform(0.0, 2.0 * math.pi, n_features)
    return w, b


_JITTER = 1e-10  # scikit-learn's alpha: added to the kernel's diagonal


def latent_cross(xp, x, c: float, length) -> np.ndarray:
    """``k(xp, x)`` of ``C * Matern(nu = 5/2, length)``: scikit-learn's ``(C * Matern)(xp, x)``
    value for value (its operations in its order), in place: its temporaries and the
    constant kernel's full matrix were ~60 % of the cost of the grids' predictions."""
    from scipy.spatial.distance import cdist

    length = np.squeeze(length).astype(float)
    k = cdist(np.atleast_2d(xp) / length, np.atleast_2d(x) / length, metric="euclidean")
    k *= math.sqrt(5)
    sq = np.square(k)  # scikit-learn's K**2
    sq /= 3.0
    e = np.negative(k)
    np.exp(e, out=e)
    k += 1.0
    k += sq
    k *= e
    k *= c  # ConstantKernel's full matrix times the Matern's
    return k


def _gp_surrogate(x, y, log: bool, seed: int, n_restarts: int = 2, n_features: int = 500) -> Surrogate:
    from scipy import linalg
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    from . import gp_fit

    t = np.log(y) if log else np.asarray(y, float)
    mu, sd = float(t.mean()), float(t.std())
    ts = (t - mu) / sd
    k = x.shape[1]
    nu = 2.5
    kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * Matern(np.full(k, 0.7), (0.02, 50.0), nu=nu)
              + WhiteKernel(1e-4, (1e-10, 1e-1)))
    # scikit-learn's fit of this kernel with its likelihood written out (harness.doe.gp_fit)
    theta, lml = gp_fit.fit(x, ts, kernel.theta, kernel.bounds, n_restarts, seed, alpha=_JITTER)
    kf = kernel.clone_with_theta(theta)
    c, length, noise = float(kf.k1.k1.constant_value), np.atleast_1d(kf.k1.k2.length_scale), float(kf.k2.noise_level)
    n = len(ts)
    kmat = kf(x)
    kmat[np.diag_indices(n)] += _JITTER
    kinv = linalg.cho_solve((linalg.cholesky(kmat, lower=True), True), np.eye(n))
    alpha = kinv @ ts
    loo_s = alpha / np.diag(kinv)  # t_i - mean_(-i), standardised (R&W eq. 5.12)
    # LOO variance calibration (Bachoc 2013): the ML kernel's posterior tends to be
    # overconfident; the mean square of the LOO residuals over their predicted
    # variances 1/[K^-1]_ii estimates the factor its covariance is off by
    var_scale = float(np.mean(alpha**2 / np.diag(kinv)))
    back = np.exp if log else (lambda v: v)
    y_loo = back(t - sd * loo_s)
    q2 = q2_score(y, y_loo) if np.all(np.isfinite(y_loo)) else math.nan

    def latent(xp, xs):  # C * Matern: the latent function's kernel, kf.k1
        return latent_cross(xp, xs, c, length)

    def predict(xp):
        xp = np.atleast_2d(xp)
        out = np.empty(len(xp))
        for s in range(0, len(xp), 8192):
            out[s:s + 8192] = latent(xp[s:s + 8192], x) @ alpha
        return back(mu + sd * out)

    def realizations(xp, n_real, rng):
        w, b = _matern_features(length, nu, n_features, rng)
        weights = rng.standard_normal((n_features, n_real))
        scale = math.sqrt(2.0 * c / n_features)
        f_x = scale * np.cos(x @ w.T + b) @ weights  # prior draws at the runs (n, R)
        eps = math.sqrt(noise + 1e-10) * rng.standard_normal((n, n_real))
        v = kinv @ (ts[:, None] - f_x - eps)  # (n, R)
        xp = np.atleast_2d(xp)
        out = np.empty((len(xp), n_real))
        root = math.sqrt(var_scale)
        for s in range(0, len(xp), 2048):
            blk = xp[s:s + 2048]
            cross = latent(blk, x)
            mean = cross @ alpha
            # scale cos(blk w^T + b) weights + cross v, then mean + root (draw - mean), in
            # place (the same operations; the (2048, 500) temporaries cost as much as the cos)
            feat = blk @ w.T
            feat += b
            np.cos(feat, out=feat)
            feat *= scale
            draw = feat @ weights
            draw += cross @ v
            draw -= mean[:, None]
            draw *= root
            draw += mean[:, None]
            out[s:s + 2048] = draw
        return back(mu + sd * out)

    theta_names = [h.name for h in kernel.hyperparameters for _ in range(h.n_elements)]
    at_bound = gp_fit.at_bounds(theta, kernel.bounds, theta_names)
    info = {"response": "log(y)" if log else "y", "standardisation": {"mean": mu, "std": sd},
            "kernel": str(kf), "length_scales_coded": length.tolist(), "signal_variance_std": c,
            "noise_variance_std": noise, "log_marginal_likelihood": lml,
            "hyperparameters_at_bounds": at_bound, "n_features_realizations": n_features,
            "loo_variance_scale": var_scale}
    def refit(xs, ys):
        sub = GaussianProcessRegressor(kf, alpha=_JITTER, normalize_y=False, optimizer=None)
        sub.fit(xs, ((np.log(ys) if log else ys) - mu) / sd)
        return lambda xp: back(mu + sd * sub.predict(np.atleast_2d(xp)))

    last_cross = []  # (points, k(points, X)): the jackknife evaluates every fold on one grid

    def refit_without(drop):
        weights = gp_fit.delete_group_weights(kinv, alpha, drop)

        def predict_without(xp):
            if not (last_cross and last_cross[0][0] is xp):
                last_cross[:] = [(xp, latent(np.atleast_2d(xp), x))]
            return back(mu + sd * (last_cross[0][1] @ weights))
        return predict_without

    r2 = q2_score(y, predict(x))
    return Surrogate("gp_log" if log else "gp", q2, r2, predict, realizations, info, refit=refit,
                     refit_without=refit_without)


# ------------------------------------------------------------------ fit and choose
def fit_candidates(x, y, candidates=CANDIDATES, seed: int = 0, stop_when_validated: bool = False) -> tuple[dict, dict]:
    """Fit every applicable candidate to coded ``x`` (n, k) and finite ``y`` (n,).

    Returns ``(surrogates, skipped)``: name -> :class:`Surrogate`, and name -> the reason
    a candidate was not fitted (too few runs for the quadratic's terms, ``y <= 0`` for a
    log candidate, a failed fit). ``stop_when_validated``: stop at the first validated
    candidate (the order of ``candidates`` is cheapest first).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.asarray(y, dtype=float)
    out, skipped = {}, {}
    for name in candidates:
        log = name.endswith("_log")
        if log and not np.all(y > 0):
            skipped[name] = "y <= 0 in some runs: no log transform"
            continue
        try:
            if name.startswith("quadratic"):
                out[name] = _quadratic_surrogate(x, y, log)
            elif name.startswith("gp"):
                if len(y) < 3:
                    raise ValueError("a GP needs at least 3 runs")
                out[name] = _gp_surrogate(x, y, log, seed)
            else:
                raise ValueError(f"unknown candidate {name!r}")
            out[name].n_runs, out[name].n_factors = len(y), x.shape[1]
        except (ValueError, np.linalg.LinAlgError) as exc:
            skipped[name] = str(exc)
            continue
        if stop_when_validated and out[name].validated:
            break
    return out, skipped


def choose(surrogates: dict) -> Surrogate | None:
    """The candidate with the highest finite Q2 (None if there is none)."""
    ok = [s for s in surrogates.values() if np.isfinite(s.q2)]
    return max(ok, key=lambda s: s.q2) if ok else None
