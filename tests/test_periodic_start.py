"""The periodic start (reducer_fmu.dynamics.periodic_start and its C port evr_periodic.c): a run started
there repeats itself from its first period, with either mesh model; the C core gives the specification's
state; a step that does not divide the period is refused.

The default model at 4400 rpm, 50 N.m (the DOE's point), sampled at the DOE's window step (30 samples
per mesh cycle): one period of the tables is one pinion revolution, 690 steps.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.dynamics import periodic_start
from reducer_fmu.model.units import RPM

SPEED = 4400.0 * RPM
TORQUE = 50.0


def _step_s(z1: int = 23, per_mesh_cycle: int = 30) -> float:
    return 2.0 * math.pi / z1 / SPEED / per_mesh_cycle


def _two_periods(dm, x, h):
    """Outputs (2N, n_acc) over two periods from state ``x`` with steps ``h`` (numpy step)."""
    prop = dynamics.propagator(dm, h)
    n = periodic_start.steps_per_period(dm, SPEED, h)
    ys = []
    for _ in range(2 * n):
        x, y = dynamics.step(dm, prop, x, SPEED, TORQUE)
        ys.append(y[:dm.n_acc])
    return np.array(ys), n


def _period_change(ys, n) -> float:
    """max |period 2 - period 1| over the RMS of the largest channel: 0 for a periodic run."""
    return float(np.max(np.abs(ys[n:] - ys[:n])) / np.max(np.std(ys[:n], axis=0)))


@pytest.fixture(scope="module")
def nonlinear_dm(model, default_tables, default_modes):
    return dynamics.build_dynamic_model(model, default_tables, mesh_model="nonlinear", **default_modes)


def test_a_linear_run_started_periodic_has_no_transient(dm):
    h = _step_s()
    x, ratio, periods = periodic_start.periodic_state(dm, SPEED, TORQUE, h)
    assert periods == 2 and ratio < 1e-12  # affine: one Newton step, the second period only checks it
    ys, n = _two_periods(dm, x, h)
    assert n == 690
    assert _period_change(ys, n) < 1e-8  # measured 4e-11
    # the check sees a start transient: from the quasi-static start the two periods differ by far more
    ys0, _ = _two_periods(dm, dynamics.initial_state(dm, SPEED, TORQUE), h)
    assert _period_change(ys0, n) > 1e-2


def test_the_fixed_point_is_where_the_settling_goes(dm, core_lib):
    # independent of the fixed-point algebra: settle from the quasi-static start for 200 periods (2.7 s,
    # 11 time constants of the slowest mode: e^-11 = 2e-5 of the start's distance left) in the C core
    from reducer_fmu.fmu.native import binding, resource

    h = _step_s()
    x, _, _ = periodic_start.periodic_state(dm, SPEED, TORQUE, h)
    core = binding.Core(binding.load_library(core_lib), resource.write_core_resource(dm))
    core.set_mesh_model("linear")
    core.init(SPEED, TORQUE)
    w = np.concatenate([dm.omega, np.ones(dm.n_modes)])
    d0 = np.linalg.norm(w * (core.state[2:] - x[2:]))
    for _ in range(200 * periodic_start.steps_per_period(dm, SPEED, h)):
        core.step(h, SPEED, TORQUE)
    assert np.linalg.norm(w * (core.state[2:] - x[2:])) < 1e-4 * d0
    core.close()


@pytest.mark.slow  # quick tier: 2.3 CPU-s; the linear case and the C core's fixed point stay quick
def test_a_nonlinear_run_started_periodic_has_no_transient(nonlinear_dm):
    h = _step_s()
    x, ratio, periods = periodic_start.periodic_state(nonlinear_dm, SPEED, TORQUE, h)
    assert ratio <= periodic_start.RESIDUAL_TOLERANCE and periods <= 8, (ratio, periods)
    assert x[-2:].tolist() == [0.0, 0.0]  # no contact loss counted at the start
    ys, n = _two_periods(nonlinear_dm, x, h)
    assert _period_change(ys, n) < 1e-6


def test_the_c_core_gives_the_specifications_state(dm, nonlinear_dm, core_lib):
    from reducer_fmu.fmu.native import binding, resource

    h = _step_s()
    for model in (dm, nonlinear_dm):
        x, ratio, periods = periodic_start.periodic_state(model, SPEED, TORQUE, h)
        core = binding.Core(binding.load_library(core_lib), resource.write_core_resource(model))
        core.set_mesh_model(model.mesh_model)
        core.init(SPEED, TORQUE)
        ratio_c, periods_c = core.periodic_start(h, SPEED, TORQUE)
        assert periods_c == periods and ratio_c <= periodic_start.RESIDUAL_TOLERANCE
        np.testing.assert_allclose(core.state, x, rtol=0, atol=1e-9 * np.max(np.abs(x[2:])))
        y = dynamics.outputs(model, dynamics.propagator(model, h), x, SPEED, TORQUE)
        na = model.n_acc
        np.testing.assert_allclose(core.outputs[:na], y[:na], rtol=0, atol=1e-9 * np.max(np.abs(y[:na])))
        core.close()


def test_a_step_that_does_not_divide_the_period_is_refused(dm, core_lib):
    from reducer_fmu.fmu.native import binding, resource

    h = _step_s() * 1.01
    with pytest.raises(dynamics.InputError, match="not a whole number of steps"):
        periodic_start.periodic_state(dm, SPEED, TORQUE, h)
    core = binding.Core(binding.load_library(core_lib), resource.write_core_resource(dm))
    core.init(SPEED, TORQUE)
    before = core.state.copy()
    with pytest.raises(binding.CoreError, match="not a whole number of steps"):
        core.periodic_start(h, SPEED, TORQUE)
    np.testing.assert_array_equal(core.state, before)  # the state as it was
    core.close()
