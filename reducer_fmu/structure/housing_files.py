"""Reading a condensed housing exported from an FE tool, and the checks its matrices must pass.

The 24 x 24 ``K_h`` and ``M_h`` on the 4 bearing seats, in the DOF order and SI units of
:mod:`.housing`, from ``.mtx`` (Matrix Market) or ``.npz`` files. The matrix checks
(:func:`_check_matrix`: shape, real, finite, symmetric, (semi-)definite) serve the
superelement reader too (:mod:`.solid.superelement_io`), with its own size and error class.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from .housing import N_MASTER_DOF


def _read_matrix(path: Path, key: str, single: bool) -> np.ndarray:
    """One matrix from .mtx or .npz; ``key`` names the array in an .npz (a single-array
    .npz is accepted as is when ``single``)."""
    suffix = path.suffix.lower()
    if suffix not in (".mtx", ".npz"):
        raise ValueError(f"{path}: unsupported file type {suffix!r} (use .mtx or .npz)")
    try:
        if suffix == ".mtx":
            a = scipy.io.mmread(str(path))
            return a.toarray() if sp.issparse(a) else np.asarray(a)
        with np.load(path, allow_pickle=False) as z:
            names = list(z.files)
            chosen = key if key in names else (names[0] if single and len(names) == 1 else None)
            if chosen is not None:
                return np.asarray(z[chosen])
    except Exception as exc:  # unreadable or malformed file
        raise ValueError(f"{path}: cannot read the matrix: {exc}") from None
    raise ValueError(f"{path}: no array named {key!r} (arrays: {', '.join(names) or 'none'})")


def _check_matrix(a: np.ndarray, path: Path, name: str, rtol: float, definite: bool, n: int = N_MASTER_DOF,
                  size_text: str = "24 x 24 (4 seats x 6 DOF)", error=ValueError) -> np.ndarray:
    """``a`` symmetrised, after checks that raise ``error`` naming ``path``: shape (n, n), real,
    finite, not all zero, symmetric to ``rtol``, positive (semi-)definite (the superelement
    reader uses it too, with its own size and error class)."""
    where = f"{path}: housing {name}"
    if a.ndim != 2 or a.shape != (n, n):
        raise error(f"{where} must be {size_text}, got shape {a.shape}")
    if np.iscomplexobj(a):
        raise error(f"{where} must be real")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise error(f"{where} has {np.count_nonzero(~np.isfinite(a))} non-finite entries (NaN/inf)")
    scale = np.abs(a).max()
    if scale == 0.0:
        raise error(f"{where} is all zeros")
    asym = np.abs(a - a.T).max() / scale
    if asym > rtol:
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise error(f"{where} is not symmetric: max |A - A^T| / max |A| = {asym:.3g} > {rtol:g} "
                         f"(at row {i}, column {j})")
    a = 0.5 * (a + a.T)
    w = np.linalg.eigvalsh(a)
    if definite and not w[0] > 1e-12 * w[-1]:
        raise error(f"{where} is not positive definite: smallest eigenvalue {w[0]:.6g}, largest {w[-1]:.6g}")
    if not definite and w[0] < -max(rtol, 1e-8) * w[-1]:
        raise error(f"{where} is not positive semi-definite: smallest eigenvalue {w[0]:.6g}, "
                         f"largest {w[-1]:.6g}")
    return a


def load_housing_matrices(path_K, path_M=None, symmetry_rtol=1e-6):
    """Read and check a condensed housing (24 x 24 K_h, M_h) exported from an FE tool.

    Parameters
    ----------
    path_K : str or Path
        ``.mtx`` (Matrix Market, dense or sparse, general or symmetric) or ``.npz``
        holding the stiffness as array ``K`` (or as its only array).
    path_M : str or Path or None
        The mass, likewise (array ``M``). None: ``path_K`` is one ``.npz`` holding both
        ``K`` and ``M``.
    symmetry_rtol : float
        Allowed ``max |A - A^T| / max |A|`` (exported matrices carry rounding); the
        returned matrices are symmetrised.

    Returns
    -------
    K, M : (24, 24) ndarray
        SI, the DOF order of :mod:`.housing` (seat by seat ``[x y z thx thy thz]``).

    Raises
    ------
    ValueError
        naming the file and the defect: unreadable, missing array, shape not 24 x 24,
        non-finite entries, not symmetric, K not positive semi-definite (smallest
        eigenvalue below ``-max(symmetry_rtol, 1e-8)`` times the largest: the same
        rounding allowance), M not positive definite.
    """
    pK = Path(path_K)
    if path_M is None:
        if pK.suffix.lower() != ".npz":
            raise ValueError(f"{pK}: with no mass file, the stiffness file must be an .npz holding K and M")
        K = _read_matrix(pK, "K", single=False)
        M = _read_matrix(pK, "M", single=False)
        pM = pK
    else:
        pM = Path(path_M)
        K = _read_matrix(pK, "K", single=True)
        M = _read_matrix(pM, "M", single=True)
    return (_check_matrix(K, pK, "stiffness K", symmetry_rtol, definite=False),
            _check_matrix(M, pM, "mass M", symmetry_rtol, definite=True))
