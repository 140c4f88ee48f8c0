"""harness.runup.fmu_cache.cached_fmu: building one kind of FMU takes the excitation tables of the cached
FMU of the other kind for the same model and code (the python FMU's bundled file, the native FMU's
sidecar) instead of recomputing them; tables of another model are not taken."""
import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.runup import fmu_cache
from reducer_fmu.excitation import tables as excitation

MODEL = "models/ev_reducer.toml"


def _tables(model_hash, value):
    return {"format": np.str_(excitation.TABLE_FORMAT), "model_hash": np.str_(model_hash),
            "km": np.full((3, 2), float(value))}


@pytest.fixture
def builds(monkeypatch, tmp_path):
    """Fake builders that record the tables they were given; the table computation must not run."""
    from reducer_fmu.fmu import build, native_build
    from reducer_fmu.structure import loaded_tables

    seen = {}

    def fake_python(model_path, out_dir, tables=None, progress=None):
        seen["python"] = tables
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        return Path(out_dir) / "EVReducer.fmu"

    def fake_native(model_path, out_dir, tables=None, progress=None):
        seen["native"] = tables
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        return Path(out_dir) / "EVReducer_native.fmu"

    def computed(model):
        seen.setdefault("computed", []).append(model.hash)
        return _tables(model.hash, -1)

    monkeypatch.setattr(build, "build_fmu", fake_python)
    monkeypatch.setattr(native_build, "build_native_fmu", fake_native)
    monkeypatch.setattr(loaded_tables, "build_tables", computed)
    monkeypatch.setattr(fmu_cache, "_save_beside", lambda fmu, tables: None)
    return seen


def _folder(cache, kind):
    from reducer_fmu import LAYOUT_VERSION
    from reducer_fmu.fmu.build import PACKAGE_DIR
    from reducer_fmu.fmu.bundle import package_digest
    from reducer_fmu.model.schema import load_model

    name = f"{load_model(MODEL).hash}-L{LAYOUT_VERSION}-{package_digest(PACKAGE_DIR)}"
    return cache / (name + ("-native" if kind == "native" else ""))


def test_the_python_build_takes_the_native_fmus_tables(builds, tmp_path):
    from reducer_fmu.model.schema import load_model

    h = load_model(MODEL).hash
    native = _folder(tmp_path, "native")
    native.mkdir(parents=True)
    (native / "EVReducer_native.fmu").write_bytes(b"")
    excitation.save_tables(native / ("EVReducer_native.fmu" + fmu_cache.TABLES_SIDECAR),
                           {**_tables(h, 7), "fmu_guid": np.str_("{g}")})
    fmu_cache.cached_fmu(MODEL, cache_dir=tmp_path, quiet=True, kind="python")
    assert builds["python"]["km"][0, 0] == 7.0 and "fmu_guid" not in builds["python"]
    # a sidecar of another model in that place: not taken (the build computes its own)
    excitation.save_tables(native / ("EVReducer_native.fmu" + fmu_cache.TABLES_SIDECAR), _tables("other", 8))
    fmu_cache.cached_fmu(MODEL, cache_dir=tmp_path, quiet=True, kind="python")  # the fake wrote no FMU
    assert builds["python"] is None


def test_the_native_build_takes_the_python_fmus_bundled_tables(builds, tmp_path):
    from reducer_fmu.fmu.build import TABLES_FILE
    from reducer_fmu.model.schema import load_model

    h = load_model(MODEL).hash
    python = _folder(tmp_path, "python")
    python.mkdir(parents=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, **_tables(h, 5))
    with zipfile.ZipFile(python / "EVReducer.fmu", "w") as z:
        z.writestr(f"resources/{TABLES_FILE}", buf.getvalue())
    fmu_cache.cached_fmu(MODEL, cache_dir=tmp_path, quiet=True, kind="native")
    assert builds["native"]["km"][0, 0] == 5.0 and "computed" not in builds
    # no sibling at all: computed
    fmu_cache.cached_fmu(MODEL, cache_dir=tmp_path / "empty", quiet=True, kind="native")
    assert builds["native"]["km"][0, 0] == -1.0 and builds["computed"] == [h]
