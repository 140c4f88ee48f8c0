"""Tests of the housing superelement (reducer_fmu.structure.housing, method.md eq. 36)."""
import dataclasses
import math

import numpy as np
import pytest
import scipy.io
import scipy.linalg as sla
import scipy.sparse as sp

from reducer_fmu.structure.beam_section import section_properties
from reducer_fmu.structure.condensation import guyan_reduce, irs_reduce
from reducer_fmu.structure.frame_housing import HousingParams, parametric_housing
from reducer_fmu.structure.housing import HousingSuperelement
from reducer_fmu.structure.housing_files import load_housing_matrices

# seat centres of a 23/62 pair on an 86.9 mm centre distance, 160 mm between plates
SEATS = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.16], [0.0869, 0.0, 0.0], [0.0869, 0.0, 0.16]])
PARAMS = HousingParams(youngs_modulus=7.1e10, poisson_ratio=0.33, density=2740.0,
                       wall_outer_diameter=0.040, wall_inner_diameter=0.032,
                       plate_outer_diameter=0.035, plate_inner_diameter=0.020,
                       plate_margin=0.08, lumped_mass=2.0)


@pytest.fixture(scope="module")
def housing():
    return parametric_housing(SEATS, PARAMS)


def rigid_modes(coords):
    """3 translations and 3 small rotations about the origin of nodes at ``coords``."""
    n = coords.shape[0]
    U = np.zeros((6 * n, 6))
    for k in range(3):
        U[k::6, k] = 1.0
        U[:, 3 + k].reshape(n, 6)[:, :3] = np.cross(np.eye(3)[k], coords)
        U[3 + k::6, 3 + k] = 1.0
    return U


def freqs(K, M):
    return np.sqrt(np.clip(sla.eigh(K, M, eigvals_only=True), 0, None)) / (2 * math.pi)


def mounts(kt=1e6, kr=1e3):
    return np.diag(np.tile([kt] * 3 + [kr] * 3, 4))


# ------------------------------------------------------------------------- Guyan
def test_guyan_reproduces_static_response_generic_matrix():
    rng = np.random.default_rng(1)
    n = 40
    B = rng.normal(size=(n, n))
    K = B @ B.T + n * np.eye(n)
    M = np.diag(rng.uniform(1, 2, n))
    master = rng.choice(n, 9, replace=False)
    K_r, M_r, T = guyan_reduce(K, M, master)
    assert np.array_equal(T[master], np.eye(9))
    f_m = rng.normal(size=9)
    f = np.zeros(n)
    f[master] = f_m
    u = np.linalg.solve(K, f)
    u_m = np.linalg.solve(K_r, f_m)
    assert np.allclose(u_m, u[master], rtol=1e-10, atol=1e-10 * np.abs(u).max())
    assert np.allclose(T @ u_m, u, rtol=1e-10, atol=1e-10 * np.abs(u).max())
    assert np.allclose(M_r, T.T @ M @ T)
    # sparse input gives the same
    Ks, Ms, Ts = guyan_reduce(sp.csr_matrix(K), sp.csr_matrix(M), master)
    assert np.allclose(Ks, K_r, rtol=1e-10) and np.allclose(Ms, M_r) and np.allclose(Ts, T)


def test_guyan_rejects_bad_masters_and_mechanisms():
    K = np.diag([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="distinct"):
        guyan_reduce(K, K, [0, 0])
    with pytest.raises(ValueError, match="distinct"):
        guyan_reduce(K, K, [3])
    with pytest.raises(ValueError, match="integers"):
        guyan_reduce(K, K, [0.5])
    K[2, 2] = 0.0  # slave DOF 2 is unrestrained
    with pytest.raises(ValueError, match="positive definite"):
        guyan_reduce(K, K + np.eye(3), [0, 1])


def test_housing_static_response_at_masters_is_exact(housing):
    K_h, M_h, T, fe = housing
    Km = mounts(1e7, 1e4)  # mounts on the masters make the statics solvable
    K = fe.K.copy()
    K[:24, :24] += Km
    rng = np.random.default_rng(7)
    f_m = rng.normal(size=24) * np.tile([1e3] * 3 + [10.0] * 3, 4)  # N and N.m
    f = np.zeros(K.shape[0])
    f[:24] = f_m
    u = np.linalg.solve(K, f)
    u_m = np.linalg.solve(K_h + Km, f_m)
    assert np.allclose(u_m, u[:24], rtol=1e-10, atol=1e-10 * np.abs(u[:24]).max())
    assert np.allclose(T @ u_m, u, rtol=1e-10, atol=1e-10 * np.abs(u).max())


# ---------------------------------------------------------- reduced housing model
def test_reduced_housing_symmetric_psd_with_six_rigid_modes(housing):
    K_h, M_h, T, fe = housing
    assert K_h.shape == M_h.shape == (24, 24) and T.shape == (fe.K.shape[0], 24)
    assert np.array_equal(K_h, K_h.T) and np.array_equal(M_h, M_h.T)
    w = np.linalg.eigvalsh(K_h)
    assert np.sum(np.abs(w) < 1e-9 * w.max()) == 6 and w.min() > -1e-9 * w.max()
    assert np.linalg.eigvalsh(M_h).min() > 0
    U = rigid_modes(SEATS)  # rigid seat motion must cost no energy
    assert np.abs(K_h @ U).max() < 1e-8 * np.abs(K_h).max()
    # ... and drags the whole frame rigidly
    assert np.allclose(T @ U, rigid_modes(fe.coordinates), atol=1e-9)
    assert np.allclose(fe.coordinates[:4], SEATS)


def _frame_inertia(fe):
    """Mass and inertia tensor about the origin of the frame, from the geometry alone
    (slender-rod inertia + section rotary inertia + point masses)."""
    m_tot, J = 0.0, np.zeros((3, 3))
    for e in fe.elements:
        xi, xj = fe.coordinates[list(e.nodes)]
        L = np.linalg.norm(xj - xi)
        a = (xj - xi) / L
        A, I, Jp = section_properties(e.outer_diameter, e.inner_diameter)
        m = e.rho * A * L
        c = 0.5 * (xi + xj)
        P = np.eye(3) - np.outer(a, a)
        J += (m * L**2 / 12 + e.rho * I * L) * P + e.rho * Jp * L * np.outer(a, a)
        J += m * (c @ c * np.eye(3) - np.outer(c, c))
        m_tot += m
    mp = fe.lumped_mass_per_node
    for x in fe.coordinates[fe.lumped_nodes]:
        J += mp * (x @ x * np.eye(3) - np.outer(x, x))
        m_tot += mp
    return m_tot, J


def test_reduced_mass_conserves_total_mass_and_inertia(housing):
    K_h, M_h, T, fe = housing
    m_tot, J = _frame_inertia(fe)
    assert fe.total_mass == pytest.approx(m_tot, rel=1e-12)
    assert m_tot == pytest.approx(sum(e.mass for e in fe.elements) + PARAMS.lumped_mass, rel=1e-12)
    Mr = rigid_modes(SEATS).T @ M_h @ rigid_modes(SEATS)
    assert np.allclose(np.diag(Mr)[:3], m_tot, rtol=1e-10)
    assert np.allclose(Mr[3:, 3:], J, rtol=1e-9, atol=1e-10 * np.abs(J).max())


def test_scale_knobs_scale_the_matrices(housing):
    K_h, M_h, _, fe = housing
    s = 1.7
    K2, M2, _, fe2 = parametric_housing(SEATS, dataclasses.replace(
        PARAMS, wall_stiffness_scale=s, plate_stiffness_scale=s, mass_scale=0.6))
    assert np.allclose(K2, s * K_h, rtol=1e-9, atol=1e-9 * np.abs(K_h).max())
    assert np.allclose(M2, 0.6 * M_h, rtol=1e-9, atol=1e-12 * np.abs(M_h).max())
    assert fe2.total_mass == pytest.approx(0.6 * fe.total_mass)
    K3, *_ = parametric_housing(SEATS, dataclasses.replace(PARAMS, wall_stiffness_scale=2.0))
    assert not np.allclose(K3, K_h, rtol=1e-3) and not np.allclose(K3, 2 * K_h, rtol=1e-3)


def test_parametric_housing_rejects_bad_input():
    with pytest.raises(ValueError, match=r"\(4, 3\)"):
        parametric_housing(SEATS[:3], PARAMS)
    with pytest.raises(ValueError, match="larger z"):
        parametric_housing(SEATS[[1, 0, 3, 2]], PARAMS)
    with pytest.raises(ValueError, match="coaxial"):
        parametric_housing(SEATS[[0, 1, 0, 1]], PARAMS)
    with pytest.raises(ValueError, match="inner diameter"):
        dataclasses.replace(PARAMS, wall_inner_diameter=0.05)
    with pytest.raises(ValueError, match="mass_scale"):
        dataclasses.replace(PARAMS, mass_scale=0.0)
    K_h, *_ = parametric_housing(SEATS, dataclasses.asdict(PARAMS))  # a dict works too
    assert K_h.shape == (24, 24)


# ------------------------------------------------------------ Guyan dynamics
def test_guyan_frequencies_are_upper_bounds(housing):
    # the reduced model is a Ritz projection: its k-th eigenvalue bounds the full one's
    K_h, M_h, _, fe = housing
    f_full, f_red = freqs(fe.K, fe.M)[6:24], freqs(K_h, M_h)[6:24]
    assert np.all(f_red >= f_full * (1 - 1e-9))


def test_guyan_accuracy_on_mounts_scales_with_frequency_squared(housing):
    # Guyan's dynamic error grows as (f / f_s)^2, f_s the fixed-master fundamental:
    # soft mounts (rigid-body modes on mounts, ~40-90 Hz) are reproduced closely
    K_h, M_h, _, fe = housing
    errs = []
    for kt, kr in ((1e6, 1e3), (1e7, 1e4)):
        K = fe.K.copy()
        K[:24, :24] += mounts(kt, kr)
        ff = freqs(K, fe.M)[:6]
        fr = freqs(K_h + mounts(kt, kr), M_h)[:6]
        errs.append(fr / ff - 1)
    assert np.all(errs[0] >= 0) and np.all(errs[0] < 5e-3)
    ratio = errs[1] / errs[0]  # 10x the stiffness: 10x f^2
    assert np.all((ratio > 7) & (ratio < 13))


FREE_MODES_XFAIL = (
    "Guyan onto the 4 seats is not dynamically accurate for this frame: its mass is in the "
    "walls and plates and the fixed-seat fundamental (~980 Hz) lies below the first free "
    "flexible modes (full 1604/1673/1750/1901 Hz, reduced 2469/2535/2581/3120 Hz)")


@pytest.mark.xfail(strict=True, reason=FREE_MODES_XFAIL)
def test_free_housing_lowest_flexible_modes_full_vs_reduced(housing):
    K_h, M_h, _, fe = housing
    f_full, f_red = freqs(fe.K, fe.M)[6:10], freqs(K_h, M_h)[6:10]
    assert np.allclose(f_red, f_full, rtol=0.05)


def test_irs_reduction_keeps_rigid_body_and_recovers_free_modes(housing):
    _, _, _, fe = housing
    K_i, M_i, T_i, _ = parametric_housing(SEATS, PARAMS, reduction="irs")
    assert np.array_equal(T_i[:24], np.eye(24))
    U = rigid_modes(SEATS)
    assert np.abs(K_i @ U).max() < 1e-8 * np.abs(K_i).max()
    m_tot, J = _frame_inertia(fe)
    Mr = U.T @ M_i @ U
    assert np.allclose(np.diag(Mr)[:3], m_tot, rtol=1e-10)
    assert np.allclose(Mr[3:, 3:], J, rtol=1e-9, atol=1e-10 * np.abs(J).max())
    f_full, f_irs = freqs(fe.K, fe.M)[6:24], freqs(K_i, M_i)[6:24]
    assert np.all(f_irs >= f_full * (1 - 1e-9))  # still a Ritz projection
    assert np.allclose(f_irs[:4], f_full[:4], rtol=0.03)
    # same as the generic function on the full matrices
    K2, M2, _ = irs_reduce(sp.csr_matrix(fe.K), sp.csr_matrix(fe.M), np.arange(24))
    assert np.allclose(K2, K_i, rtol=1e-8, atol=1e-9 * np.abs(K_i).max())
    with pytest.raises(ValueError, match="reduction"):
        parametric_housing(SEATS, PARAMS, reduction="craig-bampton")


# ----------------------------------------------------------------------- loading
def _good_pair(housing):
    K_h, M_h, *_ = housing
    return K_h, M_h


def test_loader_round_trip(tmp_path, housing):
    K_h, M_h = _good_pair(housing)
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), K_h, symmetry="symmetric")
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), sp.coo_matrix(M_h))  # sparse, general
    K, M = load_housing_matrices(tmp_path / "K.mtx", tmp_path / "M.mtx")
    assert np.allclose(K, K_h, rtol=1e-14, atol=1e-14 * np.abs(K_h).max()) and np.allclose(M, M_h, rtol=1e-14)
    np.savez(tmp_path / "both.npz", K=K_h, M=M_h)
    K, M = load_housing_matrices(tmp_path / "both.npz")
    assert np.array_equal(K, K_h) and np.array_equal(M, M_h)
    np.savez(tmp_path / "k.npz", K=K_h)
    np.savez(tmp_path / "m.npz", stuff=M_h)  # a single array needs no name
    K, M = load_housing_matrices(tmp_path / "k.npz", tmp_path / "m.npz")
    assert np.array_equal(K, K_h) and np.array_equal(M, M_h)
    se = HousingSuperelement((26, 27, 28, 29), K, M)
    assert np.array_equal(se.dof_map(), np.arange(156, 180))
    assert np.array_equal(se.K(), K_h) and np.array_equal(se.M(), M_h)
    assert np.array_equal(se.C(), np.zeros((24, 24)))
    assert np.array_equal(HousingSuperelement((0, 1, 2, 3), K, M, 1e-4 * K).C(), 1e-4 * K_h)


@pytest.mark.parametrize("defect, match", [
    ("shape", r"must be 24 x 24 .* got shape \(18, 18\)"),
    ("asym", "not symmetric"),
    ("nan", "non-finite"),
    ("indefinite_K", "not positive semi-definite"),
    ("singular_M", "mass M is not positive definite"),
])
def test_loader_rejects_bad_files(tmp_path, housing, defect, match):
    K, M = (a.copy() for a in _good_pair(housing))
    bad_name = "M.mtx" if defect == "singular_M" else "K.mtx"
    if defect == "shape":
        K = K[:18, :18]
    elif defect == "asym":
        K[0, 5] += 1e-3 * np.abs(K).max()
    elif defect == "nan":
        K[3, 3] = np.nan
    elif defect == "indefinite_K":
        K[2, 2] = -0.5 * np.abs(K).max()
    elif defect == "singular_M":
        M[:, 0] = M[0, :] = 0.0
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), K)
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), M)
    with pytest.raises(ValueError, match=match) as err:
        load_housing_matrices(tmp_path / "K.mtx", tmp_path / "M.mtx")
    assert bad_name in str(err.value)


def test_loader_rejects_unreadable_and_missing(tmp_path, housing):
    K, M = _good_pair(housing)
    np.savez(tmp_path / "onlyK.npz", K=K)
    with pytest.raises(ValueError, match=r"onlyK.npz: no array named 'M'"):
        load_housing_matrices(tmp_path / "onlyK.npz")
    (tmp_path / "junk.mtx").write_text("not a matrix market file\n")
    with pytest.raises(ValueError, match="junk.mtx: cannot read"):
        load_housing_matrices(tmp_path / "junk.mtx", tmp_path / "junk.mtx")
    with pytest.raises(ValueError, match="unsupported file type"):
        load_housing_matrices(tmp_path / "k.csv", tmp_path / "m.csv")
    with pytest.raises(ValueError, match="must be an .npz"):
        load_housing_matrices(tmp_path / "K.mtx")
    with pytest.raises(ValueError, match="24 x 24"):
        HousingSuperelement((0, 1, 2, 3), K[:12, :12], M[:12, :12])
    with pytest.raises(ValueError, match="4 distinct"):
        HousingSuperelement((0, 1, 2, 2), K, M)
