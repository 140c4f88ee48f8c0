"""The native FMU (issue 13): C core against numpy, both FMUs against each other, hosts
(fmpy, libcosimpy, ecospy, a C host compiled here, valgrind), state, bad inputs, source
build, generic channels and output rows, the DOE's resource rewrite.

FMU simulations run in fresh interpreters (as in tests/test_fmu.py) and exit normally.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import types
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from reducer_fmu.fmu.native import resource as core_resource, binding as native_core
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.fmu import variables as iface
from reducer_fmu.fmu.native_build import build_native_fmu, rewrite_resource
from reducer_fmu.model.schema import RPM, with_overrides

from conftest import DEFAULT_MODEL, ROOT

HOST_SOURCE = ROOT / "tests" / "hosts" / "fmi2_host.c"


def rel_diff(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    scale = np.max(np.abs(b), axis=0)
    scale[scale == 0.0] = 1.0
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


def run(script: str, *args, env=None, timeout=300) -> str:
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc.stdout


def start(script: str, *args, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def finish(p: subprocess.Popen, timeout=300) -> str:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err[-4000:]
    return out


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def dm(model, default_tables):
    return dynamics.build_dynamic_model(model, default_tables)


@pytest.fixture(scope="session")
def core_lib(tmp_path_factory):
    return native_core.compile_library(tmp_path_factory.mktemp("core") / native_core.LIBRARY_NAME)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory, default_tables, pythonfmu_fmu):
    d = tmp_path_factory.mktemp("fmus")
    native = build_native_fmu(DEFAULT_MODEL, d / "native", tables=default_tables)
    # the pythonfmu FMU without its compiled core: the slave's numpy path
    numpy_fmu = d / "numpy" / "EVReducer.fmu"
    numpy_fmu.parent.mkdir()
    with zipfile.ZipFile(pythonfmu_fmu) as zin, zipfile.ZipFile(numpy_fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename != "resources/libevr_core.so":
                zout.writestr(item, zin.read(item.filename))
    return {"native": native, "python": pythonfmu_fmu, "numpy": numpy_fmu}


@pytest.fixture(scope="session")
def unzipped_native(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("native_unzipped")
    with zipfile.ZipFile(fmus["native"]) as z:
        z.extractall(d)
    return d


def _ramp(n):
    k = np.arange(n + 1)
    return 1000.0 * RPM + 4000.0 * RPM * k / n, 40.0 + 80.0 * k / n


# ----------------------------------------------------------------- C core against numpy
@pytest.mark.parametrize("h", [5e-5, 2e-5, 1.0 / 51200.0, 1e-3])
def test_c_core_equals_numpy_path(dm, core_lib, h):
    n = 400
    speed, torque = _ramp(n)
    _, y, state = dynamics.simulate(dm, speed[:n], torque[:n], h)
    core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    _, yc, statec = native_core.simulate(core, speed[:n], torque[:n], h)
    assert yc.shape == (n + 1, len(dm.output_names) + 1)
    assert rel_diff(yc[:, :-1], y) <= 1e-12
    assert np.max(np.abs(statec[2:] - state[2:])) <= 1e-12 * np.max(np.abs(state[2:]))
    assert yc[-1, -1] == pytest.approx(state[0], rel=1e-15)  # pinion_angle
    assert np.any(yc[:, :12] != 0.0)


def test_c_core_long_steps_are_chunked_like_the_slave(dm, core_lib):
    """A 3 ms step spans 736 table increments at the top speed: 3 chunks of one propagator."""
    h, n = 3e-3, 40
    chunks = math.ceil(math.ceil(float(dm.speed[-1]) * h / dm.d_angle - 1e-9) / core_resource.MAX_SUBSTEPS)
    assert chunks == 3
    prop = dynamics.propagator(dm, h / chunks)
    x = dynamics.initial_state(dm, 3000 * RPM, 50.0)
    core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    core.init(3000 * RPM, 50.0)
    for _ in range(n):
        for _ in range(chunks):
            x, y = dynamics.step(dm, prop, x, 3000 * RPM, 50.0)
        core.step(h, 3000 * RPM, 50.0)
    na = dm.n_acc  # the seats' and the sensors' rows
    assert np.max(np.abs(core.outputs[:na] - y[:na])) <= 1e-12 * np.max(np.abs(y[:na]))
    assert np.allclose(core.outputs[na:-1], y[na:], rtol=1e-12, atol=0.0)


def test_generic_channels_and_output_rows(dm, core_lib, model, default_tables):
    """Two columns that split the TE table 0.3/0.7 give today's outputs; one more acceleration row
    (after the seats' and the sensors') that is the sum of rows 0 and 5 gives their sum; switching the 0.7 column off scales the TE-only accelerations by
    0.3; the load-centre and friction columns switched off give the TE-only model's outputs."""
    cols = core_resource.channels(dm)
    assert [c.group for c in cols] == [0] + [dynamics.mesh_forces.CHANNELS.index(c) for c in dm.x_channel]
    assert len(cols) == 1 + dm.n_x and {c.group for c in cols} == {0, 1, 2}  # every channel, several columns
    te, rest = cols[0], cols[1:]
    split = (dataclasses.replace(te, name="te_a", table=0.3 * te.table),
             dataclasses.replace(te, name="te_b", table=0.7 * te.table), *rest)
    rows = np.vstack([dm.phi_out, dm.phi_out[0] + dm.phi_out[5]])
    synthetic = types.SimpleNamespace(**{f.name: getattr(dm, f.name) for f in dataclasses.fields(dm)})
    synthetic.channels, synthetic.phi_out = split, rows
    n, h = 300, 2e-5
    speed, torque = _ramp(n)
    ref = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    _, y1, _ = native_core.simulate(ref, speed[:n], torque[:n], h)
    two = native_core.Core(core_lib, core_resource.write_core_resource(synthetic))
    _, y2, _ = native_core.simulate(two, speed[:n], torque[:n], h)
    assert y2.shape[1] == y1.shape[1] + 1
    na = dm.n_acc
    assert rel_diff(np.delete(y2, na, axis=1), y1) <= 1e-12
    assert rel_diff(y2[:, na], y1[:, 0] + y1[:, 5]) <= 1e-12
    off = [0.0] * len(rest)
    two.configure(1.0, switches=[1.0, 0.0, *off])
    _, y3, _ = native_core.simulate(two, speed[:n], torque[:n], h)
    te_only = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    te_only.configure(1.0, switches=[1.0, *off])
    _, y_te, _ = native_core.simulate(te_only, speed[:n], torque[:n], h)
    assert rel_diff(y3[:, :12], 0.3 * y_te[:, :12]) <= 1e-12
    # the extra columns switched off = the model built with the TE channel alone (numpy)
    dm_te = dynamics.build_dynamic_model(model, default_tables, channels=("te",))
    _, y_np, _ = dynamics.simulate(dm_te, speed[:n], torque[:n], h)
    assert rel_diff(y_te[:, :-1], y_np) <= 1e-12
    assert rel_diff(y1[:, :12], y_te[:, :12]) > 1e-3  # the extra channels do matter


def test_resource_file_refusals(dm, core_lib):
    data = core_resource.write_core_resource(dm)
    for bad, word in ((b"garbage" * 20, "not a reducer-fmu resource"), (data[:len(data) // 2], "need at least"),
                      (data[:-8] + b"EVREND99", "end marker")):
        with pytest.raises(native_core.CoreError, match=word):
            native_core.Core(core_lib, bad)
    core = native_core.Core(core_lib, data)
    core.init(3000 * RPM, 50.0)
    before = core.state.copy()
    for (s, t), word in (((math.nan, 50.0), "motor_speed is not finite"), ((3000 * RPM, -5.0), "below the excit"),
                         ((2e4 * RPM, 50.0), "top speed"), ((3000 * RPM, 400.0), "outside the excitation")):
        with pytest.raises(native_core.CoreError, match=word):
            core.step(2e-5, s, t)
    assert np.array_equal(core.state, before)  # nothing advanced


# ----------------------------------------------------------------- the two FMUs
def test_native_fmu_validates(fmus):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus["native"])) == []
    tool = shutil.which("fmutool")
    if tool is None:
        pytest.skip("fmutool not installed (pip install fmu-manipulation-toolbox)")
    proc = subprocess.run([tool, "-input", str(fmus["native"]), "-check"], capture_output=True, text=True,
                          timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "ERROR" not in text.upper().replace("NO SEMANTIC ERROR", ""), text


def _variables(fmu):
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.find("ModelVariables"):
        t = next(c for c in sv if c.tag in ("Real", "Integer", "Boolean"))
        out[sv.get("name")] = (sv.get("valueReference"), sv.get("causality"), sv.get("variability"), t.tag,
                               t.get("unit"), t.get("displayUnit"), t.get("min"), t.get("max"))
    return root, out


def test_same_interface_as_the_pythonfmu_fmu(fmus, model):
    root_n, nat = _variables(fmus["native"])
    root_p, py = _variables(fmus["python"])
    assert list(nat) == list(py)
    params = {p.name: p for p in iface.parameters_for(model)}
    for c in dynamics.mesh_forces.CHANNELS:  # the channel switches stay tunable in the native FMU
        assert nat[f"channel_{c}"][1:3] == ("parameter", "fixed") and nat[f"channel_{c}"][3] == "Boolean"
    for name in nat:
        vr, caus, var, *rest = nat[name]
        assert (vr, *rest) == (py[name][0], *py[name][3:]), name
        p = params.get(name)
        if (p is not None and p.native == "constant") or name == iface.OPERATING_POINT_TABLES:
            assert (caus, var) == ("local", "constant"), name
            assert "fixed when the native FMU was built" in root_n.find(
                f"ModelVariables/ScalarVariable[@name='{name}']").get("description")
        else:
            assert (caus, var) == py[name][1:3], name
    cs = root_n.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false" and cs.get("canSerializeFMUstate") == "true"
    assert [f.get("name") for f in cs.find("SourceFiles")] == ["evr_model.c", "evr_core.c", "evr_mesh.c", "evr_fmi2.c",
                                                               "evr_state.c"]
    outs_n = [u.get("index") for u in root_n.find("ModelStructure/Outputs")]
    outs_p = [u.get("index") for u in root_p.find("ModelStructure/Outputs")]
    assert outs_n == outs_p
    step = float(root_n.find("DefaultExperiment").get("stepSize"))
    assert step == float(root_p.find("DefaultExperiment").get("stepSize")) and (step * 1e9).is_integer()
    with zipfile.ZipFile(fmus["native"]) as z:
        names = z.namelist()
    assert {"sources/evr_model.c", "sources/evr_core.c", "sources/evr_fmi2.c", "sources/evr_state.c",
            "sources/evr_core.h", "sources/evr_fmi2.h", "sources/fmi2_api.h",
            "binaries/linux64/EVReducer.so", "resources/evreducer.core"} <= set(names)
    assert not any(n.endswith(".py") for n in names)  # no Python in the native FMU


# the opening of the scripts below: an instance in initialisation mode, its value references
# and its Real outputs' value references
OPEN_FMU = textwrap.dedent('''
    import json, sys, numpy as np
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Integer, fmi2Real, fmi2True, fmi2ValueReference
    def open_fmu(fmu, name):
        md = read_model_description(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="EVReducer", instanceName=name)
        f.instantiate(loggingOn=False)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        return f, vr, outs
''')

# the run-up job's input (harness.runup.ramp.input_signal), the FMI calls fmpy.simulate_fmu makes
# (inputs at t_k, doStep(t_k, h), outputs) through fmpy's FMI functions on preallocated
# arrays: half of the host's time per step with FMU2Slave's list arguments
RUNUP = OPEN_FMU + textwrap.dedent('''
    from harness.runup.ramp import input_signal
    fmu, out, rate = sys.argv[1], sys.argv[2], 50000.0
    sig = input_signal(600.0, 6000.0, float(sys.argv[3]), 50.0, rate)
    f, vr, outs = open_fmu(fmu, "runup")
    f.setReal([vr["motor_speed"], vr["motor_torque"]], [float(sig["motor_speed"][0]), float(sig["motor_torque"][0])])
    f.exitInitializationMode()
    h, n = 1.0 / rate, min(len(sig) - 1, int(sys.argv[4]) if len(sys.argv) > 4 else len(sig))
    vr_in, u = (fmi2ValueReference * 2)(vr["motor_speed"], vr["motor_torque"]), (fmi2Real * 2)()
    vr_out, y_k = (fmi2ValueReference * len(outs))(*outs), (fmi2Real * len(outs))()
    vr_status, status = (fmi2ValueReference * 1)(vr["status"]), (fmi2Integer * 1)()
    c, set_real, do_step, get_real, get_int = f.component, f.fmi2SetReal, f.fmi2DoStep, f.fmi2GetReal, f.fmi2GetInteger
    y, worst = np.empty((n + 1, len(outs))), 0
    get_real(c, vr_out, len(outs), y_k)
    y[0] = y_k
    for k in range(n):
        u[0], u[1] = sig["motor_speed"][k], sig["motor_torque"][k]
        set_real(c, vr_in, 2, u)
        do_step(c, k * h, h, fmi2True)  # fmpy raises on a refusal
        get_real(c, vr_out, len(outs), y_k)
        y[k + 1] = y_k
        get_int(c, vr_status, 1, status)
        worst = max(worst, status[0])
    refused = f.getInteger([vr["refused_steps"]])[0]
    f.terminate(); f.freeInstance()
    np.savez(out, y=y, worst_status=worst, refused=refused)
''')


@pytest.mark.slow
def test_native_equals_pythonfmu_over_the_default_runup(fmus, model, tmp_path):
    """The run-up job's default (600 -> 6000 rpm at 50 N.m, default duration, 50 kHz) with every
    excitation channel on (the default model's): the native FMU, the pythonfmu FMU (compiled core)
    and the pythonfmu FMU without its core (numpy; over the run-up's first NUMPY_STEPS steps, the
    whole 17 s would take minutes on that path) agree to 1e-12; the sensors' outputs are there
    and filled."""
    from harness.runup.ramp import default_duration
    from harness.runup.fmu_model import modal_table

    _, nat = _variables(fmus["native"])
    assert all(nat[f"channel_{c}"][1] == "parameter" for c in dynamics.mesh_forces.CHANNELS)
    assert dynamics.enabled_channels(model) == dynamics.mesh_forces.CHANNELS

    nat_hz, _, zeta = modal_table(model)
    duration = default_duration(nat_hz, zeta, 23.0, 600.0, 6000.0)
    procs = {k: start(RUNUP, fmus[k], tmp_path / f"{k}.npz", duration) for k in ("native", "python")}
    procs["numpy"] = start(RUNUP, fmus["numpy"], tmp_path / "numpy.npz", duration, NUMPY_STEPS)
    for p in procs.values():
        finish(p, timeout=900)
    r = {k: np.load(tmp_path / f"{k}.npz") for k in procs}
    n = int(round(duration * 50000.0))
    for k in r:
        assert r[k]["y"].shape[0] == (n if k != "numpy" else NUMPY_STEPS) + 1, k  # ran to the end
        assert r[k]["worst_status"] == 0 and r[k]["refused"] == 0, k
    assert rel_diff(r["native"]["y"], r["python"]["y"]) <= 1e-12
    d = rel_diff(r["native"]["y"][:NUMPY_STEPS + 1], r["numpy"]["y"])
    print(f"native vs pythonfmu (numpy path) over the default run-up: {d:.3g}")
    assert d <= 1e-12
    assert np.any(r["native"]["y"][:, :12] != 0.0)
    # the sensors' rows follow the seats' in both FMUs, and the native FMU fills them
    names = [name for name, v in nat.items() if v[1] == "output" and v[3] == "Real"]
    sensors = [f"housing.{s.name}.{ax}" for s in model.sensors for ax in ("ax", "ay", "az")]
    assert len(sensors) == 6 and names[12:18] == sensors
    assert [u for u in names if u.startswith("housing.")] == list(dynamics.acc_output_names(model))
    for k in (12, 15):  # each sensor's x row: nonzero and not a copy of a seat's
        col = r["native"]["y"][:, k]
        assert np.max(np.abs(col)) > 1e-3 * np.max(np.abs(r["native"]["y"][:, :12]))
        assert all(rel_diff(col, r["native"]["y"][:, j]) > 1e-3 for j in range(12))


NUMPY_STEPS = 100_000  # 2 s of the run-up


PARAMS_RUN = OPEN_FMU + textwrap.dedent('''
    fmu, out, params = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    f, vr, outs = open_fmu(fmu, "p")
    f.setReal([vr[k] for k in params], list(params.values()))
    f.exitInitializationMode()
    rows, h = [f.getReal(outs)], 2e-5
    for k in range(300):
        f.setReal([vr["motor_speed"], vr["motor_torque"]], [300.0 + 0.5 * k, 60.0])
        f.doStep(k * h, h)
        rows.append(f.getReal(outs))
    f.terminate(); f.freeInstance()
    np.save(out, np.array(rows))
''')


@pytest.mark.slow
def test_tunable_parameters_equal_the_pythonfmu_fmu(fmus, tmp_path):
    """Damping ratios and the excitation gain, changed before initialisation: the native FMU's
    affine damping update equals the pythonfmu FMU's rebuilt modal model."""
    params = {"mesh_damping_ratio": 0.12, "modal_damping_ratio": 0.035, "excitation_gain": 0.6}  # modal damping
    procs = [start(PARAMS_RUN, fmus[k], tmp_path / f"{k}.npy", json.dumps(params)) for k in ("native", "python")]
    procs.append(start(PARAMS_RUN, fmus["native"], tmp_path / "default.npy", "{}"))
    for p in procs:
        finish(p)
    a, b, c = (np.load(tmp_path / f"{k}.npy") for k in ("native", "python", "default"))
    assert rel_diff(a, b) <= 1e-12
    assert rel_diff(a[:, :12], c[:, :12]) > 1e-3  # the parameters did change the response


@pytest.mark.slow
def test_channel_switches_and_validity_warning_equal_the_pythonfmu_fmu(fmus, model, default_tables, tmp_path):
    """The channel switches are tunable in the native FMU: every channel on (the default), the
    load-centre and friction channels off, friction off; native equals pythonfmu to 1e-12, and
    with the extra channels off both equal the model built with the TE channel alone. A torque
    ramp into the flagged 10 N.m column gives the same single validity warning in both FMUs."""
    from test_fmu import PARAMETER_RUN, run_script

    H = 5e-5
    speed = list(np.linspace(2000 * RPM, 4000 * RPM, 250))
    ramp = {"speed": speed, "torque": list(np.linspace(40.0, 90.0, 250))}
    spec = {"all": {"params": {}} | ramp,
            "te_only": {"params": {"channel_load_centre": False, "channel_friction": False}} | ramp,
            "no_friction": {"params": {"channel_friction": False}} | ramp,
            "flagged": {"params": {}, "speed": [3000 * RPM] * 250, "torque": list(np.linspace(50.0, 10.0, 250))}}
    assert dynamics.build_dynamic_model(model, default_tables).channel_names == dynamics.mesh_forces.CHANNELS
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    got, info = {}, {}
    for k in ("native", "python"):
        info[k] = json.loads(run_script(PARAMETER_RUN, fmus[k], tmp_path / f"{k}.npz", tmp_path / "spec.json"))
        got[k] = dict(np.load(tmp_path / f"{k}.npz"))
    for case in spec:
        assert rel_diff(got["native"][case], got["python"][case]) <= 1e-12, case
    for case, channels in (("all", None), ("te_only", ("te",)), ("no_friction", ("te", "load_centre"))):
        d = dynamics.build_dynamic_model(model, default_tables, channels=channels)
        _, y, _ = dynamics.simulate(d, ramp["speed"], ramp["torque"], H)
        assert rel_diff(got["native"][case][:, :-1], y) <= 1e-12, case
    assert rel_diff(got["native"]["te_only"][:, :12], got["native"]["all"][:, :12]) > 1e-3
    assert rel_diff(got["native"]["no_friction"][:, :12], got["native"]["all"][:, :12]) > 1e-6
    warned = {k: [m for s_, m in info[k]["flagged"]["messages"] if s_ == 1 and "outside the linear model" in m]
              for k in info}
    assert len(warned["native"]) == 1 and "contact loss" in warned["native"][0], info["native"]["flagged"]
    # the same words (the native logger doubles '%': its message is also a printf format, evr_fmi2.c)
    assert [m.replace("%%", "%") for m in warned["native"]] == warned["python"]
    for k in info:
        assert not any("outside the linear model" in m for case in ("all", "te_only", "no_friction")
                       for _, m in info[k][case]["messages"]), k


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


BAD_RUN = textwrap.dedent('''
    import json, math, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy import calloc, free
    fmu = sys.argv[1]
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu)
    log = []
    def logger(env, name, status, category, message):
        log.append([int(status), message.decode()])
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    def call(f, *a):
        try:
            r = f(*a)
            return 0, r
        except FMICallException as e:
            return int(e.status), None
    def new(name, params=None, ints=None, bools=None):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="EVReducer", instanceName=name)
        f.instantiate(callbacks=cb, loggingOn=False)  # debug logging off: errors must still be logged
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        res = {k: call(f.setReal, [vr[k]], [v])[0] for k, v in (params or {}).items()}
        res.update({k: call(f.setInteger, [vr[k]], [v])[0] for k, v in (ints or {}).items()})
        res.update({k: call(f.setBoolean, [vr[k]], [v])[0] for k, v in (bools or {}).items()})
        res["init"] = call(f.exitInitializationMode)[0]
        return f, res
    rpm = 2 * math.pi / 60
    out, h = {}, 2e-5
    f, _ = new("a")
    t = 0.0
    for name, (s, T) in {"nan_speed": (math.nan, 50.0), "inf_torque": (3000 * rpm, math.inf),
                         "negative_speed": (-1.0, 50.0), "above_range_speed": (10001 * rpm, 50.0),
                         "coast_below_tables": (3000 * rpm, -5.0), "zero_torque": (3000 * rpm, 0.0),
                         "torque_above_tables": (3000 * rpm, 400.0)}.items():
        del log[:]
        f.setReal([vr["motor_speed"], vr["motor_torque"]], [s, T])
        st = call(f.doStep, t, h)[0]
        f.setReal([vr["motor_speed"], vr["motor_torque"]], [3000 * rpm, 50.0])
        ok = call(f.doStep, t, h)[0]
        t += h
        out[name] = {"status": st, "log": list(log), "recovered": ok,
                     "counters": f.getInteger([vr["status"], vr["refused_steps"]])}
    for name, step in {"step_zero": 0.0, "step_nan": math.nan, "step_negative": -h}.items():
        del log[:]
        out[name] = {"status": call(f.doStep, t, step)[0], "log": list(log)}
    del log[:]
    out["time_jump"] = {"status": call(f.doStep, t + 0.5, h)[0], "log": list(log),
                        "status_output": f.getInteger([vr["status"]])[0]}
    # parameters: a build constant, out-of-range values; a corrupt serialised state
    for name, (params, ints, bools) in {"Ra_constant": ({"Ra": 1.2e-6}, None, None),
                                        "waves_constant": (None, {"waviness_waves_per_rev": 3}, None),
                                        "op_tables_constant": (None, None, {"operating_point_tables": True}),
                                        "damping_out_of_range": ({"mesh_damping_ratio": 0.5}, None, None),
                                        "gain_negative": ({"excitation_gain": -1.0}, None, None)}.items():
        del log[:]
        g, res = new(name, params, ints, bools)
        res["step"] = call(g.doStep, 0.0, h)[0]
        res["log"] = list(log)
        g.terminate(); g.freeInstance()
        out[name] = res
    # the build constant at its build value is accepted and reads back
    g, res = new("op_tables_false", bools={"operating_point_tables": False})
    res["value"] = g.getBoolean([vr["operating_point_tables"]])[0]
    g.terminate(); g.freeInstance()
    out["op_tables_false"] = res
    del log[:]
    out["garbage_state"] = {"status": call(f.deSerializeFMUstate, b"garbage" * 20)[0], "log": list(log)}
    f.terminate(); f.freeInstance()
    print(json.dumps(out))
''')


@pytest.mark.slow
def test_native_bad_inputs_get_fmi2error_and_a_logged_message(fmus):
    r = json.loads(run(BAD_RUN, fmus["native"]))
    words = {"nan_speed": "motor_speed is not finite", "inf_torque": "motor_torque is not finite",
             "negative_speed": "negative", "above_range_speed": "top speed", "coast_below_tables": "below the excit",
             "zero_torque": "below the excit",
             "torque_above_tables": "outside the excitation tables"}
    for k, (name, word) in enumerate(words.items()):
        case = r[name]
        assert case["status"] == 3 and case["recovered"] == 0, (name, case)
        assert any(s == 3 and word in m for s, m in case["log"]), (name, case["log"])
        assert case["counters"] == [0, k + 1], name  # status of the recovered step, refusals so far
    for name in ("step_zero", "step_nan", "step_negative"):
        assert r[name]["status"] == 3 and any("communication step" in m or "not finite" in m
                                               for _, m in r[name]["log"]), name
    jump = r["time_jump"]
    # fmi2Warning (fmpy does not raise on it): the status output and the log say it
    assert jump["status_output"] == 1 and any(s == 1 and "jumps to" in m for s, m in jump["log"]), jump
    for name, word in {"Ra_constant": "fixed in the native FMU", "waves_constant": "fixed in the native FMU",
                       "op_tables_constant": "fixed in the native FMU",
                       "damping_out_of_range": "outside", "gain_negative": "outside"}.items():
        case = r[name]
        assert 3 in [v for k, v in case.items() if k not in ("init", "step", "log")], (name, case)
        assert any(word in m for _, m in case["log"]), (name, case["log"])
    assert r["op_tables_false"] == {"operating_point_tables": 0, "init": 0, "value": False}
    assert r["garbage_state"]["status"] == 3
    assert any("not a serialised EVReducer state" in m for _, m in r["garbage_state"]["log"])
    text = json.dumps(r)
    assert "np.float64" not in text  # plain numbers in messages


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


# ----------------------------------------------------------------- DOE: new resource, no recompiling
def test_rewritten_resource_equals_the_pythonfmu_recomputation(fmus, model, unzipped_native, tmp_path, core_lib):
    """A DOE run on the native kind rewrites resources/evreducer.core for its surface errors:
    its outputs equal the in-process model of the same parameters, and the binary is untouched."""
    d = tmp_path / "run"
    shutil.copytree(unzipped_native, d)
    so = (d / "binaries" / "linux64" / "EVReducer.so").read_bytes()
    m_run = with_overrides(model, **{"surface.ra_um": 1.3, "surface.pinion.waviness_pp_um": 4.0})
    t_run = excitation.build_tables(m_run)
    target = rewrite_resource(d, m_run, t_run)
    assert (d / "binaries" / "linux64" / "EVReducer.so").read_bytes() == so
    core = native_core.Core(core_lib, target.read_bytes())
    n = 200
    speed, torque = _ramp(n)
    _, yc, _ = native_core.simulate(core, speed[:n], torque[:n], 2e-5)
    _, y, _ = dynamics.simulate(dynamics.build_dynamic_model(m_run, t_run), speed[:n], torque[:n], 2e-5)
    assert rel_diff(yc[:, :-1], y) <= 1e-12
    # the build constants the C layer serves are the run's
    text = target.read_bytes()
    assert b"Ra" in text and text[40:104].rstrip(b"\0").decode() == ET.parse(
        d / "modelDescription.xml").getroot().get("guid")


@pytest.mark.slow
def test_doe_on_the_native_kind_equals_the_python_kind(tmp_path):
    """``reducer doe --fmu-kind native`` (resource file rewritten per run, no recompiling) gives the
    metrics of ``--fmu-kind python`` for the same design, to 1e-12. Run in ``tmp_path``: the FMU cache
    (``build/fmu-cache`` of the working directory) is this test's own."""
    import csv

    procs = {k: subprocess.Popen([sys.executable, "-m", "harness.cli", "doe", str(DEFAULT_MODEL), "--fmu-kind", k,
                                  "--samples", "11", "--max-runs", "2", "--no-analysis", "--workers", "0", "--out", str(tmp_path / k), "--quiet"],
                                 cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in ("native", "python")}
    for k, p in procs.items():
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, (k, err[-3000:])
    assert len(list((tmp_path / "build" / "fmu-cache").glob("*-native/EVReducer.fmu"))) == 1
    rows = {}
    for k in procs:
        with open(tmp_path / k / "runs.csv", newline="") as f:
            rows[k] = list(csv.DictReader(f))
    assert len(rows["native"]) == len(rows["python"]) == 2
    metrics = [c for c in rows["python"][0] if c.endswith("_m_s2") or c.endswith("_m")]
    assert metrics
    worst = 0.0
    for a, b in zip(rows["native"], rows["python"]):
        assert a["run_id"] == b["run_id"] and a["status"] == b["status"] == "ok", (a["error"], b["error"])
        assert all(a[f] == b[f] for f in ("ra_um", "waviness_pp_um", "waviness_angle_deg")), (a, b)
        for col in metrics:
            worst = max(worst, abs(float(a[col]) - float(b[col])) / abs(float(b[col])))
    print(f"DOE native vs python kind: largest relative difference of a metric {worst:.3g}")
    assert worst <= 1e-12
    # the runs' surface errors differ, and so do their metrics: each native run got its own resource file
    assert rows["native"][0]["ra_um"] != rows["native"][1]["ra_um"]
    assert rows["native"][0][metrics[0]] != rows["native"][1][metrics[0]]


@pytest.mark.slow
def test_runup_job_on_the_native_kind(tmp_path, model, default_tables):
    """``reducer runup --fmu-kind native`` builds the native FMU (its own cache entry), runs it through
    fmpy and writes the run-up: its accelerations are the in-process model's (runup.npz keeps float32)."""
    from harness.runup import ramp as runup

    out = tmp_path / "runup"
    cmd = [sys.executable, "-m", "harness.cli", "runup", str(DEFAULT_MODEL), "--fmu-kind", "native", "--out", str(out),
           "--rpm-from", "2400", "--rpm-to", "2600", "--duration", "0.25", "--no-uff", "--quiet"]
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert [f.name for f in (tmp_path / "build" / "fmu-cache").glob("*-native/*.fmu")] == ["EVReducer.fmu"]
    npz = np.load(out / "runup.npz")
    ref = runup.simulate_in_process(dynamics.build_dynamic_model(model, default_tables),
                                    runup.input_signal(2400.0, 2600.0, 0.25, 50.0, 50000.0))
    n = ref.size
    assert npz["time"].size == n
    for c in runup.CHANNELS:
        scale = np.abs(ref[c]).max()
        assert scale > 0 and np.abs(npz[c] - ref[c]).max() <= 1e-6 * scale, c
    assert json.loads((out / "resonances.json").read_text())["sample_rate_hz"] == 50000.0
