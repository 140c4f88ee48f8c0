"""The model a job runs: the model file bundled in an FMU, the FMU's own dynamic model and the
structure's modal table.

A job takes MODEL or ``--fmu PATH``; with an FMU, everything it computes besides the FMU
run (the steady-state reference, the mode table, the channel shares) comes from the model
and the tables the FMU carries, so it describes exactly what the FMU integrates.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from reducer_fmu.model.schema import load_model, parse_model

from .ramp import OptionError


def model_from_fmu(fmu_path) -> tuple:
    """The model file bundled in an FMU (resources/*.toml): (Model, text).

    The FMU's model folder (the model file and the housing files it refers to, e.g. the
    housing superelement) is extracted to a temporary folder removed at exit, so the
    model's relative paths resolve as they do inside the FMU.
    """
    import atexit
    import shutil
    import tempfile

    with zipfile.ZipFile(fmu_path) as z:
        names = [n for n in z.namelist() if n.startswith("resources/") and n.endswith(".toml")]
        if not names:
            raise OptionError(f"{fmu_path}: no model file in the FMU's resources (not a reducer FMU?)")
        text = z.read(names[0]).decode("utf-8")
        folder = Path(tempfile.mkdtemp(prefix="reducer_fmu_model_"))
        atexit.register(shutil.rmtree, folder, True)
        prefix = names[0].rsplit("/", 1)[0] + "/"
        for n in z.namelist():
            if n.startswith(prefix) and not n.endswith("/"):
                target = folder / n[len(prefix):]
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(z.read(n))
    import tomllib

    return parse_model(tomllib.loads(text), str(folder / names[0][len(prefix):])), text


def model_and_fmu(model_path, fmu_path=None):
    """``(model, fmu)`` for a job given MODEL or ``--fmu PATH``: with an FMU, the model bundled in it;
    without, the model file and ``fmu = None`` (the caller builds or takes it from the cache)."""
    if fmu_path:
        fmu = Path(fmu_path)
        if not fmu.exists():
            raise OptionError(f"--fmu {fmu}: no such file")
        return model_from_fmu(fmu)[0], fmu
    return load_model(model_path), None


_LATEST: dict = {}  # the latest fmu_dynamic_model: {"key": ..., "value": (dm, tables)}


def fmu_dynamic_model(fmu_path, model):
    """The FMU's modal model, built in-process from the tables and parameter defaults it carries.

    Used for the steady-state reference and the mode table, so both describe exactly what
    the FMU integrates. A native FMU carries its tables only inside its binary resource
    file: they are recomputed from its bundled model by the preprocessor that wrote it.
    The latest one is kept for the same FMU file (path, size, modification time) and model
    hash: a second job in the process on that FMU (e.g. ``reducer cycle`` after ``reducer runup``)
    does not build it again (~1 CPU-s). Both are read-only.
    """
    import os

    st = os.stat(fmu_path)
    key = (os.path.realpath(fmu_path), st.st_size, st.st_mtime_ns, model.hash)
    if _LATEST.get("key") != key:
        _LATEST.clear()  # one model at a time
        _LATEST.update(key=key, value=_fmu_dynamic_model(fmu_path, model))
    return _LATEST["value"]


def _fmu_dynamic_model(fmu_path, model):
    import fmpy

    from reducer_fmu.dynamics import forced_response as dynamics
    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.fmu.build import TABLES_FILE

    with zipfile.ZipFile(fmu_path) as z:
        name = next((n for n in z.namelist() if n.endswith("/" + TABLES_FILE)), None)
        if name is None:
            from .fmu_cache import native_tables

            tables = native_tables(fmu_path, model)
        else:
            with np.load(io.BytesIO(z.read(name)), allow_pickle=False) as data:
                tables = {k: data[k] for k in data.files}
    if str(tables.get("format", "")) != excitation.TABLE_FORMAT:
        raise OptionError(f"{fmu_path}: {name} is not a reducer-fmu excitation table file")
    start = {v.name: v.start for v in fmpy.read_model_description(str(fmu_path)).modelVariables}
    cutoff = float(start.get("cutoff_frequency") or dynamics.DEFAULT_CUTOFF_HZ)
    gain = float(start.get("excitation_gain") or 1.0)
    return dynamics.build_dynamic_model(model, tables, cutoff_hz=cutoff, excitation_gain=gain), tables


def modal_table(model):
    """Natural frequencies (Hz), descriptions and modal damping ratios of the model's structure."""
    from reducer_fmu.dynamics.modal_model import modal_damping_ratios
    from reducer_fmu.structure.assembly import build_structure
    from reducer_fmu.structure.modal import modal_analysis

    st = build_structure(model)
    res = modal_analysis(st)
    return res.frequencies_hz, res.descriptions, modal_damping_ratios(st, res)
