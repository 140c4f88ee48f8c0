"""The native FMU (issue 13) in hosts: fmpy, libcosimpy and ecospy agree; a C host compiled
here runs it (state, refusals), its source-only build compiles with the documented command
and with fmpy, valgrind finds no error, and the pythonfmu FMU runs in it with LD_PRELOAD.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from reducer_fmu.fmu.native import binding as native_core

from conftest import ROOT
from native_fmu_helpers import _variables, finish, rel_diff, start

HOST_SOURCE = ROOT / "tests" / "hosts" / "fmi2_host.c"


HOSTS_RUN = textwrap.dedent('''
    import sys, numpy as np
    host, fmu, out, n = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    outs = sys.argv[5].split(",")
    step_ns = 20000
    H = step_ns * 1e-9
    def inputs(t):
        return float(np.interp(t, [0.0, n * H], [150.0, 500.0])), float(np.interp(t, [0.0, n * H], [40.0, 120.0]))
    rows = []
    if host == "fmpy":
        from fmpy import simulate_fmu
        sig = np.array([(0.0, 150.0, 40.0), (n * H, 500.0, 120.0)],
                       dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
        res = simulate_fmu(fmu, stop_time=n * H, output_interval=H, input=sig, output=outs)
        rows = np.array([res[k] for k in outs]).T[1:]
    elif host == "libcosim":
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
        ex = CosimExecution.from_step_size(step_size=step_ns)
        idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="reducer"))
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
        manip, obs = CosimManipulator.create_override(), CosimObserver.create_last_value()
        ex.add_manipulator(manip); ex.add_observer(obs)
        s0, T0 = inputs(0.0)
        ex.real_initial_value(idx, refs["motor_speed"], s0); ex.real_initial_value(idx, refs["motor_torque"], T0)
        for k in range(n):
            manip.slave_real_values(idx, [refs["motor_speed"], refs["motor_torque"]], list(inputs(k * H)))
            assert ex.step(), k
            rows.append(obs.last_real_values(idx, [refs[o] for o in outs]))
    else:
        from ecospy import EcosSimulation, EcosSimulationStructure
        ss = EcosSimulationStructure()
        ss.add_model("reducer", fmu)
        sim = EcosSimulation(structure=ss, step_size=H)
        s0, T0 = inputs(0.0)
        sim.set_real("reducer::motor_speed", s0); sim.set_real("reducer::motor_torque", T0)
        sim.init()
        for k in range(n):
            s, T = inputs(k * H)
            sim.set_real("reducer::motor_speed", s); sim.set_real("reducer::motor_torque", T)
            sim.step()
            rows.append([sim.get_real(f"reducer::{o}") for o in outs])
        sim.terminate()
    np.save(out, np.array(rows))
''')


@pytest.mark.slow
def test_fmpy_libcosim_and_ecospy_agree_on_the_native_fmu(fmus, tmp_path):
    _, nat = _variables(fmus["native"])
    outs = [k for k, v in nat.items() if v[1] == "output" and v[3] == "Real"]
    n = 400
    hosts, missing = ["fmpy"], []
    for module, host in (("libcosimpy", "libcosim"), ("ecospy", "ecospy")):
        try:
            __import__(module)
            hosts.append(host)
        except (ImportError, OSError) as exc:  # ecospy's library needs Debian's libtbb12 (.ci/run installs it)
            missing.append(f"{host}: {exc}")
    procs = {h: start(HOSTS_RUN, h, fmus["native"], tmp_path / f"{h}.npy", n, ",".join(outs)) for h in hosts}
    for p in procs.values():
        finish(p)
    ref = np.load(tmp_path / "fmpy.npy")
    assert ref.shape == (n, len(outs)) and np.any(ref[:, :12] != 0)
    for h in hosts[1:]:
        d = rel_diff(np.load(tmp_path / f"{h}.npy"), ref)
        print(f"fmpy vs {h} (native FMU): {d:.3g}")
        assert d <= 1e-12, h
    if missing:
        pytest.skip(f"only {hosts} ran; {'; '.join(missing)}")


# ----------------------------------------------------------------- the C host
@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([cc, "-O1", "-g", "-std=c99", "-D_DEFAULT_SOURCE", f"-I{native_core.SOURCE_DIR}", "-o", str(exe),
                    str(HOST_SOURCE), "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


def _host_env(fmu_dir):
    _, v = _variables_dir(fmu_dir)
    outs = [vr for name, (vr, caus, _, typ, *_) in v.items() if caus == "output" and typ == "Real"]
    return dict(os.environ, FMU_VRS=" ".join([v["motor_speed"][0], v["motor_torque"][0], *outs])), len(outs)


def _variables_dir(fmu_dir):
    root = ET.parse(fmu_dir / "modelDescription.xml").getroot()
    out = {}
    for sv in root.find("ModelVariables"):
        t = next(c for c in sv if c.tag in ("Real", "Integer", "Boolean"))
        out[sv.get("name")] = (sv.get("valueReference"), sv.get("causality"), sv.get("variability"), t.tag)
    return root, out


def test_c_host_runs_the_native_fmu(c_host, unzipped_native, tmp_path):
    root, _ = _variables_dir(unzipped_native)
    env, n_out = _host_env(unzipped_native)
    proc = subprocess.run([str(c_host), str(unzipped_native), root.get("guid"), "400", "2e-5", str(tmp_path / "o.csv"),
                           "bad"], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "replay after state restore: 0 of 200 steps differ" in proc.stdout
    # debug logging off in this host: the refusals are logged all the same
    assert "status=3" in proc.stdout and "motor_torque is not finite (nan)" in proc.stdout
    y = np.loadtxt(tmp_path / "o.csv", delimiter=",")
    assert y.shape == (400, n_out + 1) and np.all(np.isfinite(y))


def _source_only_copy(unzipped_native, tmp_path):
    src = tmp_path / "fmu"
    shutil.copytree(unzipped_native, src)
    shutil.rmtree(src / "binaries")
    return src


def _c_host_outputs(c_host, fmu_dirs, tmp_path, steps=300):
    """The C host's outputs (time and every Real output per step) for each extracted FMU in ``fmu_dirs``."""
    root, _ = _variables_dir(fmu_dirs[0])
    env, _ = _host_env(fmu_dirs[0])
    out = []
    for i, d in enumerate(fmu_dirs):
        csv_file = tmp_path / f"host{i}.csv"
        proc = subprocess.run([str(c_host), str(d), root.get("guid"), str(steps), "2e-5", str(csv_file)],
                              capture_output=True, text=True, timeout=120, env=env)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        out.append(np.loadtxt(csv_file, delimiter=","))
    return out


DOCUMENTED_COMPILE = "cc -O2 -std=c99 -fPIC -shared -o binaries/linux64/EVReducer.so sources/*.c -lm"


@pytest.mark.slow  # quick tier: a compiler run (2.2 CPU-s); the C host on the native FMU stays quick
def test_source_only_build_compiles_with_the_documented_command(c_host, unzipped_native, tmp_path):
    """Delete the binary, compile sources/ with the command of docs/fmu.md, get the same outputs."""
    assert f"`{DOCUMENTED_COMPILE}`" in (ROOT / "docs" / "fmu.md").read_text(encoding="utf-8")
    src = _source_only_copy(unzipped_native, tmp_path)
    (src / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run(DOCUMENTED_COMPILE, shell=True, cwd=src, check=True)
    a, b = _c_host_outputs(c_host, [unzipped_native, src], tmp_path)
    assert a.shape == b.shape and rel_diff(b, a) <= 1e-12


@pytest.mark.slow
def test_source_only_build_compiles_with_fmpy(c_host, unzipped_native, tmp_path):
    """fmpy 0.3.32 has no ``fmpy.util.compile_platform_binary``; its ``fmpy.build.build_platform_binary``
    (CMake, from the modelDescription's <SourceFiles>) builds the source-only FMU, given libm as
    docs/fmu.md says (fmpy's CMake project links no library: without it the binary loads only in
    hosts that already loaded libm, and this C host fails with "undefined symbol: sinh")."""
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        pytest.skip("cmake not on PATH (fmpy 0.3.32 depends on the cmake package)")
    src = _source_only_copy(unzipped_native, tmp_path)
    (tmp_path / "cmake").mkdir()  # fmpy writes its CMakeCache.txt there before configuring
    build_platform_binary(src, build_dir=tmp_path / "cmake", cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    assert (src / "binaries" / "linux64" / "EVReducer.so").is_file()
    a, b = _c_host_outputs(c_host, [unzipped_native, src], tmp_path)
    assert a.shape == b.shape and rel_diff(b, a) <= 1e-12


@pytest.mark.slow
def test_valgrind_finds_no_error_in_the_c_host(c_host, unzipped_native, tmp_path):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed (apt-get install valgrind; .ci/run installs it)")
    root, _ = _variables_dir(unzipped_native)
    env, _ = _host_env(unzipped_native)
    proc = subprocess.run([valgrind, "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
                           str(c_host), str(unzipped_native), root.get("guid"), "60", "2e-5", str(tmp_path / "v.csv"),
                           "bad"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


@pytest.mark.slow
def test_c_host_runs_the_pythonfmu_fmu_with_ld_preload(c_host, fmus, tmp_path):
    """A non-Python host: LD_PRELOAD of libpython, PYTHONHOME and PYTHONPATH as docs/fmu.md says; exit 0."""
    libdir, ldlib = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    libpython = os.path.join(libdir or "", ldlib or "")
    if not (ldlib and ldlib.endswith(".so") and os.path.exists(libpython)):
        pytest.skip(f"this Python has no shared libpython ({libpython})")
    d = tmp_path / "py"
    with zipfile.ZipFile(fmus["python"]) as z:
        z.extractall(d)
    root, _ = _variables_dir(d)
    env, _ = _host_env(d)
    site = [p for p in sys.path if p.endswith("site-packages")]
    env.update(LD_PRELOAD=libpython, PYTHONHOME=sys.base_prefix, PYTHONPATH=os.pathsep.join(site))
    proc = subprocess.run([str(c_host), str(d), root.get("guid"), "200", "2e-5", str(tmp_path / "p.csv")],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    assert "replay after state restore: 0 of 100 steps differ" in proc.stdout
