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
