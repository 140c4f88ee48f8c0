"""DOE design and the study's quadratic ANOVA (method.md section 9): LHS and nested Sobol'
designs, adaptive batch sizes, exact quadratic variance shares, closed-form PRESS.

References are closed forms computed here: variances of polynomial terms of uniform
inputs, brute-force leave-one-out, stratum counts. The validated surrogates are tested in
tests/test_surrogates.py.
"""
import json
import math

import numpy as np
import pytest

from harness.doe.contributions import QUADRATIC_ANOVA_DEFINITION, analyse_metric, quadratic_anova
from harness.doe.design import (
    DEFAULT_FACTORS,
    batch_sizes,
    code_inputs,
    decode_inputs,
    design_points,
    factors_from_specs,
    latin_hypercube,
    nested_design,
    parse_factor,
    run_id,
)
from harness.doe.surrogates import fit_quadratic, quadratic_basis

UNIT3 = {"x1": (-1.0, 1.0), "x2": (-1.0, 1.0), "x3": (-1.0, 1.0)}
NAMES = list(UNIT3)


def lhs_coded(n=50, seed=11):
    d = latin_hypercube(UNIT3, n, seed)
    return d.unit_samples, d.samples  # UNIT3 is the coded box itself


# ------------------------------------------------------------------ design


def test_lhs_one_point_per_stratum_and_seed_reproduces():
    n = 47
    d = latin_hypercube(DEFAULT_FACTORS, n, seed=5)
    assert d.unit_samples.shape == d.samples.shape == (n, 3)
    for col in range(3):
        np.testing.assert_array_equal(np.sort(np.floor(d.unit_samples[:, col] * n)), np.arange(n))
    low = np.array([v[0] for v in DEFAULT_FACTORS.values()])
    high = np.array([v[1] for v in DEFAULT_FACTORS.values()])
    assert np.all(d.samples >= low) and np.all(d.samples <= high)
    again = latin_hypercube(DEFAULT_FACTORS, n, seed=5)
    np.testing.assert_array_equal(again.samples, d.samples)
    assert again.centred_discrepancy == d.centred_discrepancy
    assert not np.allclose(latin_hypercube(DEFAULT_FACTORS, n, seed=6).samples, d.samples)


def test_random_cd_only_permutes_and_lowers_discrepancy():
    plain = latin_hypercube(UNIT3, 40, seed=2, optimization=None)
    opt = latin_hypercube(UNIT3, 40, seed=2)
    np.testing.assert_array_equal(np.sort(plain.unit_samples, 0), np.sort(opt.unit_samples, 0))
    assert opt.centred_discrepancy <= plain.centred_discrepancy


def test_coding_maps_range_ends_to_minus_one_and_one():
    f = DEFAULT_FACTORS
    ends = np.array([[v[0] for v in f.values()], [v[1] for v in f.values()]])
    np.testing.assert_allclose(code_inputs(ends, f), [[-1, -1, -1], [1, 1, 1]])
    x = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    np.testing.assert_allclose(code_inputs(decode_inputs(x, f), f), x, atol=1e-14)


def test_run_id_stable_and_discriminating():
    p = {"ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 20.0}
    rid = run_id(p, seed=1)
    assert rid == run_id(dict(reversed(list(p.items()))), seed=1)
    assert rid == run_id({k: v * (1 + 1e-13) for k, v in p.items()}, seed=1)  # float noise
    assert rid != run_id(p, seed=2)
    assert rid != run_id({**p, "ra_um": 0.8001}, seed=1)
    d = latin_hypercube(DEFAULT_FACTORS, 20, seed=3)
    recs = design_points(DEFAULT_FACTORS, d.samples, seed=3)
    assert len({r["run_id"] for r in recs}) == 20
    assert [r["run_id"] for r in recs] == [r["run_id"] for r in design_points(DEFAULT_FACTORS, d.samples, 3)]


def test_parse_factor_valid():
    assert parse_factor("ra_um=0.4:1.6") == ("ra_um", (0.4, 1.6))
    assert parse_factor(" t_deg = -10 : 1e1 ") == ("t_deg", (-10.0, 10.0))


@pytest.mark.parametrize("spec, match", [
    ("ra_um=1.6:0.4", "low"),
    ("ra_um=1:1", "low"),
    ("ra_um=a:1", "not a number"),
    ("ra_um=0.4:", "not a number"),
    ("ra_um=nan:1", "not finite"),
    ("ra_um=0:inf", "not finite"),
    ("ra_um0.4:1.6", "NAME=LOW:HIGH"),
    ("ra_um=0.4-1.6", "LOW:HIGH"),
    ("ra_um=0:1:2", "LOW:HIGH"),
    ("=0:1", "identifier"),
    ("a=b=0:1", "NAME=LOW:HIGH"),
])
def test_parse_factor_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_factor(spec)


def test_factors_from_specs():
    assert factors_from_specs([]) == DEFAULT_FACTORS
    f = factors_from_specs(["ra_um=0.2:2"])
    assert f["ra_um"] == (0.2, 2.0) and f["waviness_pp_um"] == DEFAULT_FACTORS["waviness_pp_um"]
    assert DEFAULT_FACTORS["ra_um"] == (0.4, 1.6)  # not mutated
    with pytest.raises(ValueError, match="unknown"):
        factors_from_specs(["rz_um=1:2"])
    with pytest.raises(ValueError, match="twice"):
        factors_from_specs(["ra_um=1:2", "ra_um=1:3"])


def test_nested_design_prefixes_and_latin_hypercube_at_powers_of_two():
    big = nested_design(DEFAULT_FACTORS, 128, seed=3)
    for n in (16, 32, 64, 128):
        d = nested_design(DEFAULT_FACTORS, n, seed=3)
        np.testing.assert_array_equal(d.samples, big.samples[:n])  # a batch keeps every earlier run
        for col in range(3):  # one point in each of the n strata of every factor
            np.testing.assert_array_equal(np.sort(np.floor(d.unit_samples[:, col] * n)), np.arange(n))
    # the same prefix gives the same run ids: a resumed, extended study finds its runs
    ids = [r["run_id"] for r in design_points(DEFAULT_FACTORS, big.samples, 3)]
    assert ids[:32] == [r["run_id"] for r in design_points(DEFAULT_FACTORS, nested_design(DEFAULT_FACTORS, 32, 3).samples, 3)]
    assert len(set(ids)) == 128
    # lower discrepancy than a random LHS of the same size
    assert big.centred_discrepancy < latin_hypercube(DEFAULT_FACTORS, 128, seed=3, optimization=None).centred_discrepancy
    # a batch that is not a power of two is not stratified (why the batches double)
    d = nested_design(DEFAULT_FACTORS, 24, seed=3)
    assert any(len(np.unique(np.floor(d.unit_samples[:, c] * 24))) < 24 for c in range(3))


def test_batch_sizes_double_to_the_budget():
    assert batch_sizes(32, 32) == [32]
    assert batch_sizes(32, 256) == [32, 64, 128, 256]
    assert batch_sizes(24, 100) == [24, 32, 64, 100]
    assert batch_sizes(16, 17) == [16, 17]
    with pytest.raises(ValueError, match="max-samples"):
        batch_sizes(32, 16)


# ------------------------------------------------------------------ the study's quadratic ANOVA


def _anova(u, y):
    return quadratic_anova(2.0 * u - 1.0, y, NAMES)


def test_additive_shares_exact_on_coded_inputs():
    a, b, c = 2.0, 3.0, 1.0
    u, x = lhs_coded(50)
    y = 4.0 + a * x[:, 0] + b * x[:, 1] ** 2 + c * x[:, 2]
    v = np.array([a**2 / 3, 4 * b**2 / 45, c**2 / 3])  # Var(a x), Var(b x^2), x ~ U(-1, 1)
    res = _anova(u, y)
    got = np.array([res["contributions_pct"][n] for n in NAMES])
    np.testing.assert_allclose(got, 100 * v / v.sum(), atol=1e-8)
    assert all(abs(p) < 1e-8 for p in res["interactions_pct"].values())
    assert res["variance_total"] == pytest.approx(v.sum(), rel=1e-10)
    assert res["definition"] == QUADRATIC_ANOVA_DEFINITION and res["validated"]


def test_shares_in_physical_units_match_exact_uniform_variances():
    f = DEFAULT_FACTORS
    d = latin_hypercube(f, 40, seed=8)
    ra, pp, th = d.samples.T
    y = 2.0 * ra + 0.1 * pp**2 + 0.05 * th

    def moment(lo, hi, m):  # E[v^m], v ~ U(lo, hi)
        return (hi ** (m + 1) - lo ** (m + 1)) / ((m + 1) * (hi - lo))

    (l1, h1), (l2, h2), (l3, h3) = f.values()
    v = np.array([4.0 * (h1 - l1) ** 2 / 12,
                  0.01 * (moment(l2, h2, 4) - moment(l2, h2, 2) ** 2),
                  0.0025 * (h3 - l3) ** 2 / 12])
    res = quadratic_anova(code_inputs(d.samples, f), y, list(f))
    got = np.array([res["contributions_pct"][n] for n in f])
    np.testing.assert_allclose(got, 100 * v / v.sum(), atol=1e-8)


def test_share_intervals_cover_the_truth_95_percent_of_the_time():
    """Noisy additive response over 100 independent designs and noise draws: the 95 %
    intervals hold the exact shares in 95 % of the 300 cases (measured 95-96.5 % over 200
    designs); the band 0.90-0.99 is the binomial +/- 4 sd of 300 trials. One fixed seed
    would test nothing: a calibrated interval misses 1 case in 20."""
    a, b, c = 2.0, 3.0, 1.0
    v = np.array([a**2 / 3, 4 * b**2 / 45, c**2 / 3])
    exact = 100 * v / v.sum()
    hits, widths = [], []
    for seed in range(100):
        x = latin_hypercube(UNIT3, 50, seed, optimization=None).samples
        noise = 0.05 * math.sqrt(v.sum()) * np.random.default_rng(1000 + seed).standard_normal(50)
        res = quadratic_anova(x, a * x[:, 0] + b * x[:, 1] ** 2 + c * x[:, 2] + noise, NAMES, seed=seed)
        for n, e in zip(NAMES, exact):
            lo, hi = res["contributions_pct_interval"][n]
            hits.append(lo <= e <= hi)
            widths.append(hi - lo)
    assert 0.90 <= np.mean(hits) <= 0.99, np.mean(hits)
    assert np.median(widths) < 5.0  # and they say something (percentage points)


def test_interaction_share_exact():
    u, x = lhs_coded(40, seed=9)
    y = x[:, 0] + x[:, 1] + 2 * x[:, 0] * x[:, 1]
    # Var(x1) = Var(x2) = 1/3, Var(2 x1 x2) = 4/9, total 10/9
    res = _anova(u, y)
    assert res["contributions_pct"]["x1"] == pytest.approx(30.0, abs=1e-8)
    assert res["contributions_pct"]["x2"] == pytest.approx(30.0, abs=1e-8)
    assert res["contributions_pct"]["x3"] == pytest.approx(0.0, abs=1e-8)
    assert res["interactions_pct"]["x1:x2"] == pytest.approx(40.0, abs=1e-8)
    total = sum(res["contributions_pct"].values()) + sum(res["interactions_pct"].values())
    assert total == pytest.approx(100.0, abs=1e-10)
    assert res["S1_exact"]["x1"] == pytest.approx(0.3, abs=1e-10)
    assert res["ST_exact"]["x1"] == pytest.approx(0.7, abs=1e-10)


def test_exact_quadratic_gives_r2_and_q2_one_and_is_chosen():
    u, x = lhs_coded(30, seed=3)
    coef = np.random.default_rng(7).normal(size=10)
    y = quadratic_basis(x) @ coef
    fit = fit_quadratic(x, y)
    np.testing.assert_allclose(fit.coef, coef, atol=1e-10)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert fit.q2 == pytest.approx(1.0, abs=1e-10)
    res = analyse_metric(u, y, NAMES, candidates=("quadratic", "gp"), n_realizations=50)
    assert res["surrogate"] == "quadratic" and res["validated"]
    # the chosen quadratic's quadrature indices are its exact Legendre ones
    for n in NAMES:
        assert res["S1"][n] == pytest.approx(res["quadratic_anova"]["S1_exact"][n], abs=1e-9)
        assert res["ST"][n] == pytest.approx(res["quadratic_anova"]["ST_exact"][n], abs=1e-9)


def test_press_closed_form_matches_refitting():
    u, x = lhs_coded(25, seed=12)
    y = np.exp(x[:, 0]) + np.sin(2 * x[:, 1]) + 0.3 * x[:, 2]
    fit = fit_quadratic(x, y)
    press = 0.0
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        c, *_ = np.linalg.lstsq(quadratic_basis(x[keep]), y[keep], rcond=None)
        press += (y[i] - quadratic_basis(x[i:i + 1]) @ c)[0] ** 2
    assert fit.q2 == pytest.approx(1 - press / np.sum((y - y.mean()) ** 2), abs=1e-10)


def test_overfit_surface_flagged_by_q2_alone():
    # 13 noisy runs for 10 terms: the surface chases the noise, R^2 looks good, Q^2 does not
    d = latin_hypercube(UNIT3, 13, seed=1)
    y = d.samples[:, 0] + 0.3 * np.random.default_rng(1).standard_normal(13)
    res = quadratic_anova(d.samples, y, NAMES)
    assert res["R2"] >= 0.9 and res["Q2"] < 0.9 and not res["validated"]


def test_input_validation_and_failed_runs():
    u, x = lhs_coded(40, seed=5)
    y = x[:, 0] + x[:, 1] ** 2
    with pytest.raises(ValueError, match="space='coded'"):
        analyse_metric(x, y, NAMES)  # coded passed as unit
    with pytest.raises(ValueError, match="no variance"):
        analyse_metric(u, np.ones(40), NAMES)
    y_failed = y.copy()
    y_failed[[3, 17]] = np.nan
    res = analyse_metric(u, y_failed, NAMES, candidates=("quadratic",), n_realizations=20)
    assert res["n_runs"] == 38 and res["n_excluded"] == 2
    json.dumps(res)  # JSON-serialisable
    few = analyse_metric(u[:10], y[:10], NAMES, candidates=("quadratic",), n_realizations=20)
    assert "need more than 10 runs" in few["skipped"]["quadratic"] and few["surrogate"] is None
