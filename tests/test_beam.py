"""Tests of the Timoshenko beam elements (reducer_fmu.structure.beam, method.md eq. 28).

References are closed forms computed here independently of the element code:
Euler-Bernoulli free-free and simply supported frequencies, the Timoshenko
simply-supported frequency equation, bar and torsion wave solutions, the exact
Timoshenko cantilever deflection, and a Gauss-quadrature integration of the
Timoshenko interpolation functions.
"""
import itertools
import math

import numpy as np
import pytest
import scipy.linalg as sla

from reducer_fmu.structure.beam import BeamElement, ShaftElement
from reducer_fmu.structure.beam_matrices import local_matrices, rotation_matrix
from reducer_fmu.structure.beam_section import section_properties, shear_coefficient
from reducer_fmu.structure.stepped_shaft import node_positions, shaft_mesh

E, NU, RHO = 2.06e11, 0.3, 7850.0
G = E / (2 * (1 + NU))


def assemble(elements, n_nodes):
    n = 6 * n_nodes
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for e in elements:
        idx = e.dof_map()
        np.add.at(K, (idx[:, None], idx[None, :]), e.K())
        np.add.at(M, (idx[:, None], idx[None, :]), e.M())
    return K, M


def uniform_shaft(L, D, d, n_el, **kw):
    z = np.linspace(0.0, L, n_el + 1)
    els = shaft_mesh([(0.0, L, D, d)], z, E, NU, RHO, **kw)
    return (*assemble(els, n_el + 1), els)


def sub(K, M, n_nodes, local_dofs, drop=()):
    """Submatrices on the given per-node DOFs, minus the listed global DOFs."""
    idx = np.array([6 * n + i for n in range(n_nodes) for i in local_dofs])
    idx = np.array([i for i in idx if i not in set(drop)])
    return K[np.ix_(idx, idx)], M[np.ix_(idx, idx)]


def freqs_hz(K, M):
    w2 = sla.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi)


# ------------------------------------------------------------------ section data
def test_section_properties_hollow_vs_solid():
    D, d = 0.040, 0.025
    A, I, J = section_properties(D, d)
    As, Is, Js = section_properties(D, 0.0)
    Ai, Ii, Ji = section_properties(d, 0.0)
    assert As == pytest.approx(math.pi * 0.02**2, rel=1e-14)
    assert Is == pytest.approx(math.pi * 0.02**4 / 4, rel=1e-14)  # pi R^4 / 4
    assert (A, I, J) == pytest.approx((As - Ai, Is - Ii, Js - Ji), rel=1e-13)
    assert J == pytest.approx(2 * I, rel=1e-15)
    assert I / A == pytest.approx((D**2 + d**2) / 16, rel=1e-13)  # radius of gyration of a tube


def test_shear_coefficient_limits():
    nu = 0.3
    assert shear_coefficient(1.0, 0.0, nu) == pytest.approx(6 * (1 + nu)**2 / (7 + 12 * nu + 4 * nu**2))
    assert shear_coefficient(1.0, 0.0, nu, "cowper") == pytest.approx(6 * (1 + nu) / (7 + 6 * nu))
    assert shear_coefficient(1.0, 1 - 1e-7, nu) == pytest.approx((1 + nu) / (2 + nu), rel=1e-6)
    assert shear_coefficient(1.0, 1 - 1e-7, nu, "cowper") == pytest.approx(
        2 * (1 + nu) / (4 + 3 * nu), rel=1e-6)
    # Cowper's published solid-circle value at nu = 0.3 (Cowper 1966, Table 1: 0.886)
    assert shear_coefficient(1.0, 0.0, nu, "cowper") == pytest.approx(0.886, abs=5e-4)
    k = shear_coefficient(1.0, np.linspace(0, 0.99, 50), nu)
    assert np.all(np.diff(k) < 0)  # thinner walls shear more
    with pytest.raises(ValueError):
        shear_coefficient(1.0, 0.0, nu, "timoshenko")


# ----------------------------------------------------- element vs interpolation
def _timoshenko_shape(xi, L, phi):
    """Exact static Timoshenko interpolation (Friswell et al. 2010, eq. 5.108 form) of
    w and psi = rotation (w' - psi = shear strain), DOF [w1, psi1, w2, psi2]."""
    c = 1 / (1 + phi)
    Nw = c * np.array([1 - 3 * xi**2 + 2 * xi**3 + phi * (1 - xi),
                       L * (xi - 2 * xi**2 + xi**3 + phi / 2 * (xi - xi**2)),
                       3 * xi**2 - 2 * xi**3 + phi * xi,
                       L * (-xi**2 + xi**3 + phi / 2 * (-xi + xi**2))])
    Np = c * np.array([6 / L * (-xi + xi**2),
                       1 - 4 * xi + 3 * xi**2 + phi * (1 - xi),
                       6 / L * (xi - xi**2),
                       -2 * xi + 3 * xi**2 + phi * xi])
    return Nw, Np


def test_element_matrices_equal_integrated_timoshenko_interpolation():
    L, D, d = 0.07, 0.05, 0.02
    A, I, J = section_properties(D, d)
    kap = float(shear_coefficient(D, d, NU))
    phi = 12 * E * I / (kap * G * A * L**2)
    # the interpolation satisfies the homogeneous static equations:
    # moment balance E I psi'' + kappa G A (w' - psi) = 0 and nodal interpolation
    x, h = np.linspace(0.05, 0.95, 7), 1e-4
    dNw = (_timoshenko_shape(x + h, L, phi)[0] - _timoshenko_shape(x - h, L, phi)[0]) / (2 * h * L)
    Np = _timoshenko_shape(x, L, phi)[1]
    d2Np = (_timoshenko_shape(x + h, L, phi)[1] - 2 * Np + _timoshenko_shape(x - h, L, phi)[1]) / (h * L)**2
    assert np.allclose(E * I * d2Np + kap * G * A * (dNw - Np), 0, atol=1e-3 * kap * G * A)
    nw0, np0 = _timoshenko_shape(np.array(0.0), L, phi)
    nw1, np1 = _timoshenko_shape(np.array(1.0), L, phi)
    assert np.allclose(nw0, [1, 0, 0, 0]) and np.allclose(np0, [0, 1, 0, 0])
    assert np.allclose(nw1, [0, 0, 1, 0]) and np.allclose(np1, [0, 0, 0, 1])

    # Gauss integration of the energies (polynomials of degree <= 6: 6 points exact)
    g, wg = np.polynomial.legendre.leggauss(6)
    xi = (g + 1) / 2
    wts = wg / 2 * L
    Nw, Npsi = _timoshenko_shape(xi, L, phi)
    eps = 1e-6
    Nw_p = (_timoshenko_shape(xi + eps, L, phi)[0] - _timoshenko_shape(xi - eps, L, phi)[0]) / (2 * eps * L)
    Np_p = (_timoshenko_shape(xi + eps, L, phi)[1] - _timoshenko_shape(xi - eps, L, phi)[1]) / (2 * eps * L)
    gam = Nw_p - Npsi
    Kq = (E * I * (Np_p * wts) @ Np_p.T + kap * G * A * (gam * wts) @ gam.T)
    Mq = RHO * A * (Nw * wts) @ Nw.T + RHO * I * (Npsi * wts) @ Npsi.T

    Ml, Kl = local_matrices(L, A, I, J, E, G, RHO, kap)
    xz = [0, 4, 6, 10]
    assert np.allclose(Kl[np.ix_(xz, xz)], Kq, rtol=1e-6, atol=1e-6 * np.abs(Kq).max())
    assert np.allclose(Ml[np.ix_(xz, xz)], Mq, rtol=1e-9, atol=1e-12 * np.abs(Mq).max())
    yz = [1, 3, 7, 9]  # dv/dz = -thx: same matrices with the rotations negated
    S = np.diag([1, -1, 1, -1])
    assert np.allclose(Kl[np.ix_(yz, yz)], S @ Kq @ S, rtol=1e-6, atol=1e-6 * np.abs(Kq).max())
    assert np.allclose(Ml[np.ix_(yz, yz)], S @ Mq @ S, rtol=1e-9, atol=1e-12 * np.abs(Mq).max())


def test_cantilever_tip_deflection_bending_plus_shear_exact():
    # Timoshenko cantilever under a tip force P: delta = P L^3/(3 E I) + P L/(kappa G A),
    # reproduced exactly by the element (exact static interpolation), any mesh.
    L, D, d, P = 0.15, 0.04, 0.01, 1e3
    for n_el in (1, 5):
        K, M, els = uniform_shaft(L, D, d, n_el)
        e = els[0]
        free = np.arange(6, K.shape[0])
        for dof_tip, dof_rot in ((0, 4), (1, 3)):
            f = np.zeros(K.shape[0])
            f[6 * n_el + dof_tip] = P
            u = np.linalg.solve(K[np.ix_(free, free)], f[free])
            tip = u[6 * n_el + dof_tip - 6]
            expect = P * L**3 / (3 * E * e.I) + P * L / (e.kappa * G * e.A)
            assert tip == pytest.approx(expect, rel=1e-10)
            rot = u[6 * n_el + dof_rot - 6]  # slope P L^2 / (2 E I), sign per convention
            assert rot == pytest.approx((1 if dof_tip == 0 else -1) * P * L**2 / (2 * E * e.I), rel=1e-10)


# ------------------------------------------------------------- modal closed forms
def test_free_free_slender_beam_euler_bernoulli_limit():
    L, D, n_el = 2.0, 0.02, 20
    K, M, els = uniform_shaft(L, D, 0.0, n_el)
    e = els[0]
    beta_l = np.array([4.730040745, 7.853204624, 10.995607838])
    f_eb = beta_l**2 / (2 * math.pi) * math.sqrt(E * e.I / (RHO * e.A * L**4))
    for plane in ((0, 4), (1, 3)):
        f = freqs_hz(*sub(K, M, n_el + 1, plane))
        assert np.all(f[:2] < 1e-3 * f_eb[0])  # translation + rotation rigid modes
        assert np.allclose(f[2:5], f_eb, rtol=5e-3)


def test_simply_supported_slender_beam_euler_bernoulli_limit():
    L, D, d, n_el = 3.0, 0.02, 0.012, 20
    K, M, els = uniform_shaft(L, D, d, n_el)
    e = els[0]
    n = np.arange(1, 4)
    f_eb = (n * math.pi / L)**2 / (2 * math.pi) * math.sqrt(E * e.I / (RHO * e.A))
    f = freqs_hz(*sub(K, M, n_el + 1, (0, 4), drop=(0, 6 * n_el)))
    assert np.allclose(f[:3], f_eb, rtol=5e-3)


def _timoshenko_ss_frequency(n, L, A, I, kap):
    """Lower root of the simply-supported Timoshenko frequency equation for mode n:
    (kGA k^2 - rho A w^2)(E I k^2 + kGA - rho I w^2) - (kGA k)^2 = 0, k = n pi / L."""
    k = n * math.pi / L
    s = kap * G * A
    a = RHO * A * RHO * I
    b = -(RHO * A * (E * I * k**2 + s) + RHO * I * s * k**2)
    c = s * k**2 * (E * I * k**2 + s) - (s * k)**2
    w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(w2) / (2 * math.pi)


@pytest.mark.parametrize("shear_model", ["hutchinson", "cowper"])
def test_thick_simply_supported_beam_against_timoshenko_frequency_equation(shear_model):
    L, D, d, n_el = 0.25, 0.06, 0.02, 40  # L/D ~ 4: shear and rotary inertia matter
    K, M, els = uniform_shaft(L, D, d, n_el, shear_model=shear_model)
    e = els[0]
    f = freqs_hz(*sub(K, M, n_el + 1, (1, 3), drop=(1, 6 * n_el + 1)))
    f_t = np.array([_timoshenko_ss_frequency(n, L, e.A, e.I, e.kappa) for n in (1, 2, 3)])
    f_eb = (np.arange(1, 4) * math.pi / L)**2 / (2 * math.pi) * math.sqrt(E * e.I / (RHO * e.A))
    assert np.allclose(f[:3], f_t, rtol=2e-3)
    assert np.all(f[:3] < 0.97 * f_eb)  # the test separates Timoshenko from Euler-Bernoulli


def test_torsion_free_free():
    L, D, d, n_el = 0.4, 0.03, 0.01, 40
    K, M, _ = uniform_shaft(L, D, d, n_el)
    f = freqs_hz(*sub(K, M, n_el + 1, (5,)))
    n = np.arange(1, 4)
    c = math.sqrt(G / RHO)
    assert f[0] < 1e-6 * c / L
    assert np.allclose(f[1:4], n * c / (2 * L), rtol=5e-3)
    # exact discrete spectrum of linear elements with consistent mass
    h, th = L / n_el, n * math.pi / n_el
    f_disc = np.sqrt(6 * c**2 / h**2 * (1 - np.cos(th)) / (2 + np.cos(th))) / (2 * math.pi)
    assert np.allclose(f[1:4], f_disc, rtol=1e-9)


def test_axial_fixed_free():
    L, D, d, n_el = 0.5, 0.025, 0.0, 40
    K, M, _ = uniform_shaft(L, D, d, n_el)
    f = freqs_hz(*sub(K, M, n_el + 1, (2,), drop=(2,)))
    n = np.arange(1, 4)
    assert np.allclose(f[:3], (2 * n - 1) * math.sqrt(E / RHO) / (4 * L), rtol=5e-3)


# ------------------------------------------------------- structure and rotation
def _rigid_modes(coords):
    """6 rigid-body fields (3 translations, 3 small rotations about the origin)."""
    n = coords.shape[0]
    U = np.zeros((6 * n, 6))
    for k in range(3):
        U[k::6, k] = 1.0
        w = np.eye(3)[k]
        U[:, 3 + k].reshape(n, 6)[:, :3] = np.cross(w, coords)
        U[3 + k::6, 3 + k] = 1.0
    return U


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (0.3, -0.8, 0.52), (-1, 2, 2)])
def test_free_free_beam_along_any_axis_has_six_rigid_modes(axis):
    ax = np.asarray(axis, float) / np.linalg.norm(axis)
    L, n_el, D, d = 0.6, 6, 0.03, 0.01
    s = np.linspace(0, L, n_el + 1)
    coords = np.array([0.1, -0.2, 0.05]) + s[:, None] * ax
    els = [BeamElement.from_points((k, k + 1), coords[k], coords[k + 1], D, d, E, NU, RHO,
                                   reference=(0.2, 0.9, -0.4)) for k in range(n_el)]
    assert els[0].length == pytest.approx(L / n_el) and np.allclose(els[0].axis, ax)
    K, M = assemble(els, n_el + 1)
    assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
    assert np.allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-9 * w.max()) == 6
    assert w.min() > -1e-9 * w.max()
    U = _rigid_modes(coords)
    assert np.abs(K @ U).max() < 1e-9 * np.abs(K).max()  # rigid motion strains nothing
    Mr = U.T @ M @ U
    A, I, J = section_properties(D, d)
    m = RHO * A * L
    assert np.allclose(np.diag(Mr)[:3], m, rtol=1e-12)  # mass conservation
    # inertia about the centre of mass: rho A L^3/12 + rho I L across, rho J L along the axis
    c = coords.mean(axis=0)
    Ic = (RHO * A * L**3 / 12 + RHO * I * L) * (np.eye(3) - np.outer(ax, ax)) + RHO * J * L * np.outer(ax, ax)
    I_expect = Ic + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # parallel axes
    assert np.allclose(Mr[3:, 3:], I_expect, rtol=1e-10, atol=1e-12 * np.abs(I_expect).max())


def test_rotation_is_proper_and_preserves_spectrum():
    R = rotation_matrix((1, -2, 0.5), (0, 0, 1))
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(R[2], np.array([1, -2, 0.5]) / np.linalg.norm([1, -2, 0.5]))
    assert np.allclose(rotation_matrix((0, 0, 1)), np.eye(3))
    e = BeamElement((0, 1), 0.1, 0.03, 0.0, E, NU, RHO, axis=(1, -2, 0.5), reference=(0, 0, 1))
    Ml, Kl = e.local_matrices()
    assert np.allclose(np.linalg.eigvalsh(e.K()), np.linalg.eigvalsh(Kl), rtol=1e-10, atol=1e-6)
    assert np.allclose(np.linalg.eigvalsh(e.M()), np.linalg.eigvalsh(Ml), rtol=1e-10, atol=1e-14)
    with pytest.raises(ValueError, match="parallel"):
        rotation_matrix((0, 0, 2), (0, 0, -1))


def test_shaft_element_is_beam_along_z_and_contract():
    s = ShaftElement((2, 3), 0.05, 0.03, 0.01, E, NU, RHO)
    b = BeamElement((2, 3), 0.05, 0.03, 0.01, E, NU, RHO)
    Ml, Kl = s.local_matrices()
    assert np.array_equal(s.K(), Kl) and np.array_equal(s.M(), Ml)
    assert np.array_equal(s.K(), b.K()) and np.array_equal(s.M(), b.M())
    assert s.axis == (0.0, 0.0, 1.0)
    assert np.array_equal(s.dof_map(), np.arange(12, 24))
    assert np.array_equal(s.C(), np.zeros((12, 12)))
    assert s.mass == pytest.approx(RHO * math.pi * (0.03**2 - 0.01**2) / 4 * 0.05)
    with pytest.raises(TypeError):
        ShaftElement((0, 1), 0.05, 0.03, 0.01, E, NU, RHO, axis=(1, 0, 0))
    with pytest.raises(ValueError):
        ShaftElement((0, 1), 0.05, 0.03, 0.04, E, NU, RHO)  # d > D
    with pytest.raises(ValueError):
        ShaftElement((1, 1), 0.05, 0.03, 0.0, E, NU, RHO)


# ------------------------------------------------------------------------- meshing
def test_node_positions_include_required_and_minimise_longest_element():
    L, req = 0.2, [0.013, 0.05, 0.182]
    z = node_positions(L, req, 13)
    assert z.size == 13 and z[0] == 0.0 and z[-1] == L and np.all(np.diff(z) > 0)
    for r in req:
        assert np.any(z == r)
    # brute force over all ways of sharing the 8 free nodes among the 4 gaps
    fixed = np.array([0.0, *req, L])
    gaps = np.diff(fixed)
    best = min(max(g / (k + 1) for g, k in zip(gaps, ks))
               for ks in itertools.product(range(9), repeat=4) if sum(ks) == 8)
    assert np.diff(z).max() == pytest.approx(best, rel=1e-12)
    assert np.allclose(node_positions(1.0, [], 5), [0, 0.25, 0.5, 0.75, 1.0])
    assert node_positions(1.0, [0.0, 1.0, 0.5], 3).tolist() == [0.0, 0.5, 1.0]
    with pytest.raises(ValueError, match="outside"):
        node_positions(1.0, [1.2])
    with pytest.raises(ValueError, match="do not fit"):
        node_positions(1.0, np.linspace(0.05, 0.95, 12), 13)


def test_shaft_mesh_sections_and_steps():
    sections = [(0.0, 0.03, 0.025, 0.0), (0.03, 0.12, 0.035, 0.01), (0.12, 0.16, 0.025, 0.0)]
    z = node_positions(0.16, [0.03, 0.12, 0.02, 0.14], 13)
    els = shaft_mesh(sections, z, E, NU, RHO, first_node=13)
    assert len(els) == 12 and els[0].nodes == (13, 14) and els[-1].nodes == (24, 25)
    mid = 0.5 * (z[:-1] + z[1:])
    D = np.array([e.outer_diameter for e in els])
    assert np.array_equal(D, np.where((mid > 0.03) & (mid < 0.12), 0.035, 0.025))
    m_expect = sum(RHO * math.pi * (Do**2 - di**2) / 4 * (b - a) for a, b, Do, di in sections)
    assert sum(e.mass for e in els) == pytest.approx(m_expect, rel=1e-12)
    assert np.allclose([e.length for e in els], np.diff(z))
    with pytest.raises(ValueError, match=r"step at z = 0.03 m: put a node there"):
        shaft_mesh(sections, np.linspace(0, 0.16, 13), E, NU, RHO)
    with pytest.raises(ValueError, match="not fully covered"):
        shaft_mesh(sections[:2], z, E, NU, RHO)
    with pytest.raises(ValueError, match="overlap"):
        shaft_mesh([(0.0, 0.1, 0.02, 0.0), (0.09, 0.16, 0.03, 0.0)], z, E, NU, RHO)
    # equal consecutive sections are no step
    same = shaft_mesh([(0.0, 0.05, 0.02, 0.0), (0.05, 0.16, 0.02, 0.0)], np.linspace(0, 0.16, 4), E, NU, RHO)
    assert len(same) == 3
