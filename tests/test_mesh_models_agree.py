"""The nonlinear mesh equals the linear one inside the linear model's validity, at a resonance (issue 21).

The finding this guards against: on the default model at 50 N.m the nonlinear mesh read 1.5 - 2.8x the
linear model at the 1146 Hz mode (order 23 near 3000 rpm). Its cause: the contact law left out the
static misalignment the tables carry, so the law saw the pinion's 3.7 um lead-slope correction
uncorrected (reducer_fmu.excitation.micro_geometry.flank_misalignments).

Here on dry flanks (mu = 0: the law is the dry slice stiffness, so the tables' STE and the law's are one
flank; with friction the tables' slice stiffness carries the friction correction of eqs. 13-15 that the
law leaves out, up to 4 % at this resonance, docs/nonlinear.md), every contact closed (50 N.m: no
contact loss, tables valid), at the resonance: order-23 RMS at every acceleration output within 1 %
(measured 0.42 %; before the fix 0.88 - 1.73x with friction).

The linear model runs on the numpy path, the nonlinear one on the compiled core (the step both FMU
kinds take; tests/test_native_mesh.py holds it to the numpy path to 1e-10 through a reversal): 0.1
instead of 3.3 CPU-s for its 7084 steps. The structure, modes and both flanks' misalignments are the
session's (the default model's: friction enters none of them, and with them the dry model's tables
are bit for bit those computed from its own structure).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from harness.doe.metrics import order_amplitudes, sampling_plan
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.fmu.native import binding as native_core, resource as core_resource
from reducer_fmu.model.schema import with_overrides

RPM = 2 * math.pi / 60
TORQUE, SPEED = 50.0, 2990.0 * RPM  # order 23 at 1146 Hz: the mode of the finding


def _order23(dm, plan, core_lib=None):
    """Order-23 amplitudes of every acceleration output over the plan's window, and the outputs: on the
    numpy path from the quasi-static start, or on the compiled core (which starts there itself)."""
    n = plan.n_settle * plan.samples_per_mesh_cycle + plan.n_window
    if core_lib is None:
        x = dynamics.initial_state(dm, SPEED, TORQUE)
        _, y, _ = dynamics.simulate(dm, np.full(n, SPEED), TORQUE, plan.step_s, state=x)
    else:
        core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
        _, y, _ = native_core.simulate(core, np.full(n, SPEED), np.full(n, TORQUE), plan.step_s)
        core.close()
        y = y[:, :-1]  # the core's last output is pinion_angle, not in dm.output_names
    return order_amplitudes(y[-plan.n_window:, :dm.n_acc], plan.samples_per_rev, [23.0])[0], y


@pytest.mark.slow
def test_nonlinear_mesh_equals_linear_at_the_1146_hz_resonance(model, default_modes, default_tables, core_lib):
    dry = with_overrides(model, **{"friction.model": "constant", "friction.constant_mu": 0.0})
    tables = excitation.build_tables_at(dry, TORQUE, SPEED, misalignment_um=default_tables["misalignment_um"],
                                        coast_misalignment_um=default_tables["coast_misalignment_um"])
    # one structure and modal analysis for both mesh models
    lin = dynamics.build_dynamic_model(dry, tables, mesh_model="linear", channels=("te", "load_centre"),
                                       **default_modes)
    nl = dynamics.build_dynamic_model(dry, tables, mesh_model="nonlinear", channels=("te", "load_centre"),
                                      **default_modes)
    assert dynamics.validity_message(lin, TORQUE, SPEED) is None
    f = lin.natural_frequencies_hz
    mode = f[np.argmin(np.abs(f - 23 * SPEED / (2 * math.pi)))]
    assert abs(mode - 1146.0) < 5.0  # the resonance is where the order is
    ctx = excitation.contexts_reusing_geometry(dry)[0]
    plan = sampling_plan(SPEED, ctx.g.mesh_angle, ctx.period, 0.1, 46, 50_000.0)
    a_lin, _ = _order23(lin, plan)
    a_nl, y = _order23(nl, plan, core_lib)
    assert np.all(y[:, nl.output_names.index("mesh_contact")] == 1.0)  # the drive flank throughout
    big = a_lin > 0.1 * a_lin.max()
    ratio = a_nl[big] / a_lin[big]
    assert np.max(np.abs(ratio - 1.0)) < 0.01, ratio
