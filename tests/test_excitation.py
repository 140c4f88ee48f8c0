"""Excitation tables end to end: load balance with waviness, ideal limit, periods, files, CLI."""
import json
import math

import numpy as np
import pytest

from reducer_fmu.excitation import tables as excitation
from reducer_fmu.model.schema import with_overrides
from reducer_fmu.model.units import RPM

from conftest import aligned_flanks


@pytest.fixture(scope="session")  # as conftest's: its session fixtures (geometry) take it here
def model(model):
    """The default model's flanks as the contact sees them in the reducer (conftest.aligned_flanks)."""
    return aligned_flanks(model)


@pytest.fixture(scope="module")
def ctx(model):
    return excitation.mesh_context(model)


@pytest.fixture(scope="module")
def op(ctx, model):
    return excitation.operating_state(ctx, model.operating.torque, model.operating.speed)


def test_waviness_load_balance_and_no_tension(ctx, op, model):
    load = model.operating.torque / ctx.g.rb1
    np.testing.assert_allclose(op["loads"].sum(axis=1), load, rtol=1e-9)
    assert np.all(op["loads"] >= 0.0)


def test_large_waviness_opens_contacts_and_still_balances(model):
    # 10 um PP (the study's upper bound) at 25 N.m: the waviness amplitude (5 um) is close to
    # the elastic approach P/km (~3 um), so slices lose contact (eq. 23: delta < 0 carries nothing)
    wavy = with_overrides(model, **{"surface.pinion.waviness_pp_um": 10.0})
    c = excitation.mesh_context(wavy)
    st = excitation.operating_state(c, 25.0, model.operating.speed)
    np.testing.assert_allclose(st["loads"].sum(axis=1), 25.0 / c.g.rb1, rtol=1e-9)
    assert np.all(st["loads"] >= 0.0)
    opened = c.in_contact & ~(st["loads"] > 0)
    assert opened.any()
    assert np.all(st["km_loaded"] <= st["km"])
    assert np.any(st["km_loaded"] < st["km"])


def test_ideal_surfaces_give_p_over_km_everywhere(model):
    ideal = excitation.mesh_context(model, with_waviness=False)
    st = excitation.operating_state(ideal, 80.0, 3000 * RPM)
    np.testing.assert_allclose(st["ste"], (80.0 / ideal.g.rb1) / st["km"], rtol=1e-12)


def test_waviness_adds_the_stiffness_weighted_mean_separation(ctx, op, model):
    # while every contact stays loaded, eqs. 24-25 give x = (P + sum k eps) / sum k exactly:
    # the STE with waviness is the ideal P/km plus the stiffness-weighted mean separation
    assert np.all(op["loads"][ctx.in_contact] > 0), "default waviness should keep every slice loaded"
    k = excitation.slice_stiffness(ctx, op["mu_path"])
    ideal = excitation.operating_state(excitation.mesh_context(model, period=ctx.period, with_waviness=False),
                                       model.operating.torque, model.operating.speed)
    expected = ideal["ste"] + (k * ctx.eps).sum(axis=1) / k.sum(axis=1)
    np.testing.assert_allclose(op["ste"], expected, rtol=1e-9)
    assert np.ptp(op["ste"]) > np.ptp(ideal["ste"])


def test_table_angle_span_follows_surface_errors(model, ctx, geometry):
    # pinion waviness with gcd(q, z1) = 1: one pinion revolution
    assert ctx.period == pytest.approx(2 * math.pi)
    ideal = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0})
    assert excitation.mesh_context(ideal).period == pytest.approx(geometry.mesh_angle)


def test_tables_small_grid_save_and_load(tmp_path, model):
    tables = excitation.build_tables(model, torques=[20.0, 60.0], speeds=[1000 * RPM, 5000 * RPM])
    n = len(tables["angle"])
    assert tables["km"].shape == (n, 2, 2) and tables["ste"].shape == (n, 2, 2)
    # more torque, more approach; friction makes km depend on speed only weakly
    assert np.all(tables["ste"][:, 1, :].mean(axis=0) > tables["ste"][:, 0, :].mean(axis=0))
    assert np.all(tables["power_loss"] > 0)
    path = excitation.save_tables(tmp_path / "t.npz", tables)
    back = excitation.load_tables(path)
    assert str(back["model_hash"]) == model.hash
    np.testing.assert_array_equal(back["km"], tables["km"])
    units = json.loads(str(back["units"]))
    assert units["ste"] == "m" and units["speed"] == "rad/s"
    # plain numpy reads it too (no preprocessor needed)
    with np.load(path) as raw:
        assert "km" in raw.files
    bad = tmp_path / "bad.npz"
    np.savez(bad, km=np.zeros(2))
    with pytest.raises(ValueError, match="not a reducer-fmu"):
        excitation.load_tables(bad)


@pytest.mark.slow
def test_cli_writes_report(tmp_path, capsys):
    from harness.cli import main
    from harness.output import excitation_summary
    from reducer_fmu.excitation.micro_geometry import perfect_flanks
    from reducer_fmu.model.schema import load_model
    from conftest import DEFAULT_MODEL
    out = tmp_path / "exc"
    assert main(["excitation", str(DEFAULT_MODEL), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "excitation.json").read_text())
    for key in ("contact_ratio_transverse", "contact_ratio_overlap", "base_helix_angle_deg",
                "mean_mesh_stiffness_N_per_m", "mesh_stiffness_min_N_per_m", "mesh_stiffness_max_N_per_m",
                "mean_mesh_stiffness_no_friction_N_per_m", "iso6336_c_gamma_alpha_N_per_m",
                "ste_mean_um", "ste_peak_to_peak_um", "mesh_efficiency", "inputs",
                "load_centroid_face_peak_to_peak_mm", "tilting_moment_mesh_order_Nm", "friction_force_mesh_order_N",
                "validity", "waviness_components"):
        assert key in summary, key
    # the figures at 50 N.m / 4400 rpm were for perfect flanks: order-23 tilting moment ~1.2 N.m,
    # friction ~3.3 N; the default flanks' lead crowning and tip relief cut the moment (0.8 N.m at 3 um of
    # crowning alone, the review)
    assert summary["tilting_moment_mesh_order_Nm"] < 0.8 * 1.24
    assert summary["friction_force_mesh_order_N"] > 0  # 4.2 N: the relieved tips shift load where sliding is fast
    perfect = excitation_summary.summarise(perfect_flanks(load_model(DEFAULT_MODEL)))[0]
    assert perfect["tilting_moment_mesh_order_Nm"] == pytest.approx(1.24, rel=0.02)
    # the 3.3 N was Xu 2007 fed S = Ra; the default law is now ISO/TR 14179-2, one mu along the
    # path reversing at the pitch point, whose square-wave friction has more mesh-order content
    assert perfect["friction_force_mesh_order_N"] > 3.3
    assert {(o["torque_Nm"], round(o["speed_rpm"])) for o in summary["validity"]["outside"]} == {
        (t, r) for t in (10.0, 25.0) for r in (500, 1000, 2000, 4000, 6000, 8000, 10000)}  # crowned ends open
    assert summary["mesh_stiffness_min_N_per_m"] <= summary["mean_mesh_stiffness_N_per_m"] \
        <= summary["mesh_stiffness_max_N_per_m"]
    for f in ("excitation.npz", "mesh_stiffness.png", "ste.png", "contact_conditions.png", "waviness_map.png",
              "excitation_channels.png"):
        assert (out / f).stat().st_size > 1000, f
    # command-line surface override: no waviness -> the STE fluctuation is the modified flanks' alone (its
    # numbers, not its figures: drawn above, closed here)
    out2 = tmp_path / "exc2"
    from pathlib import Path

    import matplotlib.pyplot as plt

    from harness.output import plots

    def closed(fig, path, *args, **kwargs):
        plt.close(fig)
        Path(path).write_bytes(b"")
        return Path(path)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_save", closed)
        assert main(["excitation", str(DEFAULT_MODEL), "--out", str(out2), "--quiet", "--waviness-pp-um", "0"]) == 0
    s2 = json.loads((out2 / "excitation.json").read_text())
    smooth = with_overrides(load_model(DEFAULT_MODEL), **{"surface.pinion.waviness_pp_um": 0.0})
    # at the reducer's static misalignment, as the job's tables and summary have it
    tilt = 1e-6 * s2["mesh_misalignment_f_beta_um"]["50"]
    st = excitation.operating_state(excitation.mesh_context(smooth), 50.0, smooth.operating.speed, lead_slope=tilt)
    assert s2["ste_peak_to_peak_um"] == pytest.approx(np.ptp(st["ste"]) * 1e6, rel=1e-9)
    ideal = excitation.operating_state(excitation.mesh_context(perfect_flanks(smooth)), 50.0, smooth.operating.speed)
    assert s2["ste_ideal_peak_to_peak_um"] == pytest.approx(np.ptp(ideal["ste"]) * 1e6, rel=1e-9)  # perfect flanks
    assert s2["inputs"]["surface"]["pinion"]["waviness_pp_um"] == 0
    # a bad override is refused with the key named
    assert main(["excitation", str(DEFAULT_MODEL), "--out", str(out2), "--ra-um", "-1"]) == 2
    assert "ra_um" in capsys.readouterr().err
