"""Measured flanks (issue 10): CSV layout and its errors, whole-gear unwrapping, least-squares fit of
the waviness components, and the measured waviness in the STE (fitted components or the map).

The synthetic traces are sampled from the model's own waviness field (reducer_fmu.excitation.waviness), so the
fit is checked against the conventions the STE uses (phase, angle sign, tooth numbering).
"""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from reducer_fmu.excitation import tables as excitation, measured_flanks as mf, waviness
from reducer_fmu.excitation import flank_traces
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import load_model, with_overrides

from conftest import DEFAULT_MODEL

TRUE = (NS(pp=2.5e-6, waves_per_rev=70, theta=math.radians(20.0), phase=0.7),  # ghost, the default's
        NS(pp=1.0e-6, waves_per_rev=46, theta=math.radians(-10.0), phase=-1.2),  # tooth-periodic (2 z1)
        NS(pp=1.5e-6, waves_per_rev=13, theta=math.radians(30.0), phase=2.0))  # a long ghost wave
MISSING = (4, 11, 12)


def _synthetic(geometry, path, member=1, noise=0.05, seed=1, flank="left", comps=TRUE, offsets=True):
    geo = flank_traces.member_geometry(geometry, member)
    teeth = [t for t in range(1, geo.z_teeth + 1) if t not in MISSING]
    pts = flank_traces.trace_points(geo, teeth)
    u = (pts["tooth"] - 1) * geometry.pbt + pts["rho"]
    zt = geometry.z1 if member == 1 else geometry.z2
    eps = sum(waviness.waviness(u, pts["z"], c, geometry.pbt, zt, member) for c in comps)
    rng = np.random.default_rng(seed)
    dev = -eps + noise * np.sqrt(np.mean(eps**2)) * rng.normal(size=eps.size)
    if offsets:  # per trace offset and slope: pitch / profile-slope / helix-slope errors, not waviness
        keys = pts["tooth"] * 2 + (pts["trace"] == "lead")
        _, idx = np.unique(keys, return_inverse=True)
        off, slope = rng.normal(size=idx.max() + 1) * 2e-6, rng.normal(size=idx.max() + 1) * 1e-4
        dev = dev + off[idx] + slope[idx] * (pts["position"] - pts["position"].mean())
    return flank_traces.write_traces(path, pts, dev, flank=flank, header="synthetic test traces"), geo


@pytest.fixture(scope="module")
def fitted(geometry, tmp_path_factory):
    path, geo = _synthetic(geometry, tmp_path_factory.mktemp("flanks") / "pinion.csv")
    tr = flank_traces.read_traces(path, geo, "left")
    return tr, mf.fit_waviness(tr)


def test_unwrapping_puts_all_teeth_on_one_closed_curve(fitted, geometry):
    tr, _ = fitted
    prof = tr.kind == 0
    u = tr.u[prof]
    # consecutive teeth follow each other one base pitch apart around the base circle (eq. 4-7)
    first = {t: u[tr.tooth[prof] == t].min() for t in np.unique(tr.tooth[prof])}
    steps = np.diff([first[t] for t in sorted(first)])
    gaps = np.diff(sorted(first)) * geometry.pbt
    np.testing.assert_allclose(steps, gaps, rtol=1e-12)
    geo = tr.geometry  # one revolution: the last tooth ends a profile length past (z - 1) pbt
    assert u.max() == pytest.approx((geometry.z1 - 1) * geometry.pbt + geo.rho_max, abs=1e-9)  # CSV: 1 nm
    assert tr.teeth_missing == MISSING and len(tr.teeth_measured) == geometry.z1 - len(MISSING)


def test_fit_recovers_amplitudes_and_angles_from_noisy_traces_with_missing_teeth(fitted):
    _, fit = fitted
    by_q = {c.waves_per_rev: c for c in fit.components}
    assert set(by_q) == {c.waves_per_rev for c in TRUE}, fit.to_dict()
    for c in TRUE:
        got = by_q[c.waves_per_rev]
        assert got.pp == pytest.approx(c.pp, rel=0.02), c.waves_per_rev
        assert abs(math.degrees(got.theta - c.theta)) < 0.5, c.waves_per_rev
        assert abs(math.remainder(got.phase - c.phase, 2 * math.pi)) < math.radians(3.0), c.waves_per_rev
        # the reported standard errors are honest: the errors are a few of them at most
        assert abs(got.pp - c.pp) < 5 * got.pp_stderr + 1e-9
    assert by_q[46].kind == "tooth-periodic" and by_q[70].kind == "ghost"
    assert fit.r2 > 0.99 and fit.noise_estimate == pytest.approx(fit.rms_residual, rel=0.05)
    d = fit.to_dict()
    assert d["teeth_missing"] == list(MISSING) and d["components"][0]["pp_um"] == pytest.approx(2.5, rel=0.02)


def test_gear_traces_fit_with_the_gear_convention(geometry, tmp_path):
    comps = (NS(pp=2.0e-6, waves_per_rev=93, theta=math.radians(25.0), phase=0.3),)
    path, geo = _synthetic(geometry, tmp_path / "gear.csv", member=2, comps=comps, flank="right")
    fit = mf.fit_waviness(flank_traces.read_traces(path, geo, "right"), max_components=1)
    got = fit.components[0]
    assert got.waves_per_rev == 93 and got.pp == pytest.approx(2.0e-6, rel=0.02)
    assert abs(math.degrees(got.theta) - 25.0) < 0.5


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace("tooth,flank", "tooth,flnk"), r"line 2: header column 'flank' missing"),
    (lambda t: t.replace("\n3,left,profile", "\nx,left,profile", 1), r"line \d+: column tooth: expected an integer"),
    (lambda t: t.replace("\n3,left,profile", "\n24,left,profile", 1), r"line \d+: column tooth: 24 is outside 1..23"),
    (lambda t: t.replace("\n3,left,profile", "\n3,top,profile", 1), r"line \d+: column flank: expected left or right"),
    (lambda t: t.replace("\n3,left,profile", "\n3,left,helix", 1), r"line \d+: column trace: expected profile or lead"),
    (lambda t: t.replace("\n3,left,lead,0.000000,", "\n3,left,lead,0.000000,nan", 1),
     r"line \d+: column deviation_um: expected a finite number"),
    (lambda t: t.replace("\n3,left,lead,0.000000,", "\n3,left,lead,99.0,", 1), r"line \d+: face position 99 mm is off"),
])
def test_malformed_csv_names_the_file_and_the_line(geometry, tmp_path, edit, message):
    path, geo = _synthetic(geometry, tmp_path / "good.csv", noise=0.0, offsets=False)
    bad = tmp_path / "bad.csv"
    bad.write_text(edit(path.read_text()))
    with pytest.raises(flank_traces.FlankFileError, match=r"bad\.csv: " + message):
        flank_traces.read_traces(bad, geo, "left")


def test_malformed_csv_line_number_is_the_editors(geometry, tmp_path):
    path, geo = _synthetic(geometry, tmp_path / "good.csv", noise=0.0, offsets=False)
    lines = path.read_text().splitlines()
    lines[57] = lines[57].replace("profile", "profil")
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(flank_traces.FlankFileError, match=r"bad\.csv: line 58: column trace"):
        flank_traces.read_traces(bad, geo, "left")
    with pytest.raises(flank_traces.FlankFileError, match="no point on the drive flank"):
        flank_traces.read_traces(path, geo, "right")


def _measured_model(tmp_path, csv_path, use):
    text = DEFAULT_MODEL.read_text().replace(
        "waviness_pp_um = 2.5                # ASSUMPTION", "waviness_pp_um = 0.0                # ASSUMPTION", 1)
    text = text.replace("[surface.gear]", f'[surface.pinion.measured]\nfile = "{csv_path.name}"\nuse = "{use}"\n'
                                          f'drive_flank = "left"\nmax_components = 4\n\n[surface.gear]', 1)
    p = tmp_path / f"measured_{use}.toml"
    p.write_text(text)
    return p


def test_fitted_components_and_the_measured_map_drive_the_ste(model, geometry, tmp_path):
    path, _ = _synthetic(geometry, tmp_path / "pinion.csv", comps=TRUE[:1], noise=0.02)
    truth = excitation.mesh_context(with_overrides(model, **{"surface.pinion.waviness_phase_deg":
                                                             math.degrees(TRUE[0].phase)}))
    st_true = excitation.operating_state(truth, 50.0, model.operating.speed)["ste"]
    results = {}
    for use in ("fit", "map"):
        m = load_model(_measured_model(tmp_path, path, use))
        assert m.surface.pinion.measured.use == use
        ctx = excitation.mesh_context(m)
        assert ctx.period == pytest.approx(2 * math.pi)  # q = 70 (fit) / a whole-revolution map
        results[use] = excitation.operating_state(ctx, 50.0, m.operating.speed)["ste"]
        fluct = lambda x: x - x.mean()  # noqa: E731
        err = np.max(np.abs(fluct(results[use]) - fluct(st_true))) / np.ptp(st_true)
        assert err < 0.03, (use, err)
    # the map holds what the sinusoids do not: a local defect on one tooth shows in the map only
    pts = flank_traces.read_traces(path, flank_traces.member_geometry(geometry, 1), "left")
    text = path.read_text().splitlines()
    bump = []
    for line in text:
        parts = line.split(",")
        if len(parts) > 4 and parts[0] == "8" and parts[2] == "profile":
            x = float(parts[3])
            parts[4] = f"{float(parts[4]) - 3.0 * math.exp(-((x - 12.0) / 0.5) ** 2):.6f}"  # 3 um dent at 12 mm
        bump.append(",".join(parts))
    dented = tmp_path / "dented.csv"
    dented.write_text("\n".join(bump) + "\n")
    assert len(pts.tooth) > 0
    m_map = load_model(_measured_model(tmp_path, dented, "map"))
    m_fit = load_model(_measured_model(tmp_path, dented, "fit"))
    st_map = excitation.operating_state(excitation.mesh_context(m_map), 50.0, model.operating.speed)["ste"]
    st_fit = excitation.operating_state(excitation.mesh_context(m_fit), 50.0, model.operating.speed)["ste"]
    assert np.ptp(st_map - st_fit) > 0.1 * np.ptp(st_true)


def test_model_file_errors_for_measured_flanks(tmp_path, geometry):
    path, _ = _synthetic(geometry, tmp_path / "pinion.csv", noise=0.0, offsets=False)
    p = _measured_model(tmp_path, path, "fit")
    p.write_text(p.read_text().replace('file = "pinion.csv"', 'file = "nope.csv"'))
    with pytest.raises(ModelError, match=r"\[surface\.pinion\.measured\]\.file: no such file"):
        load_model(p)
    p.write_text(p.read_text().replace('file = "nope.csv"', 'file = "pinion.csv"').replace('use = "fit"', 'use = "all"'))
    with pytest.raises(ModelError, match=r"\[surface\.pinion\.measured\]\.use: must be one of fit, map"):
        load_model(p)
    # the file's content is part of the model hash
    p.write_text(p.read_text().replace('use = "all"', 'use = "fit"'))
    h1 = load_model(p).hash
    path.write_text(path.read_text().replace("\n1,left,profile,", "\n1,left,profile,", 1) + "\n")
    assert load_model(p).hash != h1


def test_flanks_command_writes_the_fit_and_the_model_entries(geometry, tmp_path, capsys):
    from harness.cli import main

    path, _ = _synthetic(geometry, tmp_path / "pinion.csv", comps=TRUE[:1])
    out = tmp_path / "fit"
    assert main(["flanks", str(path), str(DEFAULT_MODEL), "--out", str(out), "--max-components", "2"]) == 0
    fit = __import__("json").loads((out / "flank_fit.json").read_text())
    assert fit["components"][0]["waves_per_rev"] == 70 and fit["teeth_missing"] == list(MISSING)
    entries = (out / "flank_components.toml").read_text()
    assert "[[surface.pinion.components]]" in entries and "waves_per_rev = 70" in entries
    assert (out / "flank_fit.png").stat().st_size > 1000
    bad = tmp_path / "bad.csv"
    bad.write_text(path.read_text().replace("\n1,left,profile", "\n1,left,profile,", 1).replace("tooth,", "teeth,", 1))
    assert main(["flanks", str(bad), "--out", str(out)]) == 2
    assert "bad.csv: line" in capsys.readouterr().err
