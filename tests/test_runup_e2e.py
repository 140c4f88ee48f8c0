"""The run-up job end to end through the real FMU (issue 5): files, JSON fields, peaks on modes."""
import json

import numpy as np
import pytest

from harness.cli import main
from harness.runup_job import modal_table

from conftest import DEFAULT_MODEL


def test_bad_options_are_refused_before_any_simulation(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--rpm-from", "5000", "--rpm-to", "1000"]) == 2
    assert "must be below --rpm-to" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--torque", "-5"]) == 2
    assert "coast is not modelled" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--sample-rate", "8000"]) == 2
    assert "Nyquist" in capsys.readouterr().err
    assert not out.exists()  # nothing was built or simulated


@pytest.mark.slow
def test_short_runup_writes_every_file_and_peaks_sit_on_natural_frequencies(tmp_path, model):
    out = tmp_path / "runup"
    # a shortened run-up at the default (quasi-static) sweep rate for this speed range
    rpm_from, rpm_to = 2000.0, 5000.0
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--rpm-from", str(rpm_from),
                 "--rpm-to", str(rpm_to), "--quiet"]) == 0
    for name in ("runup.csv", "runup.npz", "resonances.json", "order_cut_23.png", "order_cut_46.png",
                 "order_cut_69.png", "order_map.png", "campbell.png", "report.html"):
        assert (out / name).stat().st_size > 1000, name
    summary = json.loads((out / "resonances.json").read_text())
    duration = summary["duration_s"]
    for key in ("order", "orders_tracked", "scaling", "rpm_from", "rpm_to", "torque_Nm", "duration_s",
                "sample_rate_hz", "natural_frequencies_hz", "channels", "model_hash"):
        assert key in summary, key
    assert len(summary["channels"]) == 12
    for row in summary["channels"]:
        for key in ("seat", "direction", "rpm_at_max", "max_amplitude_m_per_s2", "peaks"):
            assert key in row
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 9
    # issue 10: each excitation channel's share, from the FMU's own model, adds up to the FMU's output
    ch = summary["excitation_channels"]
    assert ch["channels_on"] == ["te", "load_centre", "friction"]
    assert ch["sum_vs_fmu_max_relative_difference"] < 1e-6
    assert len(ch["at_maximum"]) == 12 and ch["outside_linear_model_rpm"] == []  # 50 N.m: inside
    for r in ch["at_maximum"]:
        assert r["te+load_centre+friction"] == pytest.approx(
            next(c for c in summary["channels"] if c["channel"].endswith(f"{r['seat']}.a{r['direction'].lower()}"))
            ["max_amplitude_m_per_s2"], rel=1e-6)
    with np.load(out / "channel_cuts.npz") as cuts:
        assert cuts["cut:te"].shape == cuts["cut:te+load_centre+friction"].shape
    assert "Excitation channels" in html and (out / "channel_cuts_23.png").stat().st_size > 1000
    # every order-23 peak above 20 % of its channel maximum sits where 23 n / 60 meets a
    # natural frequency, within the order cut's speed resolution: the speed span of one
    # order-tracking block (8 revolutions), over which a block averages
    # (a peak between two close modes, e.g. 1827 Hz between 1798 and 2215 Hz on output_left Y,
    # sits about 1.6 % off the nearer mode: modal interference, inside that span)
    nat, _, _ = modal_table(model)
    ramp = (rpm_to - rpm_from) / duration  # rpm/s
    checked = 0
    for row in summary["channels"]:
        top = row["max_amplitude_m_per_s2"]
        for p in row["peaks"]:
            if p["amplitude_m_per_s2"] < 0.2 * top:
                continue
            smear_rpm = ramp * 8 * 60.0 / p["rpm"]  # speed change over one block
            tol_hz = 23 / 60.0 * smear_rpm
            assert np.min(np.abs(nat - p["excitation_hz"])) <= tol_hz, (row["channel"], p)
            checked += 1
    assert checked >= 12
