"""The modal model the pythonfmu FMU bundles (``resources/modal_model.pickle.gz``, reducer_fmu.fmu.bundle):
bit for bit the one an instance with the default parameters builds from the bundled tables, used
only for those parameters and only by the bundled package.
"""
from __future__ import annotations

import dataclasses
import math
import zipfile

import numpy as np
import pytest

from reducer_fmu.fmu import bundle as fmu_bundle, configuration
from reducer_fmu.fmu.build import read_build_info


def differences(a, b, where="dm") -> list:
    """Where ``a`` and ``b`` differ (arrays: dtype, shape and every bit; floats: exactly, NaN = NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        same = (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and a.tobytes() == b.tobytes())
        return [] if same else [where]
    if type(a) is not type(b):
        return [f"{where} ({type(a).__name__} vs {type(b).__name__})"]
    if dataclasses.is_dataclass(a):
        return [d for f in dataclasses.fields(a) for d in differences(getattr(a, f.name), getattr(b, f.name),
                                                                        f"{where}.{f.name}")]
    if isinstance(a, (tuple, list)):
        if len(a) != len(b):
            return [where]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return [where]
        return [d for k in a for d in differences(a[k], b[k], f"{where}[{k!r}]")]
    if isinstance(a, float):
        return [] if a == b or (math.isnan(a) and math.isnan(b)) else [where]
    if hasattr(a, "__dict__"):
        return differences(vars(a), vars(b), where)
    return [] if a == b else [where]


def test_differences_sees_one_bit():
    x = np.linspace(0.0, 1.0, 5)
    y = x.copy()
    y[3] = np.nextafter(y[3], 2.0)
    assert differences((x, {"a": 1.0}), (x.copy(), {"a": 1.0})) == []
    assert differences((x, {"a": 1.0}), (y, {"a": 1.0})) == ["dm[0]"]
    assert differences(x, x.astype(np.float32)) == ["dm"]


@pytest.mark.slow
def test_the_bundled_modal_model_is_the_one_an_instance_builds(built, default_model, tmp_path):
    with zipfile.ZipFile(built["path"]) as z:
        z.extractall(tmp_path)
    resources = tmp_path / "resources"
    info = read_build_info(built["path"])
    args = configuration.default_model_args(default_model)
    key = configuration.model_key(default_model, "bundled", *args)
    dm, why = fmu_bundle.bundled_modal_model(resources, key)
    assert why == "bundled" and dm is not None
    tables = fmu_bundle.read_tables(resources / info["tables_file"], info["tables_format"])
    own = configuration.build_model(default_model, tables, *args, *configuration.structure_and_modes(default_model))
    assert differences(dm, own) == []
    assert dm.mesh_model == default_model.mesh.model and dm.cutoff_hz == args[0]
    # any other parameters (here the cut-off) build their own: the bundled one is not offered
    other = configuration.model_key(default_model, "bundled", 10000.0, *args[1:])
    assert fmu_bundle.bundled_modal_model(resources, other) == (None, "the bundled one is for the default parameters")
