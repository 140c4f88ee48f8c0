"""Linear limit of the nonlinear mesh on the default model (issue 12: "nonlinear equals linear within
1e-6 relative, at high torque and small waviness").

The real per-slice law's total stiffness varies with the mesh angle (about +/- 3 % on the
default model): the parametric term ``(km - k_mean) delta`` that the linear model leaves out
(reducer_fmu.dynamics.forced_response module docstring), so the two models differ by that physics even with
every contact closed. The honest linear limit removes exactly that term and nothing else:

* a synthetic law with the real law's separations and each row's stiffnesses scaled so that
  their sum is the modal model's ``k_t`` at every angle;
* the loaded STE table solved from that same law (transmission_error.solve_approach) at each
  table torque, so the linear model's excitation is the law's;
* the linear DynamicModel from those tables, the nonlinear one from the same tables and law.

At 200 N.m every contact of every row is closed (the loaded approach is > 25 um, the largest
separation ~5 um: waviness, lead crowning and tip relief at the corners), the law is affine in the approach, and the nonlinear model is the linear
one plus the static deflection: the outputs must agree to rounding (asserted: 1e-6 of the RMS
of each output's fluctuation, a tighter measure than of the signal; measured <= 2e-8).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import transmission_error


@pytest.fixture(scope="module")
def constant_stiffness_tables(default_tables, default_dm):
    tables = default_tables
    eps, k = tables["law_eps"], tables["law_k"]
    ks = k * (default_dm.k_t / k.sum(axis=1, keepdims=True))
    n_angle, n_speed = len(tables["angle"]), len(tables["speed"])
    ste = np.empty((n_angle, len(tables["torque"]), n_speed))
    for i, T in enumerate(tables["torque"]):
        ste[:, i, :] = transmission_error.solve_approach(ks, eps, T / default_dm.rb1)[:, None]
    return {**tables, "ste": ste, "law_eps": eps, "law_k": ks, "coast_law_eps": eps, "coast_law_k": ks}


def test_real_law_stiffness_varies_with_angle(default_tables, default_dm):
    """The reason for the synthetic law: the real law's total stiffness is not k_t at every angle."""
    k = default_tables["law_k"].sum(axis=1) / default_dm.k_t
    assert k.max() - k.min() > 0.01


@pytest.mark.parametrize("channels,bound", [(("te",), 1e-6), (None, 0.05)])
def test_nonlinear_equals_linear_at_high_torque(model, constant_stiffness_tables, default_modes, channels, bound):
    """TE alone: equal to rounding. With the load-centre and friction columns the nonlinear mesh scales
    them with the instantaneous flank force (issue 21), the linear model with the commanded torque: they
    differ by the columns times the force fluctuation over the mean force, a few per cent (measured 2.7 %)."""
    tables = constant_stiffness_tables
    lin = dynamics.build_dynamic_model(model, tables, mesh_model="linear", channels=channels, **default_modes)
    nl = dynamics.build_dynamic_model(model, tables, mesh_model="nonlinear", channels=channels, **default_modes)
    torque, speed, h, n = 200.0, 3000.0 * 2.0 * math.pi / 60.0, 2e-5, 1000  # 20 ms, one pinion revolution
    # no contact loss anywhere: the loaded approach is above every closed contact's separation
    x = tables["ste"][:, list(tables["torque"]).index(torque), 0]
    eps_top = np.max(np.where(tables["law_k"] > 0.0, tables["law_eps"], -np.inf), axis=1)
    assert np.min(x - eps_top) > 10e-6
    _, yl, _ = dynamics.simulate(lin, np.full(n, speed), torque, h)
    _, yn, _ = dynamics.simulate(nl, np.full(n, speed), torque, h)
    names = lin.output_names
    assert nl.output_names == names
    cols = [j for j, nm in enumerate(names) if nm.startswith("housing.") or nm in ("dte", "mesh_force")]
    diff = np.max(np.abs(yn[:, cols] - yl[:, cols]), axis=0)
    fluct = np.std(yl[:, cols], axis=0)
    assert np.all(fluct > 0.0)
    rel = diff / fluct
    worst = int(np.argmax(rel))
    assert rel.max() < bound, (names[cols[worst]], rel.max())
    if channels is None:
        assert rel.max() > 1e-4  # the columns do follow the flank force
    j = names.index("mesh_contact")
    assert np.all(yn[:, j] == 1.0)
