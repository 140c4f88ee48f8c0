"""harness.runup.fmu_cache.cached_tables (``reducer orders``' tables): built once per model and code with one
BLAS thread, read back from the cache's own file or from beside the cached native FMU of the same key, and
never taken from a file of another model."""
import types

import numpy as np

from harness.runup import fmu_cache
from reducer_fmu.excitation import tables as excitation

MODEL = types.SimpleNamespace(hash="0123456789abcdef", source="model.toml")


def _fake_build(monkeypatch):
    from threadpoolctl import threadpool_info
    from reducer_fmu.structure import loaded_tables

    calls = []

    def build(model):
        blas = [p["num_threads"] for p in threadpool_info() if p.get("user_api") == "blas"]
        calls.append(blas)
        return {"format": np.str_(excitation.TABLE_FORMAT), "model_hash": np.str_(model.hash),
                "km": np.full((3, 2), float(len(calls)))}

    monkeypatch.setattr(loaded_tables, "build_tables", build)
    return calls


def test_built_once_single_threaded_then_read(monkeypatch, tmp_path):
    calls = _fake_build(monkeypatch)
    first = fmu_cache.cached_tables(MODEL, cache_dir=tmp_path)
    again = fmu_cache.cached_tables(MODEL, cache_dir=tmp_path)
    assert len(calls) == 1 and all(n == 1 for n in calls[0])  # one build, one BLAS thread (where BLAS is seen)
    own = tmp_path / f"{fmu_cache.cache_key(MODEL)}-tables" / "tables.npz"
    assert own.exists()
    assert np.array_equal(again["km"], first["km"]) and str(again["model_hash"]) == MODEL.hash


def test_native_sidecar_of_the_same_key_is_read(monkeypatch, tmp_path):
    calls = _fake_build(monkeypatch)
    side = tmp_path / f"{fmu_cache.cache_key(MODEL)}-native" / ("EVReducer_native.fmu" + fmu_cache.TABLES_SIDECAR)
    excitation.save_tables(side, {"format": np.str_(excitation.TABLE_FORMAT), "model_hash": np.str_(MODEL.hash),
                                  "km": np.full((3, 2), 7.0), "fmu_guid": np.str_("{g}")})
    tables = fmu_cache.cached_tables(MODEL, cache_dir=tmp_path)
    assert not calls
    assert np.all(tables["km"] == 7.0) and "fmu_guid" not in tables


def test_a_file_of_another_model_is_not_used(monkeypatch, tmp_path):
    calls = _fake_build(monkeypatch)
    own = tmp_path / f"{fmu_cache.cache_key(MODEL)}-tables" / "tables.npz"
    excitation.save_tables(own, {"format": np.str_(excitation.TABLE_FORMAT), "model_hash": np.str_("other"),
                                 "km": np.full((3, 2), 7.0)})
    tables = fmu_cache.cached_tables(MODEL, cache_dir=tmp_path)
    assert len(calls) == 1 and np.all(tables["km"] == 1.0)
    assert str(excitation.load_tables(own)["model_hash"]) == MODEL.hash  # written again for this model
