"""Solid FE housing (scikit-fem): no locking in wall bending, rigid-body content, couplings."""
import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from reducer_fmu.structure.solid import solid_fe
from reducer_fmu.structure.solid.housing_solid import RING, SEAT_NAMES

LEISSA_CLAMPED_SQUARE = 35.985  # lambda^2 of the clamped square Kirchhoff plate (Leissa 1969, Table 4.23)


def _plate_fundamental(n: int, layers: int, order: int) -> float:
    """Lowest frequency (Hz) of a clamped 100 x 100 x 3 mm steel plate, n x n x layers hexes cut into tets."""
    from skfem import MeshTet

    a, t = 0.1, 0.003
    mesh = MeshTet.init_tensor(np.linspace(0, a, n + 1), np.linspace(0, a, n + 1), np.linspace(0, t, layers + 1))
    fe = solid_fe.solid_fe(mesh.p.T, mesh.t.T, 2.06e11, 0.3, 7850.0, order=order)
    x = fe.dof_xyz
    edge = (x[:, 0] < 1e-9) | (x[:, 0] > a - 1e-9) | (x[:, 1] < 1e-9) | (x[:, 1] > a - 1e-9)
    free = np.flatnonzero(~edge)
    K = fe.K[free][:, free]
    M = fe.M[free][:, free]
    w2 = spla.eigsh(K.tocsc(), k=1, M=M.tocsc(), sigma=0.0, which="LM")[0]
    return float(np.sqrt(w2[0]) / (2 * math.pi))


def test_quadratic_tets_do_not_lock_in_plate_bending_linear_ones_do():
    """Clamped square plate (a/t = 33), one element through the thickness, against Kirchhoff.

    Kirchhoff: f = lambda^2 / (2 pi a^2) sqrt(D / (rho t)) = 2663.5 Hz; Mindlin (shear and
    rotary inertia) would lower it by ~1 % at this a/t. Measured: quadratic tets with
    8 x 8 elements (in-plane size 4.2 t) +7.5 %, 16 x 16 (2.1 t) +0.9 % (from above, as a
    Ritz method must); linear tets on the 16 x 16 mesh +170 % (shear locking). The
    default housing has one quadratic element through its 6 mm walls at 15 mm (2.5 t):
    its first wall modes are within ~1-3 % (docs/structure.md).
    """
    E, nu, rho, a, t = 2.06e11, 0.3, 7850.0, 0.1, 0.003
    D = E * t**3 / (12 * (1 - nu**2))
    f_k = LEISSA_CLAMPED_SQUARE / (2 * math.pi * a**2) * math.sqrt(D / (rho * t))
    coarse = _plate_fundamental(8, 1, 2)
    fine = _plate_fundamental(16, 1, 2)
    linear = _plate_fundamental(16, 1, 1)
    err = [f / f_k - 1 for f in (coarse, fine, linear)]
    print(f"Kirchhoff {f_k:.1f} Hz; P2 8x8 {coarse:.1f} ({err[0]:+.2%}), 16x16 {fine:.1f} ({err[1]:+.2%}); "
          f"P1 16x16 {linear:.1f} ({err[2]:+.2%})")
    assert fine < coarse  # converges from above
    assert -0.02 < err[1] < 0.02 and abs(err[1]) < abs(err[0])
    assert err[2] > 0.5  # linear tets lock


@pytest.fixture(scope="module")
def housing_fe(housing_60mm):
    """The housing's FE on a 60 mm mesh (conftest.housing_60mm; rigid-body content, couplings and
    materials are the claims here, not the mesh's accuracy)."""
    _, geom, fe, _, material = housing_60mm
    return geom, fe, material


def _lowest(K, M, k):
    """The k lowest eigenvalues w^2 by shift-invert about a small negative shift (one factorisation)."""
    from reducer_fmu.structure.solid.craig_bampton import _factor

    lu = _factor((K + 1e3 * M).tocsc())
    op = spla.LinearOperator(K.shape, matvec=lu.solve, dtype=float)
    return spla.eigsh(K, k=k, M=M, sigma=-1e3, which="LM", OPinv=op, tol=1e-8)[0]


def _rigid(fe, p, about=np.zeros(3)):
    return solid_fe.rigid_modes(fe.dof_xyz, fe.dof_component, about) @ p


@pytest.mark.slow
def test_free_housing_has_six_rigid_body_modes_and_none_mounted(housing_fe):
    geom, fe, _ = housing_fe
    w2 = _lowest(fe.K, fe.M, 8)
    f = np.sqrt(np.abs(w2)) / (2 * math.pi)
    assert np.all(f[:6] < 1.0) and f[6] > 1000.0, f
    # every rigid motion is a null vector of K
    rng = np.random.default_rng(1)
    u = _rigid(fe, rng.normal(size=6))
    assert np.linalg.norm(fe.K @ u) < 1e-9 * abs(fe.K).max() * np.linalg.norm(u)
    # bolted at the flange (rigid couplings + springs): no rigid-body mode is left
    tol = 1e-6 + 1e-3 * geom.element_size
    cps = [solid_fe.Coupling(n, "mount", tuple(c), solid_fe.boundary_facets_where(
        fe, lambda X, k=k: geom.on_bolt_patch(k, X, tol)), "rigid") for k, (n, c) in
        enumerate(zip(geom.bolt_names(), geom.bolt_centres()))]
    cs = solid_fe.couple(fe, cps)
    K = cs.K.tolil()
    nb = cs.n_boundary
    for j in range(nb):
        if j % 6 < 3:
            K[K.shape[0] - nb + j, K.shape[0] - nb + j] += 1e8
    w2m = _lowest(K.tocsr(), cs.M, 3)
    assert np.sqrt(w2m.min()) / (2 * math.pi) > 50.0, w2m


@pytest.mark.slow
def test_couplings_move_rigidly_with_a_rigid_motion(housing_fe):
    """A rigid motion of the housing gives each master exactly that rigid motion (both couplings)."""
    geom, fe, _ = housing_fe
    tol = 1e-6 + 1e-3 * geom.element_size
    rng = np.random.default_rng(7)
    p = rng.normal(size=6) * np.array([1e-3] * 3 + [1e-2] * 3)
    u = _rigid(fe, p)
    for k, name in enumerate(SEAT_NAMES):
        facets = solid_fe.boundary_facets_where(fe, lambda X, k=k: geom.on_raceway(k, X, tol))
        xm = np.asarray(geom.seats[k])
        R = solid_fe.distributing_coupling(fe, facets, xm)
        # the master's motion: translation at x_m and the rotation
        expected = np.concatenate([p[:3] + np.cross(p[3:], xm), p[3:]])
        np.testing.assert_allclose(R @ u, expected, rtol=1e-9, atol=1e-12, err_msg=name)
        # a uniform radial expansion of the raceway hardly moves the master: it would not at all on a
        # round, evenly meshed one; the faceted, unevenly meshed one leaves < 0.2 % of the radial motion
        r = fe.dof_xyz - xm
        radial = np.where(fe.dof_component == 0, r[:, 0], np.where(fe.dof_component == 1, r[:, 1], 0.0))
        assert np.abs((R @ radial)[:3]).max() < 2e-3 * geom.ring_inner_radius[k]
    # the coupled system: v = [interior, masters]; the rigid motion's masters are its rigid motion
    cps = [solid_fe.Coupling(n, "seat", tuple(geom.seats[k]), solid_fe.boundary_facets_where(
        fe, lambda X, k=k: geom.on_raceway(k, X, tol)), "distributing") for k, n in enumerate(SEAT_NAMES)]
    cps.append(solid_fe.Coupling("bolt", "mount", tuple(geom.bolt_centres()[0]), solid_fe.boundary_facets_where(
        fe, lambda X: geom.on_bolt_patch(0, X, tol)), "rigid"))
    cs = solid_fe.couple(fe, cps)
    # solve u = S v in the least-squares sense: exact for a rigid motion
    S = cs.S.tocsc()
    v = spla.lsqr(S, u, atol=1e-14, btol=1e-14, iter_lim=20000)[0]
    np.testing.assert_allclose(S @ v, u, atol=1e-10)
    masters = v[-cs.n_boundary:].reshape(-1, 6)
    for c, q in zip(cps, masters):
        xm = np.asarray(c.xyz)
        np.testing.assert_allclose(q, np.concatenate([p[:3] + np.cross(p[3:], xm), p[3:]]), atol=1e-9)


@pytest.mark.slow
def test_rings_are_steel_and_the_housing_aluminium(housing_fe, model):
    """Each tet carries its material: the mass from M equals sum rho_j V_j over the tets (an
    independent sum over the mesh), and the ring tets fill the rings' annuli (closed form
    pi (r_bore^2 - r_race^2) w, within the faceting of the cylinders)."""
    geom, fe, material = housing_fe
    P = fe.mesh.p.T[fe.mesh.t.T]  # (T, 4, 3)
    vol = np.abs(np.einsum("ij,ij->i", P[:, 1] - P[:, 0], np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 0]))) / 6
    s_ring = vol[material == RING].sum()
    annuli = sum(math.pi * (rb**2 - ri**2) * w for rb, ri, w in
                 zip(geom.bore_radius, geom.ring_inner_radius, geom.seat_width))
    assert s_ring == pytest.approx(annuli, rel=0.03)
    rho_ring = model.housing.solid.ring_rho
    expected = fe.rho * vol[material != RING].sum() + rho_ring * s_ring
    assert fe.mass_properties()[0] == pytest.approx(expected, rel=1e-10)
    with pytest.raises(ValueError, match="material"):
        solid_fe.solid_fe(fe.mesh.p.T, fe.mesh.t.T, 7e10, 0.33, 2700.0, material=material)  # no ring material
