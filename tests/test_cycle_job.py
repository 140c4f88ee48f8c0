"""The drive-cycle job: bad traces refused before anything runs, the FMU's refusal reaching the user
with the trace line, the analysis functions on hand-made outputs, and end-to-end runs through the FMU."""
import json
import math

import numpy as np
import pytest

from harness.cycle import analysis as ca
from harness.cli import main
from harness.cycle.job import mesh_start
from harness.cycle.trace import RPM, Reversal, read_trace, resample
from harness.runup.ramp import OptionError, model_channels

from conftest import DEFAULT_MODEL, ROOT, _kind_fmu


def write_trace(path, times, rpm, torque, comment="# test trace"):
    lines = [comment, "time_s,motor_speed_rpm,motor_torque_nm"]
    lines += [f"{t:.6g},{n:.6g},{q:.6g}" for t, n, q in zip(times, rpm, torque)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_bad_trace_is_refused_before_anything_is_built(tmp_path, capsys):
    out = tmp_path / "out"
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,motor_speed_rpm,motor_torque_nm\n0,1000,50\n0.1,nan,50\n")
    assert main(["cycle", str(DEFAULT_MODEL), "--input", str(bad), "--out", str(out)]) == 2
    assert f"{bad}, line 3: motor_speed_rpm is 'nan'" in capsys.readouterr().err
    # above the tables' top speed (10000 rpm): no FMU mode accepts it, so it is caught here, with its line
    fast = write_trace(tmp_path / "fast.csv", [0, 0.1, 0.2, 0.3], [1000, 10500, 12000, 1000], [50, 50, 50, 50])
    assert main(["cycle", str(DEFAULT_MODEL), "--input", str(fast), "--out", str(out)]) == 2
    # the first row over the limit (line 4), not the fastest (line 5)
    assert f"{fast}, line 4: motor_speed_rpm 10500 is above the excitation tables' top speed" in capsys.readouterr().err
    assert main(["cycle", str(DEFAULT_MODEL), "--input", str(tmp_path / "none.csv"), "--out", str(out)]) == 2
    assert "none.csv" in capsys.readouterr().err
    assert not out.exists()


def test_mesh_model_option_against_the_fmu():
    assert mesh_start({}, None) == ({}, "linear")  # an FMU from before the nonlinear mesh is linear
    assert mesh_start({}, "linear") == ({}, "linear")
    with pytest.raises(OptionError, match="no nonlinear_mesh parameter"):
        mesh_start({}, "nonlinear")
    assert mesh_start({"nonlinear_mesh": True}, None) == ({}, "nonlinear")  # the FMU's start: the model file's
    assert mesh_start({"nonlinear_mesh": "false"}, None) == ({}, "linear")
    assert mesh_start({"nonlinear_mesh": False}, "nonlinear") == ({"nonlinear_mesh": True}, "nonlinear")


def _result(t, channels: dict):
    res = np.zeros(t.size, dtype=[("time", float), ("motor_speed", float)] + [(n, float) for n in channels])
    res["time"] = t
    res["motor_speed"] = 3000 * RPM
    for n, v in channels.items():
        res[n] = v
    return res


def test_event_peaks_and_contact_on_hand_made_outputs():
    t = np.arange(1001) / 1000.0
    ax, ay = np.zeros_like(t), np.zeros_like(t)
    ax[520], ay[520] = 3.0, 4.0  # |a| = 5 inside the event's window
    ax[900] = 9.0  # larger, outside every window: must not be read
    ic = np.where(t >= 0.51, 1.0, 0.0) + np.where(t >= 0.53, 1.0, 0.0) + np.where(t >= 0.95, 1.0, 0.0)
    clt = np.clip(t - 0.5, 0.0, 0.02) + np.clip(t - 0.94, 0.0, 0.01)
    chans = {"housing.wall.ax": ax, "housing.wall.ay": ay, "housing.wall.az": 0 * t,
             "mesh_contact": np.where((t > 0.5) & (t < 0.52), 0, 1), "contact_loss_time": clt, "impact_count": ic}
    res = _result(t, chans)
    locs = ca.locations([n for n in chans if n.startswith("housing.")])
    assert locs == {"wall": ("housing.wall.ax", "housing.wall.ay", "housing.wall.az")}
    (row,) = ca.event_peaks(res, [Reversal("tip-out", 0.5, (0.45, 0.55), 7)], locs)
    assert row["peak_acceleration_m_s2"]["wall"] == {"peak": 5.0, "time_s": 0.52}
    assert row["impacts"] == 2 and row["contact_loss_time_s"] == pytest.approx(0.02)
    assert row["rpm"] == pytest.approx(3000.0) and row["trace_line"] == 7
    c = ca.contact_summary(res, "nonlinear")
    assert c["impact_count"] == 3 and c["contact_loss_time_s"] == pytest.approx(0.03)
    assert c["contact_loss_time_fraction"] == pytest.approx(0.03)
    assert c["mesh_contact_fraction"]["none"] == pytest.approx(19 / 1001)
    # without the contact outputs: "not available", never a number
    res = _result(t, {k: v for k, v in chans.items() if k.startswith("housing.")})
    c = ca.contact_summary(res, "linear")
    assert c["contact_loss_time_fraction"] == ca.NOT_AVAILABLE and c["impact_count"] == ca.NOT_AVAILABLE
    assert "impacts" not in ca.event_peaks(res, [Reversal("tip-in", 0.5, (0.45, 0.55), 7)], locs)[0]


def test_event_peaks_count_a_step_on_the_first_sample_of_the_window():
    """The counters are cumulative: a window's count is the difference across its first sample.
    An impact and 5 ms of loss whose step sits exactly on the window's first sample (t = 0.45 s)
    belong to the window; a run whose first sample opens the window counts from zero."""
    t = np.arange(1001) / 1000.0
    first = t >= 0.45  # 0.45 is the first sample with t >= window start
    chans = {"housing.wall.ax": 0 * t, "housing.wall.ay": 0 * t, "housing.wall.az": 0 * t,
             "mesh_contact": np.ones_like(t), "impact_count": np.where(first, 1.0, 0.0),
             "contact_loss_time": np.where(first, 0.005, 0.0)}
    res = _result(t, chans)
    locs = ca.locations([n for n in chans if n.startswith("housing.")])
    (row,) = ca.event_peaks(res, [Reversal("tip-in", 0.5, (0.45, 0.55), 3)], locs)
    assert row["impacts"] == 1 and row["contact_loss_time_s"] == pytest.approx(0.005)
    res["impact_count"] = 1.0  # the first sample of the run already counts one impact
    res["contact_loss_time"] = 0.005
    (row,) = ca.event_peaks(res, [Reversal("tip-in", 0.02, (0.0, 0.05), 3)], locs)
    assert row["impacts"] == 1 and row["contact_loss_time_s"] == pytest.approx(0.005)


def test_spectrogram_reads_a_sinusoid_at_its_rms_level():
    fs = 50000.0
    t = np.arange(int(0.2 * fs)) / fs
    # 1000 Hz sits on a 25 Hz bin: RMS 2 in x and 1 in z read 10 log10(4 + 1) dB in the summed spectrogram
    res = _result(t, {"housing.a.ax": 2 * math.sqrt(2) * np.sin(2 * math.pi * 1000 * t), "housing.a.ay": 0 * t,
                      "housing.a.az": math.sqrt(2) * np.cos(2 * math.pi * 1000 * t)})
    f, ts, level = ca.spectrogram_db(t, res, ("housing.a.ax", "housing.a.ay", "housing.a.az"), fs, 5000.0)
    assert f[1] - f[0] == pytest.approx(25.0) and f[-1] <= 5000.0
    k = int(np.argmin(np.abs(f - 1000.0)))
    np.testing.assert_allclose(level[k], 10 * math.log10(5.0), atol=1e-6)


def test_order_segments_need_speed_and_revolutions():
    t = np.arange(0, 1.0, 1e-3)
    rpm = np.where(t < 0.5, 3000.0, 300.0)  # 25 revolutions above 500 rpm, then too slow
    (seg,) = ca.order_segments(t, rpm * RPM, revs_per_block=2.0, hop_revs=0.5, min_rpm=500.0)
    assert seg == (0, 500)
    assert ca.order_segments(t[:40], rpm[:40] * RPM, 2.0, 0.5) == []  # 2 revolutions: fewer than 4 blocks


def test_a_trace_the_linear_mesh_cannot_run_is_refused_before_the_fmu_is_built(tmp_path, capsys, monkeypatch):
    """From the model file: the mesh model is --mesh-model's or the file's [mesh] model, known before the
    FMU is built, so the refusal costs no build (cached_fmu would fail the test)."""
    import harness.cycle.job as cycle_job
    from reducer_fmu.model.schema import load_model

    def no_build(*args, **kwargs):
        raise AssertionError("the FMU was built for a trace the linear mesh cannot run")

    monkeypatch.setattr(cycle_job, "cached_fmu", no_build)
    tr = write_trace(tmp_path / "low.csv", [0, 0.01, 0.02, 0.03, 0.04, 0.05], [2000] * 6, [50, 50, 50, 50, 5, 5])
    out = tmp_path / "out"
    assert main(["cycle", str(DEFAULT_MODEL), "--input", str(tr), "--out", str(out), "--quiet",
                 "--mesh-model", "linear"]) == 2
    err = capsys.readouterr().err
    assert f"{tr}, line 7" in err and "nonlinear_mesh = false" in err, err
    # without --mesh-model: the model file's [mesh] model; a linear one refuses the same trace
    linear = tmp_path / "linear.toml"
    linear.write_text(DEFAULT_MODEL.read_text().replace('model = "nonlinear"', 'model = "linear"'))
    assert load_model(linear).mesh.model == "linear"
    assert main(["cycle", str(linear), "--input", str(tr), "--out", str(out), "--quiet"]) == 2
    assert f"{tr}, line 7" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_trace_the_linear_mesh_cannot_run_is_refused_before_the_simulation(tmp_path, capsys, pythonfmu_fmu):
    # 50 N.m, then 5 N.m from 0.04 s (line 7): below the tables' 10 N.m, which the linear mesh does not run
    tr = write_trace(tmp_path / "low.csv", [0, 0.01, 0.02, 0.03, 0.04, 0.05], [2000] * 6, [50, 50, 50, 50, 5, 5])
    out = tmp_path / "out"
    args = ["cycle", "--fmu", str(pythonfmu_fmu), "--input", str(tr), "--out", str(out), "--quiet",
            "--mesh-model", "linear"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"{tr}, line 7" in err and "motor_torque_nm 5" in err, err
    assert "the FMU refused" not in err  # refused before the simulation, naming the flag
    assert "nonlinear_mesh = false" in err and "nonlinear_mesh = true" in err
    # a sign change between two rows crosses zero torque even with no row below 10 N.m
    tr = write_trace(tmp_path / "flip.csv", [0, 0.01, 0.02], [2000] * 3, [50, 50, -50])
    assert main(["cycle", "--fmu", str(pythonfmu_fmu), "--input", str(tr), "--out", str(out), "--quiet",
                 "--mesh-model", "linear"]) == 2
    assert f"{tr}, line 5" in capsys.readouterr().err
    assert not out.exists()  # refused before the folder is made: nothing to clean up


@pytest.mark.slow
def test_short_positive_cycle_end_to_end_linear(tmp_path, fmu_cache, model):
    """The job's files and numbers on a short linear trace, through the session's native FMU: the same host
    loop as the pythonfmu kind's (harness.runup.host_loop, fmpy's points and inputs), without the pythonfmu
    FMU's Python slave in the run's process and its dearer step (4.4 - 7.6 -> 3.3 - 4.7 CPU-s, alternated
    runs at load 3 - 5, benchmarks/README.md round 7). The pythonfmu kind's cycle runs in the flagged cycle
    below (linear) and on the shipped trace (nonlinear)."""
    fmu = _kind_fmu(fmu_cache, "native")
    times = np.round(np.arange(0, 0.2501, 0.005), 3)
    rpm = np.interp(times, [0, 0.25], [2400, 2600])
    torque = np.interp(times, [0, 0.1, 0.25], [50, 90, 40])
    tr = write_trace(tmp_path / "pos.csv", times, rpm, torque)
    out = tmp_path / "cycle"
    assert main(["cycle", "--fmu", str(fmu), "--input", str(tr), "--out", str(out), "--quiet",
                 "--mesh-model", "linear", "--csv", "--mdf"]) == 0
    locs = ca.locations(model_channels(model))
    for name in ("cycle.npz", "cycle.csv", "cycle.mf4", "summary.json", "order_cuts.npz", "order_cut_23.png",
                 "report.html", *(f"spectrogram_{loc}.png" for loc in locs)):
        assert (out / name).stat().st_size > 1000, name
    s = json.loads((out / "summary.json").read_text())
    d = np.load(out / "cycle.npz")
    # the FMU ran the whole trace on the 50 kHz grid, with the trace's values at every point
    sig = resample(read_trace(tr), 50000.0)
    assert s["steps"] == 12500 and d["time"].size == 12501 and d["time"][-1] == pytest.approx(0.25)
    # fmpy records the inputs after each step: row k holds the value the FMU held over the step ending
    # there, the trace at t[k-1] (docs/cycle.md)
    for n in ("motor_speed", "motor_torque"):
        np.testing.assert_allclose(d[n][1:], sig[n][:-1], rtol=1e-12)
        assert d[n][0] == sig[n][0]
    # the summary's figures are those of the outputs
    for loc, names in locs.items():
        peak = np.sqrt(sum(d[n].astype(float) ** 2 for n in names)).max()
        assert s["peak_acceleration_m_s2"][loc] == pytest.approx(peak, rel=1e-6), loc
        assert peak > 0
    assert s["events"] == [] and s["mesh_model"] == "linear"
    c = s["contact"]
    if "impact_count" in d.files:  # an FMU with the contact outputs: linear mode keeps contact on the drive flank
        assert c["impact_count"] == int(d["impact_count"][-1]) == 0
        assert c["contact_loss_time_fraction"] == 0.0 and np.all(d["mesh_contact"] == 1)
    else:
        assert c["impact_count"] == c["contact_loss_time_fraction"] == "not available"
    cuts = np.load(out / "order_cuts.npz")
    assert cuts["amplitude"].shape == (cuts["time"].size, len(s["order_tracking"]["orders"]), 3 * len(locs))
    assert 0 < cuts["time"][0] < cuts["time"][-1] < 0.25
    np.testing.assert_allclose(cuts["rpm"], np.interp(cuts["time"], times, rpm), rtol=2e-3)
    # Parseval: the tracked orders (distinct frequencies, RMS) hold at most the signal's mean square over the
    # blocks' span, and here most of it (the mesh harmonics dominate): a peak-for-RMS slip (2x) breaks it
    span = (d["time"] >= cuts["time"][0]) & (d["time"] <= cuts["time"][-1])
    for j, ch in enumerate(cuts["channels"]):
        share = np.mean(np.sum(cuts["amplitude"][:, :, j] ** 2, axis=1)) / np.mean(d[ch][span].astype(float) ** 2)
        assert share < 1.05, ch
        if ch == "housing.side_wall.ay":
            assert share > 0.6


@pytest.mark.slow
def test_a_flagged_cycle_names_every_order_and_shades_every_plot(tmp_path, pythonfmu_fmu, capsys, monkeypatch):
    """10 N.m (the default tables' contact-loss column) for part of a cycle: the spectrograms name every
    tracked order, every plot hatches that stretch, the report opens with the banner and the terminal's
    last line is the warning."""
    import harness.output.plots as out_plots
    from harness.output import validity

    shaded, named = {}, {}

    def spy(fig, path, *a, **kw):  # the figure's artists; closed, not drawn (left an empty PNG)
        shaded[path.name] = sum(p.get_gid() == validity.GID for ax in fig.axes for p in ax.patches)
        named[path.name] = [t.get_text() for ax in fig.axes for t in ax.texts if t.get_gid() == "order-label"]
        out_plots.plt.close(fig)
        path.write_bytes(b"")
        return path

    monkeypatch.setattr(out_plots, "_save", spy)
    monkeypatch.setattr("harness.cycle.plots._save", spy)
    times = np.round(np.arange(0, 0.2501, 0.005), 3)
    torque = np.where(times < 0.12, 50.0, 10.0)
    tr = write_trace(tmp_path / "low.csv", times, np.interp(times, [0, 0.25], [2400, 2600]), torque)
    out = tmp_path / "cycle"
    assert main(["cycle", "--fmu", str(pythonfmu_fmu), "--input", str(tr), "--out", str(out), "--quiet",
                 "--mesh-model", "linear"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].strip().startswith("WARNING:") and "validity" in lines[-1]
    s = json.loads((out / "summary.json").read_text())
    (lo, hi), = s["outside_validity"]["spans"]
    assert 0.115 <= lo <= 0.125 and hi == pytest.approx(0.25)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs and all(shaded[n] > 0 for n in pngs), shaded
    orders = s["order_tracking"]["orders"]
    for n in pngs:
        if n.startswith("spectrogram_"):
            assert sorted(float(t.split()[0]) for t in named[n]) == sorted(orders), named[n]
            assert any(t.startswith("70 waviness") for t in named[n]) and any(t.startswith("47 ") for t in named[n])
    html = (out / "report.html").read_text()
    assert html.index("class='banner'") < html.index("What this run shows") and "<pre>" not in html


@pytest.mark.slow
def test_shipped_trace_by_default(tmp_path, fmu_cache, no_figures):
    # the default FMU's parameters: the default model's nonlinear mesh, no --mesh-model (issue 21); the
    # claim is the events and the contact, not the figures (conftest.no_figures). The job's default
    # kind (pythonfmu): the only test of the nonlinear cycle through it (the native FMU gives these
    # 100000 steps' outputs bit for bit, 0.0 on every channel, 2026-12-22, at 0.78x the CPU)
    out = tmp_path / "cycle"
    assert main(["cycle", "--fmu", str(_kind_fmu(fmu_cache, "python")), "--input", str(ROOT / "models" / "drive_cycle.csv"),
                 "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["mesh_model"] == "nonlinear"
    d = np.load(out / "cycle.npz")
    assert [e["kind"] for e in s["events"]] == ["tip-out", "tip-in", "tip-out"]
    np.testing.assert_allclose([e["time_s"] for e in s["events"]], [0.8 + 0.1 / 3, 1.3375, 1.8 + 0.05 / 1.4],
                               atol=1e-9)
    c = s["contact"]
    # every reversal crosses the backlash: contact is lost and the other flank is struck at least once each
    assert c["impact_count"] == int(d["impact_count"][-1]) >= 3
    assert c["contact_loss_time_fraction"] == pytest.approx(float(d["contact_loss_time"][-1]) / 2.0)
    assert 0 < c["contact_loss_time_fraction"] < 0.5
    assert sum(e["impacts"] for e in s["events"]) <= c["impact_count"]
    assert np.all(np.isfinite([d[n] for n in d.files if n != "units"]))


def test_the_csv_is_the_text_fmpy_writes(tmp_path):
    """cycle.csv: harness.output.nvh_files.write_csv writes fmpy.util.write_csv's text, character for
    character, on fmpy's kinds of field (float64, Integer, Boolean) and on the values whose text is
    the hardest (signed zero, inf, nan, the switches to exponent form at 1e-4 and 1e16, subnormals)."""
    import fmpy.util

    from harness.output.nvh_files import write_csv

    rng = np.random.default_rng(3)
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e16, 9999999999999998.0, 1e-4, 9.999999999999999e-05,
               1e-5, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3, 100.0, 1e22, -2.5e-7]
    res = np.zeros(400, dtype=[("time", float), ("a", float), ("n", np.int32), ("on", np.bool_)])
    res["time"] = np.arange(400) / 50000.0
    res["a"] = rng.normal(size=400) * 10.0 ** rng.integers(-30, 30, 400)
    res["a"][:len(special)] = special
    res["n"] = rng.integers(-1000, 1000, 400)
    res["on"] = rng.random(400) > 0.5
    for rows in (res, res[:0]):
        fmpy.util.write_csv(tmp_path / "fmpy.csv", rows)
        write_csv(tmp_path / "ours.csv", rows)
        assert (tmp_path / "ours.csv").read_text() == (tmp_path / "fmpy.csv").read_text()


def test_the_job_does_not_import_the_dynamic_model():
    # the cycle job drives the FMU and reads its outputs, nothing else
    import subprocess
    import sys

    code = ("import sys, harness.cycle.job, harness.cycle.plots, harness.cycle.analysis, harness.cycle.trace; "
            "print(sorted(m for m in sys.modules if m.startswith('reducer_fmu.dynamics.forced_response') or "
            "m.startswith('reducer_fmu.fmu.slave')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"
