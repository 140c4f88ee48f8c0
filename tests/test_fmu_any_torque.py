"""The default FMU takes any torque (issue 21): a +50 -> -50 N.m ramp at 3000 rpm runs to the end, both kinds.

Through fmpy in a fresh interpreter (a test's runs in one, on one extraction), with the default parameters (no ``nonlinear_mesh`` given):
the pythonfmu FMU and the native C FMU run through zero torque and on the coast flank to the
stop time. With the linear override the validity warning reads the flank in contact at |T|:
none at -50 N.m (the coast flank's 50 N.m columns are valid), and at -10 N.m it names the coast
flank, in both kinds alike.
"""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import torque_ramps

OUTS = ["housing.output_bearing.ax", "mesh_force", "mesh_contact", "impact_count"]


def _run(fmu, tmp_path, *runs):
    """Each run ``(t_hi, t_lo, stop, start values)``, its ramp over the middle 80 %: ``[(outputs, messages)]``."""
    return [(r, m) for r, m, _ in torque_ramps(fmu, tmp_path, OUTS, *[(0.1 * T, 0.9 * T, T, hi, lo, start)
                                                                      for hi, lo, T, start in runs])]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["python", "native"])
def test_default_fmu_runs_the_torque_reversal_to_the_end(fmus, tmp_path, kind):
    [(r, msgs)] = _run(fmus[kind], tmp_path, (50.0, -50.0, 0.2, {}))
    assert r["time"][-1] == pytest.approx(0.2, abs=1e-9), msgs[-3:]  # fmpy stops silently on a discard
    assert np.all(np.isfinite(r["housing.output_bearing.ax"])) and np.all(np.isfinite(r["mesh_force"]))
    assert r["mesh_contact"][1] == 1.0 and r["mesh_contact"][-1] == -1.0
    assert r["mesh_force"][10] > 0.0 and r["mesh_force"][-1] < 0.0
    assert r["impact_count"][-1] >= 1
    assert any("nonlinear mesh" in m for m in msgs)  # the initialisation names the mesh model it runs


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["python", "native"])
def test_linear_override_validity_warning_reads_the_coast_flank_at_abs_torque(fmus, tmp_path, kind):
    def warned(msgs):
        return [m for m in msgs if "outside the linear model" in m]

    # -120 N.m: between the coast flank's 100 and 150 N.m columns, both valid (its 50 N.m column is not: the
    # coast flank carries its own static misalignment, -6.3 um, with no correction, and its face end opens)
    (_, msgs), (_, msgs_10) = _run(fmus[kind], tmp_path, (-120.0, -120.0, 0.002, {"nonlinear_mesh": False}),
                                   (-10.0, -10.0, 0.002, {"nonlinear_mesh": False}))  # one interpreter
    assert warned(msgs) == []  # before: "table column 10 N.m: contact loss 55 %" at any negative torque
    msgs = msgs_10
    assert len(warned(msgs)) == 1 and "(coast flank)" in warned(msgs)[0] and "table column 10 N.m" in warned(msgs)[0]


def test_validity_message_reads_the_flank_in_contact_at_abs_torque(default_dm):
    from dataclasses import replace

    from reducer_fmu.dynamics import forced_response as dynamics

    dm = replace(default_dm, mesh_model="linear")
    w = 3000 * 2 * np.pi / 60
    assert dynamics.validity_message(dm, 50.0, w) is None
    # |T|: a signed look-up would clamp -100 N.m to the 10 N.m column (100 % contact loss)
    assert dynamics.validity_message(dm, -100.0, w) is None
    # the flank: at 50 N.m the coast flank, misaligned by its own static tilt with no correction, loses
    # contact where the corrected drive flank does not
    msg = dynamics.validity_message(dm, -50.0, w)
    assert "(coast flank)" in msg and "table column 50 N.m" in msg and "contact loss" in msg
    msg = dynamics.validity_message(dm, -10.0, w)
    assert "(coast flank)" in msg and "table column 10 N.m" in msg
    assert "(drive flank)" in dynamics.validity_message(dm, 10.0, w)
