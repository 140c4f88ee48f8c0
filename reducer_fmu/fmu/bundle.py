"""What a built FMU carries and what the pythonfmu slave keeps per process.

* Package identity: :func:`package_digest` (the ``reducer_fmu`` code, Python and C
  sources) and :func:`package_report` (which copy of the package the slave runs).
* The bundle in ``resources/``: ``build_info.json``, the model file
  (:func:`copy_model_file`), the excitation tables, and for the pythonfmu FMU the
  compiled core ``libevr_core.so`` (:mod:`reducer_fmu.fmu.native.binding`) and the modal model
  of the default parameters (:func:`save_modal_model`, :func:`bundled_modal_model`).
* Process-wide caches of the slave: the bundle per extraction, recomputed tables and
  assembled structures and modal models (small LRU), so instances with equal parameters share them.
"""
from __future__ import annotations

import gzip
import hashlib
import json
import pickle
import shutil
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reducer_fmu.model import schema as model_file
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.keys import DYNAMICS_TABLES, STRUCTURE_TABLES

BUILD_INFO = "build_info.json"
CORE_LIBRARY = "libevr_core.so"
MODAL_MODEL_FILE = "modal_model.pickle.gz"  # the DynamicModel of the default parameters (save_modal_model)
CACHE_SIZE = 4
CODE_SUFFIXES = (".py", ".c", ".h")


def package_digest(package_dir) -> str:
    """SHA-256 (16 hex digits) of a package's code files (``*.py``, ``*.c``, ``*.h``): paths and contents."""
    root = Path(package_dir)
    h = hashlib.sha256()
    files = (p for p in root.rglob("*") if p.suffix in CODE_SUFFIXES and "__pycache__" not in p.parts)
    for f in sorted(files):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


_PACKAGE_REPORTS: dict = {}


def package_report(package_file, resources: Path, build_info: dict) -> tuple[str, bool]:
    """Which ``reducer_fmu`` this process runs (path, digest) versus the one bundled at build time.

    ``package_file``: ``reducer_fmu.__file__`` of the running package.
    """
    key = str(resources)
    if key not in _PACKAGE_REPORTS:
        used = Path(package_file).resolve().parent
        bundled = (resources / "reducer_fmu").resolve()
        digest = package_digest(used)
        expected = build_info.get("package_digest", "?")
        where = ("this FMU's bundled copy" if used == bundled
                 else "a copy imported earlier in this process (by the host or another FMU instance)")
        if digest == expected:
            verdict = f"digest {digest} matches the bundled package"
        else:
            verdict = (f"WARNING: digest {digest} differs from the bundled package's {expected}: "
                       f"the outputs may differ from those of the FMU alone")
        _PACKAGE_REPORTS[key] = (f"reducer_fmu from {used} ({where}); {verdict}", digest == expected)
    return _PACKAGE_REPORTS[key]


def _copy_data_file(model_path: Path, name: str, key: str, dest: Path, source: Path | None = None) -> None:
    """Copy a data file the model names (relative to it) to the same relative place under ``dest``
    (from ``source`` when given, e.g. the housing cache, else from next to the model)."""
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts:
        raise ModelError(f"{model_path}: {key} {name!r} must be relative and inside the model's "
                         f"folder to be bundled in the FMU")
    (dest / rel).parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(source if source is not None else model_path.parent / rel, dest / rel)


def copy_model_file(m, model_path: Path, dest: Path) -> str:
    """Copy the model file and the data files it needs to ``dest``; return its name.

    A file housing's matrices (and, in the reducer form, the interface map of a .mtx/.op4
    superelement) keep their relative paths; a built-in solid housing's superelement is
    copied (from the shipped file or the cache, whichever matched) to
    ``[housing].superelement_file``, so the FMU never needs the FE mesher; measured flank
    traces are copied too (the fit runs inside the FMU).
    """
    dest.mkdir(parents=True)
    shutil.copy2(model_path, dest / model_path.name)
    for member in ("pinion", "gear"):
        name = m.raw["surface"][member].get("measured", {}).get("file")
        if name:
            _copy_data_file(model_path, name, f"[surface.{member}.measured].file", dest)
    h = m.housing
    if h is None:
        return model_path.name
    if h.source == "file":
        for name in (h.stiffness_file, h.mass_file):
            if name:
                _copy_data_file(model_path, name, "[housing] file", dest)
        if m.structure is not None and m.structure.form == "reducer":
            from reducer_fmu.structure.solid.superelement_io import interface_path

            ip = interface_path(Path(h.stiffness_file))
            if (model_path.parent / ip).exists():
                _copy_data_file(model_path, str(ip), "[housing] interface map", dest)
    elif h.source == "solid":
        from reducer_fmu.structure.solid.superelement_lookup import superelement_path

        if not h.superelement_file:
            raise ModelError(f"{model_path}: [housing].superelement_file: required to bundle the "
                             f"housing in the FMU")
        found = superelement_path(m)
        if found is None:
            raise ModelError(f"{model_path}: the housing superelement was not built "
                             f"(run reducer housing MODEL)")
        _copy_data_file(model_path, h.superelement_file, "[housing].superelement_file", dest, source=found)
    return model_path.name


class LRU(OrderedDict):
    """A small least-recently-used cache: ``get_or(key, make) -> (value, hit)``."""

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key], True
        value = make()
        self[key] = value
        while len(self) > CACHE_SIZE:
            self.popitem(last=False)
        return value, False


_BUNDLES: dict = {}  # resources path -> [build_info, model, tables or None]
TABLES = LRU()  # excitation key (+ operating point) -> tables
MODELS = LRU()  # (model hash, tables key, cutoff, gain, channels) -> DynamicModel
STRUCTURES = LRU()  # structure key -> assembled Structure (surface errors do not enter it)
MODES = LRU()  # structure key -> (modal analysis, damping ratios) of the structure (configuration.dynamic_model)
MISALIGNMENTS = LRU()  # (static key, table torques, flank) -> mesh misalignment, um (configuration._misalignments)
DAMPING_BASES = LRU()  # (structure key, cut-off) -> a native resource's damping basis (native_build.rewrite_resource)

_STRUCTURE_KEYS = frozenset(name for name, _ in STRUCTURE_TABLES + DYNAMICS_TABLES)


def excitation_key(m) -> str:
    """Hash of the model tables the excitation preprocessor reads (all but the structural and dynamics ones)."""
    return model_file.model_hash({k: v for k, v in m.raw.items() if k not in _STRUCTURE_KEYS})


def structure_key(m) -> str:
    """Hash of the model without its surface errors (the structure does not read them)."""
    return model_file.model_hash({k: v for k, v in m.raw.items() if k != "surface"})


def static_key(m) -> str:
    """Hash of the model without its surface errors and its ``[damping]`` table: what the structure's
    static solve (the bearings' loads, the gear tilt: the tables' misalignment) reads. Damping enters
    only the damping matrix, never the stiffness or the loads."""
    return model_file.model_hash({k: v for k, v in m.raw.items() if k not in ("surface", "damping")})


def bundle(resources: Path):
    """``(build_info, bundled model)`` of the FMU extracted around ``resources`` (cached)."""
    key = str(resources)
    if key not in _BUNDLES:
        info = json.loads((resources / BUILD_INFO).read_text(encoding="utf-8"))
        m = model_file.load_model(resources / info["model_file"])
        _BUNDLES[key] = [info, m, None]
    info, m, _ = _BUNDLES[key]
    return info, m


def bundled_tables(resources: Path):
    """The excitation tables bundled in the FMU (read once per extraction).

    Read with numpy and checked against the format the build recorded (``tables_format`` in
    ``build_info.json``), not with :func:`reducer_fmu.excitation.tables.load_tables`: importing the
    preprocessor (scipy.ndimage, optimize, spatial, ...) would add ~0.7 s to every
    instantiation whose tables are bundled. FMUs built before that key existed use the
    preprocessor's reader. Each array is read when first asked for (:class:`BundledTables`).
    """
    bundle(resources)
    entry = _BUNDLES[str(resources)]
    if entry[2] is None:
        info, path = entry[0], resources / entry[0]["tables_file"]
        if "tables_format" not in info:
            from reducer_fmu.excitation import tables as excitation

            entry[2] = excitation.load_tables(path)
        else:
            entry[2] = BundledTables(path, info["tables_format"])
    return entry[2]


class BundledTables(Mapping):
    """The excitation tables in an ``.npz`` of format ``table_format``, each array read from the file
    when first asked for, then kept: the arrays :func:`read_tables` gives.

    An instance needs the speed and torque axes (its variables' ranges) and, when the FMU bundles
    the modal model of its parameters, no other array: reading and inflating them all (~30 MB) was a
    tenth of a second of every instantiation (and 1.2 CPU-s of it under valgrind)."""

    def __init__(self, path: Path, table_format: str):
        self._path = Path(path)
        with np.load(self._path, allow_pickle=False) as data:
            self._names = tuple(data.files)
            self._values = {"format": data["format"]} if "format" in self._names else {}
        if str(self._values.get("format", "")) != table_format:
            raise ValueError(f"{path}: not the excitation table file this FMU was built with")

    def __getitem__(self, key):
        if key not in self._values:
            if key not in self._names:
                raise KeyError(key)
            with np.load(self._path, allow_pickle=False) as data:
                self._values[key] = data[key]
        return self._values[key]

    def __contains__(self, key) -> bool:
        return key in self._names

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def read_tables(path: Path, table_format: str) -> dict:
    """The excitation tables in ``path`` (an ``.npz`` of format ``table_format``), read with numpy."""
    with np.load(path, allow_pickle=False) as data:
        tables = {k: data[k] for k in data.files}
    if str(tables.get("format", "")) != table_format:
        raise ValueError(f"{path}: not the excitation table file this FMU was built with")
    return tables


def save_modal_model(path: Path, key: tuple, dm) -> list:
    """Write the DynamicModel ``dm`` of the model-cache key ``key`` (:data:`MODELS`) to ``path`` for
    :func:`bundled_modal_model`; returns the key as JSON data (for ``build_info.json``).

    Building it costs every instantiation ~1.5 CPU-s (the structure's assembly and modes: most of
    an FMU's start-up) and it is the same in every process. A pickle of the bundled package's own
    classes, read back only by that package, is bit for bit what the slave would compute.
    """
    data = pickle.dumps({"key": _json_key(key), "model": dm}, protocol=pickle.HIGHEST_PROTOCOL)
    Path(path).write_bytes(gzip.compress(data, compresslevel=1))  # 38 MB -> 15 MB, read back in 0.2 s
    return _json_key(key)


def _json_key(key) -> list:
    return json.loads(json.dumps(list(key)))


def bundled_modal_model(resources: Path, key: tuple):
    """``(DynamicModel, "bundled")`` when the FMU extracted around ``resources`` bundles the modal model
    of the model-cache key ``key`` and this process runs the bundled package (its classes are the
    pickle's), else ``(None, why not)``."""
    info, _ = bundle(resources)
    name = info.get("modal_model_file")
    if not name:
        return None, "this FMU bundles none"
    if info.get("modal_model_key") != _json_key(key):
        return None, "the bundled one is for the default parameters"
    _, same_package = package_report(Path(__file__).resolve().parent.parent / "__init__.py", resources, info)
    if not same_package:
        return None, "this process runs another reducer_fmu than the bundled one"
    try:
        data = pickle.loads(gzip.decompress((resources / name).read_bytes()))
    except Exception as exc:  # noqa: BLE001 - e.g. another numpy's pickle: build it instead
        return None, f"{name} is not readable ({type(exc).__name__}: {exc})"
    if data.get("key") != _json_key(key):
        return None, f"{name} is not the one build_info.json names"
    return data["model"], "bundled"
