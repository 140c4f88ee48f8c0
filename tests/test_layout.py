"""The layout keeps the chain: import contracts, no import circles, small modules, package APIs.

* ``lint-imports`` (import-linter, contracts in pyproject.toml) passes, and fails on a
  planted upward import;
* the module graph (grimp, every import, function-level ones included) has no cycle;
* no source or test file is over 500 lines (a file that long usually holds two concepts);
* every package's ``__init__`` names its public API, and every name resolves.
"""
from __future__ import annotations

import importlib
import pkgutil
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from conftest import ROOT

PACKAGES = ("reducer_fmu", "harness")
MAX_LINES = 500
SOURCE_DIRS = ("reducer_fmu", "harness", "tests", "benchmarks", "examples", "scripts")
SOURCE_SUFFIXES = (".py", ".c", ".h")
LINT = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"


def _lint(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the packages and pyproject.toml under ``root``, in a fresh interpreter."""
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root), "HOME": str(root)}
    return subprocess.run([sys.executable, "-c", LINT], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


def test_import_contracts_are_kept():
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert " 0 broken" in res.stdout


def _contract_name(contract_id: str) -> str:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return next(c["name"] for c in config["tool"]["importlinter"]["contracts"] if c["id"] == contract_id)


def _copy_tree(dest: Path) -> None:
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, dest / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.c", "*.h"))
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")


@pytest.mark.parametrize("module, planted, contract", [
    # the model file layer reaching up into the FMU layer
    ("reducer_fmu/model/csv_data.py", "import reducer_fmu.fmu.build", "reducer_fmu-chain"),
    # the excitation tables reaching up to the structure
    ("reducer_fmu/excitation/validity.py", "from reducer_fmu.structure import assembly", "reducer_fmu-chain"),
    # the model reaching into the harness
    ("reducer_fmu/dynamics/steady_state.py", "import harness.orders.spectra", "harness-over-reducer_fmu"),
    # one job package importing another
    ("harness/cycle/trace.py", "import harness.doe.design", "harness-chain"),
    # inside a package: the table reads reaching up to the step that uses them
    ("reducer_fmu/dynamics/table_lookup.py", "from reducer_fmu.dynamics import forced_response", "reducer_fmu.dynamics"),
])
def test_a_planted_upward_import_breaks_a_contract(tmp_path, module, planted, contract):
    _copy_tree(tmp_path)
    path = tmp_path / module
    path.write_text(path.read_text(encoding="utf-8") + f"\n{planted}  # planted\n", encoding="utf-8")
    res = _lint(tmp_path)
    assert res.returncode != 0, res.stdout
    assert f"{_contract_name(contract)} BROKEN" in res.stdout, res.stdout


def _module_graph():
    import grimp

    g = grimp.build_graph(*PACKAGES)
    mods = sorted(g.modules)
    ix = {m: i for i, m in enumerate(mods)}
    rows, cols = [], []
    for m in mods:
        for t in g.find_modules_directly_imported_by(m):
            rows.append(ix[m])
            cols.append(ix[t])
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(mods), len(mods)))
    return mods, adj


def _cycles(mods, adj) -> list[list[str]]:
    n, labels = connected_components(adj, directed=True, connection="strong")
    groups = [[mods[i] for i in np.flatnonzero(labels == k)] for k in range(n)]
    return [g for g in groups if len(g) > 1]


def test_no_import_cycles():
    mods, adj = _module_graph()
    assert _cycles(mods, adj) == []


def test_the_cycle_check_sees_a_cycle():
    # the same check on a graph with a planted back edge: a -> b -> c -> a
    mods = ["a", "b", "c", "d"]
    adj = csr_matrix((np.ones(4), ([0, 1, 2, 3], [1, 2, 0, 0])), shape=(4, 4))
    assert _cycles(mods, adj) == [["a", "b", "c"]]


def _source_files():
    for d in SOURCE_DIRS:
        for f in sorted((ROOT / d).rglob("*")):
            if f.suffix in SOURCE_SUFFIXES and "__pycache__" not in f.parts:
                yield f
    yield ROOT / "build_fmu.py"


def test_no_source_or_test_file_over_500_lines():
    long = {str(f.relative_to(ROOT)): n for f in _source_files()
            if (n := len(f.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert long == {}


def _packages():
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        yield pkg
        for info in pkgutil.walk_packages(pkg.__path__, f"{name}."):
            if info.ispkg:
                yield importlib.import_module(info.name)


def test_every_package_names_its_public_api():
    for pkg in _packages():
        assert (pkg.__doc__ or "").strip(), f"{pkg.__name__}: no docstring"
        submodules = {i.name for i in pkgutil.iter_modules(pkg.__path__)}
        api = getattr(pkg, "__all__", [])
        # a public name equal to a submodule's would be replaced by the module on its import
        assert not set(api) & submodules, (pkg.__name__, set(api) & submodules)
        for name in api:
            assert getattr(pkg, name) is not None, f"{pkg.__name__}.{name}"
