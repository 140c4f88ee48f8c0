"""Build the native reducer FMU: FMI 2.0 co-simulation, the step in C, no Python in the host.

``python build_fmu.py [MODEL] --native [--out DIR]`` calls :func:`build_native_fmu`,
which writes ``DIR/EVReducer_native.fmu`` (:data:`FMU_NAME`: its own name, so that it never
replaces the pythonfmu FMU ``DIR/EVReducer.fmu`` built into the same folder) with

``modelDescription.xml``
    the same variables, units, display units and outputs as the pythonfmu FMU
    (:mod:`reducer_fmu.fmu.variables`); surface errors and the cut-off are constants of
    the build (``causality="local" variability="constant"``), the damping ratios, the
    excitation gain and the channel switches are tunable parameters; ``<SourceFiles>``
    lists the C sources.
``sources/``
    ``evr_model.c`` (resource file, tables), ``evr_core.c`` (step), ``evr_mesh.c`` (mesh-input
    step), ``evr_contact.c`` (the flanks' contact laws and their solve), ``evr_fmi2.c`` (FMI 2.0
    API), ``evr_state.c`` (FMU state), each with its header, and
    ``evr_instance.h``, ``fmi2_api.h``: generic C, the same for every model; an importer on
    another platform compiles them
    (``cc -O2 -std=c99 -fPIC -shared -o EVReducer.so sources/*.c -lm``, docs/fmu.md).
``binaries/linux64/EVReducer.so``
    compiled here with the system C compiler.
``resources/evreducer.core``
    the model's numbers (:func:`reducer_fmu.fmu.native.resource.write_core_resource`), read at
    ``fmi2Instantiate``: the modal model with every excitation channel's columns (so each
    ``channel_<name>`` switch can turn its channel on or off; the start values are the
    model file's ``[channels]``); ``resources/model/`` the model file, ``resources/build_info.json``.

:func:`rewrite_resource` writes the resource file of another parameter set into an
extracted native FMU (a DOE run changes surface errors that way, without recompiling).
"""
from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import tempfile
import time
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .native import resource as core_resource
from reducer_fmu.dynamics import forced_response as dynamics, mesh_forces
from reducer_fmu.excitation import tables as excitation
from . import variables as iface
from .cosim_capabilities import CoSimCapabilities, set_cosimulation_capabilities
from .description import annotate_model_description
from .build import build_inputs
from .bundle import BUILD_INFO, copy_model_file, package_digest
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.fmu.native.binding import FMI_SOURCES, HEADERS, SOURCE_DIR, compile_library

PACKAGE_DIR = Path(__file__).resolve().parent.parent  # the whole reducer_fmu package
FMU_NAME = f"{iface.MODEL_IDENTIFIER}_native.fmu"  # the file only: the modelIdentifier stays EVReducer


def native_guid(model_hash: str, digest: str, names) -> str:
    """Deterministic GUID of a native build: model, code and variable list."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"reducer-fmu-native/{model_hash}/{digest}/{'|'.join(names)}"))


def _xml_start(v: iface.Variable) -> str | None:
    if v.start is None:
        return None
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))


def _acceleration_outputs(vs) -> list:
    return [v.name for v in vs if v.causality == "output" and v.name.startswith("housing.")]


def model_description(vs, guid: str, version: str, model_name: str) -> bytes:
    """modelDescription.xml of the native FMU for the variables ``vs``."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": iface.MODEL_IDENTIFIER, "guid": guid,
        "description": f"{iface.model_description_text(_acceleration_outputs(vs), 'native C')} ({model_name})", "author": "reducer-fmu", "version": version,
        "generationTool": "reducer-fmu build_fmu.py --native",
        "generationDateAndTime": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "variableNamingConvention": "structured"})
    cs = SubElement(root, "CoSimulation", {
        "modelIdentifier": iface.MODEL_IDENTIFIER, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false"})
    files = SubElement(cs, "SourceFiles")
    for name in FMI_SOURCES:
        SubElement(files, "File", {"name": name})
    cats = SubElement(root, "LogCategories")
    for name, text in (("logStatusWarning", "warnings (always logged)"),
                       ("logStatusError", "errors: refused calls (always logged)"),
                       ("logAll", "information messages (with debug logging on)")):
        SubElement(cats, "Category", {"name": name, "description": text})
    SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": repr(iface.DEFAULT_STOP_S),
                                           "stepSize": repr(iface.DEFAULT_STEP_S)})
    mv = SubElement(root, "ModelVariables")
    for v in vs:
        sv = SubElement(mv, "ScalarVariable", {"name": v.name, "valueReference": str(v.vr),
                                               "causality": v.causality, "variability": v.variability})
        attrs = {} if _xml_start(v) is None else {"start": _xml_start(v)}
        SubElement(sv, v.type, attrs)
    SubElement(root, "ModelStructure")
    annotate_model_description(root, iface.interface_table(vs))
    set_cosimulation_capabilities(root, CoSimCapabilities(variable_step=True, get_set_state=True,
                                                          serialize_state=True))
    indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


def native_model(m, tables: dict, channels=mesh_forces.CHANNELS, structure=None, modes=None):
    """The DynamicModel the native FMU carries: with the contact law (the nonlinear mesh's data)
    when the model can have it, so ``nonlinear_mesh`` is tunable; else the linear one.

    The linear numbers are the same in both (the mesh-input data are added to the linear
    model); the resource's start mesh model is the model file's (``Model.mesh_model``).
    ``structure``, ``modes``: the model's, when known (as ``build_dynamic_model`` takes them).
    """
    try:
        return dynamics.build_dynamic_model(m, tables, channels=channels, mesh_model="nonlinear",
                                            structure=structure, modes=modes)
    except ValueError:  # e.g. the study form: no driveline for the motor torque
        return dynamics.build_dynamic_model(m, tables, channels=channels, structure=structure, modes=modes)


def build_native_fmu(model_path, out_dir="dist", tables: dict | None = None, progress=None,
                     channels=mesh_forces.CHANNELS, structure=None) -> Path:
    """Build ``<out_dir>/EVReducer_native.fmu`` (:data:`FMU_NAME`) for ``model_path`` and return its path.

    ``channels``: the excitation channels the resource carries (default all, each with its
    switch parameter); ``tables``, ``structure``: as :func:`reducer_fmu.fmu.build.build_fmu` takes them.

    Raises :class:`reducer_fmu.model.schema.ModelError` for an invalid model,
    :class:`reducer_fmu.fmu.native.binding.CompileError` when no C compiler works.
    """
    say = progress or (lambda line: None)
    t_start = time.perf_counter()
    try:  # with the contact law, so that nonlinear_mesh is tunable (native_model)
        model_path, m, tables, dm, (st, modes) = build_inputs(model_path, tables, say, channels=channels,
                                                              mesh_model="nonlinear", structure=structure)
    except ModelError:
        model_path, m, tables, dm, (st, modes) = build_inputs(model_path, tables, say, channels=channels,
                                                              structure=structure)
    vs = iface.variables(m, dm, tables["speed"], tables["torque"], kind="native")
    digest = package_digest(PACKAGE_DIR)
    guid = native_guid(m.hash, digest, [v.name for v in vs])
    try:
        version = f"{importlib.metadata.version('reducer-fmu')}+{digest}"
    except importlib.metadata.PackageNotFoundError:
        version = f"unknown+{digest}"
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="evreducer_native_") as tmp:
        stage = Path(tmp) / "fmu"
        (stage / "sources").mkdir(parents=True)
        (stage / "resources").mkdir()
        for name in FMI_SOURCES + HEADERS:
            shutil.copy2(SOURCE_DIR / name, stage / "sources" / name)
        t0 = time.perf_counter()
        compile_library(stage / "binaries" / "linux64" / f"{iface.MODEL_IDENTIFIER}.so", FMI_SOURCES,
                        stage / "sources")
        say(f"compiled binaries/linux64/{iface.MODEL_IDENTIFIER}.so: {time.perf_counter() - t0:.2f} s")
        core_resource.write_core_resource(dm, stage / "resources" / core_resource.RESOURCE_NAME, guid=guid,
                                          variables=vs,
                                          damping=core_resource.damping_basis(m, dm, structure=st, modes=modes),
                                          mesh_model=m.mesh_model)
        model_name = copy_model_file(m, model_path, stage / "resources" / "model")
        info = {"kind": "native", "model_identifier": iface.MODEL_IDENTIFIER, "guid": guid, "model_hash": m.hash,
                "model_name": m.meta.name, "model_file": f"model/{model_name}", "package_digest": digest,
                "package_version": version, "resource_file": core_resource.RESOURCE_NAME,
                "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        (stage / "resources" / BUILD_INFO).write_text(json.dumps(info, indent=2), encoding="utf-8")
        (stage / "modelDescription.xml").write_bytes(model_description(vs, guid, version, m.meta.name))
        target = out_dir / FMU_NAME
        partial = out_dir / f".{FMU_NAME}.{os.getpid()}.tmp"
        replaced = target.exists()
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(stage.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(stage).as_posix())
        os.replace(partial, target)
    say(f"wrote {target}{' (replacing the earlier native build)' if replaced else ''} "
        f"in {time.perf_counter() - t_start:.2f} s")
    return target


def rewrite_resource(unzip_dir, model, tables: dict | None = None) -> Path:
    """Write the resource file of ``model`` (e.g. other surface errors) into an extracted native FMU.

    The variable list and GUID stay the build's (same interface); the constants' values,
    tables and modes become ``model``'s. No recompiling. What the resource takes from the
    structure alone (the structure, its modes, both flanks' static misalignment, the damping
    basis: ~70 % of a call) is computed once per structural model in the process, in
    :mod:`reducer_fmu.fmu.bundle`'s caches (keyed by :func:`reducer_fmu.fmu.bundle.structure_key`,
    the model without its surface errors), which the pythonfmu slave's rebuilds use too: a DOE
    worker's later calls compute only the tables and modal model of their surface errors.
    """
    unzip_dir = Path(unzip_dir)
    info = json.loads((unzip_dir / "resources" / BUILD_INFO).read_text(encoding="utf-8"))
    if info.get("kind") != "native":
        raise ValueError(f"{unzip_dir} is not an extracted native reducer FMU")
    dm, damping, tables = _resource_model(model, tables)
    vs = iface.variables(model, dm, tables["speed"], tables["torque"], kind="native")
    target = unzip_dir / "resources" / info["resource_file"]
    core_resource.write_core_resource(dm, target, guid=info["guid"], variables=vs,
                                      damping=damping, mesh_model=model.mesh_model)
    return target


def _resource_model(model, tables) -> tuple:
    """``(modal model, damping basis, tables)`` of ``model`` for :func:`rewrite_resource`, its structure's
    parts from the process caches: the numbers the same as computed afresh."""
    from reducer_fmu.dynamics.modal_model import structure_modes
    from reducer_fmu.structure import loaded_tables

    from . import bundle as fmu_bundle, configuration

    key = fmu_bundle.structure_key(model)
    st = configuration._cached_structure(model)
    modes, _ = fmu_bundle.MODES.get_or(key, lambda: structure_modes(st))
    if tables is None:
        tables = loaded_tables.build_tables(model, structure=st, **configuration._misalignments(model, None, None))
    dm = native_model(model, tables, structure=st, modes=modes)
    damping, _ = fmu_bundle.DAMPING_BASES.get_or((key, repr(dm.cutoff_hz)),
                                                 lambda: core_resource.damping_basis(model, dm, structure=st,
                                                                                     modes=modes))
    return dm, damping, tables
