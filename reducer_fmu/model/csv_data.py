"""Measured-data CSV files (profiles, flank traces): comment lines, the header, line numbers.

The files the project reads from measuring machines share one convention: UTF-8 (a BOM is
accepted), blank lines and lines starting with ``#`` (the instrument's metadata) skipped,
a header row naming the columns, one data row per line; every error names the file and
the line as an editor counts it (1-based).
"""
from __future__ import annotations

import csv
from pathlib import Path


def data_rows(path, what: str, expected: str, error=ValueError):
    """``(header, [(line number, cells), ...], header line number)`` of a CSV file.

    ``what`` names the file's kind in messages ("profile file"), ``expected`` the header
    it should have; ``error`` is the exception class raised (a ValueError).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise error(f"{path}: empty file, expected a header {expected}")
    rows = list(csv.reader([ln for _, ln in lines]))
    header = [h.strip() for h in rows[0]]
    return header, [(no, row) for (no, _), row in zip(lines[1:], rows[1:])], lines[0][0]
