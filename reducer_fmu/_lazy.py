"""A package's public API, imported on first use (PEP 562): ``lazy_loader.attach``'s contract.

Not ``lazy_loader`` itself, which the harness uses: the pythonfmu FMU runs this package
inside the host's Python, which must need nothing beyond numpy, scipy and threadpoolctl
(docs/fmu.md). No package ``__init__`` imports its own modules, so importing a package
costs nothing and the import contracts (pyproject.toml) see the real dependencies.
"""
from __future__ import annotations

import importlib
import sys


def attach(package: str, submod_attrs: dict[str, list[str]]):
    """``(__getattr__, __dir__, __all__)`` for ``package``, whose public names live in the
    given submodules (``{"tables": ["build_tables", ...]}``)."""
    where = {name: module for module, names in submod_attrs.items() for name in names}

    def __getattr__(name):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__, sorted(where)
