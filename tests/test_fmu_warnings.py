"""The FMU's warnings reach a plain fmpy user, in both kinds: an operating point outside the
linear model's validity (10 N.m is flagged in the default tables: contact loss; the linear mesh, the
``nonlinear_mesh = false`` override, since the default nonlinear mesh models the loss) gives one
warning on standard error from ``fmpy.simulate_fmu`` with no logger or debug logging set,
and its ``%`` survives (FMI 2.0 loggers read the message as a printf format)."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT

PLAIN_FMPY = textwrap.dedent('''
    import sys
    import numpy as np
    import fmpy
    rpm = 2 * np.pi / 60
    sig = np.array([(0.0, 3000 * rpm, 10.0), (0.002, 3000 * rpm, 10.0)],
                   dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    debug = sys.argv[2] == "debug"
    res = fmpy.simulate_fmu(sys.argv[1], stop_time=0.002, output_interval=5e-5, input=sig,
                            output=["dte"], debug_logging=debug, start_values={"nonlinear_mesh": False})
    print("ran to", res["time"][-1])
''')


def _run(fmu, mode):
    proc = subprocess.run([sys.executable, "-c", PLAIN_FMPY, str(fmu), mode], capture_output=True, text=True,
                          timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.mark.parametrize("kind", [pytest.param("python", marks=pytest.mark.slow), "native"])  # python: ~6 s
def test_a_validity_warning_reaches_stderr_of_a_plain_fmpy_script(fmus, kind):
    proc = _run(fmus[kind], "plain")
    lines = [ln for ln in proc.stderr.splitlines() if "outside the linear model's validity" in ln]
    assert len(lines) == 1, proc.stderr
    assert "warning" in lines[0] and "% of the mesh positions" in lines[0] and "%%" not in lines[0], lines[0]
    assert "ran to 0.002" in proc.stdout


@pytest.mark.slow  # quick tier: a pythonfmu host (1.9 CPU-s); the warning reaching stderr stays quick
def test_with_debug_logging_the_logged_percent_survives_fmpys_formatting(fmus):
    """fmpy formats the message (printf) before printing it: the slave's doubled '%' prints as one."""
    proc = _run(fmus["python"], "debug")
    logged = [ln for ln in proc.stdout.splitlines() if ln.startswith("[WARNING]") and "validity" in ln]
    assert len(logged) == 1 and "% of the mesh positions" in logged[0] and "%%" not in logged[0], proc.stdout
