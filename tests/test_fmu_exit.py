"""The pythonfmu 0.7.0 exit-time fault (issue 13): hosts that exit normally after using the
pythonfmu FMU; valgrind sees no invalid access in the FMU's library; refusals are visible in a
plain fmpy script. The host is ``examples/lowlevel_host.py`` (logging on, bad input samples
mid-run, terminate, free, normal exit: no ``os._exit``).

Which test catches a broken guard: valgrind, in every run. A guard that is not installed is
caught by every host (its FMU log says so). A guard that says it is installed but does not work
(the fault left in place) makes a host abort too rarely for repeated hosts to catch it: with the
guard switched off, 0 of 130 hosts aborted on 2026-12-22 (60 + 40 two at a time at load 6-9, 30
one at a time under ``/work/shared/repro/load.sh``; ``python benchmarks/exit_abort_rate.py FMU
--runs 60 --no-guard``), 2 of 30 on 2026-12-15 (docs/fmu.md). At 2 of 30, 30 hosts would catch
it in 87 % of runs and 99 % would need 67 hosts; at 0 of 130 no number would. The valgrind run
shows the invalid access with the guard off in every run (docs/fmu.md), so the hosts here are
one per kind of bad input, not a repetition.
"""
from __future__ import annotations

import compileall
import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import ROOT

HOST = ROOT / "examples" / "lowlevel_host.py"
BAD_INPUTS = ("nan_torque", "neg_speed")


def _host(fmu, *extra, env=None, prefix=(), timeout=600):
    return subprocess.run([*prefix, sys.executable, str(HOST), str(fmu), *extra], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)


@pytest.mark.slow
def test_the_reproducer_host_exits_cleanly(pythonfmu_fmu):
    """One host per kind of bad input, two at a time; each installs the guard and exits 0 (the
    module's docstring: why not 30 hosts)."""
    fmu = pythonfmu_fmu
    with ThreadPoolExecutor(max_workers=2) as pool:
        procs = list(pool.map(lambda bad: _host(fmu, "--bad", bad, "--stop-time", "0.002"), BAD_INPUTS))
    codes = [p.returncode for p in procs]
    aborts = sum(c == -6 or c == 134 for c in codes)
    assert codes == [0] * len(BAD_INPUTS), f"{aborts} aborts of {len(BAD_INPUTS)}; exit codes {codes}; stderr:\n" + \
        next((p.stderr[-2000:] for p in procs if p.returncode), "")
    for p in procs:
        assert "freed the instance, host exiting normally" in p.stdout
        assert "exit guard: installed" in p.stdout  # fmpy's default logger prints the FMU log
        assert "Discard" in p.stdout  # the bad samples were refused
        # the host moves on after a refusal: the FMU accepts the jump in time and says so
        assert "differs from the FMU's time" in p.stdout and "jumped to" in p.stdout


INVALID = re.compile(r"==\d+== (Invalid (?:read|write|free)[^\n]*)\n((?:==\d+==    (?:at|by) [^\n]*\n)+)")


def invalid_accesses_in(log: str, library: str) -> list[str]:
    """The valgrind 'Invalid read/write/free' reports whose faulting (first) frame is in ``library``."""
    out = []
    for head, frames in INVALID.findall(log):
        first = frames.splitlines()[0]
        if library in first:
            out.append(head + "\n" + frames)
    return out


def test_valgrind_log_parser():
    log = textwrap.dedent("""\
        ==1== Invalid read of size 8
        ==1==    at 0x4023C6C: strncmp (strcmp-sse2.S:160)
        ==1==    by 0x4004BEE: is_dst (dl-load.c:216)
        ==1==
        ==1== Invalid read of size 4
        ==1==    at 0xA360865: finalizePythonInterpreter (in /tmp/x/binaries/linux64/EVReducer.so)
        ==1==    by 0x4001129: _dl_call_fini (dl-call_fini.c:43)
        """)
    found = invalid_accesses_in(log, "EVReducer.so")
    assert len(found) == 1 and "finalizePythonInterpreter" in found[0]
    assert invalid_accesses_in(log, "libother.so") == []


@pytest.mark.slow
def test_valgrind_sees_no_invalid_access_in_the_fmu_library(pythonfmu_fmu, tmp_path):
    """The host on the FMU extracted here, its bundled package's bytecode compiled here too: under
    valgrind the host would compile those ~110 modules itself (~3 CPU-s of valgrind's ~17) and inflate
    the archive; the library, its loading, the steps and the exit under test are the same."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed (apt-get install valgrind; .ci/run installs it)")
    fmu = tmp_path / "fmu"
    with zipfile.ZipFile(pythonfmu_fmu) as z:
        z.extractall(fmu)
    assert compileall.compile_dir(fmu / "resources", quiet=1)
    # PYTHONMALLOC=malloc: Python objects too are valgrind's blocks. Only the faulting stack is
    # needed, so no allocation/free stacks are recorded (--keep-stacktraces=none: 20 % faster),
    # and the claim is invalid access, not leaks: no leak scan of the heap at exit
    # (--leak-check=no; the invalid read happens inside exit(), before that scan). ~15 CPU-s on
    # 2026-12-22, but valgrind gets a small share of a busy machine: 10 min of wall time seen, hence
    # the longer limit.
    env = dict(os.environ, PYTHONMALLOC="malloc")
    p = _host(fmu, "--stop-time", "0.0005", env=env, timeout=2400,
              prefix=(valgrind, "--undef-value-errors=no", "--error-limit=no", "--keep-stacktraces=none",
                      "--leak-check=no"))
    assert p.returncode == 0, p.stderr[-3000:]
    assert "ERROR SUMMARY" in p.stderr
    found = invalid_accesses_in(p.stderr, "EVReducer.so")
    assert found == [], "\n".join(found)


PLAIN_SCRIPT = textwrap.dedent('''
    import math, sys, numpy as np
    from fmpy import simulate_fmu
    sig = np.array([(0.0, 400.0, 50.0), (0.001, 400.0, 50.0), (0.001, 400.0, float("nan")), (0.002, 400.0, float("nan"))],
                   dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    res = simulate_fmu(sys.argv[1], stop_time=0.002, output_interval=2e-5, input=sig,
                       output=["mesh_force", "status", "refused_steps"])
    print("rows", len(res), "last time", res["time"][-1])
''')


@pytest.mark.slow
def test_a_discard_is_visible_in_a_plain_simulate_fmu_script(pythonfmu_fmu):
    """No logger, debug logging off: the refusal still reaches the user (standard error)."""
    fmu = pythonfmu_fmu
    p = subprocess.run([sys.executable, "-c", PLAIN_SCRIPT, str(fmu)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "motor_torque is not finite (nan)" in p.stderr and "step discarded" in p.stderr
    assert "np.float64" not in p.stderr  # plain numbers
    assert "terminated after 1 refused" in p.stderr
    # opting out of the stderr lines: nothing is printed
    q = subprocess.run([sys.executable, "-c", PLAIN_SCRIPT, str(fmu)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT, env=dict(os.environ, REDUCER_FMU_STDERR="0"))
    assert q.returncode == 0 and "not finite" not in q.stderr
