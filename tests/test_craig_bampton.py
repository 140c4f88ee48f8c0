"""Craig-Bampton reduction against the full FE model (a small thin-walled box), Guyan beside it,
and the exact modulus/density rescaling of the reduced matrices."""
import math

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from reducer_fmu.structure.solid import craig_bampton, solid_fe

MOUNT_K = 5e8


def _box(E=7.1e10, rho=2700.0, L=(0.2, 0.14, 0.1), t=0.006, n=(6, 4, 3)):
    """A closed 6 mm aluminium box of quadratic tets (one element through the wall), with 4
    'seat' patches (distributing couplings) on the end walls and 4 'feet' (rigid) at the bottom."""
    from skfem import MeshTet

    ax = [np.unique(np.concatenate([[0, t], np.linspace(t, length - t, k + 1), [length - t, length]]))
          for length, k in zip(L, n)]
    m = MeshTet.init_tensor(*ax)
    c = m.p[:, m.t].mean(axis=1)
    inner = np.all([(c[i] > t) & (c[i] < L[i] - t) for i in range(3)], axis=0)
    tets = m.t[:, ~inner]
    used = np.unique(tets)
    remap = -np.ones(m.p.shape[1], dtype=int)
    remap[used] = np.arange(used.size)
    fe = solid_fe.solid_fe(m.p[:, used].T, remap[tets].T, E, 0.33, rho)
    cps = []
    for k, s in enumerate(((0.06, 0.07, 0.0), (0.06, 0.07, L[2]), (0.14, 0.07, 0.0), (0.14, 0.07, L[2]))):
        s = np.array(s)
        f = solid_fe.boundary_facets_where(
            fe, lambda X, s=s: (np.abs(X[:, 2] - s[2]) < 1e-9) & (np.hypot(X[:, 0] - s[0], X[:, 1] - s[1]) < 0.04))
        cps.append(solid_fe.Coupling(f"seat{k}", "seat", tuple(s), f, "distributing"))
    for k, (x, z) in enumerate(((0.0, 0.0), (0.0, L[2]), (L[0], 0.0), (L[0], L[2]))):
        f = solid_fe.boundary_facets_where(
            fe, lambda X, x=x, z=z: (np.abs(X[:, 1]) < 1e-9) & (np.abs(X[:, 0] - x) < 0.04) & (np.abs(X[:, 2] - z) < 0.04))
        cps.append(solid_fe.Coupling(f"foot{k}", "mount", (x, 0.0, z), f, "rigid"))
    return solid_fe.couple(fe, cps)


def _mount_springs(n_boundary: int) -> np.ndarray:
    """Translational springs on the 4 feet (boundary DOF 24..47), as the reducer's mounts."""
    k = np.zeros(n_boundary)
    for j in range(24, 48):
        if j % 6 < 3:
            k[j] = MOUNT_K
    return k


@pytest.fixture(scope="module")
def box():
    return _box()


@pytest.fixture(scope="module")
def mounted(box):
    """``(springs, f_full, red)``: the feet's springs, the 12 lowest mounted frequencies of the full
    FE box (springs inside it, Hz) and its Craig-Bampton reduction with fixed-interface modes to 4x
    the highest of them. A lower cut-off's Craig-Bampton model is exactly its leading block (the
    same constraint modes, the fixed-interface modes below that cut-off: eigenvectors of
    (K_ii, M_ii), whatever the cut-off), so the tests slice it rather than reduce again."""
    nb = box.n_boundary
    N = box.K.shape[0]
    springs = _mount_springs(nb)
    K_full = (box.K + sp.diags(np.concatenate([np.zeros(N - nb), springs]))).tocsr()
    lu = craig_bampton._factor(K_full)
    op = spla.LinearOperator(K_full.shape, matvec=lu.solve, dtype=float)
    f_full = np.sort(np.sqrt(spla.eigsh(K_full, k=12, M=box.M, sigma=0.0, which="LM", OPinv=op,
                                        tol=1e-10)[0])) / (2 * math.pi)
    return springs, f_full, craig_bampton.reduce(box.K, box.M, nb, "craig_bampton", 2 * math.pi * 4 * f_full[-1])


def _leading(red, nb, f_c):
    """The Craig-Bampton model of cut-off ``f_c`` (Hz) inside ``red``: ``(K, M, omega_fixed)``."""
    keep = nb + int(np.sum(red.omega_fixed <= 2 * math.pi * f_c))
    return red.K[:keep, :keep], red.M[:keep, :keep], red.omega_fixed[:keep - nb]


def test_craig_bampton_reproduces_the_full_mounted_frequencies(box, mounted):
    """Full FE (springs at the feet inside it) vs CB and Guyan (springs added after reduction).

    Measured on this box (12 lowest mounted modes, up to 4.6 kHz), CB with fixed-interface
    modes to a cut-off f_c: every mode below f_c / 4 within 1 % (0.4 %), below f_c / 3
    1.05 %, below f_c / 2 2.8 %, below f_c / 1.5 5.8 %; Guyan (no fixed-interface modes)
    27 %. On the coarse reducer housing, f_c / 2: 0.7 % (docs/structure.md). So "within
    1 % up to the cut-off" holds up to about a third of f_c; the default housing keeps
    modes to 32 kHz for the FMU's 20 kHz.
    """
    nb = box.n_boundary
    n = 12
    springs, f_full, red = mounted
    top = f_full[-1]
    assert np.all(np.diff(red.omega_fixed) >= 0)
    guyan = craig_bampton.reduce(box.K, box.M, nb, "static")
    np.testing.assert_allclose(guyan.K, red.K[:nb, :nb], rtol=1e-9, atol=1e-9 * np.abs(guyan.K).max())
    errors = {}
    for label, f_c in (("CB 4x", 4 * top), ("CB 2x", 2 * top), ("CB 1.5x", 1.5 * top), ("Guyan", 0.0)):
        Kr, Mr, _ = _leading(red, nb, f_c)
        Kr = Kr.copy()
        Kr[np.arange(nb), np.arange(nb)] += springs
        f = np.sqrt(sla.eigvalsh(Kr, Mr)[:n]) / (2 * math.pi)
        errors[label] = f / f_full - 1
        assert np.all(errors[label] > -1e-9), label  # Ritz: upper bounds
    print({k: f"{np.abs(v).max():.2%}" for k, v in errors.items()}, f"modes up to {top:.0f} Hz")
    assert np.abs(errors["CB 4x"]).max() < 0.01
    assert np.abs(errors["CB 2x"]).max() < 0.04
    assert np.abs(errors["CB 1.5x"]).max() < 0.08
    assert np.abs(errors["Guyan"]).max() > 0.05
    assert np.all(np.abs(errors["CB 2x"]) <= np.abs(errors["Guyan"]) + 1e-12)


def test_reduced_housing_is_free_free_with_six_rigid_modes_and_rescales_exactly(box, mounted):
    nb = box.n_boundary
    K, M, omega_fixed = _leading(mounted[2], nb, 3000.0)  # Craig-Bampton to 3 kHz
    w2 = sla.eigvalsh(K, M)
    assert np.sum(np.abs(w2) < 1e-8 * w2.max()) == 6
    # fixed-interface block: diag(w^2) and the identity (mass-normalised modes)
    nq = omega_fixed.size
    np.testing.assert_allclose(np.diag(K)[nb:], omega_fixed**2, rtol=1e-9)
    np.testing.assert_allclose(M[nb:, nb:], np.eye(nq), atol=1e-9)
    # doubling E and halving rho: the reduction of the rebuilt model equals 2 K_r and M_r / 2
    box2 = _box(E=2 * 7.1e10, rho=1350.0)
    red2 = craig_bampton.reduce(box2.K, box2.M, nb, "craig_bampton", 2 * math.pi * 3000.0 * 2.0)
    k = min(nq, red2.omega_fixed.size)
    np.testing.assert_allclose(red2.omega_fixed[:k], 2 * omega_fixed[:k], rtol=1e-8)
    np.testing.assert_allclose(red2.K[:nb, :nb], 2 * K[:nb, :nb], rtol=1e-8, atol=1e-8 * np.abs(K).max())
    np.testing.assert_allclose(red2.M[:nb, :nb], 0.5 * M[:nb, :nb], rtol=1e-8,
                               atol=1e-8 * np.abs(M).max())
