"""Both flanks and the nonlinear mesh in the dynamic model (reducer_fmu.dynamics.mesh_step, nonlinear_mesh).

The integration scheme itself is checked against an independent integration in
tests/test_gear_pair_backlash.py; here: the model-level behaviour of issue 12 (torque reversal,
the linear model's limits, the contact outputs, bad input).
"""
import math

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.model.conversion import ModelError
from reducer_fmu.model.schema import parse_model

RPM = 2 * math.pi / 60


@pytest.fixture(scope="module")
def nonlinear_dm(default_tables):
    """The reducer in its car (a torque reversal is a vehicle's tip-in/tip-out; on the bench the load
    machine's speed loop takes longer than this run to settle). Same gear pair: the default tables."""
    from reducer_fmu.model.schema import load_model

    from conftest import ROOT

    vehicle = load_model(ROOT / "models" / "ev_reducer_vehicle.toml")
    return dynamics.build_dynamic_model(vehicle, default_tables, channels=("te",), mesh_model="nonlinear")


@pytest.fixture(scope="module")
def reversal(nonlinear_dm):
    """A torque ramp +50 -> -50 N.m in 0.1 s at 3000 rpm (issue 12), 20 us steps."""
    T = np.concatenate([np.full(1000, 50.0), np.linspace(50.0, -50.0, 5000), np.full(2500, -50.0)])
    t, y, x = dynamics.simulate(nonlinear_dm, np.full(T.size, 3000 * RPM), T, 2e-5)
    return T, t, y


def _col(dm, name):
    return dm.n_acc + dynamics.SCALAR_OUTPUTS.index(name)


def test_torque_reversal_completes_with_finite_outputs_and_counts_the_impact(nonlinear_dm, reversal):
    dm = nonlinear_dm
    T, t, y = reversal
    assert np.all(np.isfinite(y))
    assert t[-1] == pytest.approx(T.size * 2e-5)
    contact = y[:, _col(dm, "mesh_contact")]
    assert contact[0] == 1.0 and contact[-1] == -1.0
    # the flanks part once, the coast flank takes the load once (no chatter at this rate)
    assert y[-1, _col(dm, "impact_count")] >= 1.0
    loss = y[-1, _col(dm, "contact_loss_time")]
    assert 0.0 < loss < 0.05
    assert np.count_nonzero(contact == 0.0) * 2e-5 <= loss + 2e-5  # counted on sub-steps, at least the steps'


def test_mesh_force_sign_change_is_clean(nonlinear_dm, reversal):
    """Positive only on the drive flank, negative only on the coast flank, only the mesh damper's share
    while the flanks are apart; the static force at both ends is the torque's."""
    dm = nonlinear_dm
    T, t, y = reversal
    F = y[:, _col(dm, "mesh_force")]
    contact = y[:, _col(dm, "mesh_contact")]
    damper = dm.c_n * np.abs(np.gradient(y[:, _col(dm, "dte")] * dm.cos_beta_b, t))
    assert np.all(F[contact == 1.0] > -damper[contact == 1.0])
    assert np.all(F[contact == -1.0] < damper[contact == -1.0])
    first_coast = int(np.argmax(contact == -1.0))
    last_drive = int(np.flatnonzero(contact == 1.0)[-1])
    assert last_drive < first_coast  # one passage through the backlash
    static = 50.0 / (dm.rb1 * dm.cos_beta_b)
    assert np.mean(F[100:1000]) == pytest.approx(static, rel=0.02)
    # the end of the run still rings (driveline shuffle); its mean is the coast flank's static force
    assert np.mean(F[-2000:]) == pytest.approx(-static, rel=0.05)


def test_backlash_is_crossed_by_the_drive_flank_approach(nonlinear_dm, reversal):
    dm = nonlinear_dm
    T, t, y = reversal
    dte = y[:, _col(dm, "dte")]
    # from the drive flank's loaded approach to minus (backlash + coast flank's approach)
    assert dte[500] > 0.0
    assert dte[-1] < -dm.backlash_t
    assert dte[-1] > -dm.backlash_t - 3 * dte[500]


def test_nonlinear_mesh_at_constant_torque_starts_static(nonlinear_dm):
    """The quasi-static start: the mesh carries the motor torque, the rotor's torque winds the driveline
    through the mesh (the torque path has no other way to ground)."""
    dm = nonlinear_dm
    x = dynamics.initial_state(dm, 3000 * RPM, 50.0)
    prop = dynamics.propagator(dm, 2e-5)
    y = dynamics.outputs(dm, prop, x, 3000 * RPM, 50.0)
    assert y[_col(dm, "mesh_force")] == pytest.approx(50.0 / (dm.rb1 * dm.cos_beta_b), rel=0.02)
    assert y[_col(dm, "mesh_contact")] == 1.0
    assert y[_col(dm, "dte")] == pytest.approx(y[_col(dm, "ste")], rel=0.05)


def test_linear_mesh_refuses_the_gap_around_zero_torque_and_says_what_to_do(model, default_tables, default_modes):
    dm = dynamics.build_dynamic_model(model, default_tables, channels=("te",), mesh_model="linear", **default_modes)
    with pytest.raises(dynamics.InputError, match="nonlinear"):
        dynamics.check_inputs(dm, 3000 * RPM, 2.0)
    with pytest.raises(dynamics.InputError, match="nonlinear"):
        dynamics.check_inputs(dm, 3000 * RPM, 0.0)
    dynamics.check_inputs(dm, 3000 * RPM, -50.0)  # the coast flank is in the linear model's range
    with pytest.raises(dynamics.InputError, match="outside"):
        dynamics.check_inputs(dm, 3000 * RPM, -400.0)


def test_linear_mesh_without_coast_tables_refuses_negative_torque(model, default_tables, default_modes):
    tables = {k: v for k, v in default_tables.items() if not k.startswith("coast_")}
    dm = dynamics.build_dynamic_model(model, tables, channels=("te",), mesh_model="linear", **default_modes)
    with pytest.raises(dynamics.InputError, match="coast"):
        dynamics.check_inputs(dm, 3000 * RPM, -50.0)


def test_nonlinear_mesh_needs_the_driveline(study_model, default_tables):
    from reducer_fmu.excitation import tables as excitation

    tables = excitation.build_tables_at(study_model, 50.0, 3000 * RPM)
    with pytest.raises(ValueError, match="reducer"):
        dynamics.build_dynamic_model(study_model, tables, channels=("te",), mesh_model="nonlinear")


def test_mesh_table_keys_are_checked(model):
    raw = dict(model.raw)
    raw["mesh"] = {"model": "nonlinear", "normal_backlash_um": 100.0, "backlash_um": 5.0}
    with pytest.raises(ModelError, match=r"backlash_um.*x\.toml|x\.toml.*backlash_um"):
        parse_model(raw, "x.toml")
    raw["mesh"] = {"model": "quadratic", "normal_backlash_um": 100.0}
    with pytest.raises(ModelError, match="model"):
        parse_model(raw, "x.toml")


@pytest.mark.parametrize("torque", [-50.0, -0.5, 0.0, 1e-3, 0.5, 50.0])
def test_static_start_balances_the_torque_on_the_loaded_flank(nonlinear_dm, torque):
    """With the mesh open the rotor turns freely, so the static state is found from the loaded flank's side;
    the mesh force is then the torque over rb1 cos(beta_b) exactly (no other torque path), of its sign."""
    dm = nonlinear_dm
    x = dynamics.initial_state(dm, 3000 * RPM, torque)
    y = dynamics.outputs(dm, dynamics.propagator(dm, 2e-5), x, 3000 * RPM, torque)
    assert y[_col(dm, "mesh_force")] == pytest.approx(torque / (dm.rb1 * dm.cos_beta_b), rel=1e-6, abs=1e-9)
    assert y[_col(dm, "mesh_contact")] == np.sign(torque)
    if torque < 0.0:  # across the backlash, give or take the flanks' waviness and the light load's deflection
        assert -dm.backlash_t - 20e-6 < y[_col(dm, "dte")] < -dm.backlash_t + 5e-6


def test_every_channel_through_a_reversal_uses_each_flanks_own_columns(model, default_tables, default_modes):
    """The coast flank carries its own load-centre and friction columns (the coast frame's vectors);
    they act per unit normal force of the table torque (at least T_min), scaled by the flank's force."""
    dm = dynamics.build_dynamic_model(model, default_tables, mesh_model="nonlinear", **default_modes)
    assert dm.coast.x_names == tuple(n + "_coast" for n in dm.x_names)
    assert not np.allclose(dm.coast.x_gamma, dm.x_gamma)
    T = np.concatenate([np.linspace(30.0, -30.0, 1500), np.full(500, -30.0)])
    _, y, _ = dynamics.simulate(dm, np.full(T.size, 3000 * RPM), T, 2e-5)
    assert np.all(np.isfinite(y))
    assert y[-1, _col(dm, "mesh_contact")] == -1.0
    from reducer_fmu.dynamics import mesh_step

    u = np.ones((1 + dm.n_x, 3))
    f_min = dm.torque[0] / (dm.rb1 * dm.cos_beta_b)
    ux, _, f_nom = mesh_step._inputs(dm, 0.25 * dm.torque[0], u)
    assert ux == pytest.approx(np.ones((dm.n_x, 3))) and f_nom == pytest.approx(f_min)
    ux, _, f_nom = mesh_step._inputs(dm, -2.0 * dm.torque[0], u)
    assert ux == pytest.approx(np.ones((dm.n_x, 3))) and f_nom == pytest.approx(2.0 * f_min)
