"""The folder of this package's built artefacts: ``$REDUCER_FMU_CACHE``, else ``~/.cache/reducer-fmu``.

Housings built by input hash live in ``housing/`` (:mod:`reducer_fmu.structure.solid.superelement_lookup`)
and compiled C libraries in ``native/`` (:func:`reducer_fmu.fmu.native.binding.compile_library`). The
standard library only: a compile must not load scipy to find the folder.
"""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """The cache folder (module docstring), read from the environment at each call."""
    base = os.environ.get("REDUCER_FMU_CACHE")
    return Path(base) if base else Path.home() / ".cache" / "reducer-fmu"
