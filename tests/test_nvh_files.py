"""UFF type 58 and ASAM MDF4 files read back with the libraries that wrote them (harness/output/nvh_files.py)."""
import numpy as np
import pytest

from harness.output import nvh_files as nf
from harness.runup.ramp import CHANNELS


def test_channel_dof_numbers_locations_and_directions():
    assert nf.channel_dof(CHANNELS[:4]) == [(1, 1), (1, 2), (1, 3), (2, 1)]
    assert nf.channel_dof(CHANNELS)[-1] == (4, 3)
    with pytest.raises(ValueError):
        nf.channel_dof(["housing.input_left.temperature"])


def test_order_cuts_uff_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    rpm = np.cumsum(rng.uniform(4, 6, 300)) + 600.0  # uneven, as block centres are
    amp = rng.uniform(0, 3, (300, 2, 12))
    steady = amp * 0.97
    p = nf.write_order_cuts_uff(tmp_path / "cuts.uff", rpm, amp, [23.0, 70.0], ["mesh", "waviness pinion q=70"],
                                CHANNELS, {"model": "ev_reducer abc", "convention": "RMS amplitude, m/s^2"},
                                rpm, steady)
    sets = nf.read_uff(p)
    assert len(sets) == 2 * 12 * 2
    for k, order in enumerate((23, 70)):
        for c, name in enumerate(CHANNELS):
            cut, ref = sets[(k * 12 + c) * 2], sets[(k * 12 + c) * 2 + 1]
            assert cut["id2"].strip() == name and "run-up cut" in cut["id1"] and f"order {order}" in cut["id1"]
            assert "steady state" in ref["id1"]
            assert (cut["rsp_node"], cut["rsp_dir"]) == nf.channel_dof(CHANNELS)[c]
            assert cut["abscissa_spec_data_type"] == 19 and cut["ordinate_spec_data_type"] == 12
            assert cut["abscissa_axis_units_lab"].strip() == "rpm"
            np.testing.assert_allclose(cut["x"], rpm, rtol=1e-5)  # ASCII abscissa: 6 digits
            np.testing.assert_allclose(cut["data"], amp[:, k, c], rtol=1e-10)
            np.testing.assert_allclose(ref["data"], steady[:, k, c], rtol=1e-10)
    assert sets[0]["id5"].strip() == "RMS amplitude, m/s^2"


def test_spectra_uff_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    f = np.arange(500) * 10.0
    rpm = np.array([700.0, 1234.5, 5999.0])
    amp = rng.uniform(0, 1, (500, 3, 12))
    sets = nf.read_uff(nf.write_spectra_uff(tmp_path / "spectra.uff", f, rpm, amp, CHANNELS, {"model": "m"}))
    assert len(sets) == 3 * 12
    for s, r in enumerate(rpm):
        for c in range(12):
            d = sets[s * 12 + c]
            assert d["abscissa_spacing"] == 1 and d["z_axis_value"] == pytest.approx(r, rel=1e-5)
            np.testing.assert_allclose(d["x"], f, atol=1e-9)
            np.testing.assert_array_equal(d["data"], amp[:, s, c])  # binary: exact
    with pytest.raises(ValueError, match="evenly"):
        nf.write_spectra_uff(tmp_path / "bad.uff", f**1.1, rpm, amp, CHANNELS, {})


def test_mdf4_round_trip(tmp_path):
    t = np.arange(20000) / 51200.0
    chans = {"motor_speed": (100 + 50 * t, "rad/s", "pinion speed"),
             **{c: (np.sin(2 * np.pi * (300 + 10 * i) * t), "m/s^2", c) for i, c in enumerate(CHANNELS)}}
    p = nf.write_mdf(tmp_path / "runup.mf4", t, chans, comment="test", float32=False)
    back = nf.read_mdf(p)
    assert set(back) == set(chans)
    for name, (v, unit, _) in chans.items():
        ts, samples, u = back[name]
        np.testing.assert_array_equal(ts, t)
        np.testing.assert_array_equal(samples, v)
        assert u == unit
    p32 = nf.write_mdf(tmp_path / "runup32.mf4", t, chans)
    ts, samples, _ = nf.read_mdf(p32, [CHANNELS[3]])[CHANNELS[3]]
    np.testing.assert_allclose(samples, chans[CHANNELS[3]][0], rtol=0, atol=1e-7)  # float32 samples


def test_set_by_set_writing_gives_pyuffs_own_file(tmp_path):
    """The writer appends one scratch-file set at a time (linear time, where pyuff's own writing
    into one file re-scans it after every set): the bytes must be those pyuff writes itself,
    binary (spectra) and ASCII (cuts) sets mixed."""
    import pyuff

    rng = np.random.default_rng(3)
    meta = {"model": "m", "date": "2026-12-15T00:00:00"}
    sets = [nf._uff_set(np.arange(64) * 10.0, rng.uniform(0, 1, 64), "spectrum", CHANNELS[c], 1 + c // 3, 1 + c % 3,
                        meta, True, nf.FREQUENCY, "Hz", z=1000.0 + c, z_type=nf.RPM_TYPE, z_unit="rpm")
            for c in range(5)]
    sets += [nf._uff_set(np.sort(rng.uniform(600, 6000, 40)), rng.uniform(0, 1, 40), "cut", CHANNELS[c],
                         1 + c // 3, 1 + c % 3, meta, False, nf.RPM_TYPE, "rpm") for c in range(3)]
    pyuff.UFF(str(tmp_path / "own.uff")).write_sets([dict(s) for s in sets], mode="add")
    ours = nf._write(tmp_path / "ours.uff", [dict(s) for s in sets])
    assert ours.read_bytes() == (tmp_path / "own.uff").read_bytes()
    assert not (tmp_path / "ours.uff.set").exists()
