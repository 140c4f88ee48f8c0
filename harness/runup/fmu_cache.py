"""The FMU cache: one FMU of each kind built per model content and code, under build/fmu-cache."""
from __future__ import annotations

import sys
from pathlib import Path

from reducer_fmu.model.schema import load_model

from .ramp import OptionError

CACHE_DIR = Path("build") / "fmu-cache"
FMU_KINDS = ("python", "native")


def cached_fmu(model_path, cache_dir: Path = CACHE_DIR, quiet: bool = False, kind: str = "python") -> Path:
    """Build the FMU of ``kind`` (:data:`FMU_KINDS`) for ``model_path`` once per model content and code.

    Cache key: the kind, the model hash, the package layout (:data:`reducer_fmu.LAYOUT_VERSION`)
    and the digest of the ``reducer_fmu`` sources, so a code change rebuilds instead of serving a
    stale FMU.
    """
    from reducer_fmu.fmu.build import build_fmu
    from reducer_fmu.fmu.native_build import build_native_fmu

    if kind not in FMU_KINDS:
        raise OptionError(f"--fmu-kind must be one of {FMU_KINDS}, got {kind!r}")
    model = load_model(model_path)
    suffix = "" if kind == "python" else f"-{kind}"
    target = Path(cache_dir) / f"{cache_key(model)}{suffix}"
    fmu = next(target.glob("*.fmu"), None) if target.exists() else None
    if fmu is not None:
        return fmu
    if not quiet:
        print(f"building the {kind} FMU for {model_path} (model hash {model.hash}) ...", file=sys.stderr)
    # the other kind's FMU of the same model and code carries the same tables (4-10 s of static solves)
    shared = sibling_tables(target, model, kind)
    if kind == "python":
        return Path(build_fmu(model_path, target, **({} if shared is None else {"tables": shared})))
    from reducer_fmu.structure import loaded_tables

    # once, for the build and for the jobs (native_tables)
    tables = shared if shared is not None else loaded_tables.build_tables(model)
    fmu = Path(build_native_fmu(model_path, target, tables=tables))
    _save_beside(fmu, tables)
    return fmu


def cache_key(model) -> str:
    """The cache's name for ``model`` and this code: the model hash, the package layout
    (:data:`reducer_fmu.LAYOUT_VERSION`) and the digest of the ``reducer_fmu`` sources."""
    from reducer_fmu import LAYOUT_VERSION
    from reducer_fmu.fmu.build import PACKAGE_DIR
    from reducer_fmu.fmu.bundle import package_digest

    return f"{model.hash}-L{LAYOUT_VERSION}-{package_digest(PACKAGE_DIR)}"


def cached_tables(model, cache_dir: Path = CACHE_DIR, quiet: bool = True) -> dict:
    """The excitation tables of ``model`` (``reducer_fmu.structure.loaded_tables.build_tables``) once per
    model content and code: read from beside the cached native FMU of the same key (:func:`cached_fmu`
    keeps them there) or from the cache's own ``<key>-tables/tables.npz``; otherwise built with one BLAS
    thread (the build's time swings 4 - 21 s with the thread count on a shared machine) and kept there.

    Each file is read only if its ``model_hash`` is the model's (the key carries the code digest)."""
    from threadpoolctl import threadpool_limits

    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.structure import loaded_tables

    key = cache_key(model)
    native = Path(cache_dir) / f"{key}-native"
    own = Path(cache_dir) / f"{key}-tables" / "tables.npz"
    candidates = sorted(native.glob("*" + TABLES_SIDECAR)) if native.exists() else []
    for path in [*candidates, own]:
        if not path.exists():
            continue
        try:
            tables = excitation.load_tables(path)
        except (OSError, ValueError):
            continue  # unreadable or foreign: the next candidate, or built again below
        tables.pop("fmu_guid", None)
        if str(tables.get("model_hash", "")) == model.hash:
            return tables
    if not quiet:
        print(f"excitation tables for {model.source} (kept in {own.parent}) ...", file=sys.stderr)
    with threadpool_limits(limits=1, user_api="blas"):
        tables = loaded_tables.build_tables(model)
    try:
        excitation.save_tables(own, tables)
    except OSError:
        pass  # a read-only cache: the next run builds them again
    return tables


TABLES_SIDECAR = ".tables.npz"  # beside a cached native FMU: <fmu>.tables.npz


def sibling_tables(target: Path, model, kind: str) -> dict | None:
    """The excitation tables of the cached FMU of the other kind for the same model and code (the
    python FMU's bundled file, the native FMU's sidecar), or None if there is none readable."""
    import io
    import zipfile

    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.fmu.build import TABLES_FILE

    target = Path(target)
    folder = target.with_name(target.name + "-native") if kind == "python" else target.with_name(
        target.name.removesuffix(f"-{kind}"))
    try:
        fmu = next(folder.glob("*.fmu"), None) if folder.is_dir() else None
        if fmu is None:
            return None
        if kind == "python":
            tables = excitation.load_tables(fmu.with_name(fmu.name + TABLES_SIDECAR))
            tables.pop("fmu_guid", None)
        else:
            with zipfile.ZipFile(fmu) as z:
                name = next(n for n in z.namelist() if n.endswith("/" + TABLES_FILE))
                tables = excitation.load_tables(io.BytesIO(z.read(name)))
    except Exception:  # noqa: BLE001 - missing, torn or foreign: the build computes them
        return None
    return tables if str(tables.get("model_hash", "")) == model.hash else None


def native_tables(fmu_path, model) -> dict:
    """The tables of a native FMU, recomputed from ``model`` by the preprocessor that wrote its binary
    resource (``reducer_fmu.structure.loaded_tables.build_tables``: 4-10 s of static deflection solves).

    In the FMU cache (its folder names carry the model hash and the code digest) they are kept beside
    the FMU (written by :func:`cached_fmu` when it builds one, or by the first run of an older one), tagged with the FMU's GUID and the model
    hash, and read back by every later run of that FMU; an FMU elsewhere (``--fmu``) gets no file
    beside it (its folder is the user's).
    """
    import fmpy

    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.structure import loaded_tables

    fmu_path = Path(fmu_path)
    guid = fmpy.read_model_description(str(fmu_path)).guid
    side = fmu_path.with_name(fmu_path.name + TABLES_SIDECAR)
    if side.exists():
        try:
            tables = excitation.load_tables(side)
            if str(tables.pop("fmu_guid", "")) == guid and str(tables.get("model_hash", "")) == model.hash:
                return tables
        except (OSError, ValueError):
            pass  # unreadable or foreign: recomputed and written again below
    tables = loaded_tables.build_tables(model)
    if fmu_path.resolve().is_relative_to(CACHE_DIR.resolve()):
        _save_beside(fmu_path, tables)
    return tables


def _save_beside(fmu_path: Path, tables: dict) -> None:
    import fmpy
    import numpy as np

    from reducer_fmu.excitation import tables as excitation

    guid = fmpy.read_model_description(str(fmu_path)).guid
    try:
        excitation.save_tables(fmu_path.with_name(fmu_path.name + TABLES_SIDECAR),
                               {**tables, "fmu_guid": np.str_(guid)})
    except OSError:
        pass  # a read-only cache: the next run recomputes them

