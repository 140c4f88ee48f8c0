"""Validated surrogates and their contributions (harness.doe.surrogates, harness.doe.contributions).

References: analytic Sobol indices of the Ishigami function and of a sharply peaked
product function (a Lorentzian peak in the angle, like the waviness-angle response,
times a linear amplitude factor, and a factor with no effect), brute-force
leave-one-out refits, the Matern kernel itself for the random-feature realizations.
"""
import math

import numpy as np
import pytest

from harness.doe.contributions import analyse_metric, anova_on_grid, tensor_grid
from harness.doe.design import nested_design
from harness.doe.plots import pareto_figure, sobol_figure
from harness.doe.surrogates import _matern_features, fit_candidates

BOX = {"x1": (-1.0, 1.0), "x2": (-1.0, 1.0), "x3": (-1.0, 1.0)}
NAMES = list(BOX)


# ------------------------------------------------------------------ reference functions
def ishigami(x, a=7.0, b=0.1):
    p = math.pi * np.asarray(x)
    return np.sin(p[:, 0]) + a * np.sin(p[:, 1]) ** 2 + b * p[:, 2] ** 4 * np.sin(p[:, 0])


def ishigami_indices(a=7.0, b=0.1):
    pi = math.pi
    v1 = 0.5 * (1 + b * pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return ({"x1": v1 / v, "x2": v2 / v, "x3": 0.0}, {"x1": (v1 + v13) / v, "x2": v2 / v, "x3": v13 / v})


PEAK_C, PEAK_W, AMP = 0.22, 0.15, 0.6  # peak at coded 0.22 (28.3 deg in 10-40 deg), half-width 0.15


def peaked(x):
    """(1 + A x2) / (1 + ((x3 - c)/w)^2): x1 has no effect (Ra without a friction channel)."""
    x = np.asarray(x)
    return (1 + AMP * x[:, 1]) / (1 + ((x[:, 2] - PEAK_C) / PEAK_W) ** 2)


def peaked_indices():
    """Product of independent factors a(x2) g(x3): V2 = Var a E[g]^2, V3 = E[a]^2 Var g,
    V23 = Var a Var g; E[g], E[g^2] of the Lorentzian in closed form (arctan)."""
    ea, ea2 = 1.0, 1.0 + AMP**2 / 3
    lo, hi = (-1 - PEAK_C) / PEAK_W, (1 - PEAK_C) / PEAK_W
    eg = PEAK_W / 2 * (math.atan(hi) - math.atan(lo))

    def f(u):
        return u / (2 * (1 + u * u)) + math.atan(u) / 2

    eg2 = PEAK_W / 2 * (f(hi) - f(lo))
    va, vg = ea2 - ea**2, eg2 - eg**2
    v = ea2 * eg2 - ea**2 * eg**2
    return ({"x1": 0.0, "x2": va * eg**2 / v, "x3": ea**2 * vg / v},
            {"x1": 0.0, "x2": (va * eg**2 + va * vg) / v, "x3": (ea**2 * vg + va * vg) / v})


def _within(res, exact_s1, exact_st):
    for key, exact in (("S1", exact_s1), ("ST", exact_st)):
        for n in NAMES:
            lo, hi = res[f"{key}_interval"][n]
            assert lo <= exact[n] <= hi, (key, n, lo, exact[n], hi, res[key][n])


# ------------------------------------------------------------------ analytic functions
def test_ishigami_gp_validated_quadratic_rejected_indices_within_intervals():
    d = nested_design(BOX, 256, seed=1)
    res = analyse_metric(d.samples, ishigami(d.samples), NAMES, space="coded")
    assert res["surrogate"] == "gp" and res["validated"] and res["Q2"] >= 0.9  # measured 0.963
    assert res["candidates"]["quadratic"]["Q2"] < 0.5  # measured 0.14: rejected
    assert res["quadratic_anova"]["Q2"] == pytest.approx(res["candidates"]["quadratic"]["Q2"], rel=1e-12)
    assert "quadratic_log" in res["skipped"]  # y <= 0: no log candidates
    _within(res, *ishigami_indices())
    # the intervals are informative, not [0, 1]
    assert all(hi - lo < 0.1 for lo, hi in res["ST_interval"].values())


def test_ishigami_with_too_few_runs_is_not_validated():
    d = nested_design(BOX, 64, seed=1)
    res = analyse_metric(d.samples, ishigami(d.samples), NAMES, space="coded", indices=False)
    assert not res["validated"] and res["Q2"] < 0.9  # measured 0.67
    assert res["warnings"] and "extend the study" in res["warnings"][0]


def test_peaked_response_log_gp_chosen_null_factor_near_zero():
    d = nested_design(BOX, 32, seed=1)
    res = analyse_metric(d.samples, peaked(d.samples), NAMES, space="coded")
    q2 = {n: c["Q2"] for n, c in res["candidates"].items()}
    assert res["validated"] and res["surrogate"] in ("gp", "gp_log")
    assert q2["quadratic"] < 0.5 and q2["quadratic_log"] < 0.5  # the quadratic fails on a peak
    _within(res, *peaked_indices())
    # the factor without effect: ~0 with an interval that holds 0, not a fit residual
    assert res["contributions_pct_interval"]["x1"][0] == 0.0 and res["contributions_pct_interval"]["x1"][1] < 1.0
    # the study's quadratic ANOVA gives x1 a share it does not have
    assert res["quadratic_anova"]["contributions_pct"]["x1"] > 10 * res["contributions_pct"]["x1"]


def test_tensor_quadrature_reproduces_the_analytic_indices():
    _, w, pts = tensor_grid(3)
    for f, (s1, st) in ((ishigami, ishigami_indices()), (peaked, peaked_indices())):
        g1, gt = anova_on_grid(f(pts), w, 3)
        np.testing.assert_allclose(g1[:, 0], [s1[n] for n in NAMES], atol=2e-4)
        np.testing.assert_allclose(gt[:, 0], [st[n] for n in NAMES], atol=2e-4)


# ------------------------------------------------------------------ the GP's pieces
def test_gp_loo_closed_form_matches_refits():
    d = nested_design(BOX, 24, seed=2)
    y = np.sin(2 * d.samples[:, 0]) + d.samples[:, 1] ** 2
    sur, _ = fit_candidates(d.samples, y, ("gp",))
    gp = sur["gp"]
    loo = []
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        loo.append(gp.refit(d.samples[keep], y[keep])(d.samples[i:i + 1])[0])
    ss = np.sum((y - y.mean()) ** 2)
    assert gp.q2 == pytest.approx(1 - np.sum((y - np.array(loo)) ** 2) / ss, abs=1e-6)


def test_matern_random_features_reproduce_the_kernel():
    from sklearn.gaussian_process.kernels import Matern

    length = np.array([0.3, 0.8, 2.0])
    w, b = _matern_features(length, 2.5, 40000, np.random.default_rng(0))
    x = np.random.default_rng(1).uniform(-1, 1, (6, 3))
    phi = np.sqrt(2.0 / len(b)) * np.cos(x @ w.T + b)
    approx = phi @ phi.T
    exact = Matern(length, nu=2.5)(x)
    assert np.max(np.abs(approx - exact)) < 5 * math.sqrt(2.0 / len(b))  # RFF error ~ sqrt(2/F)


def test_gp_realizations_spread_like_its_posterior():
    d = nested_design(BOX, 16, seed=3)
    y = np.sin(2 * d.samples[:, 0]) + d.samples[:, 1]
    gp = fit_candidates(d.samples, y, ("gp",))[0]["gp"]
    xp = np.array([[0.9, -0.9, 0.9], *d.samples[:2]])
    real = gp.realizations(xp, 4000, np.random.default_rng(0))
    np.testing.assert_allclose(real.mean(axis=1), gp.predict(xp), atol=0.05 * np.std(y))
    # far from the runs the realizations spread; at a run they do not
    assert real[0].std() > 5 * real[1].std()


# ------------------------------------------------------------------ charts
def test_pareto_and_sobol_charts_show_the_same_indices(tmp_path):
    d = nested_design(BOX, 32, seed=1)
    res = analyse_metric(d.samples, peaked(d.samples), NAMES, space="coded", n_realizations=50)
    pareto = pareto_figure(res, "peak")
    sobol = sobol_figure(res, "peak")
    ax = pareto.axes[0]
    bars = {t.get_text(): p.get_height() for t, p in zip(ax.get_xticklabels(), ax.patches)}
    s_ax = sobol.axes[0]
    names = [t.get_text() for t in s_ax.get_xticklabels()]
    s1_bars = dict(zip(names, [p.get_height() for p in s_ax.patches[:len(names)]]))
    heights = sorted(bars.values(), reverse=True)
    assert list(bars.values()) == heights  # sorted
    for n in NAMES:
        assert bars[n] == pytest.approx(100 * s1_bars[n], rel=1e-12)
        assert s1_bars[n] == pytest.approx(res["S1"][n], rel=1e-12)
    assert sum(bars.values()) == pytest.approx(100.0)
    title = pareto._suptitle.get_text()
    assert res["surrogate"] in title and f"{res['Q2']:.3f}" in title
    texts = " ".join(t.get_text() for t in pareto.texts).replace("\n", " ")
    assert "first-order Sobol index" in texts and "NOT VALIDATED" not in texts
    # an unvalidated result and a spent budget say so in words on the chart
    bad = {**res, "validated": False, "Q2": 0.5}
    texts = " ".join(t.get_text() for t in pareto_figure(bad, "peak", note="RUN BUDGET ENDED FIRST").texts)
    assert "NOT VALIDATED" in texts and "RUN BUDGET ENDED FIRST" in texts
