"""Gear-pair geometry against the derived values of method.md section 1 and closed forms."""
import math

import numpy as np
import pytest
from dataclasses import replace

from reducer_fmu.excitation.geometry import contact_grid, inv, inv_inverse, pair_geometry



@pytest.fixture(scope="module")
def g(geometry):
    return geometry


def test_derived_values_of_the_study(g):
    # method.md section 1, to 4 significant digits
    assert math.degrees(g.alpha_t) == pytest.approx(21.124, abs=5e-4)
    assert g.mt * 1e3 == pytest.approx(2.0438, abs=5e-5)
    assert g.a * 1e3 == pytest.approx(86.862, abs=5e-4)
    assert g.eps_alpha == pytest.approx(1.441, abs=5e-4)
    assert g.eps_beta == pytest.approx(1.798, abs=5e-4)
    assert g.eps_gamma == pytest.approx(3.240, abs=5e-4)
    # base helix angle: 28.3048 deg by both tan(bb) = tan(b) cos(at) and sin(bb) = sin(b) cos(an);
    # the study prints 28.31 (28.305 rounded up): agree to 2e-4 relative (4 significant digits)
    assert math.degrees(g.beta_b) == pytest.approx(28.31, rel=2e-4)
    assert math.sin(g.beta_b) == pytest.approx(math.sin(g.beta) * math.cos(g.alpha_n), rel=1e-12)


def test_mesh_frequency_and_base_pitch(g):
    # base pitch on the base circle: z1 pbt = 2 pi rb1
    assert g.z1 * g.pbt == pytest.approx(2 * math.pi * g.rb1, rel=1e-12)
    assert g.z2 * g.pbt == pytest.approx(2 * math.pi * g.rb2, rel=1e-12)
    # path ends: tip circles
    assert math.hypot(g.rb1, g.rb1 * math.tan(g.alpha_wt) + g.s_end) == pytest.approx(g.ra1)
    assert math.hypot(g.rb2, g.rb2 * math.tan(g.alpha_wt) - g.s_start) == pytest.approx(g.ra2)
    assert g.s_start < 0 < g.s_end


def test_involute_inverse_round_trip():
    for a in (0.1, 0.3, 0.5, 0.8):
        assert inv_inverse(float(inv(a))) == pytest.approx(a, rel=1e-12)


def test_profile_shift_changes_operating_angle(model):
    m = model
    g0 = pair_geometry(m.pair)
    g1 = pair_geometry(replace(m.pair, x1=0.3, x2=0.2))
    assert g1.alpha_wt > g0.alpha_wt and g1.a > g0.a
    # zero-backlash centre distance: a cos(awt) = (rb1 + rb2) stays
    assert g1.a * math.cos(g1.alpha_wt) == pytest.approx(g0.rb1 + g0.rb2, rel=1e-12)


def test_contact_grid_counts_match_contact_ratio(g):
    # the mean number of slices in contact over a mesh cycle is eps_gamma-weighted:
    # mean contact "face width" = b eps_alpha (slice method identity behind eqs. 18-19)
    # with the partial-slice weights this holds at any slice count, pointwise to the
    # exactness of the contact-length integral: the weighted count is the total contact
    # length / slice contact length, constant only when eps_beta is an integer
    for n in (7, 40, 200):
        phi = np.linspace(0, g.mesh_angle, 512, endpoint=False)
        grid = contact_grid(g, phi, n)
        assert grid.weight.sum(axis=(1, 2)).mean() / n == pytest.approx(g.eps_alpha, rel=1e-3)
        assert np.all(grid.in_contact == (grid.weight > 0))
    # the slice sum converges to the exact contact length: compare 40 and 400 slices pointwise
    w40 = contact_grid(g, phi, 40).weight.sum(axis=(1, 2)) / 40
    w400 = contact_grid(g, phi, 400).weight.sum(axis=(1, 2)) / 400
    np.testing.assert_allclose(w40, w400, rtol=1e-12)
    # the grid repeats after one base pitch with the pair index shifted by one
    g2 = contact_grid(g, phi + g.mesh_angle, n)
    np.testing.assert_allclose(g2.s, grid.s, atol=1e-15)
    np.testing.assert_array_equal(g2.pair_index, grid.pair_index + 1)
