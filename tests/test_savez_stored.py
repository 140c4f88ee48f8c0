"""harness.runup.result_files.savez's ``stored``: the members named are written without compression, the
others deflated, and numpy reads every one back exactly (the steady-state npz of ``reducer orders``)."""
import zipfile

import numpy as np
import pytest


@pytest.mark.parametrize("stored", [True, ("z",), ()])
def test_stored_members_are_not_deflated_and_read_back_exactly(tmp_path, stored):
    from harness.runup.result_files import savez

    rng = np.random.default_rng(2)
    arrays = {"a": rng.standard_normal(4000), "z": np.zeros(20000), "units": np.str_('{"a": "m/s2"}')}
    p = savez(tmp_path / "x.npz", stored=stored, **arrays)
    with np.load(p) as z:
        assert sorted(z.files) == sorted(arrays)
        for k, v in arrays.items():
            assert z[k].dtype == np.asarray(v).dtype
            np.testing.assert_array_equal(z[k], v)
    with zipfile.ZipFile(p) as z:
        assert z.testzip() is None
        for info in z.infolist():
            plain = stored is True or info.filename[:-4] in stored
            assert info.compress_type == (zipfile.ZIP_STORED if plain else zipfile.ZIP_DEFLATED), info.filename
            if plain:
                assert info.compress_size == info.file_size
    zeros = zipfile.ZipFile(p).getinfo("z.npy")
    assert (zeros.compress_size == zeros.file_size) == (stored is True or "z" in stored)  # else deflated to ~0


def test_runup_npz_stores_the_responses_and_deflates_time_and_speed(tmp_path):
    """runup.npz: the float32 accelerations (noise: 7 % by zlib) not deflated, time and speed deflated; every
    channel as the run's record gives it."""
    import types

    from harness.runup.result_files import write_result_files

    n = 5000
    res = np.zeros(n, dtype=[("time", "f8"), ("motor_speed", "f8"), ("housing.a.ax", "f8"), ("housing.a.ay", "f8")])
    res["time"] = np.arange(n) / 25000.0
    res["motor_speed"] = 60.0 + 100.0 * res["time"]
    rng = np.random.default_rng(3)
    res["housing.a.ax"], res["housing.a.ay"] = rng.standard_normal((2, n))
    args = types.SimpleNamespace(sample_rate=25000.0, record_rate=0.0, csv=False, mdf=False, all_outputs=False)
    [p] = write_result_files(tmp_path, res, args, None, None)
    with zipfile.ZipFile(p) as z:
        kinds = {i.filename[:-4]: i.compress_type for i in z.infolist()}
    assert kinds["time"] == kinds["motor_speed"] == zipfile.ZIP_DEFLATED
    assert kinds["housing.a.ax"] == kinds["housing.a.ay"] == zipfile.ZIP_STORED
    with np.load(p) as z:
        np.testing.assert_array_equal(z["time"], res["time"])
        np.testing.assert_array_equal(z["motor_speed"], res["motor_speed"])
        for c in ("housing.a.ax", "housing.a.ay"):
            assert z[c].dtype == np.float32
            np.testing.assert_array_equal(z[c], res[c].astype(np.float32))
