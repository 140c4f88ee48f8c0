"""The pythonfmu FMU with the nonlinear mesh and on the coast flank, through fmpy (issue 12).

Runs in a fresh interpreter (as tests/test_fmu_runs.py does; a test's runs in one, on one extraction): a torque reversal +50 -> -50 N.m
at 3000 rpm with ``nonlinear_mesh = true`` must reach its stop time with finite outputs and
count the impact; the linear mesh must take the coast flank and refuse |T| below the tables
with a message that names the nonlinear mesh.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import ROOT

RUN = textwrap.dedent('''
    import json, sys
    import numpy as np
    from fmpy import extract, simulate_fmu
    fmu, out, runs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    unzipped = extract(fmu)  # one extraction for the runs: the later ones reuse the instance's modal model
    H, T = 2e-5, 0.1
    w = 3000 * 2 * np.pi / 60
    outs = ["housing.output_bearing.ax", "mesh_force", "dte", "mesh_contact", "contact_loss_time", "impact_count"]
    messages = []
    for i, (nonlinear, t_lo, t_hi) in enumerate(runs):
        print(f"=== run {i}", file=sys.stderr, flush=True)
        sig = np.array([(0.0, w, t_hi), (0.02, w, t_hi), (T - 0.03, w, t_lo), (T, w, t_lo)],
                       dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
        msgs = []
        res = simulate_fmu(unzipped, stop_time=T, output_interval=H, input=sig, output=outs,
                           start_values={"nonlinear_mesh": nonlinear, "motor_torque": t_hi, "motor_speed": w},
                           logger=lambda *a: msgs.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])),
                           debug_logging=True)
        np.savez(f"{out}{i}.npz", time=res["time"], **{k: res[k] for k in outs})
        messages.append(msgs)
    print(json.dumps({"messages": messages}))
''')


def _run(fmu, tmp_path, *runs):
    """Each run ``(nonlinear, t_lo, t_hi)`` in one interpreter: ``[(outputs, messages, stderr)]``."""
    proc = subprocess.run([sys.executable, "-c", RUN, str(fmu), str(tmp_path / "r"), json.dumps(runs)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    messages = json.loads(proc.stdout.splitlines()[-1])["messages"]
    errs = proc.stderr.split("=== run ")[1:]
    assert len(errs) == len(runs) == len(messages)
    return [(dict(np.load(tmp_path / f"r{i}.npz")), messages[i], errs[i]) for i in range(len(runs))]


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
