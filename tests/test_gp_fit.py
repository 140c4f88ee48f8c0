"""The DOE GP's own likelihood, fit and closed-form jackknife against scikit-learn's computations.

harness.doe.gp_fit writes out, for the one kernel the DOE uses, what scikit-learn's
GaussianProcessRegressor computes generically: these tests hold it to scikit-learn's own
numbers (likelihood, gradient, fitted hyperparameters) and to brute-force refits.
"""
import numpy as np
import pytest

from harness.doe import gp_fit
from harness.doe.contributions import anova_on_grid, surrogate_indices, tensor_grid
from harness.doe.surrogates import fit_candidates


# scikit-learn is imported by the tests that use it, not at collection: ~1.4 CPU-s in every
# process that collects the suite (each xdist worker), most of which run no GP.
def _regressor(kernel, **kwargs):
    from sklearn.gaussian_process import GaussianProcessRegressor

    return GaussianProcessRegressor(kernel, **kwargs)


def _kernel(k):
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    return (ConstantKernel(1.0, (1e-2, 1e2)) * Matern(np.full(k, 0.7), (0.02, 50.0), nu=2.5)
            + WhiteKernel(1e-4, (1e-10, 1e-1)))


def _data(n=40, k=3, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, k))
    y = np.sin(2 * x[:, 0]) + 0.5 * x[:, 1] ** 2 + 0.1 * x[:, 0] * x[:, 2]
    return x, (y - y.mean()) / y.std()


def test_likelihood_and_gradient_are_scikit_learns():
    x, y = _data()
    kernel = _kernel(3)
    gp = _regressor(kernel, alpha=1e-10, optimizer=None).fit(x, y)
    d2 = gp_fit.squared_differences(x)
    rng = np.random.default_rng(1)
    bounds = kernel.bounds
    for theta in [kernel.theta, *rng.uniform(bounds[:, 0], bounds[:, 1], (5, len(kernel.theta)))]:
        want, want_grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
        got, grad = gp_fit.log_marginal_likelihood(theta, d2, y)
        assert got == pytest.approx(want, rel=1e-10, abs=1e-9)
        np.testing.assert_allclose(grad, want_grad, rtol=1e-8, atol=1e-8)


def test_fit_finds_scikit_learns_optimum():
    x, y = _data(n=48, seed=3)
    kernel = _kernel(3)
    gp = _regressor(kernel, alpha=1e-10, n_restarts_optimizer=2, random_state=0).fit(x, y)
    theta, lml = gp_fit.fit(x, y, kernel.theta, kernel.bounds, n_restarts=2, seed=0)
    assert lml == pytest.approx(gp.log_marginal_likelihood_value_, abs=1e-6)
    np.testing.assert_allclose(theta, gp.kernel_.theta, atol=1e-3)


def test_hyperparameter_at_a_bound_is_named():
    bounds = np.log([[1e-2, 1e2], [0.02, 50.0], [1e-10, 1e-1]])
    theta = np.array([0.0, np.log(50.0), np.log(1e-3)])
    assert gp_fit.at_bounds(theta, bounds, ["c", "length", "noise"]) == ["length"]


def test_delete_group_closed_form_matches_refits():
    """The GP without a group of runs, from the full fit's K^-1, equals refitting it (same kernel)."""
    x, y = _data(n=30, seed=5)
    sur, _ = fit_candidates(x, y, ("gp",))
    gp = sur["gp"]
    xp = np.random.default_rng(2).uniform(-1, 1, (50, 3))
    for drop in (np.arange(30) % 10 == 3, np.arange(30) == 7, np.arange(30) < 6):
        fast = gp.refit_without(drop)(xp)
        slow = gp.refit(x[~drop], y[~drop])(xp)
        np.testing.assert_allclose(fast, slow, rtol=1e-8, atol=1e-8 * np.abs(slow).max())


def test_quadrature_of_stacked_columns_is_the_column_by_column_one():
    """The jackknife's one quadrature over all folds gives each fold's own indices."""
    _, w, pts = tensor_grid(3, 16)
    rng = np.random.default_rng(0)
    cols = np.column_stack([np.sin(a * pts[:, 0]) + b * pts[:, 1] ** 2 + c * pts[:, 0] * pts[:, 2]
                            for a, b, c in rng.uniform(0.5, 2.0, (6, 3))])
    s1, st = anova_on_grid(cols, w, 3)
    for j in range(cols.shape[1]):
        s1_j, st_j = anova_on_grid(cols[:, j], w, 3)
        np.testing.assert_allclose(s1[:, j], s1_j[:, 0], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(st[:, j], st_j[:, 0], rtol=1e-12, atol=1e-14)


def test_jackknife_interval_is_the_refit_jackknifes():
    """surrogate_indices' interval with the closed-form folds equals the one with brute-force refits."""
    x, y = _data(n=40, seed=7)
    gp = fit_candidates(x, y, ("gp",))[0]["gp"]
    names = ["a", "b", "c"]
    fast = surrogate_indices(gp, names, x, y, n_realizations=20)
    gp.refit_without = lambda drop: gp.refit(x[~drop], y[~drop])
    slow = surrogate_indices(gp, names, x, y, n_realizations=20)
    for key in ("S1_interval", "ST_interval"):
        for n in names:
            np.testing.assert_allclose(fast[key][n], slow[key][n], rtol=1e-7, atol=1e-9)
