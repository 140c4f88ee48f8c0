"""Flank micro-geometry: crowning against the closed form of a parabolic gap on the slice (Winkler)
contact, the load centre under a symmetric crown and a lead slope, the classic tip-relief curve,
the misalignment input against the same lead slope, the model keys."""
import copy
import math

import numpy as np
import pytest

from reducer_fmu.excitation import micro_geometry as mg
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import parse_model
from reducer_fmu.model.units import RPM, UM

SPEED = 4400 * RPM


EXCITATION_TABLES = ("meta", "pair", "material", "lubricant", "surface", "friction", "operating", "numerics", "tables")


def flanks(model, pinion=None, gear=None, excitation_only=False, **file_values):
    """``model`` with these modification tables on both flanks (file units; None: perfect flanks) and other overrides;
    ``excitation_only``: without the structural tables (whose gear blanks a changed pair may not fit)."""
    raw = copy.deepcopy(model.raw)
    if excitation_only:
        raw = {k: v for k, v in raw.items() if k in EXCITATION_TABLES}
    coast = raw["surface"].get("coast") or {}
    for member, mod in (("pinion", pinion), ("gear", gear)):
        raw["surface"][member].pop("modification", None)
        if isinstance(coast.get(member), dict):  # the coast flank then carries these, mirrored
            coast[member].pop("modification", None)
        if mod:
            raw["surface"][member]["modification"] = dict(mod)
    for dotted, v in file_values.items():
        *tables, key = dotted.split(".")
        node = raw
        for t in tables:
            node = node.setdefault(t, {})
        node[key] = v
    return parse_model(raw, model.source + " (test)")


@pytest.fixture(scope="module")
def spur(model):
    """A spur pair of the default geometry, no waviness, fine slices: each pair's slices all sit at one
    path position, so the stiffness per unit face width is uniform across the face at every position."""
    return flanks(model, excitation_only=True, **{"pair.helix_angle_deg": 0.0, "surface.pinion.waviness_pp_um": 0.0,
                            "numerics.slices": 400, "numerics.positions_per_mesh_cycle": 16})


def crowned_approach(load, km, crown):
    """Closed form: approach x carrying ``load`` on a uniform Winkler strip (total stiffness km over the face)
    with the gap C (2 zeta / b)^2. Partial contact (x < C): P = km (2/3) x^1.5 / sqrt(C); full: x = P/km + C/3."""
    x = (1.5 * load * math.sqrt(crown) / km) ** (2.0 / 3.0)
    return np.where(x < crown, x, load / km + crown / 3.0)


@pytest.mark.parametrize("torque", [25.0, 150.0])  # partial contact, then the whole face loaded
def test_crowned_ste_matches_the_closed_form_of_a_parabolic_gap(spur, torque):
    crown = 10 * UM
    ctx = excitation.mesh_context(flanks(spur, pinion={"lead_crowning_um": crown / UM}))
    st = excitation.operating_state(ctx, torque, SPEED)
    load = torque / ctx.g.rb1
    expected = crowned_approach(load, st["km"], crown)
    partial = expected < crown
    assert partial.all() if torque == 25.0 else not partial.any()
    # 400 midpoint slices of a load that vanishes linearly at the contact edge: O(1/n^2), 1e-4 is ~10x that
    np.testing.assert_allclose(st["ste"], expected, rtol=1e-4)
    perfect = excitation.operating_state(excitation.mesh_context(spur), torque, SPEED)
    assert np.all(st["ste"] > perfect["ste"])


def test_symmetric_crown_keeps_the_load_centre_mid_face_and_a_lead_slope_moves_it(spur):
    crown, slope, torque = 20 * UM, 4 * UM, 10.0
    ctx = excitation.mesh_context(flanks(spur, pinion={"lead_crowning_um": crown / UM}))
    st = excitation.operating_state(ctx, torque, SPEED)
    force = torque / (ctx.g.rb1 * math.cos(ctx.g.beta_b))
    assert np.max(np.abs(st["lc_face"])) / force < 1e-9 * ctx.g.b
    # the gap C (2 zeta/b)^2 + f zeta/b is the same parabola with its vertex at zeta0 = -f b / (8 C): a contact
    # patch clear of the face ends is symmetric about it, so the load centre sits there
    tilted = excitation.mesh_context(flanks(spur, pinion={"lead_crowning_um": crown / UM},
                                            gear={"lead_slope_um": slope / UM}))
    st = excitation.operating_state(tilted, torque, SPEED)
    x = st["ste"]
    zeta0 = -slope * ctx.g.b / (8 * crown)
    half_width = 0.5 * ctx.g.b * np.sqrt((x + crown * (2 * zeta0 / ctx.g.b) ** 2) / crown)
    assert np.all(abs(zeta0) + half_width < 0.5 * ctx.g.b)  # clear of the face ends
    np.testing.assert_allclose(st["lc_face"] / force, zeta0, rtol=2e-3)


def test_lead_slope_on_a_fully_loaded_face_moves_the_load_centre_by_the_linear_law(spur):
    # uncrowned, every slice loaded: p(zeta) = k'(x - f zeta / b), centroid = -km f b / (12 P)
    slope, torque = 2 * UM, 150.0
    ctx = excitation.mesh_context(flanks(spur, pinion={"lead_slope_um": slope / UM}))
    st = excitation.operating_state(ctx, torque, SPEED)
    load = torque / ctx.g.rb1
    assert np.all(st["loads"][ctx.in_contact] > 0)
    centroid = st["lc_face"] * math.cos(ctx.g.beta_b) / load
    np.testing.assert_allclose(centroid, -st["km"] * slope * ctx.g.b / (12 * load), rtol=1e-4)


def relieved(model, amount_um, fraction=0.3):
    """Linear tip relief of ``amount_um`` over the last ``fraction`` of both members' active profiles."""
    g = excitation.pair_geometry(model.pair)
    mods = []
    for member, rb in ((1, g.rb1), (2, g.rb2)):
        lo, hi = mg.active_roll_range(g, member)
        diameter = 2 * math.hypot(rb, hi - fraction * (hi - lo))
        mods.append({"tip_relief_um": amount_um, "tip_relief_start_diameter_mm": diameter * 1e3})
    return flanks(model, *mods)


def test_tip_relief_lowers_the_ste_at_its_design_torque_and_raises_it_off_design(model):
    # the classic curve (e.g. Munro's Harris map): a relief close to the mesh deflection at the design torque
    # (~6 um at 50 N.m here) smooths the entry and exit of the teeth there; at light load the relieved tips
    # never touch and the relief itself is the transmission error
    perfect = flanks(model, **{"surface.pinion.waviness_pp_um": 0.0})
    ctx0, ctx1 = excitation.mesh_context(perfect), excitation.mesh_context(relieved(perfect, 8.0))

    def pp(ctx, torque):
        return np.ptp(excitation.operating_state(ctx, torque, SPEED)["ste"])

    assert pp(ctx1, 50.0) < 0.5 * pp(ctx0, 50.0)
    assert pp(ctx1, 10.0) > 2.0 * pp(ctx0, 10.0)
    # and above the design torque the benefit fades: the relieved pair approaches the perfect one
    assert pp(ctx1, 300.0) / pp(ctx0, 300.0) > pp(ctx1, 50.0) / pp(ctx0, 50.0)


def test_relief_shapes_amounts_and_starts(geometry):
    class Mod:
        profile_crowning = profile_slope = root_relief = lead_crowning = lead_slope = end_relief = 0.0
        tip_relief, tip_relief_shape = 4 * UM, "parabolic"
        root_relief_start_diameter = None

    g = geometry
    lo, hi = mg.active_roll_range(g, 1)
    r0 = 0.5 * (lo + hi)
    Mod.tip_relief_start_diameter = 2 * math.hypot(g.rb1, r0)
    rho = np.array([lo, r0, 0.5 * (r0 + hi), hi])
    np.testing.assert_allclose(mg.profile_removal(g, rho, Mod, 1), [0, 0, 1 * UM, 4 * UM], atol=1e-15)
    Mod.tip_relief_shape = "linear"
    np.testing.assert_allclose(mg.profile_removal(g, rho, Mod, 1), [0, 0, 2 * UM, 4 * UM], atol=1e-15)
    Mod.tip_relief = 0.0
    Mod.profile_crowning, Mod.profile_slope = 3 * UM, 2 * UM
    np.testing.assert_allclose(mg.profile_removal(g, rho, Mod, 1), [3 * UM - 1 * UM, 0, 0.75 * UM + 0.5 * UM,
                                                                    3 * UM + 1 * UM], atol=1e-15)
    Mod.lead_crowning, Mod.lead_slope, Mod.end_relief, Mod.end_relief_length = 3 * UM, 2 * UM, 5 * UM, 0.25 * g.b
    Mod.end_relief_shape = "linear"
    z = np.array([0.0, 0.125, 0.5, 1.0]) * g.b
    # crowning 3, 1.6875, 0, 3; slope -1, -0.75, 0, +1; end relief 5, 2.5, 0, 5 (um)
    np.testing.assert_allclose(mg.lead_removal(g, z, Mod), np.array([7, 3.4375, 0, 9]) * UM, atol=1e-15)
    Mod.tip_relief, Mod.tip_relief_start_diameter = 1 * UM, 2 * g.rb1
    with pytest.raises(ValueError, match=r"tip_relief_start_diameter_mm: must lie inside the active profile"):
        mg.profile_removal(g, rho, Mod, 1)


def test_misalignment_is_the_same_lead_slope_per_torque(model):
    f, torques, speeds = 5.0, [25.0, 100.0], [SPEED]
    base = flanks(model, pinion={"lead_crowning_um": 3.0})
    sloped = flanks(model, pinion={"lead_crowning_um": 3.0, "lead_slope_um": f})
    ref = excitation.build_tables(sloped, torques, speeds, coast=False)
    both = excitation.build_tables(base, torques, speeds, coast=False, misalignment_um=[f, f])
    one = excitation.build_tables(base, torques, speeds, coast=False, misalignment_um=[0.0, f])
    none = excitation.build_tables(base, torques, speeds, coast=False)
    for name in ("ste", "km_loaded", "lc_face", "lc_path", "friction_tilt", "contact_loss_fraction"):
        np.testing.assert_allclose(both[name], ref[name], rtol=1e-12, atol=1e-18, err_msg=name)
        np.testing.assert_allclose(one[name][..., 1, :], ref[name][..., 1, :], rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(one[name][..., 0, :], none[name][..., 0, :], rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(one["misalignment_um"], [0.0, f])
    assert "misalignment_um" not in none
    # positive opens the face end that enters contact last: the load centre moves towards the other
    assert np.all(both["lc_face"].mean(axis=0) < none["lc_face"].mean(axis=0))
    at = excitation.build_tables_at(base, 100.0, SPEED, misalignment_um=[0.0] * 6 + [f])
    assert np.isfinite(at["ste"]).any()
    with pytest.raises(ValueError, match="one finite value .* per table torque"):
        excitation.build_tables(base, torques, speeds, coast=False, misalignment_um=[f])


def test_modification_keys(model):
    with pytest.raises(ModelError, match=r"\[surface.pinion.modification\].tip_relief_start_diameter_mm: needed"):
        flanks(model, pinion={"tip_relief_um": 3.0})
    with pytest.raises(ModelError, match=r"\[surface.gear.modification\].end_relief_length_mm: must be below"):
        flanks(model, gear={"end_relief_um": 3.0, "end_relief_length_mm": 10.0})
    with pytest.raises(ModelError, match=r"lead_crowning_um"):
        flanks(model, pinion={"lead_crowning_um": -1.0})
    with pytest.raises(ModelError, match=r"crowning_lead"):
        flanks(model, pinion={"crowning_lead": 1.0})
    assert model.surface.pinion.modification.lead_crowning > 0  # the default model's flanks are modified


def test_study_model_keeps_perfect_flanks(study_model):
    assert not mg.is_modified(study_model.surface)


def test_micro_geometry_amounts_are_doe_factors_that_reach_the_contact(model, study_model):
    # --factor pinion_lead_crowning_um=0:8 -> FMU parameter pinion_lead_crowning (m) -> the model key -> eps
    from types import SimpleNamespace

    from harness.doe import metrics, worker
    from harness.doe.design import resolve_factors
    from harness.doe.study import factor_aliases
    from reducer_fmu.fmu import configuration, variables as iface
    from reducer_fmu.model.schema import with_overrides

    for m in (model, study_model):  # the study model has no modification table: its amounts start at 0
        params = {p.name: "Real" for p in iface.parameters_for(m) if not (p.integer or p.boolean)}
        f = resolve_factors(["pinion_lead_crowning_um=0:8", "gear_lead_slope_um=-5:5"], params, factor_aliases(m),
                            base={})
        assert [(x.parameter, x.scale) for x in f] == [("pinion_lead_crowning", UM), ("gear_lead_slope", UM)]
        point = {"run_id": "a", "pinion_lead_crowning_um": 6.0, "gear_lead_slope_um": -2.0}
        spec = worker.build_specs(f, [point], 4400.0, 50.0, metrics.SamplingPlan(1e-4, 3, 4, 1, 1, 4), ("dte",))[0]
        values = dict(spec.parameters)
        assert values["pinion_lead_crowning"] == pytest.approx(6 * UM, rel=1e-15)
        ps = iface.parameters_for(m)
        defaults = {p.name: iface.parameter_default(p, m) for p in ps}
        slave = SimpleNamespace(**{**defaults, **values})
        overrides, changed = configuration.parameter_overrides(slave, ps, defaults)
        assert overrides == {"surface.pinion.modification.lead_crowning_um": 6.0,
                             "surface.gear.modification.lead_slope_um": -2.0}, changed
        varied = with_overrides(m, **overrides)
        assert varied.surface.pinion.modification.lead_crowning == pytest.approx(6 * UM)
        g = excitation.pair_geometry(varied.pair)
        grid = excitation.contact_grid(g, np.zeros(1), 4)
        change = mg.mesh_removal(g, grid, varied.surface) - mg.mesh_removal(g, grid, m.surface)
        z = grid.z - 0.5 * g.b
        np.testing.assert_allclose(change, np.broadcast_to(
            (6 * UM - getattr(m.surface.pinion.modification, "lead_crowning", 0.0)) * (2 * z / g.b) ** 2
            - 2 * UM * z / g.b, change.shape), atol=1e-18)


def test_coast_flank_carries_the_mirror_image_of_the_drive_modifications(model):
    # the same modification on both flanks (no [surface.coast]): the toothing is invariant under the half turn
    # that maps the drive flanks onto the coast flanks, so coast at phi_m - phi = drive at phi (dry), lc_face
    # reversed (docs/excitation.md section 9), here with asymmetric lead and profile modifications
    from reducer_fmu.excitation import coast_flank
    from reducer_fmu.model.schema import coast_surface

    m = flanks(model, pinion={"lead_crowning_um": 2.0, "lead_slope_um": 3.0, "tip_relief_um": 4.0,
                              "tip_relief_start_diameter_mm": 48.5, "tip_relief_shape": "parabolic"},
               gear={"profile_slope_um": -2.0, "root_relief_um": 3.0, "root_relief_start_diameter_mm": 126.0,
                     "end_relief_um": 3.0, "end_relief_length_mm": 3.0})
    g = excitation.pair_geometry(m.pair)
    phi = np.linspace(0.0, 2 * np.pi, 499, endpoint=False) + 0.0123
    d_grid = excitation.contact_grid(g, phi, m.numerics.slices)
    c_grid = coast_flank.coast_grid(g, coast_flank.mirror_angle(g) - phi, m.numerics.slices)
    surf = coast_surface(m.surface)
    ctx = excitation.context_from_grid(m, g, d_grid, 2 * np.pi, mg.flank_separation(g, d_grid, m.surface))
    coast = excitation.context_from_grid(m, g, c_grid, 2 * np.pi, mg.flank_separation(g, c_grid, surf, coast=True),
                                         flank="coast", surface=surf)
    for torque in (15.0, 60.0):
        d = excitation.operating_state(ctx, torque, SPEED, with_friction=False)
        c = excitation.operating_state(coast, torque, SPEED, with_friction=False)
        for name in ("km_loaded", "ste", "lc_path"):
            np.testing.assert_allclose(c[name], d[name], rtol=1e-12, atol=1e-12 * np.abs(d[name]).max())
        np.testing.assert_allclose(c["lc_face"], -d["lc_face"], atol=1e-12 * np.abs(d["lc_face"]).max())
    assert d["opened"].any()  # the reliefs open contacts: the mapping holds through them
    # read at the drive flank's own face coordinate instead, the coast flank would differ
    wrong = excitation.context_from_grid(m, g, c_grid, 2 * np.pi, mg.flank_separation(g, c_grid, surf),
                                         flank="coast", surface=surf)
    w = excitation.operating_state(wrong, 60.0, SPEED, with_friction=False)
    assert np.max(np.abs(w["ste"] - d["ste"])) > 0.05 * np.ptp(d["ste"])


@pytest.mark.slow
def test_fmu_takes_a_crowning_parameter_and_recomputes_its_tables(fmu_path, tmp_path, default_model, default_modes,
                                                                   default_tables):
    # the DOE factor's path through the pythonfmu FMU: the parameter -> tables recomputed at the operating point
    # (as a DOE at a fixed point runs it; the whole grid's recomputation: test_fmu_parameters) -> the in-process model
    import json

    from reducer_fmu.dynamics import forced_response as dynamics
    from reducer_fmu.model.schema import with_overrides

    from fmu_helpers import H, PARAMETER_RUN, rel_diff, run_script

    speed, n = 3000 * RPM, 200
    spec = {"crowned": {"params": {"pinion_lead_crowning": 8e-6, "operating_point_tables": True},
                        "speed": [speed] * n, "torque": [50.0] * n}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    info = json.loads(run_script(PARAMETER_RUN, fmu_path, tmp_path / "p.npz", tmp_path / "spec.json"))
    got = dict(np.load(tmp_path / "p.npz"))["crowned"]
    assert info["crowned"]["init_status"] == 0, info["crowned"]["messages"]
    log = "\n".join(m for _, m in info["crowned"]["messages"])
    assert "excitation tables: recomputed at the operating point" in log and "pinion_lead_crowning" in log, log
    m = with_overrides(default_model, **{"surface.pinion.modification.lead_crowning_um": 8.0})
    from reducer_fmu.structure import loaded_tables  # as the FMU recomputes them: at the misalignment

    # the surface errors enter neither the structure and its modes nor its static misalignment: the
    # default model's (the session's), as the FMU takes them (its bundled tables' misalignment)
    st, modes = default_modes["structure"], default_modes["modes"]
    misalignments = {k: default_tables[k] for k in ("misalignment_um", "coast_misalignment_um")}
    dm = dynamics.build_dynamic_model(m, loaded_tables.build_tables_at(m, 50.0, speed, structure=st, **misalignments),
                                      structure=st, modes=modes)
    _, y, _ = dynamics.simulate(dm, spec["crowned"]["speed"], spec["crowned"]["torque"], H)
    assert rel_diff(got[:, :-1], y) <= 1e-12


def test_each_member_s_tip_relief_sits_at_its_own_end_of_the_path(model):
    # s_end is the pinion's tip (recess), s_start the gear's (approach): each relief's full amount appears there
    from types import SimpleNamespace

    m = flanks(model, pinion={"tip_relief_um": 3.0, "tip_relief_start_diameter_mm": 48.18},
               gear={"tip_relief_um": 5.0, "tip_relief_start_diameter_mm": 128.17, "lead_crowning_um": 4.0})
    g = excitation.pair_geometry(m.pair)
    grid = SimpleNamespace(s=np.array([[[g.s_start, 0.0, g.s_end]]]), z=np.array([0.5, 1.0, 0.0]) * g.b)
    np.testing.assert_allclose(mg.mesh_removal(g, grid, m.surface), [[[5 * UM, 4 * UM, 3 * UM + 4 * UM]]],
                               atol=1e-15)
