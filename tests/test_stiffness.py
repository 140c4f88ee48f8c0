"""Mesh stiffness (method.md section 5, eqs. 8-20) against closed forms, independent
quadratures of the printed integrals and of the beam formulas in the physical coordinate,
conservation of the slice sum, and the ISO 6336-1 estimate of section 1."""
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad, quad_vec
from scipy.optimize import brentq

from reducer_fmu.excitation import stiffness as st
from reducer_fmu.excitation import slice_stiffness as sst
from reducer_fmu.excitation.geometry import contact_grid, load_angle, roll_distances


@pytest.fixture(scope="module")
def g(geometry):
    return geometry


@pytest.fixture(scope="module")
def mat(model):
    return model.material


@pytest.fixture(scope="module")
def nq(model):
    return model.numerics.quadrature_points


@pytest.fixture(scope="module")
def n_slices(model):
    return model.numerics.slices


@pytest.fixture(scope="module")
def phi_rev(g, model):
    """One pinion revolution at the tables' resolution (23 x 64 = 1472 angles)."""
    n = g.z1 * model.numerics.positions_per_mesh_cycle
    return np.arange(n) * (2 * math.pi / n)


def _spur_equivalent(g):
    # same transverse geometry, no helix: every slice at the same path position
    return replace(g, beta=0.0, beta_b=0.0, eps_beta=0.0)


def _member(g, member):
    if member == 1:
        return g.rb1, g.alpha2_1, g.rf1
    return g.rb2, g.alpha2_2, g.rf2


def _sample_s(g):
    L = g.path_length
    return np.array([g.s_start + 0.02 * L, -0.3 * L, 0.25 * L, g.s_end - 0.02 * L])


QUAD = dict(epsabs=0.0, epsrel=1e-11, limit=200)


# ------------------------------------------------------------------------ eq. 9
def test_hertz_closed_form(mat):
    L = 0.5e-3
    expected = math.pi * 2.06e11 * L / (4 * (1 - 0.3**2))  # 8.8897e7 N/m for 0.5 mm
    assert mat.E == 2.06e11 and mat.nu == 0.3
    assert sst.hertz_stiffness(mat, L) == pytest.approx(expected, rel=1e-14)
    assert sst.hertz_stiffness(mat, L) == pytest.approx(8.88967e7, rel=1e-5)
    assert sst.hertz_stiffness(mat, 2 * L) == pytest.approx(2 * expected, rel=1e-14)


# ------------------------------------------------ reference 1: printed eqs. 10-12 in alpha
def _straight_segment_in_y(rb, a2, rf, fb, fa, hc, yc, E, nu, L):
    """Root segment below the base circle by quad in y (constant half thickness rb sin a2)."""
    if rf >= rb:
        return 0.0, 0.0, 0.0
    hb = rb * math.sin(a2)
    y0, y1 = math.sqrt(rf**2 - hb**2), rb * math.cos(a2)
    G = E / (2 * (1 + nu))
    I, A = (2 * hb) ** 3 * L / 12, 2 * hb * L
    kb = quad(lambda y: (fb * (yc - y) - fa * hc) ** 2 / (E * I), y0, y1, **QUAD)[0]
    return kb, 1.2 * fb**2 * (y1 - y0) / (G * A), fa**2 * (y1 - y0) / (E * A)


def _end_angle_by_root_finding(rb, a2, rf):
    """Tangent-point angle where the flank leaves the root circle (rf > rb), by brentq on
    the radius of the flank point of the alpha parametrisation."""
    if rf < rb:
        return a2
    radius = lambda a: math.hypot(rb * (math.sin(a) + (a2 - a) * math.cos(a)),
                                  rb * (math.cos(a) - (a2 - a) * math.sin(a)))
    return brentq(lambda a: radius(a) - rf, -1.0, a2, xtol=1e-15)


def _printed_eqs(g, mat, s, member, L):
    """Eqs. 10-12 exactly as printed in method.md (mu = 0), scipy quad, plus the root segment."""
    rb, a2, rf = _member(g, member)
    E, nu = mat.E, mat.nu
    a1 = float(load_angle(g, s, member))
    hi = _end_angle_by_root_finding(rb, a2, rf)
    kb = quad(lambda a: 3 * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2
              * (a2 - a) * math.cos(a)
              / (2 * E * L * (math.sin(a) + (a2 - a) * math.cos(a)) ** 3), -a1, hi, **QUAD)[0]
    ks = quad(lambda a: 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2
              / (E * L * (math.sin(a) + (a2 - a) * math.cos(a))), -a1, hi, **QUAD)[0]
    ka = quad(lambda a: (a2 - a) * math.cos(a) * math.sin(a1) ** 2
              / (2 * E * L * (math.sin(a) + (a2 - a) * math.cos(a))), -a1, hi, **QUAD)[0]
    hc = rb * (-math.sin(a1) + (a2 + a1) * math.cos(a1))
    yc = rb * (math.cos(a1) + (a2 + a1) * math.sin(a1))
    sb, ss, sa = _straight_segment_in_y(rb, a2, rf, math.cos(a1), math.sin(a1), hc, yc, E, nu, L)
    return kb + sb, ks + ss, ka + sa


def _friction_eqs_in_alpha(g, mat, s, member, L, mu):
    """Friction form in alpha: F_b/F = cos a1 - zeta mu sin a1, F_a/F = sin a1 + zeta mu cos a1,
    M = F_b (y_c - y) - F_a h_c, integrated with quad."""
    rb, a2, rf = _member(g, member)
    E, nu = mat.E, mat.nu
    G = E / (2 * (1 + nu))
    zeta = -math.copysign(1.0, s) if s != 0 else 0.0
    a1 = float(load_angle(g, s, member))
    fb = math.cos(a1) - zeta * mu * math.sin(a1)
    fa = math.sin(a1) + zeta * mu * math.cos(a1)
    hc = rb * (-math.sin(a1) + (a2 + a1) * math.cos(a1))
    yc = rb * (math.cos(a1) + (a2 + a1) * math.sin(a1))
    h = lambda a: rb * (math.sin(a) + (a2 - a) * math.cos(a))
    y = lambda a: rb * (math.cos(a) - (a2 - a) * math.sin(a))
    dy = lambda a: rb * (a2 - a) * math.cos(a)
    hi = _end_angle_by_root_finding(rb, a2, rf)
    kb = quad(lambda a: (fb * (yc - y(a)) - fa * hc) ** 2 * dy(a) / (E * 2 * h(a) ** 3 * L / 3),
              -a1, hi, **QUAD)[0]
    ks = quad(lambda a: 1.2 * fb**2 * dy(a) / (G * 2 * h(a) * L), -a1, hi, **QUAD)[0]
    ka = quad(lambda a: fa**2 * dy(a) / (E * 2 * h(a) * L), -a1, hi, **QUAD)[0]
    sb, ss, sa = _straight_segment_in_y(rb, a2, rf, fb, fa, hc, yc, E, nu, L)
    return kb + sb, ks + ss, ka + sa


# ------------------------------- reference 2: beam in the physical coordinate y (no alpha)
def _psi(rb, a2, r):
    """Polar angle of the flank from the tooth centre line at radius r (involute, r >= rb)."""
    al = math.acos(min(rb / r, 1.0))
    return a2 - (math.tan(al) - al)


def _flank(rb, a2, r):
    p = _psi(rb, a2, r)
    return r * math.sin(p), r * math.cos(p)  # (half thickness x, height y)


def _contact_and_force(g, s, member, mu):
    """Contact point, unit outward normal, F_b/F and F_a/F from vectors on the flank curve."""
    rb, a2, _ = _member(g, member)
    rho = roll_distances(g, s)[member - 1]
    rc = math.hypot(rb, float(rho))
    d = 1e-7
    (x1, y1), (x2, y2) = _flank(rb, a2, rc - d), _flank(rb, a2, rc + d)
    tx, ty = (x2 - x1), (y2 - y1)
    n = math.hypot(tx, ty)
    tx, ty = tx / n, ty / n  # flank tangent towards the tip
    nx, ny = ty, -tx  # outward normal (flank on the +x side)
    zeta = -math.copysign(1.0, s) if s != 0 else 0.0
    fx = -nx + zeta * mu * (-tx)  # normal push into the flank + friction towards the root
    fy = -ny + zeta * mu * (-ty)
    hc, yc = _flank(rb, a2, rc)
    return (hc, yc), (nx, ny), -fx, -fy


def _beam_in_y(g, mat, s, member, L, mu):
    rb, a2, rf = _member(g, member)
    E, nu = mat.E, mat.nu
    G = E / (2 * (1 + nu))
    (hc, yc), _, fb, fa = _contact_and_force(g, s, member, mu)
    rc = math.hypot(hc, yc)
    r_lo = max(rb, rf)
    y_of_r = lambda r: _flank(rb, a2, r)[1]

    def h_of_y(y):
        r = brentq(lambda r: y_of_r(r) - y, r_lo, rc, xtol=1e-16, rtol=1e-15)
        return _flank(rb, a2, r)[0]

    y_lo = y_of_r(r_lo)
    bend = lambda y: (fb * (yc - y) - fa * hc) ** 2 / (E * (2 * h_of_y(y)) ** 3 * L / 12)
    shear = lambda y: 1.2 * fb**2 / (G * 2 * h_of_y(y) * L)
    axial = lambda y: fa**2 / (E * 2 * h_of_y(y) * L)
    opts = dict(epsabs=0.0, epsrel=1e-10, limit=200)
    kb, ks, ka = (quad(f, y_lo, yc, **opts)[0] for f in (bend, shear, axial))
    sb, ss, sa = _straight_segment_in_y(rb, a2, rf, fb, fa, hc, yc, E, nu, L)
    return kb + sb, ks + ss, ka + sa


# --------------------------------------------------------------------- eqs. 10-15 tests
@pytest.mark.parametrize("member", [1, 2])
def test_pem_mu0_reduces_to_printed_eqs_10_12(g, mat, nq, member):
    """The code has only the friction form; at mu = 0 it must give eqs. 10-12 as printed."""
    L = 0.5e-3
    s = _sample_s(g)
    got = sst.tooth_compliances(g, mat, s, member, L, mu=0.0, n_quad=nq)
    for i, si in enumerate(s):
        kb, ks, ka = _printed_eqs(g, mat, si, member, L)
        assert got["bending"][i] == pytest.approx(kb, rel=1e-9)
        assert got["shear"][i] == pytest.approx(ks, rel=1e-9)
        assert got["axial"][i] == pytest.approx(ka, rel=1e-9)


@pytest.mark.parametrize("member", [1, 2])
@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_pem_with_friction_against_quad_in_alpha(g, mat, nq, member, mu):
    L = 0.5e-3
    s = _sample_s(g)
    got = sst.tooth_compliances(g, mat, s, member, L, mu=mu, n_quad=nq)
    for i, si in enumerate(s):
        kb, ks, ka = _friction_eqs_in_alpha(g, mat, si, member, L, mu)
        assert got["bending"][i] == pytest.approx(kb, rel=1e-9)
        assert got["shear"][i] == pytest.approx(ks, rel=1e-9)
        assert got["axial"][i] == pytest.approx(ka, rel=1e-9)


@pytest.mark.parametrize("member", [1, 2])
@pytest.mark.parametrize("mu", [0.0, 0.1])
def test_pem_against_beam_in_physical_coordinate(g, mat, nq, member, mu):
    """Independent geometry: involute in polar form, section height y solved numerically,
    load direction and friction from the flank tangent; beam energies integrated in y."""
    L = 0.5e-3
    s = _sample_s(g)[[0, 3]]
    got = sst.tooth_compliances(g, mat, s, member, L, mu=mu, n_quad=nq)
    for i, si in enumerate(s):
        kb, ks, ka = _beam_in_y(g, mat, si, member, L, mu)
        assert got["bending"][i] == pytest.approx(kb, rel=1e-7)
        assert got["shear"][i] == pytest.approx(ks, rel=1e-7)
        assert got["axial"][i] == pytest.approx(ka, rel=1e-7)


@pytest.mark.parametrize("member", [1, 2])
def test_load_line_is_alpha1_and_tangent_to_base_circle(g, member):
    """The convention behind eqs. 10-16: the flank normal at the contact makes alpha_1 with
    the normal to the centre line, and the load line touches the base circle."""
    rb = _member(g, member)[0]
    for si in _sample_s(g):
        (hc, yc), (nx, ny), _, _ = _contact_and_force(g, si, member, 0.0)
        a1 = float(load_angle(g, si, member))
        assert math.atan2(ny, nx) == pytest.approx(a1, abs=1e-8)
        assert abs(hc * ny - yc * nx) == pytest.approx(rb, rel=1e-8)


@pytest.mark.parametrize("member", [1, 2])
def test_friction_scales_shear_and_axial_exactly(g, mat, member):
    """Shear and axial energies are quadratic in F_b, F_a over a section that does not depend
    on mu: the eq. 14-15 multipliers are (1 - zeta mu tan a1)^2 and (1 + zeta mu cot a1)^2."""
    L, mu = 0.5e-3, 0.07
    s = np.linspace(g.s_start, g.s_end, 23)
    s = s[s != 0.0]
    c0 = sst.tooth_compliances(g, mat, s, member, L, mu=0.0)
    c1 = sst.tooth_compliances(g, mat, s, member, L, mu=mu)
    a1 = load_angle(g, s, member)
    zeta = np.where(s < 0, 1.0, -1.0)
    np.testing.assert_allclose(c1["shear"] / c0["shear"], (1 - zeta * mu * np.tan(a1)) ** 2,
                               rtol=1e-12)
    np.testing.assert_allclose(c1["axial"] / c0["axial"], (1 + zeta * mu / np.tan(a1)) ** 2,
                               rtol=1e-12)


def test_friction_direction_from_kinematics(g):
    """zeta = -sign(s) from the surface speeds. Both flanks move along the common tangent in
    the direction e that points to the pinion root and to the gear tip (each contact point
    climbs its own flank the other way: the pinion contact radius grows with s, the gear's
    shrinks). Pinion sliding relative to the gear: (w1 rho1 - w2 rho2) e; friction on the
    pinion opposes it, on the gear it is the reaction."""
    s = np.linspace(g.s_start, g.s_end, 41)
    s = s[s != 0.0]
    rho1, rho2 = roll_distances(g, s)
    assert np.all(np.diff(np.hypot(g.rb1, rho1)) > 0) and np.all(np.diff(np.hypot(g.rb2, rho2)) < 0)
    w1 = 1.0
    w2 = w1 * g.rb1 / g.rb2
    v_rel = w1 * rho1 - w2 * rho2  # along e
    pinion_towards_root = -np.sign(v_rel)  # friction on pinion along -sign(v_rel) e
    gear_towards_root = -np.sign(v_rel)  # reaction +sign(v_rel) e, and e points to the gear tip
    np.testing.assert_array_equal(sst.friction_sign(s), pinion_towards_root)
    np.testing.assert_array_equal(sst.friction_sign(s), gear_towards_root)


def test_mu_array_like_s_and_pitch_point(g, mat):
    s = np.array([-2e-3, -1e-3, 0.0, 1e-3, 2e-3])
    mu = np.array([0.03, 0.01, 0.2, 0.02, 0.04])
    got = sst.tooth_compliances(g, mat, s, 1, 1e-3, mu=mu)
    for i in range(len(s)):
        one = sst.tooth_compliances(g, mat, s[i:i + 1], 1, 1e-3, mu=mu[i])
        assert got["bending"][i] == pytest.approx(one["bending"][0], rel=1e-14)
    # at the pitch point sliding vanishes: zeta = 0, friction has no effect
    zero = sst.tooth_compliances(g, mat, s[2:3], 1, 1e-3, mu=0.0)
    assert got["bending"][2] == pytest.approx(zero["bending"][0], rel=1e-14)


# ------------------------------------------------------------------------- eq. 16
def test_sainsot_polynomial_by_hand():
    # h_f = 2, theta_f = 0.05: terms 1/theta^2 = 400, h^2 = 4, h/theta = 40, 1/theta = 20, h = 2
    # L* = -5.574e-5*400 - 1.9986e-3*4 - 2.3015e-4*40 + 4.7702e-3*20 + 0.0271*2 + 6.8045
    #    = -0.022296 - 0.0079944 - 0.009206 + 0.095404 + 0.0542 + 6.8045 = 6.9146076
    # Q* = -6.2042e-5*400 + 9.0889e-3*4 - 4.0964e-4*40 + 7.8297e-3*20 - 0.1472*2 + 0.6904
    #    = -0.0248168 + 0.0363556 - 0.0163856 + 0.156594 - 0.2944 + 0.6904 = 0.5477472
    lq = sst.sainsot_coefficients(2.0, 0.05)
    assert lq[0] == pytest.approx(6.9146076, rel=1e-12)
    assert lq[3] == pytest.approx(0.5477472, rel=1e-12)


@pytest.mark.parametrize("member", [1, 2])
def test_body_parameters_geometry(g, member):
    rb, a2, rf = _member(g, member)
    s = _sample_s(g)
    p = sst.body_parameters(g, s, member)
    assert p["in_range"]
    # u_f: where the load line through the contact point crosses the centre line (x = 0)
    for i, si in enumerate(s):
        (hc, yc), (nx, ny), _, _ = _contact_and_force(g, si, member, 0.0)
        y_cross = yc - hc * ny / nx
        assert p["u_f"][i] == pytest.approx(y_cross - rf, rel=1e-8)
    # theta_f: polar angle of the flank at the root circle (gear: rf > rb, on the involute)
    if rf >= rb:
        a_end = _end_angle_by_root_finding(rb, a2, rf)
        x = rb * (math.sin(a_end) + (a2 - a_end) * math.cos(a_end))
        y = rb * (math.cos(a_end) - (a2 - a_end) * math.sin(a_end))
        assert p["theta_f"] == pytest.approx(math.atan2(x, y), rel=1e-10)
    else:
        assert p["theta_f"] == a2  # radial-flank convention below the base circle
    assert p["S_f"] == pytest.approx(2 * rf * p["theta_f"], rel=1e-14)
    assert p["h_f"] == pytest.approx(rf / (g.r_int1 if member == 1 else g.r_int2), rel=1e-14)


@pytest.mark.parametrize("member", [1, 2])
def test_body_compliance_eq16(g, mat, member):
    s = _sample_s(g)
    p = sst.body_parameters(g, s, member)
    a1 = load_angle(g, s, member)
    L = 1e-3
    u = p["u_f"] / p["S_f"]
    expected = (np.cos(a1) ** 2 / (mat.E * L)
                * (p["L"] * u**2 + p["M"] * u + p["P"] * (1 + p["Q"] * np.tan(a1) ** 2)))
    np.testing.assert_allclose(sst.body_compliance(g, mat, s, member, L), expected, rtol=1e-13)
    # the body softens as the load moves away from the root (u_f grows with the arm)
    c = sst.body_compliance(g, mat, np.linspace(g.s_start, g.s_end, 50), member, L)
    assert np.all(np.diff(c) > 0) if member == 1 else np.all(np.diff(c) < 0)


def test_body_outside_fitted_range_warns(g, mat):
    thin = replace(g, r_int1=g.rf1 / 10.0)  # h_f = 10 > 7
    with pytest.warns(RuntimeWarning, match="outside the range"):
        sst.body_compliance(thin, mat, np.array([0.0]), 1, 1e-3)


# ------------------------------------------------------------------------- eq. 17
def test_pair_stiffness_is_eq17_and_zero_outside_path(g, mat):
    L, mu = 0.5e-3, 0.04
    s = np.array([g.s_start - 1e-4, g.s_start, -1e-3, 1e-3, g.s_end - 1e-9, g.s_end, 1.0])
    k = sst.slice_pair_stiffness(g, mat, s, L, mu=mu)
    assert k[0] == 0.0 and k[-2] == 0.0 and k[-1] == 0.0
    on = slice(1, 5)
    comp = 1.0 / sst.hertz_stiffness(mat, L)
    for member in (1, 2):
        c = sst.tooth_compliances(g, mat, s[on], member, L, mu=mu)
        comp = comp + c["bending"] + c["shear"] + c["axial"] + sst.body_compliance(g, mat, s[on], member, L)
    np.testing.assert_allclose(k[on], 1.0 / comp, rtol=1e-13)
    # proportional to the slice width (every term of eq. 17 is 1/L)
    np.testing.assert_allclose(sst.slice_pair_stiffness(g, mat, s, 2 * L, mu=mu), 2 * k, rtol=1e-12)


def test_interpolated_grid_matches_direct(g, mat, phi_rev, n_slices):
    """Each slice = mean of eq. 17 over the part of its contact-line span on the path,
    checked against adaptive quadrature (scipy quad_vec) of the direct formula on a sample of slices."""
    grid = contact_grid(g, phi_rev[:300], n_slices)
    on = grid.in_contact
    half = 0.5 * grid.width * math.tan(g.beta_b)
    lo = np.clip(grid.s - half, g.s_start, g.s_end)
    hi = np.clip(grid.s + half, g.s_start, g.s_end)
    idx = np.flatnonzero(on)
    rng = np.random.default_rng(0)
    sample = np.concatenate([rng.choice(idx, 60, replace=False),
                             idx[(grid.weight.ravel()[idx] < 1.0)][:40]])  # partial slices too
    # every sampled span at once, split at the pitch point (the friction's kink): piece p is
    # [a_p, b_p] of slice owner[p], mapped onto [0, 1]
    a, b, owner = [], [], []
    for n, j in enumerate(sample):
        ends = [lo.ravel()[j]] + ([0.0] if lo.ravel()[j] < 0 < hi.ravel()[j] else []) + [hi.ravel()[j]]
        a += ends[:-1]
        b += ends[1:]
        owner += [n] * (len(ends) - 1)
    a, b, owner = np.array(a), np.array(b), np.array(owner)
    mu_fun = lambda s: 0.05 * np.abs(s) / 4e-3
    for mu_arg, mu_direct in ((None, lambda s: 0.0 * s), (0.05, lambda s: 0.05 + 0.0 * s), (mu_fun, mu_fun)):
        k = st.slice_stiffness_on_grid(g, mat, grid, mu_arg)
        assert np.all(k[~on] == 0.0)

        def f(x):
            s = a + (b - a) * x
            return sst.slice_pair_stiffness(g, mat, s, grid.width, mu=mu_direct(s)) * (b - a)

        ref = np.bincount(owner, quad_vec(f, 0.0, 1.0, epsrel=1e-10)[0]) / (2 * half)
        np.testing.assert_allclose(k.ravel()[sample], ref, rtol=2e-5)
    # mu given as values on the path grid is the same as the callable
    sp = st.path_positions(g)
    assert np.any(sp == 0.0)
    np.testing.assert_array_equal(st.slice_stiffness_on_grid(g, mat, grid, mu_fun(sp)),
                                  st.slice_stiffness_on_grid(g, mat, grid, mu_fun))


# ------------------------------------------------------------------- eq. 20 and checks
def test_mean_km_is_slice_curve_integral(g, mat):
    """Over one mesh cycle every slice sweeps the whole path once: mean km =
    (n_slices / pbt) int k_slice(s) ds, whatever the helix (conservation of the slice sum)."""
    n = 8
    L = g.b / n
    ref = n / g.pbt * quad(lambda s: float(sst.slice_pair_stiffness(g, mat, np.array([s]), L)[0]),
                           g.s_start, g.s_end, epsabs=0, epsrel=1e-10)[0]
    phi = (np.arange(4096) + 0.5) * g.mesh_angle / 4096
    for gg in (g, _spur_equivalent(g)):
        km, _, _ = st.mesh_stiffness(gg, mat, phi, n)
        assert km.mean() == pytest.approx(ref, rel=2e-4)


def test_mean_km_against_iso6336(g, mat, model, phi_rev, n_slices, nq):
    km, _, _ = st.mesh_stiffness(g, mat, phi_rev, n_slices, n_quad=nq)
    iso = st.iso6336_c_gamma_alpha(g, model.pair)
    assert 0.8 * iso <= km.mean() <= 1.6 * iso


def test_iso6336_published_value(g, model):
    # method.md section 1: c_gamma_alpha ~ 16 N/(mm um), ~3.2e8 N/m for b = 20 mm
    iso = st.iso6336_c_gamma_alpha(g, model.pair)
    assert iso / g.b / 1e9 == pytest.approx(16.0, rel=0.01)
    assert iso == pytest.approx(3.2e8, rel=0.01)


def test_iso6336_limits(g):
    # racks (zn -> inf), x = 0, spur, hfP = 1.2 mn, alpha_Pn = 20 deg: c' = CM / C1
    rack = replace(g, z1=10**9, z2=10**9, beta=0.0, beta_b=0.0, eps_alpha=1.0)
    pair = SimpleNamespace(hf=1.2, alpha_n=math.radians(20.0), x1=0.0, x2=0.0)
    assert st.iso6336_single_stiffness(rack, pair) == pytest.approx(0.8 / 0.04723 * 1e9, rel=1e-8)
    # eps_alpha = 1: c_gamma_alpha = c'; per metre of face width
    assert st.iso6336_c_gamma_alpha(rack, pair) == pytest.approx(
        st.iso6336_single_stiffness(rack, pair) * g.b, rel=1e-12)
    # CB: 1 - 0.02 (20 - 18.5) = 0.97 on the pressure angle, 1 + 0.5 (1.2 - 1.25) on hf
    low = SimpleNamespace(hf=1.25, alpha_n=math.radians(18.5), x1=0.0, x2=0.0)
    ratio = st.iso6336_single_stiffness(rack, low) / st.iso6336_single_stiffness(rack, pair)
    assert ratio == pytest.approx(0.97 * 0.975, rel=1e-12)


def test_slice_convergence(g, mat, phi_rev, n_slices, nq):
    km_n, _, _ = st.mesh_stiffness(g, mat, phi_rev, n_slices, n_quad=nq)
    km_2n, _, _ = st.mesh_stiffness(g, mat, phi_rev, 2 * n_slices, n_quad=nq)
    rms = lambda x: np.sqrt(np.mean(x**2))
    assert abs(km_2n.mean() / km_n.mean() - 1) < 5e-3
    assert abs(rms(km_2n) / rms(km_n) - 1) < 5e-3
    # span-averaged slices tile each contact line exactly, so with the piecewise-linear
    # single-slice curve km is the exact contact-line integral at any slice count
    np.testing.assert_allclose(km_2n, km_n, rtol=1e-12)
    km_7, _, _ = st.mesh_stiffness(g, mat, phi_rev, 7, n_quad=nq)
    np.testing.assert_allclose(km_7, km_n, rtol=1e-12)


def test_friction_effect_direction(g, mat, phi_rev, n_slices):
    """Friction unloads the bending arm in approach (zeta = +1: F_b down, F_a up) and loads it
    in recess, so the slice is stiffer in approach and softer in recess; the net mean is lower."""
    L = g.b / n_slices
    s = np.linspace(g.s_start, g.s_end, 201)[:-1]
    s = s[s != 0.0]
    k0 = sst.slice_pair_stiffness(g, mat, s, L)
    k1 = sst.slice_pair_stiffness(g, mat, s, L, mu=0.05)
    assert np.all(k1[s < 0] > k0[s < 0]) and np.all(k1[s > 0] < k0[s > 0])
    for gg in (g, _spur_equivalent(g)):
        km0, _, _ = st.mesh_stiffness(gg, mat, phi_rev, n_slices)
        km1, _, _ = st.mesh_stiffness(gg, mat, phi_rev, n_slices, mu_of_s=0.05)
        assert km1.mean() < km0.mean()


def test_helical_fluctuation_much_smaller_than_spur(g, mat, phi_rev, n_slices):
    assert g.eps_beta > 1
    fluct = []
    for gg in (g, _spur_equivalent(g)):
        km, _, _ = st.mesh_stiffness(gg, mat, phi_rev, n_slices)
        fluct.append((km.max() - km.min()) / km.mean())
    assert fluct[0] < 0.25 * fluct[1]
