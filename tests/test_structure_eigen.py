"""The structure's eigenproblem kept per process (reducer_fmu.structure.eigen): a repeat is bit for bit
scipy's solve, a changed matrix is solved again, and no caller sees another's changes."""
import numpy as np
import scipy.linalg

from reducer_fmu.structure import eigen


def _pair(n=40, seed=3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n), B @ B.T + n * np.eye(n)


def test_a_repeat_is_scipys_solve_bit_for_bit_and_each_call_gets_its_own_arrays():
    K, M = _pair()
    w_ref, V_ref = scipy.linalg.eigh(K, M)
    w1, V1 = eigen.generalized_eigh(K, M)
    assert np.array_equal(w1, w_ref) and np.array_equal(V1, V_ref)
    w1[:] = 0.0  # a caller changing its result in place
    V1[:] = 0.0
    w2, V2 = eigen.generalized_eigh(K.copy(), M.copy())  # equal matrices, other arrays
    assert np.array_equal(w2, w_ref) and np.array_equal(V2, V_ref)


def test_a_changed_matrix_is_solved_again():
    K, M = _pair(seed=4)
    before, _ = eigen.generalized_eigh(K, M)
    for A in (K, M):  # either matrix, one entry
        A[5, 5] *= 1.0 + 1e-9
        w, V = eigen.generalized_eigh(K, M)
        w_ref, V_ref = scipy.linalg.eigh(K, M)
        assert not np.array_equal(w, before)
        assert np.array_equal(w, w_ref) and np.array_equal(V, V_ref)
        before = w
