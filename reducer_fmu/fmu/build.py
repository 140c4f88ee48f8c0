"""Build the reducer FMU (FMI 2.0 co-simulation, pythonfmu 0.7.0) for a model file.

:func:`build_fmu` runs the excitation preprocessor for the model (or takes tables you
pass), stages a clean FMU resources folder and lets ``pythonfmu.FmuBuilder`` zip it:

``resources/``
    ``evreducer_<model hash>_<code digest>.py`` (the slave, :mod:`reducer_fmu.fmu.slave`,
    under a build-unique module name), ``reducer_fmu/`` (only the package's code files), ``model/<model file>`` (plus a file housing's matrices, same relative paths),
    ``tables.npz`` (:func:`reducer_fmu.excitation.tables.save_tables`), ``modal_model.pickle.gz`` (the
    modal model of the default parameters, :func:`reducer_fmu.fmu.bundle.save_modal_model`) and ``build_info.json``
    (model hash, package digest and version, file names, build times), and
    ``libevr_core.so``, the C step compiled here (:mod:`reducer_fmu.fmu.native.binding`; the
    slave falls back to numpy when it is missing or does not load, e.g. when no C
    compiler was found at build time).

The FMU is ``<out_dir>/EVReducer.fmu`` (the class name is the modelIdentifier), written
atomically (temporary file, then rename), so a reader never sees half an FMU.

pythonfmu's builder imports the slave in this process and leaves its folder on
``sys.path``; both are undone here, so that an FMU loaded later in this process imports
the FMU's own copy of the slave module.
"""
from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from .native import binding as native_core
from . import configuration
from .bundle import (BUILD_INFO, CODE_SUFFIXES, CORE_LIBRARY, MODAL_MODEL_FILE, copy_model_file, package_digest,
                     read_tables, save_modal_model)
from .variables import MODEL_IDENTIFIER
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import load_model

PACKAGE_DIR = Path(__file__).resolve().parent.parent  # the whole reducer_fmu package
SLAVE_SOURCE = PACKAGE_DIR / "fmu" / "slave.py"
TABLES_FILE = "tables.npz"


def module_name(model_hash: str, digest: str) -> str:
    """The slave's top-level module name: unique per model and per package code."""
    return f"evreducer_{model_hash}_{digest[:8]}"


def _copy_package(dest: Path) -> None:
    """Copy the code files of ``reducer_fmu`` (``*.py``, ``*.c``, ``*.h``; sub-packages included) to ``dest``."""
    for f in PACKAGE_DIR.rglob("*"):
        rel = f.relative_to(PACKAGE_DIR)
        if "__pycache__" in rel.parts or f.suffix not in CODE_SUFFIXES:
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)


def build_inputs(model_path, tables: dict | None, say, channels=None, mesh_model=None, structure=None):
    """``(resolved model path, model, tables, DynamicModel, (structure, modes))`` of an FMU build (both kinds).

    Computes the tables when ``tables`` is None, and the structure and its modes when ``structure``
    is None (else it is the model's ``(structure, modes)`` as
    :func:`reducer_fmu.fmu.configuration.structure_and_modes` gives them); ``channels``: the excitation channels of the
    modal model (default: the model file's switches); ``mesh_model``: the DynamicModel's (default
    the model file's; the native build asks for "nonlinear", which carries the linear model too). Raises ModelError for an invalid model
    or one that cannot make a modal model, ValueError for tables of another model.
    """
    model_path = Path(model_path).resolve()
    m = load_model(model_path)
    if tables is not None and str(tables["model_hash"]) != m.hash:
        raise ValueError(f"tables are for model {tables['model_hash']}, {model_path} is {m.hash}")
    t0 = time.perf_counter()
    try:
        if structure is None:
            structure = configuration.structure_and_modes(m)  # as the slave computes them
    except (TypeError, AttributeError, ValueError) as exc:  # a model without the structural tables
        raise ModelError(f"{model_path}: cannot build the FMU's modal model: {exc}") from None
    if tables is None:
        t1 = time.perf_counter()
        # at the reducer's own static misalignment (the study form: none), on the structure above
        from reducer_fmu.structure import loaded_tables

        tables = loaded_tables.build_tables(m, structure=structure[0])
        say(f"excitation tables for model {m.hash}: {time.perf_counter() - t1:.2f} s")
    try:
        dm = dynamics.build_dynamic_model(m, tables, channels=channels, mesh_model=mesh_model,
                                          structure=structure[0], modes=structure[1])
    except (TypeError, AttributeError, ValueError) as exc:  # a model without the structural tables
        raise ModelError(f"{model_path}: cannot build the FMU's modal model: {exc}") from None
    say(f"modal model check: {dm.n_modes} modes up to {dm.cutoff_hz:g} Hz, {time.perf_counter() - t0:.2f} s")
    return model_path, m, tables, dm, structure


def _bundle_modal_model(stage: Path, m, structure) -> dict:
    """Write the modal model of the slave's default parameters, on the staged tables as the slave reads
    them, to ``stage``; returns its ``build_info.json`` entries."""
    args = configuration.default_model_args(m)
    dm = configuration.build_model(m, read_tables(stage / TABLES_FILE, excitation.TABLE_FORMAT), *args, *structure)
    key = save_modal_model(stage / MODAL_MODEL_FILE, configuration.model_key(m, "bundled", *args), dm)
    return {"modal_model_file": MODAL_MODEL_FILE, "modal_model_key": key}


def build_fmu(model_path, out_dir="dist", tables: dict | None = None, progress=None, structure=None) -> Path:
    """Build ``<out_dir>/EVReducer.fmu`` for ``model_path`` and return its path.

    Parameters
    ----------
    model_path : path
        Model file (``models/*.toml``).
    out_dir : path
        Destination folder (created if missing); an existing FMU there is replaced.
    tables : dict, optional
        Excitation tables of this model (:func:`reducer_fmu.excitation.tables.build_tables`);
        their ``model_hash`` must be the model's. Default: computed here (~1 s).
    progress : callable(str), optional
        Receives one line per build stage.
    structure : tuple, optional
        ``(structure, modes)`` of this model as :func:`reducer_fmu.fmu.configuration.structure_and_modes`
        gives them (e.g. a caller that builds both kinds). Default: computed here (~2 s).

    Raises
    ------
    ModelError
        The model file is invalid, or cannot make an FMU (e.g. no structural model).
    ValueError
        ``tables`` belong to another model.
    """
    say = progress or (lambda line: None)
    t_start = time.perf_counter()
    model_path, m, tables, _, structure = build_inputs(model_path, tables, say, structure=structure)
    digest = package_digest(PACKAGE_DIR)
    module = module_name(m.hash, digest)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        version = importlib.metadata.version("reducer-fmu")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    with tempfile.TemporaryDirectory(prefix="evreducer_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        _copy_package(stage / "reducer_fmu")
        model_name = copy_model_file(m, model_path, stage / "model")
        excitation.save_tables(stage / TABLES_FILE, tables)
        info = {"module": module, "model_identifier": MODEL_IDENTIFIER, "model_hash": m.hash,
                "model_name": m.meta.name, "model_file": f"model/{model_name}", "tables_file": TABLES_FILE,
                "tables_format": excitation.TABLE_FORMAT,
                "package_digest": digest, "package_version": f"{version}+{digest}",
                "tables_build_seconds": float(tables.get("build_seconds", float("nan"))),
                "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                **_bundle_modal_model(stage, m, structure)}
        (stage / BUILD_INFO).write_text(json.dumps(info, indent=2), encoding="utf-8")
        script = stage / f"{module}.py"
        shutil.copy2(SLAVE_SOURCE, script)
        project = [stage / "reducer_fmu", stage / "model", stage / TABLES_FILE, stage / MODAL_MODEL_FILE,
                   stage / BUILD_INFO]
        try:
            t0 = time.perf_counter()
            project.append(native_core.compile_library(stage / CORE_LIBRARY))
            say(f"compiled the C core {CORE_LIBRARY}: {time.perf_counter() - t0:.2f} s")
        except native_core.CompileError as exc:
            say(f"no compiled core (the FMU steps with numpy): {exc}")

        from pythonfmu import FmuBuilder

        saved_path = list(sys.path)
        try:
            t0 = time.perf_counter()
            built = Path(FmuBuilder.build_FMU(script, dest=Path(tmp) / "out", project_files=project,
                                              canHandleVariableCommunicationStepSize=True,
                                              canGetAndSetFMUstate=True, canSerializeFMUstate=True))
            say(f"pythonfmu build: {time.perf_counter() - t0:.2f} s")
        finally:
            sys.path[:] = saved_path
            sys.modules.pop(module, None)
        target = out_dir / f"{MODEL_IDENTIFIER}.fmu"
        replaced = target.exists()
        partial = out_dir / f".{MODEL_IDENTIFIER}.fmu.{os.getpid()}.tmp"
        shutil.copyfile(built, partial)
        os.replace(partial, target)
    say(f"wrote {target}{' (replacing the earlier pythonfmu build)' if replaced else ''} "
        f"in {time.perf_counter() - t_start:.2f} s")
    return target


def read_build_info(fmu_path) -> dict:
    """``build_info.json`` of a built FMU (model hash, package digest, module name, ...)."""
    with zipfile.ZipFile(fmu_path) as z:
        return json.loads(z.read(f"resources/{BUILD_INFO}").decode("utf-8"))
