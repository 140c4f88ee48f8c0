"""The pythonfmu FMU with the nonlinear mesh and on the coast flank, through fmpy (issue 12).

Runs in a fresh interpreter (as tests/test_fmu_runs.py does; a test's runs in one, on one extraction): a torque reversal +50 -> -50 N.m
at 3000 rpm with ``nonlinear_mesh = true`` must reach its stop time with finite outputs and
count the impact; the linear mesh must take the coast flank and refuse |T| below the tables
with a message that names the nonlinear mesh.
"""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import torque_ramps

OUTS = ["housing.output_bearing.ax", "mesh_force", "dte", "mesh_contact", "contact_loss_time", "impact_count"]


def _run(fmu, tmp_path, *runs):
    """Each run ``(nonlinear, t_lo, t_hi)`` over 0.1 s, its ramp from 0.02 to 0.07 s: ``[(outputs, messages, stderr)]``."""
    return torque_ramps(fmu, tmp_path, OUTS, *[(0.02, 0.07, 0.1, hi, lo, {"nonlinear_mesh": nonlinear})
                                               for nonlinear, lo, hi in runs])


@pytest.mark.slow
def test_fmu_nonlinear_mesh_takes_a_torque_reversal(pythonfmu_fmu, tmp_path):
    [(r, msgs, _)] = _run(pythonfmu_fmu, tmp_path, (True, -50.0, 50.0))
    assert r["time"][-1] == pytest.approx(0.1, abs=1e-9)  # fmpy stops silently on a discard
    for k in ("housing.output_bearing.ax", "mesh_force", "dte"):
        assert np.all(np.isfinite(r[k])), k
    assert r["mesh_contact"][1] == 1.0 and r["mesh_contact"][-1] == -1.0
    assert r["impact_count"][-1] >= 1 and r["contact_loss_time"][-1] > 0.0
    assert r["mesh_force"][10] > 0.0 and r["mesh_force"][-1] < 0.0
    assert any("nonlinear mesh" in m for m in msgs)


@pytest.mark.slow
def test_fmu_linear_mesh_runs_on_the_coast_flank_and_refuses_zero_torque(pythonfmu_fmu, tmp_path):
    # the second run: the ramp reaches |T| < 10 N.m, discarded there
    (r, _, _), (r0, _, err0) = _run(pythonfmu_fmu, tmp_path, (False, -50.0, -50.0), (False, 0.0, 50.0))
    assert r["time"][-1] == pytest.approx(0.1, abs=1e-9)
    assert np.all(r["mesh_contact"][1:] == -1.0) and np.all(r["mesh_force"][1:] < 0.0)
    assert np.all(r["impact_count"] == 0)
    assert r0["time"][-1] < 0.1
    assert "(nonlinear_mesh = true) goes through zero torque" in err0  # the refusal's line, not the warning's
