"""Nastran OUTPUT4 (OP4) matrices, formatted (ASCII) variant: read and write real matrices.

Why not pyNastran: pyNastran 1.4.1 (the newest release) pins ``numpy < 2``, which pulls
the whole environment back (SALib and pandas then break the DOE), and its binary reader
fails under numpy 2. The formatted OP4 is a small, documented text format; this module
reads and writes it and keeps to the layout Nastran and pyNastran write:

* a header per matrix, ``(4I8, A8, A)``: columns, rows, form (1 square, 2 rectangular,
  6 symmetric, ...), type (1 real single, 2 real double), the name, and the Fortran
  format of the values (e.g. ``1P,3E23.16``);
* per non-null column a record header ``(3I8)``: column (1-based), first row (1-based),
  number of words, then the values, several per line (the width comes from the format);
  a column may have several records (strings of non-zero rows);
* a closing record with column ``ncols + 1``.

Binary (unformatted) OP4 and the "bigmat" sparse variant (negative row counts) are
refused with a clear error: export formatted OP4 (``OUTPUT4 ... ITAPE=-1/FORMATTED``).
Complex types (3, 4) are refused too.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

_FMT = re.compile(r"(\d+)E(\d+)\.(\d+)", re.IGNORECASE)


class OP4Error(ValueError):
    """A file is not a readable formatted OP4; the message names the file."""


def read_op4(path) -> dict[str, np.ndarray]:
    """All matrices of a formatted OP4 file as dense float arrays, by name."""
    path = Path(path)
    raw = path.read_bytes()
    if b"\0" in raw[:512]:
        raise OP4Error(f"{path}: binary OP4 is not supported; write it formatted (ASCII)")
    lines = raw.decode("ascii", errors="replace").splitlines()
    out: dict[str, np.ndarray] = {}
    i = 0
    while i < len(lines):
        head = lines[i]
        if not head.strip():
            i += 1
            continue
        try:
            ncols, nrows, form, typ = (int(head[k:k + 8]) for k in range(0, 32, 8))
        except ValueError:
            raise OP4Error(f"{path}: line {i + 1}: not an OP4 matrix header: {head[:60]!r}") from None
        name = head[32:40].strip()
        m = _FMT.search(head[40:])
        if nrows < 0:
            raise OP4Error(f"{path}: matrix {name}: the bigmat (sparse) variant is not supported")
        if typ not in (1, 2):
            raise OP4Error(f"{path}: matrix {name}: type {typ} (complex) is not supported, only real")
        if m is None:
            raise OP4Error(f"{path}: matrix {name}: no value format in the header {head!r}")
        width = int(m.group(2))
        A = np.zeros((nrows, ncols))
        i += 1
        while True:
            if i >= len(lines):
                raise OP4Error(f"{path}: matrix {name}: file ends before the closing record")
            try:
                icol, irow, nw = (int(lines[i][k:k + 8]) for k in range(0, 24, 8))
            except ValueError:
                raise OP4Error(f"{path}: line {i + 1}: not a column record: {lines[i][:40]!r}") from None
            i += 1
            values = []
            while len(values) < nw:
                if i >= len(lines):
                    raise OP4Error(f"{path}: matrix {name}: file ends inside column {icol}")
                text = lines[i]
                values += [float(text[k:k + width].replace("D", "E")) for k in range(0, len(text.rstrip()), width)]
                i += 1
            if icol > ncols:
                break
            if len(values) != nw or irow < 1 or irow - 1 + nw > nrows or icol < 1:
                raise OP4Error(f"{path}: matrix {name}: column {icol} record does not fit the matrix")
            A[irow - 1:irow - 1 + nw, icol - 1] = values
        if form == 6:  # symmetric: some writers give one triangle only
            upper, lower = np.triu(A, 1), np.tril(A, -1)
            if not np.any(lower):
                A = A + upper.T
            elif not np.any(upper):
                A = A + lower.T
        out[name] = A
    if not out:
        raise OP4Error(f"{path}: no matrix in the file")
    return out


def write_op4(path, matrices: dict) -> Path:
    """Write real matrices (name -> 2-D array) as formatted OP4, double precision, full columns.

    Square symmetric matrices are written with form 6, others 1 (square) or 2. Entries
    below 1e-99 in magnitude are written as 0 (the fixed 23-character field holds
    two-digit exponents only; such entries are round-off).
    """
    path = Path(path)
    with path.open("w", encoding="ascii") as f:
        for name, A in matrices.items():
            A = np.array(A, dtype=float)
            A[np.abs(A) < 1e-99] = 0.0
            if A.ndim != 2 or len(name) > 8:
                raise ValueError(f"OP4 matrix {name!r}: need a 2-D array and a name of at most 8 characters")
            nrows, ncols = A.shape
            form = 6 if nrows == ncols and np.array_equal(A, A.T) else (1 if nrows == ncols else 2)
            f.write(f"{ncols:8d}{nrows:8d}{form:8d}{2:8d}{name:<8s}1P,3E23.16\n")
            for j in range(ncols):
                col = A[:, j]
                nz = np.flatnonzero(col)
                if nz.size == 0:
                    continue
                first, last = nz[0], nz[-1]
                vals = col[first:last + 1]
                f.write(f"{j + 1:8d}{first + 1:8d}{vals.size:8d}\n")
                for k in range(0, vals.size, 3):
                    f.write("".join(f"{v:23.16E}" for v in vals[k:k + 3]) + "\n")
            f.write(f"{ncols + 1:8d}{1:8d}{1:8d}\n{1.0:23.16E}\n")
    return path
