"""The contact law of both flanks (reducer_fmu.excitation.contact_law) against the load-sharing solve it inverts."""
import math

import numpy as np
import pytest

from reducer_fmu.excitation import contact_law as cl
from reducer_fmu.excitation.transmission_error import contact_law as law_arrays
from reducer_fmu.excitation.transmission_error import contact_loads, solve_approach


def _random_mesh(seed=1, n_pos=7, n_c=30):
    rng = np.random.default_rng(seed)
    k = rng.uniform(1e6, 1e7, (n_pos, n_c))
    k[rng.random((n_pos, n_c)) < 0.3] = 0.0  # contacts out of geometric contact
    eps = rng.normal(0.0, 2e-6, (n_pos, n_c))
    return eps, k


def test_law_arrays_sort_and_pad():
    eps, k = _random_mesh()
    e, kk = law_arrays(eps, k, k > 0)
    assert e.shape[1] == int((k > 0).sum(axis=1).max())
    assert np.all(np.diff(e, axis=1) >= 0.0)
    for p in range(len(eps)):  # the same contacts, only reordered; padding adds nothing
        on = k[p] > 0
        assert sorted(eps[p][on]) == pytest.approx(list(e[p][kk[p] > 0]))
        assert kk[p].sum() == pytest.approx(k[p].sum(), rel=1e-15)


@pytest.mark.parametrize("load", [50.0, 2e3, 4e4])
def test_force_at_the_loaded_approach_is_the_load(load):
    """P(x) inverts the load-sharing solve (eqs. 23-25): at the approach that carries P the law gives P,
    and its slope is the stiffness of the loaded contacts."""
    eps, k = _random_mesh()
    x = solve_approach(k, eps, load)
    law = cl.FlankLaw.from_arrays(*law_arrays(eps, k, k > 0))
    loads = contact_loads(k, eps, x)
    for p in range(len(x)):
        f, kt = law.row(p, float(x[p]))
        assert f == pytest.approx(load, rel=1e-12)
        assert kt == pytest.approx(k[p][loads[p] > 0].sum(), rel=1e-12)
    assert law.force(x, np.arange(len(x))) == pytest.approx(np.full(len(x), load), rel=1e-12)


def test_force_is_zero_before_first_touch_and_linear_beyond_the_last():
    eps, k = _random_mesh(seed=3)
    law = cl.FlankLaw.from_arrays(*law_arrays(eps, k, k > 0))
    for p in range(len(eps)):
        on = k[p] > 0
        assert law.row(p, float(eps[p][on].min()) - 1e-9) == (0.0, 0.0)
        x = float(eps[p][on].max()) + 1e-6
        f, kt = law.row(p, x)
        assert f == pytest.approx(float((k[p][on] * (x - eps[p][on])).sum()), rel=1e-12)
        assert kt == pytest.approx(float(k[p].sum()), rel=1e-12)


def test_blend_between_rows_and_periodic_position():
    eps, k = _random_mesh(seed=4, n_pos=4)
    e, kk = law_arrays(eps, k, k > 0)
    law = cl.ContactLaw(drive=cl.FlankLaw.from_arrays(e, kk), coast=cl.FlankLaw.from_arrays(e, kk),
                        backlash_t=1e-4, d_angle=0.25, period=1.0)
    x = 3e-6
    f1, _ = law.drive.row(1, x)
    f2, _ = law.drive.row(2, x)
    fd, _, _, _ = law.forces(x, -1.0, 0.25 * 1.3)  # 30 % of the way from row 1 to row 2
    assert fd == pytest.approx(0.7 * f1 + 0.3 * f2, rel=1e-12)
    f3, _ = law.drive.row(3, x)
    f0, _ = law.drive.row(0, x)
    fd, _, _, _ = law.forces(x, -1.0, -0.25 * 0.5)  # negative angle: between the last row and the first
    assert fd == pytest.approx(0.5 * f3 + 0.5 * f0, rel=1e-12)
    assert law.forces(x, -1.0, 0.0)[2:] == (0.0, 0.0)  # the coast flank far open


def test_contact_law_from_tables_checks_arrays_and_backlash():
    eps, k = _random_mesh()
    e, kk = law_arrays(eps, k, k > 0)
    tables = {"angle": np.arange(len(e)), "period": 1.0, "law_eps": e, "law_k": kk}
    with pytest.raises(ValueError, match="coast_law_eps"):
        cl.contact_law(tables, 1e-4, 0.5)
    tables.update(coast_law_eps=e, coast_law_k=kk)
    law = cl.contact_law(tables, 1e-4, 0.5)
    assert law.backlash_t == pytest.approx(1e-4 / math.cos(0.5))
    with pytest.raises(ValueError, match="backlash"):
        cl.contact_law(tables, -1.0, 0.5)
    with pytest.raises(ValueError, match="sorted"):
        cl.FlankLaw.from_arrays(e[:, ::-1], kk)


@pytest.mark.parametrize("load", [0.0, 30.0, 2e3, 4e4])
def test_static_te_inverts_the_blended_law_on_both_flanks(load):
    eps, k = _random_mesh(seed=5, n_pos=5)
    e, kk = law_arrays(eps, k, k > 0)
    eps_c, k_c = _random_mesh(seed=6, n_pos=5)
    ec, kc = law_arrays(eps_c, k_c, k_c > 0)
    law = cl.ContactLaw(drive=cl.FlankLaw.from_arrays(e, kk), coast=cl.FlankLaw.from_arrays(ec, kc),
                        backlash_t=1e-4, d_angle=0.2, period=1.0)
    angle = 0.2 * 2.6
    x = law.static_te(load, angle)
    assert law.forces(x, -1.0, angle)[0] == pytest.approx(load, rel=1e-12, abs=1e-9)
    xc = law.static_te(-load, angle)
    assert law.forces(-1.0, -xc - law.backlash_t, angle)[2] == pytest.approx(load, rel=1e-12, abs=1e-9)
    if load == 0.0:  # the first touch of the two rows blended
        assert x == min(e[2, 0], e[3, 0])
    else:  # one row alone: the load-sharing solve of eqs. 23-25
        assert law.drive.approach_for(load, 1, 0.0) == pytest.approx(float(solve_approach(k[1:2], eps[1:2], load)[0]),
                                                                     rel=1e-12)
