"""Excitation channels beyond the TE (issue 10): load centre, sliding friction, their generalised
forces, superposition, the single-channel limit, and the friction glue of the tables.

References independent of the code under test: the contact points and forces are rebuilt here
from the structure's node positions and mesh vector with plain cross products; the centroid
path comes from a direct integration over a fine contact grid; the sliding loss from its
definition with the friction law evaluated at every contact.
"""
import math

import numpy as np
import pytest

from reducer_fmu.dynamics import channel_response, forced_response as dynamics, mesh_forces
from reducer_fmu.excitation.micro_geometry import perfect_flanks
from reducer_fmu.excitation import tables as excitation, friction
from reducer_fmu.excitation import slice_stiffness
from reducer_fmu.model.schema import with_overrides
from reducer_fmu.model.units import RPM
from reducer_fmu.structure.assembly import build_structure

from conftest import aligned_flanks


@pytest.fixture(scope="session")  # as conftest's: its session fixtures (geometry) take it here
def model(model):
    """The default model's flanks as the contact sees them in the reducer (conftest.aligned_flanks)."""
    return aligned_flanks(model)

T, W = 50.0, 4400 * RPM


@pytest.fixture(scope="module")
def ctx(model):
    return excitation.mesh_context(model)


@pytest.fixture(scope="module")
def op(ctx):
    return excitation.operating_state(ctx, T, W)


@pytest.fixture(scope="module")
def structure(model):
    return build_structure(model)


def _frame_from_structure(st, g):
    """Contact normal, line of action, pitch point and centres from the assembled structure alone."""
    n = st.mesh.V[:3]
    o1, o2 = st.coordinates[st.pinion_node], st.coordinates[st.gear_node]
    e_c = (o2 - o1) / np.linalg.norm(o2 - o1)
    p = o1 + g.a * g.z1 / (g.z1 + g.z2) * e_c
    n_t = np.array([n[0], n[1], 0.0]) / math.hypot(n[0], n[1])
    h = -1.0 if n[2] < 0 else 1.0
    return n, n_t, p, o1, o2, h


def _contact_wrench(st, g, s, zeta, normal, friction_on_pinion):
    """Generalised force (12,) of contact forces placed at the contact points, by cross products.

    Normal load on the gear along +n (on the pinion -n); friction on the pinion along the
    in-plane unit vector perpendicular to n_t (the profile tangent at the contact,
    e_r = n_t x e_z), on the gear opposite. Contact point: pitch point + s along the line of
    action + the face position along the axis, the axial direction chosen so the contact line is
    perpendicular to n (the factor h).
    """
    n, n_t, p, o1, o2, h = _frame_from_structure(st, g)
    e_r = np.cross(n_t, [0.0, 0.0, 1.0])
    x = p + s[:, None] * n_t + h * zeta[:, None] * np.array([0.0, 0.0, 1.0])
    f1 = -normal[:, None] * n + friction_on_pinion[:, None] * e_r
    return np.concatenate([f1.sum(0), np.cross(x - o1, f1).sum(0), -f1.sum(0), np.cross(x - o2, -f1).sum(0)])


def _column_wrench(state, fr, index, channel):
    """Sum of one channel's columns, full values (not fluctuations) times their vectors, at one angle."""
    total = np.zeros(12)
    for col in mesh_forces.columns(state, fr):
        if col.channel == channel:
            total = total + float(col.u[index]) * col.vector
    return total


def _state_tables(st_dict):
    return {k: st_dict[k] for k in excitation.CHANNEL_TABLES}


# ----------------------------------------------------------------- geometry of the frame
def test_contact_lines_lie_in_the_plane_of_action_perpendicular_to_the_normal(model, structure, ctx):
    fr = mesh_forces.frame(ctx.g, model.structure.mounting_angle, model.structure.pinion_hand)
    n, n_t, p, *_ = _frame_from_structure(structure, ctx.g)
    np.testing.assert_allclose(fr.n, n, atol=1e-15)
    np.testing.assert_allclose(fr.n_t, n_t, atol=1e-15)
    # along one contact line of the grid (fixed angle, pair), s falls by tan(beta_b) per unit zeta
    s = ctx.grid.s[5, 1, :]
    x = fr.contact_point(s, ctx.grid.z - 0.5 * ctx.g.b)
    d = np.diff(x, axis=0)
    assert np.max(np.abs(d @ fr.n)) < 1e-15
    # T1 - O1 = rb1 e_r: the pinion's base circle touches the line of action on the e_r side
    t1 = p - ctx.g.rb1 * math.tan(ctx.g.alpha_wt) * n_t
    np.testing.assert_allclose(t1 - fr.pinion_centre, ctx.g.rb1 * fr.e_r, atol=1e-15)


# ----------------------------------------------------------------- load centre
def test_spur_pair_has_no_axial_shift(model):
    spur = with_overrides(perfect_flanks(model), **{"pair.helix_angle_deg": 0.0, "surface.pinion.waviness_pp_um": 0.0,
                                    **{f"gear_blanks.pinion.{k}": 36.0 for k in (
                                        "rim_inner_diameter_mm", "hub_outer_diameter_mm", "bore_diameter_mm")},
                                    "gear_blanks.gear.rim_inner_diameter_mm": 100.0})
    c = excitation.mesh_context(spur)
    st = excitation.operating_state(c, T, W)
    fn_total = T / c.g.rb1
    # the load is uniform across the face: its centroid stays in the middle, exactly (rounding)
    assert np.max(np.abs(st["lc_face"])) < 1e-12 * fn_total * c.g.b
    assert np.max(np.abs(st["friction_tilt"])) < 1e-12 * fn_total * c.g.b
    # and the centroid moves along the path, which for a spur normal gives no moment either
    assert np.ptp(st["lc_path"]) > 1e-4 * fn_total * c.g.pbt
    fr = mesh_forces.frame(c.g, spur.structure.mounting_angle, spur.structure.pinion_hand)
    lc = next(col for col in mesh_forces.columns(_state_tables(st), fr) if col.channel == "load_centre")
    assert np.max(np.abs(lc.u)) < 1e-12 * fn_total * c.g.b
    assert fr.n[2] == 0.0  # no axial force component either


def test_load_centre_moment_is_force_times_offset(model, structure, ctx, op):
    g = ctx.g
    fr = mesh_forces.frame(g, model.structure.mounting_angle, model.structure.pinion_hand)
    n, n_t, p, o1, o2, h = _frame_from_structure(structure, g)
    fn = op["loads"] / math.cos(g.beta_b)
    total = fn.sum(axis=1)
    np.testing.assert_allclose(total, T / (g.rb1 * math.cos(g.beta_b)), rtol=1e-9)
    lc = next(col for col in mesh_forces.columns(_state_tables(op), fr) if col.channel == "load_centre")
    zeta = np.broadcast_to(ctx.zeta, fn.shape)
    for i in (0, 17, 400, 1000):
        on = ctx.in_contact[i]
        # the whole contact force placed at the contacts minus the same force at the pitch point
        at_contacts = _contact_wrench(structure, g, ctx.s_c[i][on], zeta[i][on], fn[i][on], np.zeros(on.sum()))
        at_pitch = _contact_wrench(structure, g, np.zeros(1), np.zeros(1), total[i:i + 1], np.zeros(1))
        expected = at_contacts - at_pitch
        # = the total force at the load centroid (force x offset)
        centroid = p + op["lc_path"][i] / total[i] * n_t + h * op["lc_face"][i] / total[i] * np.array([0, 0, 1.0])
        moment = np.cross(centroid - p, total[i] * n)
        np.testing.assert_allclose(expected[9:], moment, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(expected[3:6], -moment, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(float(lc.u[i]) * lc.vector, expected, rtol=1e-9, atol=1e-9 * np.abs(moment).max())
    # it has parts about both transverse axes and none about the shaft axis
    assert abs(moment[0]) > 0.1 * abs(moment[1]) and abs(moment[2]) < 1e-12 * np.abs(moment).max()


def _fine_grid_centroids(model, phi, n_points=4000):
    """Load centroid (z from the face end, s) of ideal dry teeth by direct integration.

    Every contact carries k(s) x, so the centroid is the stiffness centroid of the contact
    lines: ``n_points`` points across the face on every contact line, the single-slice
    stiffness (per unit width) evaluated at each point (the point grid's own error is about
    one point's load at the path ends, ~0.2 % of the centroid's swing here).
    """
    from reducer_fmu.excitation.geometry import pair_geometry

    g = pair_geometry(model.pair)
    z = (np.arange(n_points) + 0.5) * g.b / n_points
    n_pairs = int(math.ceil((g.path_length + g.helix_shift) / g.pbt)) + 2
    zc, sc = [], []
    for p in phi:
        k0 = math.floor(g.rb1 * p / g.pbt)
        s = g.s_start + g.rb1 * p - (k0 - np.arange(n_pairs))[:, None] * g.pbt - z[None, :] * math.tan(g.beta_b)
        k = slice_stiffness.slice_pair_stiffness(g, model.material, s, 1.0, n_quad=48)
        zc.append(np.sum(k * z) / np.sum(k))
        sc.append(np.sum(k * s) / np.sum(k))
    return np.array(zc), np.array(sc)


def test_centroid_path_and_tilting_moment_against_a_fine_contact_grid(model):
    ideal = with_overrides(perfect_flanks(model), **{"surface.pinion.waviness_pp_um": 0.0})
    c = excitation.mesh_context(ideal, positions_per_mesh_cycle=32)
    g = c.g
    total = T / (g.rb1 * math.cos(g.beta_b))
    zc, sc = _fine_grid_centroids(model, c.phi)
    assert np.ptp(zc) == pytest.approx(1.03e-3, rel=0.02)  # the measurement: 1.03 mm p-p
    errors = {}
    for n_slices in (20, 40):  # the tables' 40 slices, and half as many: the error must shrink
        cc = c if n_slices == 40 else excitation.mesh_context(
            with_overrides(ideal, **{"numerics.slices": n_slices}), positions_per_mesh_cycle=32)
        st = excitation.operating_state(cc, T, W, with_friction=False)
        errors[n_slices] = (np.max(np.abs(st["lc_face"] / total + 0.5 * g.b - zc)) / np.ptp(zc),
                            np.max(np.abs(st["lc_path"] / total - sc)) / np.ptp(sc))
    ez, es = errors[40]
    assert ez < 0.005 and es < 0.01, errors
    assert es < 0.5 * errors[20][1] and ez < 0.5 * errors[20][0], errors
    # tilting moment cos(beta_b) F (z_c - b/2): mesh-order amplitude within 1 %
    m_fine = math.cos(g.beta_b) * total * (zc - 0.5 * g.b)
    m_table = math.cos(g.beta_b) * st["lc_face"]
    a = lambda x: 2 * abs(np.fft.rfft(x)[1]) / len(x)  # noqa: E731 - one mesh cycle: order 23 is bin 1
    assert a(m_table) == pytest.approx(a(m_fine), rel=0.01)
    assert a(m_table) == pytest.approx(1.24, rel=0.02)  # the issue's ~1.2 N.m


# ----------------------------------------------------------------- friction
def test_friction_opposes_the_slip_and_reverses_at_the_pitch_point(model, structure, ctx, op):
    g = ctx.g
    n, n_t, p, o1, o2, h = _frame_from_structure(structure, g)
    e_z = np.array([0.0, 0.0, 1.0])
    w2 = W * g.z1 / g.z2
    for s in (-3e-3, -1e-4, 1e-4, 3e-3):
        x = p + s * n_t
        slip = np.cross(W * e_z, x - o1) - np.cross(-w2 * e_z, x - o2)  # pinion relative to gear
        assert abs(slip @ n) < 1e-12 and np.linalg.norm(slip) == pytest.approx((W + w2) * abs(s), rel=1e-12)
        col = mesh_forces.columns(_state_tables(op), mesh_forces.frame(g, model.structure.mounting_angle,
                                                                       model.structure.pinion_hand))[1]
        # one contact of unit mu F: the table's definition gives sign(s) along the force column
        force_on_pinion = math.copysign(1.0, s) * col.vector[:3]
        assert force_on_pinion @ slip < -0.999 * np.linalg.norm(slip)
    # in the tables: every contact's friction has the sign of s and vanishes at the pitch point
    mu_c = excitation.contact_friction(ctx, op["mu_path"])
    signed = mu_c * np.sign(ctx.s_c) * op["loads"]
    assert np.all(signed[ctx.s_c < 0] <= 0) and np.all(signed[ctx.s_c > 0] >= 0)
    near = ctx.in_contact & (np.abs(ctx.s_c) < 2e-5)
    far = ctx.in_contact & (np.abs(ctx.s_c) > 2e-3)
    if model.friction.model in ("xu2007", "regression"):
        assert mu_c[near].max() < 0.05 * mu_c[far].min()  # mu ~ |SR|: zero at the pitch point
    else:  # ISO/TR 14179-2's one mean value (the default): Coulomb-like, the force only reverses there
        assert model.friction.model == "iso14179_2"
        np.testing.assert_allclose(mu_c[far], mu_c[far].max(), rtol=1e-12)


def test_friction_work_per_cycle_equals_the_sliding_loss(model, structure, ctx, op):
    g = ctx.g
    w2 = W * g.z1 / g.z2
    rigid = np.zeros(12)
    rigid[5], rigid[11] = W, -w2  # the gear pair turning as a rigid train
    fr = mesh_forces.frame(g, model.structure.mounting_angle, model.structure.pinion_hand)
    cols = mesh_forces.columns(_state_tables(op), fr)
    power = sum(col.u * (col.vector @ rigid) for col in cols if col.channel == "friction")
    seconds = ctx.period / W
    work = -np.mean(power) * seconds
    assert work == pytest.approx(np.mean(op["power_loss"]) * seconds, rel=1e-6)
    np.testing.assert_allclose(-power, op["power_loss"], rtol=1e-9)
    # the same from the contact forces placed at the contact points (cross products)
    mu_c = excitation.contact_friction(ctx, op["mu_path"])
    fn = op["loads"] / math.cos(g.beta_b)
    zeta = np.broadcast_to(ctx.zeta, fn.shape)
    for i in (3, 700):
        on = ctx.in_contact[i]
        wr = _contact_wrench(structure, g, ctx.s_c[i][on], zeta[i][on], np.zeros(on.sum()),
                             (mu_c * fn * np.sign(ctx.s_c))[i][on])
        np.testing.assert_allclose(wr, _column_wrench(_state_tables(op), fr, i, "friction"),
                                   rtol=1e-9, atol=1e-12 * np.abs(wr).max())
        assert -(wr @ rigid) == pytest.approx(op["power_loss"][i], rel=1e-9)


def test_zero_mu_gives_zero_friction_force(model):
    dry = with_overrides(model, **{"friction.model": "constant", "friction.constant_mu": 0.0})
    c = excitation.mesh_context(dry, positions_per_mesh_cycle=16)
    st = excitation.operating_state(c, T, W)
    for k in ("friction_force", "friction_arm", "friction_tilt", "power_loss"):
        assert np.all(st[k] == 0.0), k
    assert np.ptp(st["lc_face"]) > 0  # the load centre is not friction


# ------------------------------------------------- the friction glue of the tables (mutants)
def test_tables_use_mu_at_the_mean_load_per_length(model, ctx, op):
    g = ctx.g
    # mean contact-line length from the grid itself: in-contact share of every slice's line
    length = (ctx.grid.weight.sum(axis=(1, 2)) * ctx.grid.width / math.cos(g.beta_b)).mean()
    assert length == pytest.approx(g.b * g.eps_alpha / math.cos(g.beta_b), rel=1e-3)
    w = (T / (g.rb1 * math.cos(g.beta_b))) / length  # normal force over that length
    expected = friction.friction_coefficient(model.friction, model.lubricant, model.material, model.surface.ra,
                                             ctx.s_path, g, W, w)
    np.testing.assert_allclose(op["mu_path"], expected, rtol=2e-3)
    exact = friction.friction_coefficient(model.friction, model.lubricant, model.material, model.surface.ra,
                                          ctx.s_path, g, W, friction.load_per_length(
                                              friction.normal_force(g, T), friction.mean_contact_length(g)))
    np.testing.assert_allclose(op["mu_path"], exact, rtol=1e-12)


def test_sliding_loss_rebuilt_from_the_contact_loads(model, ctx, op):
    g = ctx.g
    on = ctx.in_contact
    s = np.clip(ctx.s_c, g.s_start, g.s_end)  # partial slices: their centre may lie off the path
    w = friction.load_per_length(friction.normal_force(g, T), friction.mean_contact_length(g))
    mu = friction.friction_coefficient(model.friction, model.lubricant, model.material, model.surface.ra,
                                       s[on], g, W, w)
    vs = friction.kinematics(g, ctx.s_c[on], W)["vs"]
    per_contact = np.zeros(on.shape)
    per_contact[on] = mu * (op["loads"][on] / math.cos(g.beta_b)) * np.abs(vs)  # mu F_n |v_s|
    loss = per_contact.sum(axis=1)
    np.testing.assert_allclose(op["power_loss"], loss, rtol=3e-3)
    assert np.mean(op["power_loss"]) == pytest.approx(np.mean(loss), rel=1e-4)


# ----------------------------------------------------------------- channels in the dynamics
@pytest.fixture(scope="module")
def small_tables(model):
    return excitation.build_tables(model, torques=[25.0, 50.0, 100.0], speeds=[2000 * RPM, 4000 * RPM, 6000 * RPM])


def test_channels_superpose_linearly(model, small_tables, structure):
    dm = dynamics.build_dynamic_model(model, small_tables, structure=structure, mesh_model="linear")
    assert dm.channel_names == ("te", "load_centre", "friction") and dm.n_x == 4
    speed = np.linspace(2500, 5500, 600) * RPM
    torque = np.linspace(40.0, 80.0, 600)
    _, y, _ = dynamics.simulate(dm, speed, torque, 5e-5)
    parts = channel_response.simulate_channels(dm, speed, torque, 5e-5)  # one pass, one state per channel
    scale = np.abs(y[:, :12]).max()
    assert np.max(np.abs(sum(parts.values()) - y[:, :12])) < 1e-12 * scale
    alone = {c: dynamics.simulate(channel_response.only_channel(dm, c), speed, torque, 5e-5)[1]
             for c in dm.channel_names}
    for name, p in parts.items():  # each channel contributes, and is the channel simulated alone
        assert np.abs(p).max() > 1e-3 * scale, name
        assert np.max(np.abs(alone[name][:, :12] - p)) < 1e-12 * scale, name
    # the mesh approach superposes too (dte = mean STE + approach / cos(beta_b))
    dte = dm.output_names.index("dte")  # after the model's acceleration outputs (seats, sensors)
    held = np.concatenate([[0], np.arange(len(speed))])  # row i holds the inputs of step i - 1
    mean = np.array([dynamics.mean_ste(dm, torque[k], speed[k]) for k in held])
    dyn = sum(a[:, dte] - mean for a in alone.values())
    assert np.max(np.abs(dyn - (y[:, dte] - mean))) < 1e-9 * np.abs(y[:, dte] - mean).max()
    # scaling one channel's table scales its response
    scaled = dict(small_tables, friction_force=2 * small_tables["friction_force"],
                  friction_arm=2 * small_tables["friction_arm"], friction_tilt=2 * small_tables["friction_tilt"])
    d2 = dynamics.build_dynamic_model(model, scaled, structure=structure, channels=("friction",), mesh_model="linear")
    _, y2, _ = dynamics.simulate(d2, speed, torque, 5e-5)
    np.testing.assert_allclose(y2[:, :12], 2 * parts["friction"], rtol=0, atol=1e-12 * scale)


def test_extra_channels_off_give_the_single_channel_model_bit_for_bit(model, small_tables, structure):
    full = small_tables  # every channel's tables
    te_only = excitation.build_tables(model, torques=full["torque"], speeds=full["speed"], channels=False)
    assert not any(k in te_only for k in excitation.CHANNEL_TABLES)
    off = with_overrides(model, **{"channels.load_centre": False, "channels.friction": False})
    a = dynamics.build_dynamic_model(off, full, structure=structure, mesh_model="linear")
    b = dynamics.build_dynamic_model(model, te_only, structure=structure, channels=("te",), mesh_model="linear")
    assert a.n_x == b.n_x == 0
    pa, pb = dynamics.propagator(a, 5e-5), dynamics.propagator(b, 5e-5)
    assert np.array_equal(pa.H, pb.H)
    speed = np.linspace(1000, 5000, 400) * RPM
    ya, yb = dynamics.simulate(a, speed, 60.0, 5e-5)[1], dynamics.simulate(b, speed, 60.0, 5e-5)[1]
    assert np.array_equal(ya, yb)
    with pytest.raises(ValueError, match="no arrays for them"):
        dynamics.build_dynamic_model(model, te_only, structure=structure, mesh_model="linear")
    with pytest.raises(ValueError, match="unknown excitation channel"):
        dynamics.build_dynamic_model(model, full, structure=structure, channels=("te", "rattle"), mesh_model="linear")


def test_te_channel_off_leaves_the_mesh_force_static(model, small_tables, structure):
    d = dynamics.build_dynamic_model(model, small_tables, structure=structure, channels=("load_centre",), mesh_model="linear")
    _, y, _ = dynamics.simulate(d, np.full(300, 3000 * RPM), 50.0, 5e-5)
    assert np.abs(y[:, :12]).max() > 0  # the moment still shakes the housing
    ste = y[:, d.output_names.index("ste")]
    assert np.ptp(ste) > 0  # the STE output is still the table's


def test_channel_columns_describe_the_step_completely(model, small_tables, structure):
    # C1: a step written only against DynamicModel.channel_columns (what a native core reads),
    # exact FOH sub-step by sub-step, reproduces dynamics.step's accelerations, DTE and mesh force
    from reducer_fmu.dynamics.integrators import exact_coefficients, exact_step

    dm = dynamics.build_dynamic_model(model, small_tables, structure=structure, mesh_model="linear")
    cols = dm.channel_columns
    assert [c.channel for c in cols] == ["te", "load_centre", "friction", "friction", "friction"]
    h, speed, torque = 5e-5, 3500 * RPM, 70.0
    prop = dynamics.propagator(dm, h)
    state = dynamics.initial_state(dm, speed, torque, angle=0.4)
    rows, w = dynamics._columns(dm, torque, speed)
    n_angle = cols[0].table.shape[1]

    def u_at(col, angle):  # periodic-linear in angle, bilinear in (torque, speed)
        a = (angle % dm.period) / dm.d_angle
        i = int(a)
        v = w @ col.table[rows][:, [i % n_angle, (i + 1) % n_angle]]
        return v[0] + (a - i) * (v[1] - v[0])

    c = exact_coefficients(dm.omega, dm.zeta, h / prop.m, hold="foh")
    x = state[2:].reshape(2, -1)
    phi = state[0]
    for j in range(prop.m):
        a0, a1 = phi + j * speed * h / prop.m, phi + (j + 1) * speed * h / prop.m
        f0 = sum(col.switch * dm.excitation_gain * col.gamma * u_at(col, a0) for col in cols)
        f1 = sum(col.switch * dm.excitation_gain * col.gamma * u_at(col, a1) for col in cols)
        x = exact_step(c, x, f0, f1)
    end = phi + speed * h
    u_end = [col.switch * dm.excitation_gain * u_at(col, end) for col in cols]
    eta, eta_d = x
    force = sum(u * col.gamma for u, col in zip(u_end, cols))
    acc = dm.phi_out @ (force - 2 * dm.zeta * dm.omega * eta_d - dm.omega**2 * eta)
    approach = dm.v_modes @ eta + sum(u * col.approach for u, col in zip(u_end, cols))
    mean = dynamics.mean_ste(dm, torque, speed)
    mesh_force = (torque / (dm.rb1 * dm.cos_beta_b) + dm.k_n * approach + dm.c_n * (dm.v_modes @ eta_d)
                  + sum(u * col.mesh_force for u, col in zip(u_end, cols)))
    _, y = dynamics.step(dm, prop, state, speed, torque)
    na = dm.n_acc  # the seats' rows, then the model's sensors' (C1)
    np.testing.assert_allclose(y[:na], acc, rtol=0, atol=1e-9 * np.abs(acc).max())
    assert y[na] == pytest.approx(mean + approach / dm.cos_beta_b, rel=1e-12)
    assert y[na + 1] == pytest.approx(mesh_force, rel=1e-12)
    assert y[na + 5] == pytest.approx(mean + sum(u * col.ste for u, col in zip(u_end, cols)), rel=1e-12)


def test_steady_state_channel_shares_add_up_to_the_steady_state(model, small_tables, structure):
    # the run-up report's default shares: each channel's steady-state response, summed as complex
    # coefficients; every channel together is the run-up's steady-state reference itself
    from harness.runup import channel_shares
    from reducer_fmu.dynamics.steady_state import steady_state_orders

    dm = dynamics.build_dynamic_model(model, small_tables, structure=structure, mesh_model="linear")
    rpm = np.linspace(2500.0, 5500.0, 31)
    orders = [23.0, 46.0, 70.0]
    ana = channel_shares.steady_channels(dm, orders, rpm, 50.0, "rms", 2e-5)
    from harness.runup.ramp import CHANNELS

    total = steady_state_orders(dm, orders, rpm * RPM, 50.0, scaling="rms", step_size=2e-5,
                                outputs=CHANNELS).amplitude  # the shares are of the 12 seat channels
    every = ana["cuts"]["te+load_centre+friction"]
    assert np.max(np.abs(every - total)) < 1e-12 * total.max()
    assert np.all(ana["cuts"]["te"] == ana["alone"]["te"])
    # the channels alone do not add as magnitudes (phases), but never exceed their sum
    assert np.all(every <= sum(ana["alone"].values()) * (1 + 1e-12))
    assert list(ana["cuts"]) == ["te", "te+load_centre", "te+load_centre+friction"] and not ana["flagged"].any()


def test_operating_point_tables_carry_every_channel_and_the_validity_flags(model, small_tables, structure):
    # the DOE's tables per run (issue 9, excitation.build_tables_at) hold the same channel and
    # validity arrays as the full tables at the columns the operating point reads, so the
    # dynamic model with every channel on steps to the same outputs bit for bit
    small = with_overrides(model, **{"tables.torque_nm": [25.0, 50.0, 100.0],
                                     "tables.speed_rpm": [2000.0, 4000.0, 6000.0]})
    at = excitation.build_tables_at(small, 60.0, 4400 * RPM)
    c = at["computed"]
    assert c.sum() == 4 and c[1:3, 1:3].all()  # 50/100 N.m x 4000/6000 rpm
    for name in ("km", "km_loaded", "ste", "power_loss") + excitation.CHANNEL_TABLES:
        np.testing.assert_array_equal(at[name][:, c], small_tables[name][:, c], err_msg=name)
        assert np.isnan(at[name][:, ~c]).all()  # the others are not computed
    for name in ("contact_loss_fraction", "km_loaded_mean", "stiffness_deviation", "valid"):
        np.testing.assert_array_equal(np.asarray(at[name])[c], np.asarray(small_tables[name])[c], err_msg=name)
    assert not at["valid"][~c].any()  # not computed: not known to be valid
    np.testing.assert_array_equal(excitation.validity(at).valid[c], excitation.validity(small_tables).valid[c])
    dm_at = dynamics.build_dynamic_model(small, at, structure=structure, mesh_model="linear")
    dm_full = dynamics.build_dynamic_model(small, small_tables, structure=structure, mesh_model="linear")
    assert dm_at.channel_names == dm_full.channel_names == ("te", "load_centre", "friction")
    assert not dm_at.invalid_columns.any()  # the NaN columns are not flagged in the model
    speed, torque = np.full(200, 4400 * RPM), np.full(200, 60.0)
    np.testing.assert_array_equal(dynamics.simulate(dm_at, speed, torque, 5e-5)[1],
                                  dynamics.simulate(dm_full, speed, torque, 5e-5)[1])


def test_runup_report_marks_the_operating_points_outside_the_linear_model(model, structure):
    # C3 in the run-up: 10 and 25 N.m open contacts in the default tables (the lead crowning unloads
    # the face ends there; the default 50 N.m does not);
    # a run at 15 N.m reads the flagged 10 and 25 N.m columns, so the report lists them, the channel shares
    # flag every speed of the run and mark the resonance rows; a run at 50 N.m marks nothing
    from harness.runup import channel_shares, report as runup_report

    tabs = excitation.build_tables(model, torques=[10.0, 25.0, 50.0], speeds=[2000 * RPM, 4000 * RPM])
    dm = dynamics.build_dynamic_model(model, tabs, structure=structure, mesh_model="linear")
    val = runup_report.validity_flags(tabs, 15.0, 2500.0, 3500.0)
    assert [(o["torque_Nm"], round(o["speed_rpm"])) for o in val["outside"]] == [
        (10.0, 2000), (10.0, 4000), (25.0, 2000), (25.0, 4000)]
    assert all("contact loss" in o["reasons"][0] for o in val["outside"])
    assert runup_report.validity_flags(tabs, 50.0, 2500.0, 3500.0)["outside"] == []
    rpm = np.linspace(2500.0, 3500.0, 5)
    for torque, flagged in ((15.0, True), (50.0, False)):
        ana = channel_shares.steady_channels(dm, [23.0], rpm, torque, "rms", 2e-5)
        assert ana["flagged"].tolist() == [flagged] * rpm.size
        rows = [{"channel": "housing.output_right.ax", "seat": "output_right", "direction": "X", "rpm_at_max": 3000.0}]
        summary = channel_shares.summary(ana, rows, 0, steady_total=ana["cuts"]["te+load_centre+friction"])
        assert summary["at_maximum"][0]["linear_model_valid"] is (not flagged)
        assert summary["outside_linear_model_rpm"] == (rpm.tolist() if flagged else [])
        text = channel_shares.section({"excitation_channels": summary}, 23.0)["text"]
        assert ("Outside the linear model's validity at 5 speeds" in text) is flagged
        assert ("contact loss" in text) is flagged
