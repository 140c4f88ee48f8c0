"""The run-up job end to end: through the real FMU (files, JSON, peaks on modes, steady state) and
the study's waviness factor through the FMU's physics in-process."""
import json
import re

import numpy as np
import pytest

from harness.cli import main

from conftest import DEFAULT_MODEL


def test_bad_options_are_refused_before_any_simulation(tmp_path, capsys, repo_fmu_cache):
    # repo_fmu_cache: the adaptive-duration message needs the FMU's modes; with the session's FMU in the
    # jobs' cache no test builds it a second time (on a fresh clone this test built it: ~9 CPU-s)
    out = tmp_path / "r"
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--rpm-from", "5000", "--rpm-to", "1000"]) == 2
    assert "must be below --rpm-to" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--torque", "-5"]) == 2
    assert "|T| is outside the model's excitation tables" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--sample-rate", "8000"]) == 2
    assert "Nyquist" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--map-channel", "gearbox.q"]) == 2
    assert "not a channel" in capsys.readouterr().err
    # 5.5 revolutions of a linear ramp: shorter than one order-map block; the message gives the shortest
    # duration; the adaptive profile stretched to 0.1 s turns fewer (it spends its time at low speed)
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--duration", "0.1", "--ramp", "linear"]) == 2
    assert "use --duration >= 0.164 s" in capsys.readouterr().err
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    revs, shortest = (float(v) for v in re.search(r"turns the pinion ([\d.]+) revolutions .* use --duration >= "
                                                   r"([\d.]+) s", err).groups())
    assert revs < 5.5 and shortest == pytest.approx(0.1 * 9 / revs, rel=0.02)
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--rpm-from", "0", "--ramp", "adaptive"]) == 2
    assert "from standstill use --ramp linear" in capsys.readouterr().err
    assert not out.exists()  # nothing was built or simulated


def test_the_fmus_dynamic_model_is_kept_for_the_same_fmu_file_and_model(tmp_path, monkeypatch):
    """harness.runup.fmu_model.fmu_dynamic_model keeps the latest model: the same FMU file and model hash
    give the same object (a second job on it in the process builds nothing), a rewritten FMU file or
    another model a new one."""
    import os
    from types import SimpleNamespace

    from harness.runup import fmu_model

    built = []
    monkeypatch.setattr(fmu_model, "_fmu_dynamic_model", lambda path, m: built.append((path, m.hash)) or object())
    monkeypatch.setattr(fmu_model, "_LATEST", {})
    fmu = tmp_path / "a.fmu"
    fmu.write_bytes(b"1")
    a, b = SimpleNamespace(hash="a"), SimpleNamespace(hash="b")
    first = fmu_model.fmu_dynamic_model(fmu, a)
    assert fmu_model.fmu_dynamic_model(str(fmu), a) is first and len(built) == 1
    assert fmu_model.fmu_dynamic_model(fmu, b) is not first and len(built) == 2
    fmu.write_bytes(b"2")  # the same size, rewritten later (a rebuilt FMU)
    st = os.stat(fmu)
    os.utime(fmu, ns=(st.st_atime_ns, st.st_mtime_ns + 1000))
    fmu_model.fmu_dynamic_model(fmu, b)
    assert len(built) == 3


@pytest.mark.slow
def test_short_runup_writes_every_file_and_peaks_sit_on_natural_frequencies(tmp_path, model, default_modes,
                                                                            repo_fmu_cache, monkeypatch):
    """``--plots all`` draws order 23's cut (the order the peaks below are read on) as the job draws it; the
    other tracked orders' figures are built by the job on the same path and counted, not rendered: their
    files hold the number of panels with curves the figure had (rendering those 9 PNGs of 18 panels cost
    this test ~7 CPU-s, 19.9 -> 13.0; what a drawn order-cut PNG holds is test_order_cut_grid's and the
    order 23 file's here; that every PNG of a --plots all run-up is written and shaded,
    test_validity_marks'). The excitation figures (the contact analyses at the run's two ends) are built the
    same way and counted (drawing them cost ~1.6 CPU-s; they are drawn by test_excitation's job, through the
    same harness.output.excitation_summary.write_plots, and by test_runup_default's job)."""
    import harness.orders.plots as order_plots
    import harness.output.plots as figure_plots
    from harness.output import nvh_files

    from figure_helpers import count_instead_of_drawing, panels_with_curves

    count_instead_of_drawing(monkeypatch, order_plots,
                             lambda path: path.name.startswith("order_cut_") and path.name != "order_cut_23.png",
                             panels_with_curves)
    # the excitation figures: built and counted, not drawn (the channel cuts are drawn)
    count_instead_of_drawing(monkeypatch, figure_plots, lambda path: path.parent.parent.name == "excitation",
                             lambda fig: f"{sum(1 for ax in fig.axes if ax.lines or ax.collections)} axes with data")
    out = tmp_path / "runup"
    # a sub-range at the default sweep rate: order 23 crosses the 954 Hz (housing on mounts),
    # 1050 Hz and 1118 Hz (output shaft bending) modes
    rpm_from, rpm_to = 2400.0, 3000.0
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--rpm-from", str(rpm_from),
                 "--rpm-to", str(rpm_to), "--quiet", "--mdf", "--csv", "--map-channel", "input_left.y",
                 "--channel-shares", "time", "--spectra", "--plots", "all"]) == 0
    orders = [1, 22, 23, 24, 46, 47, 69, 70, 92, 93]
    for name in ("runup.npz", "runup.csv", "runup.mf4", "order_cuts.uff", "spectra.uff", "resonances.json",
                 "order_cut_23.png", "order_map.png", "campbell.png", "report.html"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "order_cut_23.png").read_bytes().startswith(b"\x89PNG")
    summary = json.loads((out / "resonances.json").read_text())
    from harness.runup import sweep
    from harness.runup.fmu_model import fmu_dynamic_model
    from harness.runup.ramp import model_channels

    res, zeta = default_modes["modes"]  # = harness.runup.fmu_model.modal_table(model)
    nat = res.frequencies_hz
    # the default: the adaptive profile of this sub-range, from the FMU's own model
    dm_fmu, _ = fmu_dynamic_model(summary["fmu"], model)
    _, t_of = sweep.adaptive_profile(dm_fmu, 23, model_channels(model), rpm_from, rpm_to, 50.0, 2.0, step_size=2e-5)
    assert summary["ramp"] == "adaptive" and summary["duration_s"] == pytest.approx(t_of[-1], rel=1e-9)
    assert summary["processing"]["order_cuts_uff"]["rpm_step"] == __import__("harness.runup.settings", fromlist=["x"]).UFF_RPM_STEP == 10.0
    for key in ("order", "orders_tracked", "orders", "scaling", "rpm_from", "rpm_to", "torque_Nm", "duration_s",
                "sample_rate_hz", "natural_frequencies_hz", "channels", "model_hash", "processing", "modes",
                "steady_state", "files"):
        assert key in summary, key
    assert summary["orders_tracked"] == orders and summary["processing"]["order_map"]["channel"] == \
        "housing.input_left.ay"
    cut = summary["processing"]["order_cut"]
    assert cut["hop_revs"] <= 1 and cut["revs_per_block"] == 2 and cut["window"] == "hann"
    # the per-order section; the top-level order-23 list stays for compatibility
    sections = {s["order"]: s for s in summary["orders"]}
    assert sections[70]["label"] == "waviness pinion q=70" and sections[47]["label"] == "sideband 70-23"
    # every acceleration output of the model: the 4 seats, then its sensors (the issue's
    # housing.<sensor>.a<x,y,z>), in the FMU's order
    from harness.runup.ramp import model_channels

    channels = model_channels(model)
    n_ch = len(channels)
    assert n_ch == 12 + 3 * len(model.sensors) and len(model.sensors) >= 1
    for o in orders:  # every tracked order's figure, a panel with curves per channel
        if o != 23:
            assert (out / f"order_cut_{o}.png").read_text() == f"{n_ch} panels", o
    assert summary["channels"] == sections[23]["channels"]
    assert [r["channel"] for r in summary["channels"]] == list(channels)
    for s in summary["orders"]:
        for row in s["channels"]:
            for key in ("seat", "direction", "rpm_at_max", "max_amplitude_m_per_s2", "peaks"):
                assert key in row
    # issue 10: each excitation channel's share, from the FMU's own model, adds up to the FMU's output
    html = (out / "report.html").read_text()
    ch = summary["excitation_channels"]
    assert ch["method"] == "time" and ch["channels_on"] == ["te", "load_centre", "friction"]
    assert ch["sum_vs_fmu_max_relative_difference"] < 1e-6
    assert len(ch["at_maximum"]) == 12 and ch["outside_linear_model_rpm"] == []  # 50 N.m: inside
    for r in ch["at_maximum"]:
        assert r["te+load_centre+friction"] == pytest.approx(
            next(c for c in summary["channels"] if c["channel"].endswith(f"{r['seat']}.a{r['direction'].lower()}"))
            ["max_amplitude_m_per_s2"], rel=1e-6)
    with np.load(out / "channel_cuts.npz") as cuts:
        assert cuts["cut:te"].shape == cuts["cut:te+load_centre+friction"].shape
    assert "Excitation channels" in html and (out / "channel_cuts_23.png").stat().st_size > 1000
    assert summary["validity"]["outside"] == []  # the run's 50 N.m reads no flagged column
    # every order-23 peak sits where 23 n / 60 meets a natural frequency, within the peak's speed
    # smear (one block) plus that mode's half-power half-width zeta f_n (~20 Hz: where modes
    # 70-100 Hz apart overlap, their sum peaks off either natural frequency, e.g. input_left Y
    # at 1061 Hz for the 1050 Hz mode; the steady state peaks there too), and reads within 5 %
    # of the steady state at the default sweep rate
    # (the steady-state peak of the same mode, within its half-power band; one run-up peak per steady-state peak)
    checked = 0
    for row in summary["channels"]:
        for p in row["peaks"]:
            tol_hz = 23 / 60.0 * p["speed_smear_rpm"] + zeta * nat
            assert np.any(np.abs(nat - p["excitation_hz"]) <= tol_hz), (row["channel"], p)
            if p["steady_state"] is not None:
                assert abs(p["steady_state"]["ratio"] - 1) < 0.05, (row["channel"], p)
                checked += 1
    assert checked >= 12
    # the files: UFF holds every order cut of every channel with its steady state, MDF the time channels
    sets = nvh_files.read_uff(out / "order_cuts.uff")
    assert len(sets) == len(orders) * n_ch * 2
    npz = np.load(out / "runup.npz")
    assert all(c in npz.files for c in channels)
    k = orders.index(23)
    c = 7  # output_left Y
    got = sets[(k * n_ch + c) * 2]
    assert got["id2"].strip() == "housing.output_left.ay"
    assert got["data"].max() == pytest.approx(summary["channels"][c]["max_amplitude_m_per_s2"], rel=0.02)
    mdf = nvh_files.read_mdf(out / "runup.mf4", ["housing.output_left.ay"])["housing.output_left.ay"]
    np.testing.assert_allclose(mdf[1], npz["housing.output_left.ay"], rtol=0, atol=1e-6)
    sensor = channels[-1]  # a sensor's row: its order cut in the UFF, its samples in the MDF
    got = sets[(k * n_ch + n_ch - 1) * 2]
    assert got["id2"].strip() == sensor
    assert got["data"].max() == pytest.approx(summary["channels"][-1]["max_amplitude_m_per_s2"], rel=0.02)
    assert np.abs(nvh_files.read_mdf(out / "runup.mf4", [sensor])[sensor][1]).max() > 0
    html = (out / "report.html").read_text()
    linked = re.findall(r'<img alt="[^"]*" src="([^"]+)"', html)  # the PNGs beside it, linked
    assert len(linked) >= 10 + 2 + 4 and all((out / src).is_file() for src in linked)
    # the excitation figures at the run's two ends (5 each, the waviness map once): each built with its data
    excitation = [src for src in linked if src.startswith("excitation/")]
    assert len(excitation) == 9 and all(re.fullmatch(r"[1-9]\d* axes with data", (out / src).read_text())
                                        for src in excitation), excitation
    for text in ("Modes of the structure", "Order 70: waviness pinion q=70", "ASSUMPTION", "Processing",
                 "Hann blocks of 2 revolutions", "Validity of the linear model", "steady state"):
        assert text in html, text


@pytest.mark.slow
def test_waviness_raises_the_waviness_orders_not_the_mesh_order(model, default_tables, default_modes, core_lib):
    """Raising the pinion waviness from 2.5 to 10 um (the study's range) raises every tracked waviness
    order that stands above the run-up's floor at least 2x, while order 23 changes less than 20 %:
    the default run-up's sweep rate and analysis through the FMU's physics in-process (stepped by the
    native FMU's compiled core, tests/core_runup.py), over the 2400-3000 rpm part of the ramp (order 23
    crosses the 954-1118 Hz modes). Both cases at the reducer's own static misalignment (the default
    tables'): it depends on the structure and torque only, not on the surface errors
    (reducer_fmu.fmu.configuration._misalignments); without it the pinion's lead-slope correction acts
    as an uncorrected 3.7 um misalignment on the 10 um case alone. The waviness is a surface error:
    the structure and its modes are the default model's (conftest.default_modes, bit for bit what
    each build would compute, computed once)."""
    from core_runup import simulate_on_core
    from harness.orders import model_orders
    from harness.runup import ramp as runup, job as runup_job
    from reducer_fmu.dynamics import forced_response as dynamics
    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.model.schema import with_overrides

    tracked = model_orders.tracked_orders(model)
    res, zeta = default_modes["modes"]  # = harness.runup.fmu_model.modal_table(model)
    nat = res.frequencies_hz
    duration = runup.default_duration(nat, zeta, 23, 600, 6000, revs_per_block=runup_job.CUT_REVS) * 600 / 5400
    sig = runup.input_signal(2400.0, 3000.0, duration, 50.0, 51200.0)
    maxima = {}
    for pp in (2.5, 10.0):
        m = with_overrides(model, **{"surface.pinion.waviness_pp_um": pp})
        tables = default_tables if pp == 2.5 else excitation.build_tables(
            m, misalignment_um=default_tables["misalignment_um"],
            coast_misalignment_um=default_tables["coast_misalignment_um"])
        # the TE channel alone: the claim is the waviness's path through the transmission error (with
        # the load-centre and friction channels on, order 24 of the reducer form rises 1.7x, not 2x)
        dm = dynamics.build_dynamic_model(m, tables, channels=("te",), **default_modes)
        ana = runup_job.analyse(simulate_on_core(core_lib, dm, sig), tracked, "rms", 51200.0, False,
                                band_hz=3000.0, spectra=False)  # the order cuts; not every channel's spectra
        sections = runup_job.order_sections(ana, nat[:dm.n_modes], [""] * dm.n_modes)
        maxima[pp] = {s["order"]: max(s["channels"], key=lambda r: r["max_amplitude_m_per_s2"]) for s in sections}
    ratios = {o: maxima[10.0][o]["max_amplitude_m_per_s2"] / maxima[2.5][o]["max_amplitude_m_per_s2"]
              for o in maxima[2.5]}
    assert abs(ratios[23] - 1) < 0.2, ratios
    wavy = [t.order for t in tracked if t.kind in ("waviness", "sideband")]
    clean = [o for o in wavy if not maxima[2.5][o]["max_reading_limit"]]
    assert {70, 47, 93} <= set(clean)  # the waviness order and its sidebands of the mesh order
    for o in clean:
        assert ratios[o] >= 2.0, (o, ratios)
