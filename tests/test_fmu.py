"""The product FMU (issue 4): build, model description, equality with the in-process model,
hosts (fmpy, libcosimpy), parameters, state, bad inputs, several FMUs in one process.

The FMU is built once per session. FMU simulations run in fresh interpreters: building
imports the slave module in this process, and pythonfmu would otherwise be served the
build's copy of the module; a fatal FMU error can also not take pytest down with it.
The scripts use fmpy's low-level ``FMU2Slave`` with a logger callback, so every call's
status and every logged message is seen.
"""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import textwrap
import zipfile
import xml.etree.ElementTree as ET
from io import BytesIO

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.fmu.build import build_fmu, read_build_info
from reducer_fmu.fmu.bundle import package_digest
from reducer_fmu.fmu.variables import STATUS_OUTPUTS, model_outputs, parameters_for
from reducer_fmu.fmu.slave import EVReducer
from reducer_fmu.fmu.state import STATE_SCHEMA
from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.model.schema import RPM, load_model, with_overrides

from conftest import DEFAULT_MODEL, ROOT

OUTPUTS = model_outputs(load_model(DEFAULT_MODEL))  # the default model's: seats, its sensors, the scalars

H = 5e-5
N_STEPS = 600
SAVE_AT = 300


def ramp_inputs(n=N_STEPS):
    """Speed 1000 -> 5000 rpm and torque 40 -> 120 N.m: crosses table speeds and torques."""
    k = np.arange(n + 1)
    return 1000.0 * RPM + 4000.0 * RPM * k / n, 40.0 + 80.0 * k / n


# ----------------------------------------------------------------- subprocess scripts
PRELUDE = textwrap.dedent('''
    import json, math, sys
    import numpy as np
    from fmpy import calloc, extract, free, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    UNZIPPED, LIVE = {}, []

    class Inst:
        """One FMU instance through fmpy's low-level API; every call returns its status.

        Instances of one FMU share one extraction, and close_all() frees them before the
        interpreter exits: several separately extracted copies of a pythonfmu 0.7.0 FMU
        left alive at exit intermittently corrupted the heap at exit.
        """
        def __init__(self, fmu, name, params=None, speed=None, torque=None):
            self.md = read_model_description(fmu)
            if fmu not in UNZIPPED:
                UNZIPPED[fmu] = extract(fmu)
            self.dir = UNZIPPED[fmu]
            self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
            self.types = {v.name: v.type for v in self.md.modelVariables}
            self.out_vr = [v.valueReference for v in self.md.modelVariables
                           if v.causality == "output" and v.type == "Real"]
            self.messages = []
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._cb = cb
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, instanceName=name,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier)
            self.fmu.instantiate(callbacks=cb, loggingOn=True)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            for k, v in (params or {}).items():
                if self.types[k] == "Integer":
                    self.fmu.setInteger([self.vr[k]], [int(v)])
                elif self.types[k] == "Boolean":
                    self.fmu.setBoolean([self.vr[k]], [bool(v)])
                else:
                    self.fmu.setReal([self.vr[k]], [float(v)])
            if speed is not None:
                self.set_inputs(speed, torque)
            self.init_status = self.call(self.fmu.exitInitializationMode)
            LIVE.append(self)

        def close(self):
            if self in LIVE:
                LIVE.remove(self)
                return self.call(self.fmu.terminate), self.call(self.fmu.freeInstance)
            return None

        def _log(self, env, inst, status, category, message):
            self.messages.append([int(status), message.decode(errors="replace")])

        def call(self, f, *args):
            try:
                f(*args)
                return 0
            except FMICallException as exc:
                return int(exc.status)

        def set_inputs(self, speed, torque):
            self.fmu.setReal([self.vr["motor_speed"], self.vr["motor_torque"]], [float(speed), float(torque)])

        def step(self, t, h, speed=None, torque=None):
            if speed is not None:
                self.set_inputs(speed, torque)
            return self.call(self.fmu.doStep, t, h)

        def outputs(self):
            return self.fmu.getReal(self.out_vr)

        def pop_messages(self):
            m, self.messages = self.messages, []
            return m

    def ramp(n):
        k = np.arange(n + 1)
        rpm = 2.0 * math.pi / 60.0
        return 1000.0 * rpm + 4000.0 * rpm * k / n, 40.0 + 80.0 * k / n

    def close_all():
        for i in list(LIVE):
            i.close()

    fmu, out = sys.argv[1], sys.argv[2]
''')

MAIN_RUN = PRELUDE + textwrap.dedent('''
    H, N, SAVE = float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
    speed, torque = ramp(N)
    a = Inst(fmu, "a", speed=speed[0], torque=torque[0])
    rows, statuses = [a.outputs()], [a.init_status]
    for k in range(N):
        if k == SAVE:
            saved = a.fmu.getFMUstate()
            blob = a.fmu.serializeFMUstate(saved)
        statuses.append(a.step(k * H, H, speed[k], torque[k]))
        rows.append(a.outputs())
    # restore the mid-run state in the same instance and replay
    a.fmu.setFMUstate(saved)
    replay = [a.outputs()]
    for k in range(SAVE, N):
        statuses.append(a.step(k * H, H, speed[k], torque[k]))
        replay.append(a.outputs())
    # a second instance (started elsewhere) restores the serialised bytes and replays
    b = Inst(fmu, "b", speed=3000.0 * 2 * math.pi / 60, torque=80.0)
    h_jitter = float(np.nextafter(H, 1.0))  # as fmpy's (n+1)h - nh: another propagator-cache history
    for k in range(5):
        b.step(k * h_jitter, h_jitter)
    restored = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(restored)
    restored_inputs = b.fmu.getReal([b.vr["motor_speed"], b.vr["motor_torque"]])
    other = [b.outputs()]
    for k in range(SAVE, N):
        statuses.append(b.step(k * H, H, speed[k], torque[k]))
        other.append(b.outputs())
    # two more instances stepped alternately, one with the ramp, one at constant inputs
    c = Inst(fmu, "c", speed=speed[0], torque=torque[0])
    d = Inst(fmu, "d", speed=2000.0 * 2 * math.pi / 60, torque=150.0)
    interleaved = [c.outputs()]
    for k in range(N):
        statuses.append(c.step(k * H, H, speed[k], torque[k]))
        statuses.append(d.step(k * H, H))
        interleaved.append(c.outputs())
    np.savez(out, rows=np.array(rows), replay=np.array(replay), other=np.array(other),
             interleaved=np.array(interleaved), statuses=np.array(statuses), blob=np.frombuffer(blob, np.uint8))
    print(json.dumps({"messages": a.messages + b.messages, "restored_inputs": restored_inputs,
                      "saved_inputs": [speed[SAVE - 1], torque[SAVE - 1]]}))
    close_all()
''')

BAD_INPUTS = PRELUDE + textwrap.dedent('''
    H = 5e-5
    rpm = 2.0 * math.pi / 60.0
    good = (3000.0 * rpm, 50.0)
    a = Inst(fmu, "a", speed=good[0], torque=good[1])
    a.pop_messages()
    inputs = {"nan_speed": (math.nan, 50.0), "inf_torque": (good[0], math.inf),
              "negative_speed": (-10.0, 50.0), "above_range_speed": (10001.0 * rpm, 50.0),
              "below_tables_torque": (good[0], 5.0), "zero_torque": (good[0], 0.0),
              "coast_above_tables": (good[0], -400.0),
              "torque_above_tables": (good[0], 400.0)}
    result, t = {}, 0.0
    for name, (s, T) in inputs.items():
        before = a.outputs()
        status = a.step(t, H, s, T)
        held = a.outputs() == before
        msgs = a.pop_messages()
        recovered = a.step(t, H, *good)  # same communication point: the bad step did not advance
        t += H
        result[name] = {"status": status, "messages": msgs, "outputs_held": held, "recovered": recovered}
    for name, h in {"step_nan": math.nan, "step_negative": -H, "step_zero": 0.0}.items():
        status = a.step(t, h, *good)
        result[name] = {"status": status, "messages": a.pop_messages(), "recovered": a.step(t, H)}
        t += H
    for name, (s, T) in {"zero_speed": (0.0, 50.0), "below_first_table_speed": (300.0 * rpm, 50.0)}.items():
        status = a.step(t, H, s, T)
        t += H
        result[name] = {"status": status, "messages": a.pop_messages(), "outputs": a.outputs()}
    # a long communication step is split internally
    status = a.step(t, 0.01, *good)
    result["long_step"] = {"status": status, "messages": a.pop_messages(), "outputs": a.outputs()}
    t += 0.01
    # invalid parameters (and inputs at initialisation): exit_initialization_mode fails
    bad_params = {"Ra_negative": ({"Ra": -1e-6}, None), "Ra_nan": ({"Ra": math.nan}, None),
                  "cutoff_zero": ({"cutoff_frequency": 0.0}, None),
                  "cutoff_below_first_mode": ({"cutoff_frequency": 1.0}, None),
                  "gain_negative": ({"excitation_gain": -1.0}, None),
                  "waviness_angle_100deg": ({"waviness_angle": math.radians(100.0)}, None),
                  "mesh_damping_out_of_range": ({"mesh_damping_ratio": 0.5}, None),
                  "waves_negative": ({"waviness_waves_per_rev": -3}, None),
                  "torque_below_tables_at_initialisation": ({}, (good[0], -2.0))}
    for name, (params, inp) in bad_params.items():
        s, T = inp or good
        b = Inst(fmu, name, params=params, speed=s, torque=T)
        init_msgs = b.pop_messages()
        step = b.step(0.0, H)
        result[name] = {"status": b.init_status, "messages": init_msgs, "step_status": step,
                        "step_messages": b.pop_messages(),
                        "closed": b.close()}
    # state: garbage bytes, a state of another configuration, then a valid state again
    c = Inst(fmu, "c", speed=good[0], torque=good[1])
    valid = c.fmu.getFMUstate()
    c.pop_messages()
    for name, blob in {"garbage_state": b"garbage" * 10, "foreign_state": None}.items():
        if blob is None:
            other = Inst(fmu, "other", params={"cutoff_frequency": 5000.0}, speed=good[0], torque=good[1],
        )
            blob = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
        st = c.fmu.deSerializeFMUstate(blob)
        before = c.outputs()
        status = c.call(c.fmu.setFMUstate, st)
        msgs = c.pop_messages()
        held = c.outputs() == before
        step = c.step(0.0, H)
        step_msgs = c.pop_messages()
        c.fmu.setFMUstate(valid)
        result[name] = {"status": status, "messages": msgs, "outputs_held": held, "step_status": step,
                        "step_messages": step_msgs, "recovered": c.step(0.0, H)}
    # the host and a healthy instance are still fine
    result["alive"] = {"status": a.step(t, H, *good), "outputs": a.outputs()}
    close_all()
    print(json.dumps(result))
''')

PARAMETER_RUN = PRELUDE + textwrap.dedent('''
    H = 5e-5
    with open(sys.argv[3]) as f:
        spec = json.load(f)
    res = {}
    arrays = {}
    for name, case in spec.items():
        i = Inst(fmu, name, params=case["params"], speed=case["speed"][0], torque=case["torque"][0])
        rows = [i.outputs()]
        for k, (s, T) in enumerate(zip(case["speed"], case["torque"])):
            assert i.step(k * H, H, s, T) == 0, i.messages
            rows.append(i.outputs())
        arrays[name] = np.array(rows)
        res[name] = {"init_status": i.init_status, "messages": i.messages}
    np.savez(out, **arrays)
    close_all()
    print(json.dumps(res))
''')

FMPY_RUN = textwrap.dedent('''
    import sys, numpy as np
    from fmpy import read_model_description, simulate_fmu
    fmu, out, H, n = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    sig = np.array([(0.0, 150.0, 40.0), (n * H, 500.0, 120.0)],
                   dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    md = read_model_description(fmu)
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    res = simulate_fmu(fmu, stop_time=n * H, output_interval=H, input=sig, output=outs)
    np.savez(out, time=res["time"], y=np.array([res[k] for k in outs]).T)
''')

LIBCOSIM_RUN = textwrap.dedent('''
    import sys, numpy as np
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    fmu, out, H, n = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    step_ns = int(round(H * 1e9))
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="reducer"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    outs = sys.argv[5].split(",")
    manip = CosimManipulator.create_override()
    obs = CosimObserver.create_last_value()
    ex.add_manipulator(manip)
    ex.add_observer(obs)
    def inputs(t):
        return np.interp(t, [0.0, n * H], [150.0, 500.0]), np.interp(t, [0.0, n * H], [40.0, 120.0])
    s0, T0 = inputs(0.0)
    ex.real_initial_value(idx, refs["motor_speed"], float(s0))
    ex.real_initial_value(idx, refs["motor_torque"], float(T0))
    rows, times = [], []
    for k in range(n):
        s, T = inputs(k * step_ns * 1e-9)
        manip.slave_real_values(idx, [refs["motor_speed"], refs["motor_torque"]], [float(s), float(T)])
        assert ex.step(), f"step {k} failed"
        rows.append(obs.last_real_values(idx, [refs[o] for o in outs]))
        times.append((k + 1) * step_ns * 1e-9)
    np.savez(out, time=np.array(times), y=np.array(rows))
''')

WITH_NULL_RUN = "import reducer_fmu\n" + PRELUDE + textwrap.dedent('''
    H, N = float(sys.argv[3]), int(sys.argv[4])
    null_fmu = sys.argv[5]
    speed, torque = ramp(N)
    r = Inst(fmu, "reducer", speed=speed[0], torque=torque[0])
    z = Inst(null_fmu, "null", speed=speed[0], torque=torque[0])
    rows, zero_max = [r.outputs()], 0.0
    for k in range(N):
        assert z.step(k * H, H, speed[k], torque[k]) == 0
        assert r.step(k * H, H, speed[k], torque[k]) == 0
        rows.append(r.outputs())
        zero_max = max(zero_max, max(abs(v) for v in z.outputs()))
    np.save(out, np.array(rows))
    close_all()
    print(json.dumps({"null_max_abs": zero_max, "null_outputs": len(z.out_vr), "messages": r.messages}))
''')


def run_script(script: str, *args, timeout=240) -> str:
    """Run a script in a fresh interpreter; return its stdout (fail with its stderr)."""
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc.stdout


def start_script(script: str, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def finish(proc: subprocess.Popen, timeout=240) -> str:
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-4000:]
    return out


def rel_diff(a, b) -> float:
    """Largest per-output max |a - b| / max |b| over the columns of two (n, outputs) arrays."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.max(np.abs(b), axis=0)
    scale[scale == 0.0] = 1.0
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def default_model():
    return load_model(DEFAULT_MODEL)


@pytest.fixture(scope="session")
def built(pythonfmu_fmu, default_tables):
    return {"path": pythonfmu_fmu, "tables": default_tables}


@pytest.fixture(scope="session")
def fmu_path(built):
    return built["path"]


@pytest.fixture(scope="session")
def dm(built, default_model):
    return dynamics.build_dynamic_model(default_model, built["tables"])


@pytest.fixture(scope="session")
def main_runs(fmu_path, tmp_path_factory):
    """The main scenario, run twice in two fresh interpreters (side by side)."""
    d = tmp_path_factory.mktemp("main")
    procs = [start_script(MAIN_RUN, fmu_path, d / f"run{i}.npz", H, N_STEPS, SAVE_AT) for i in range(2)]
    outs = [finish(p) for p in procs]
    return [dict(np.load(d / f"run{i}.npz")) | json.loads(outs[i]) for i in range(2)]


@pytest.fixture(scope="session")
def bad_inputs(fmu_path, tmp_path_factory):
    return json.loads(run_script(BAD_INPUTS, fmu_path, tmp_path_factory.mktemp("bad") / "x"))


# ----------------------------------------------------------------- fast unit tests
def _state(n=10):
    return {"schema": STATE_SCHEMA, "config": "m|hash|20000.0|1.0", "x": np.arange(n, dtype=float),
            "y": np.linspace(0, 1, len(OUTPUTS)), "inputs": np.array([100.0, 50.0]),
            "counters": np.array([2.0, 5.0])}


def test_state_bytes_round_trip_and_refusals():
    s = _state()
    back = EVReducer._fmu_state_from_bytes(EVReducer._fmu_state_to_bytes(s))
    assert set(back) == set(s)
    for k in ("x", "y", "inputs", "counters"):
        assert back[k].dtype == np.float64 and np.array_equal(back[k], s[k])
    assert back["schema"] == STATE_SCHEMA and back["config"] == s["config"]

    def refused(data):
        st = EVReducer._fmu_state_from_bytes(data)
        assert set(st) == {"schema", "refused"}, st
        return st["refused"]

    assert "not a serialised EVReducer state" in refused(b"garbage")
    # an object array would need pickle: refused, not unpickled
    buf = BytesIO()
    np.savez(buf, schema=np.str_(STATE_SCHEMA), config=np.str_("c"), x=np.array([{"a": 1}], dtype=object),
             y=np.zeros(3), inputs=np.zeros(2), counters=np.zeros(2))
    assert "pickle" in refused(buf.getvalue())
    for bad in ({"schema": np.str_("other schema v9")}, {"x": np.zeros((2, 2))}, {"extra": np.zeros(1)},
                {"config": np.zeros(1)}):
        fields = {k: (np.str_(v) if isinstance(v, str) else v) for k, v in s.items()} | bad
        buf = BytesIO()
        np.savez(buf, **fields)
        assert "not a serialised" in refused(buf.getvalue())
    # a refused state survives the round trip as refused
    again = EVReducer._fmu_state_from_bytes(EVReducer._fmu_state_to_bytes(
        {"schema": STATE_SCHEMA, "refused": "why"}))
    assert again == {"schema": STATE_SCHEMA, "refused": "why"}


def test_package_digest_sees_every_python_file(tmp_path):
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    d0 = package_digest(tmp_path / "pkg")
    (tmp_path / "pkg" / "notes.txt").write_text("not code")
    assert package_digest(tmp_path / "pkg") == d0
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 3\n")
    assert package_digest(tmp_path / "pkg") != d0


def test_build_refuses_tables_of_another_model(tmp_path, built):
    tables = dict(built["tables"], model_hash=np.str_("0123456789abcdef"))
    with pytest.raises(ValueError, match="tables are for model 0123456789abcdef"):
        build_fmu(DEFAULT_MODEL, tmp_path, tables=tables)


# ----------------------------------------------------------------- build and description
def test_fmu_contents(built, default_model):
    path = built["path"]
    assert path.name == "EVReducer.fmu" and path.is_file()
    info = read_build_info(path)
    assert info["model_hash"] == default_model.hash
    assert info["package_digest"] == package_digest(ROOT / "reducer_fmu")
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        assert z.read("resources/slavemodule.txt").decode() == info["module"]
        tables = excitation.load_tables(BytesIO(z.read("resources/tables.npz")))
    assert info["module"].startswith(f"evreducer_{default_model.hash}_")
    assert f"resources/{info['module']}.py" in names
    assert "resources/model/ev_reducer.toml" in names and "binaries/linux64/EVReducer.so" in names
    assert "resources/libevr_core.so" in names  # the compiled step the slave uses
    package = [n for n in names if n.startswith("resources/reducer_fmu/")]
    assert "resources/reducer_fmu/dynamics/forced_response.py" in package
    assert "resources/reducer_fmu/structure/modal.py" in package
    code = (".py", ".c", ".h")
    assert all(n.endswith(code) for n in package), [n for n in package if not n.endswith(code)]
    assert "resources/reducer_fmu/fmu/native/evr_core.c" in package
    assert str(tables["model_hash"]) == default_model.hash
    assert np.array_equal(tables["ste"], built["tables"]["ste"])


def test_build_script_prints_the_fmu_path(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), str(DEFAULT_MODEL), "--out",
                           str(tmp_path / "dist")], capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(tmp_path / "dist" / "EVReducer.fmu")
    assert (tmp_path / "dist" / "EVReducer.fmu").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text("[meta]\nname = 1\n")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), str(bad), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2 and "bad.toml" in proc.stderr


def test_fmpy_validation_finds_no_problem(fmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path)) == []


def test_fmutool_check_passes(fmu_path):
    tool = shutil.which("fmutool")
    if tool is None:
        pytest.skip("fmutool not installed (pip install fmu-manipulation-toolbox)")
    proc = subprocess.run([tool, "-input", str(fmu_path), "-check"], capture_output=True, text=True, timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "ERROR" not in text.upper().replace("NO SEMANTIC ERROR", ""), text


def test_model_description_is_complete(fmu_path, default_model, built):
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == "EVReducer"
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate", "canHandleVariableCommunicationStepSize"):
        assert cs.get(flag) == "true"
    de = root.find("DefaultExperiment")
    # a whole number of nanoseconds (libcosim's clock): 20 us, 50 kHz
    assert float(de.get("stepSize")) == 2e-5 and float(de.get("stopTime")) == 1.0
    assert (float(de.get("stepSize")) * 1e9).is_integer()
    # the run-up and the DOE sample at the FMU's default step (one constant, harness.runup.job)
    from harness.runup.settings import DEFAULT_SAMPLE_RATE

    assert 1.0 / DEFAULT_SAMPLE_RATE == float(de.get("stepSize"))
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    assert all(u.find("BaseUnit") is not None for u in units.values())
    rpm = units["rad/s"].find("DisplayUnit")
    assert rpm.get("name") == "rpm" and float(rpm.get("factor")) == pytest.approx(60.0 / (2.0 * math.pi), rel=1e-15)
    assert units["rad/s"].find("BaseUnit").attrib == {"rad": "1", "s": "-1"}
    svs = root.find("ModelVariables").findall("ScalarVariable")
    by_name = {sv.get("name"): (i + 1, sv) for i, sv in enumerate(svs)}
    for sv in svs:
        assert sv.get("variability") and sv.get("description"), sv.get("name")
    expected_units = {"motor_speed": ("rad/s", "rpm"), "motor_torque": ("N.m", None), "Ra": ("m", "um"),
                      "waviness_pp": ("m", "um"), "waviness_angle": ("rad", "deg"), "cutoff_frequency": ("Hz", None),
                      "dte": ("m", "um"), "mesh_force": ("N", None), "output_speed": ("rad/s", "rpm"),
                      "output_torque": ("N.m", None), "mesh_power_loss": ("W", None), "ste": ("m", "um"),
                      "pinion_angle": ("rad", "deg"), "waviness_phase": ("rad", "deg"),
                      "gear_waviness_pp": ("m", "um"), "gear_waviness_angle": ("rad", "deg")}
    expected_units |= {n: ("m/s2", None) for n in dynamics.acc_output_names(default_model)}
    assert "housing.output_bearing.ay" in expected_units  # the model's sensors are outputs too
    for name, (unit, display) in expected_units.items():
        real = by_name[name][1].find("Real")
        assert (real.get("unit"), real.get("displayUnit")) == (unit, display), name
    # causality / variability
    params = [p.name for p in parameters_for(default_model)]
    assert params[:8] == ["Ra", "waviness_pp", "waviness_angle", "waviness_waves_per_rev", "mesh_damping_ratio",
                          "modal_damping_ratio", "cutoff_frequency", "excitation_gain"]
    # the Rayleigh targets are not offered: the default model has modal damping
    assert "modal_damping_ratio_1" not in by_name
    assert {"channel_te", "channel_load_centre", "channel_friction", "waviness_phase", "gear_waviness_pp",
            "gear_waviness_waves_per_rev"} <= set(params)
    for p in params:
        assert (by_name[p][1].get("causality"), by_name[p][1].get("variability")) == ("parameter", "fixed")
    assert by_name["waviness_waves_per_rev"][1].find("Integer").get("start") == "70"
    for c in ("te", "load_centre", "friction"):  # the shipped model has every channel on
        assert by_name[f"channel_{c}"][1].find("Boolean").get("start") == "true"
    # start values are the model file's, exactly
    m = default_model
    starts = {"Ra": m.surface.ra, "waviness_pp": m.surface.pinion.pp, "waviness_angle": m.surface.pinion.theta,
              "mesh_damping_ratio": m.damping.zeta_m, "modal_damping_ratio": m.damping.modal_ratio,
              "cutoff_frequency": dynamics.DEFAULT_CUTOFF_HZ,
              "excitation_gain": 1.0, "motor_speed": m.operating.speed, "motor_torque": m.operating.torque}
    for name, value in starts.items():
        assert float(by_name[name][1].find("Real").get("start")) == value, name
    speed = by_name["motor_speed"][1].find("Real")
    assert float(speed.get("min")) == 0.0 and float(speed.get("max")) == built["tables"]["speed"][-1]
    outputs = [n for n, (_, sv) in by_name.items() if sv.get("causality") == "output"]
    assert tuple(outputs) == OUTPUTS + STATUS_OUTPUTS
    for name in STATUS_OUTPUTS:
        assert by_name[name][1].find("Integer") is not None and by_name[name][1].get("variability") == "discrete"
    structure = root.find("ModelStructure")
    listed = [int(u.get("index")) for u in structure.find("Outputs")]
    assert listed == [by_name[n][0] for n in outputs]
    initial = {int(u.get("index")): u.get("dependencies") for u in structure.find("InitialUnknowns")}
    knowns = sorted(by_name[n][0] for n in ["motor_speed", "motor_torque"] + params)
    assert sorted(initial) == listed
    assert all(d == " ".join(map(str, knowns)) for d in initial.values())
    assert all(u.get("dependencies") == "" for u in structure.find("Outputs"))


# ----------------------------------------------------------------- behaviour (subprocess)
@pytest.mark.slow
def test_fmu_equals_in_process_model(main_runs, dm):
    speed, torque = ramp_inputs()
    _, y, state = dynamics.simulate(dm, speed[:N_STEPS], torque[:N_STEPS], H)
    fmu = main_runs[0]["rows"]
    assert fmu.shape == (N_STEPS + 1, len(OUTPUTS))
    assert np.all(main_runs[0]["statuses"] == 0)
    assert rel_diff(fmu[:, :-1], y) <= 1e-12
    # pinion_angle is the accumulated pinion rotation, the state's phi
    assert fmu[-1, -1] == pytest.approx(state[0], rel=1e-15)
    assert fmu[-1, -1] == pytest.approx(float(np.sum(speed[:N_STEPS])) * H, rel=1e-12)


@pytest.mark.slow
def test_same_inputs_give_bit_identical_outputs_across_runs(main_runs):
    a, b = main_runs
    assert np.array_equal(a["rows"], b["rows"])
    assert np.any(a["rows"][:, :12] != 0.0)


@pytest.mark.slow
def test_state_restore_and_replay_is_bit_identical(main_runs):
    r = main_runs[0]
    tail = r["rows"][SAVE_AT:]
    assert np.array_equal(r["replay"], tail)  # same instance, fmi2SetFMUstate
    assert np.array_equal(r["other"], tail)  # another instance, from the serialised bytes
    assert bytes(r["blob"][:2]) == b"PK"  # numpy .npz (zip), no pickle
    assert r["restored_inputs"] == r["saved_inputs"]  # the input values are part of the state


@pytest.mark.slow
def test_two_instances_in_one_process_do_not_interfere(main_runs):
    r = main_runs[0]
    assert np.array_equal(r["interleaved"], r["rows"])


@pytest.mark.slow
def test_bundled_tables_used_and_package_reported(main_runs):
    text = "\n".join(m for _, m in main_runs[0]["messages"])
    assert "excitation tables: bundled" in text
    assert "reducer_fmu from" in text and "matches the bundled package" in text


@pytest.mark.slow
def test_bad_inputs_are_discarded_with_a_message(bad_inputs):
    r = bad_inputs
    expected_words = {"nan_speed": "motor_speed", "inf_torque": "motor_torque", "negative_speed": "negative",
                      "above_range_speed": "top speed", "below_tables_torque": "nonlinear_mesh = true",
                      "zero_torque": "nonlinear_mesh = true", "coast_above_tables": "outside the excitation tables",
                      "torque_above_tables": "outside the excitation tables"}
    for name, word in expected_words.items():
        case = r[name]
        assert case["status"] == 2, name  # fmi2Discard
        assert case["outputs_held"] and case["recovered"] == 0, name
        assert any(s == 2 and word in m for s, m in case["messages"]), (name, case["messages"])
    for name in ("step_nan", "step_negative", "step_zero"):
        assert r[name]["status"] == 2 and r[name]["recovered"] == 0, name
        assert any("communication step" in m for _, m in r[name]["messages"]), name
    assert r["alive"]["status"] == 0 and all(math.isfinite(v) for v in r["alive"]["outputs"])


@pytest.mark.slow
def test_zero_and_low_speed_are_valid(bad_inputs, dm):
    r = bad_inputs
    for name in ("zero_speed", "below_first_table_speed", "long_step"):
        assert r[name]["status"] == 0, (name, r[name]["messages"])
        assert all(math.isfinite(v) for v in r[name]["outputs"]), name
    y0 = dict(zip(OUTPUTS, r["zero_speed"]["outputs"]))
    assert y0["output_speed"] == 0.0 and y0["mesh_power_loss"] == 0.0
    assert y0["output_torque"] == pytest.approx(50.0 * dm.ratio, rel=1e-14)  # no loss at standstill


@pytest.mark.slow
def test_invalid_parameters_fail_initialisation_cleanly(bad_inputs):
    words = {"Ra_negative": "ra_um", "Ra_nan": "Ra", "cutoff_zero": "cutoff_frequency",
             "cutoff_below_first_mode": "no mode below the cut-off", "gain_negative": "excitation_gain",
             "waviness_angle_100deg": "waviness_angle_deg", "mesh_damping_out_of_range": "mesh_damping_ratio",
             "waves_negative": "waviness_waves_per_rev",
             "torque_below_tables_at_initialisation": "inputs at initialisation"}
    for name, word in words.items():
        case = bad_inputs[name]
        # pythonfmu 0.7.0 can only say fmi2OK here without killing the instance (module docstring)
        assert case["status"] == 0, name
        assert any(s == 3 and "initialisation failed" in m and word in m for s, m in case["messages"]), \
            (name, case["messages"])
        assert case["step_status"] == 2, name
        assert any("cannot step: initialisation failed" in m and word in m for _, m in case["step_messages"]), name
        assert case["closed"] == [0, 0], name  # fmi2Terminate, fmi2FreeInstance


@pytest.mark.slow
def test_corrupt_or_foreign_state_is_refused(bad_inputs):
    for name, word in {"garbage_state": "not a serialised EVReducer state", "foreign_state": "configuration"}.items():
        case = bad_inputs[name]
        assert any(s == 3 and "fmi2SetFMUstate refused" in m and word in m for s, m in case["messages"]), name
        assert case["outputs_held"], name
        assert case["step_status"] == 2 and any("refused FMU state" in m for _, m in case["step_messages"]), name
        assert case["recovered"] == 0, name  # a valid state makes the instance usable again


def _constant(speed, torque, n):
    return {"speed": [speed] * n, "torque": [torque] * n}


@pytest.mark.slow
def test_parameters_select_tables_and_model(fmu_path, tmp_path, default_model, built):
    """Ideal surfaces: recomputed tables, mesh-order spectrum; gain 0: static mesh force;
    a damping change: bundled tables, another modal model. Each equals the in-process model."""
    f_mesh = 1000.0  # Hz: a mesh period of exactly 20 communication steps
    speed = f_mesh / default_model.pair.z1 * 2.0 * math.pi
    n_ideal = 3000
    ramp_t = list(np.linspace(30.0, 280.0, 200))
    spec = {"ideal": {"params": {"waviness_pp": 0.0}} | _constant(speed, 50.0, n_ideal),
            "no_excitation": {"params": {"excitation_gain": 0.0}, "speed": [speed] * 200, "torque": ramp_t},
            "damping": {"params": {"mesh_damping_ratio": 0.1}} | _constant(speed, 50.0, 200),
            # issue 10: the load-centre and friction channels off = the single TE channel
            "te_only": {"params": {"channel_load_centre": False, "channel_friction": False},
                        "speed": list(np.linspace(speed, 3 * speed, 300)), "torque": list(np.linspace(40, 90, 300))},
            "no_friction": {"params": {"channel_friction": False}} | _constant(speed, 50.0, 200),
            # 10 N.m is flagged in the default tables (contact opens): one warning per instance
            "flagged": {"params": {}, "speed": [speed] * 300, "torque": list(np.linspace(50.0, 10.0, 300))}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    info = json.loads(run_script(PARAMETER_RUN, fmu_path, tmp_path / "p.npz", tmp_path / "spec.json"))
    got = dict(np.load(tmp_path / "p.npz"))
    for name in spec:
        assert info[name]["init_status"] == 0, info[name]["messages"]
    logs = {k: "\n".join(m for _, m in v["messages"]) for k, v in info.items()}
    assert "excitation tables: recomputed" in logs["ideal"]
    assert "excitation tables: bundled" in logs["damping"] and "mesh_damping_ratio" in logs["damping"]
    assert "excitation tables: bundled" in logs["te_only"] and "channels te, linear mesh, model" in logs["te_only"]

    # channels off: the single-channel model (to 1e-12: the FMU steps in the compiled core), and
    # in process bit for bit the one of tables without channel arrays
    te_tables = excitation.build_tables(default_model, channels=False)
    y_te = []
    for tabs in (built["tables"], te_tables):
        dm_te = dynamics.build_dynamic_model(default_model, tabs, channels=("te",))
        y_te.append(dynamics.simulate(dm_te, spec["te_only"]["speed"], spec["te_only"]["torque"], H)[1])
    assert np.array_equal(y_te[0], y_te[1])
    assert rel_diff(got["te_only"][:, :-1], y_te[0]) <= 1e-12
    dm_nf = dynamics.build_dynamic_model(default_model, built["tables"], channels=("te", "load_centre"))
    _, y_nf, _ = dynamics.simulate(dm_nf, spec["no_friction"]["speed"], spec["no_friction"]["torque"], H)
    assert rel_diff(got["no_friction"][:, :-1], y_nf) <= 1e-12
    # validity: one warning per instance, naming the point and the reason; none at the default point
    warned = [m for s_, m in info["flagged"]["messages"] if s_ == 1 and "outside the linear model" in m]
    assert len(warned) == 1 and "contact loss" in warned[0], info["flagged"]["messages"]
    assert not any("outside the linear model" in m for v in info.values() if v is not info["flagged"]
                   for _, m in v["messages"])

    # ideal surfaces == in-process model with the same override and freshly built tables
    m_ideal = with_overrides(default_model, **{"surface.pinion.waviness_pp_um": 0.0})
    dm_ideal = dynamics.build_dynamic_model(m_ideal, excitation.build_tables(m_ideal))
    _, y_ideal, _ = dynamics.simulate(dm_ideal, spec["ideal"]["speed"], spec["ideal"]["torque"], H)
    assert rel_diff(got["ideal"][:, :-1], y_ideal) <= 1e-12
    m_damp = with_overrides(default_model, **{"damping.mesh_damping_ratio": 0.1})
    dm_damp = dynamics.build_dynamic_model(m_damp, built["tables"])
    _, y_damp, _ = dynamics.simulate(dm_damp, spec["damping"]["speed"], spec["damping"]["torque"], H)
    assert rel_diff(got["damping"][:, :-1], y_damp) <= 1e-12
    dm_default = dynamics.build_dynamic_model(default_model, built["tables"])
    _, y_default, _ = dynamics.simulate(dm_default, spec["damping"]["speed"], spec["damping"]["torque"], H)
    assert rel_diff(got["damping"][:, :12], y_default[:, :12]) > 1e-6  # the damping did change

    # spectrum after the transient: 0.1 s = 100 mesh periods, lines on bins of 10 Hz
    acc = got["ideal"][-2000:, :12]
    spectrum = (np.abs(np.fft.rfft(acc - acc.mean(axis=0), axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(acc.shape[0], H)
    top = freqs[np.argsort(spectrum)[::-1][:5]]
    assert np.allclose(top / f_mesh, np.round(top / f_mesh)) and np.all(top > 0), top
    harmonics = np.isclose(freqs / f_mesh, np.round(freqs / f_mesh)) & (freqs > 0)
    assert spectrum[harmonics].sum() > 0.999 * spectrum.sum()

    # no excitation: the mesh force is the static load, nothing vibrates
    g = pair_geometry(default_model.pair)
    static = np.array(ramp_t) / (g.rb1 * math.cos(g.beta_b))
    y0 = got["no_excitation"]
    assert np.allclose(y0[1:, OUTPUTS.index("mesh_force")], static, rtol=1e-12, atol=0.0)
    assert np.all(y0[:, :12] == 0.0)


@pytest.mark.slow
def test_fmpy_and_libcosim_agree(fmu_path, tmp_path):
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed (pip install libcosimpy)")
    n = 400
    p1 = start_script(FMPY_RUN, fmu_path, tmp_path / "fmpy.npz", H, n)
    outs = ",".join(OUTPUTS)
    p2 = start_script(LIBCOSIM_RUN, fmu_path, tmp_path / "cosim.npz", H, n, outs)
    finish(p1), finish(p2)
    a, b = np.load(tmp_path / "fmpy.npz"), np.load(tmp_path / "cosim.npz")
    assert a["y"].shape == (n + 1, len(OUTPUTS)) and b["y"].shape == (n, len(OUTPUTS))
    assert np.allclose(a["time"][1:], b["time"], rtol=1e-12)
    d = rel_diff(b["y"], a["y"][1:])
    print(f"fmpy vs libcosimpy: max relative difference {d:.3g}")
    assert d <= 1e-12
    assert np.any(a["y"][:, :12] != 0.0)


@pytest.mark.slow
def test_with_the_null_fmu_in_one_process(fmu_path, main_runs, tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("null_fmu_build", ROOT / "benchmarks" / "null_fmu" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    null = module.build_null_fmu(tmp_path / "null")
    out = json.loads(run_script(WITH_NULL_RUN, fmu_path, tmp_path / "rows.npy", H, N_STEPS, null))
    rows = np.load(tmp_path / "rows.npy")
    assert out["null_max_abs"] == 0.0 and out["null_outputs"] == 17
    assert np.array_equal(rows, main_runs[0]["rows"])
    # the host imported reducer_fmu first (as the harness does): its copy runs, and the log says so
    text = "\n".join(m for _, m in out["messages"])
    assert "imported earlier in this process" in text and "matches the bundled package" in text


@pytest.mark.slow
def test_every_waviness_component_is_a_parameter(tmp_path, default_model):
    """A model with a waviness spectrum on both members: each component's fields are FMU parameters,
    and setting them gives the in-process model with the same overrides."""
    text = DEFAULT_MODEL.read_text()
    text = text.replace("[surface.gear]", "[[surface.pinion.components]]\npp_um = 1.0\nwaves_per_rev = 46\n"
                                          "angle_deg = -10.0\nphase_deg = 30.0\n\n[surface.gear]", 1)
    text = text.replace("waviness_pp_um = 0.0                # ASSUMPTION: the study puts waviness on the pinion only",
                        "waviness_pp_um = 0.5", 1).replace("waviness_waves_per_rev = 0\n", "waviness_waves_per_rev = 31\n", 1)
    text = text.replace("torque_nm = [10.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0]", "torque_nm = [25.0, 50.0, 100.0]")
    text = text.replace("speed_rpm = [500.0, 1000.0, 2000.0, 4000.0, 6000.0, 8000.0, 10000.0]",
                        "speed_rpm = [1000.0, 4000.0, 6000.0]")
    path = tmp_path / "spectrum.toml"
    path.write_text(text)
    shutil.copy(DEFAULT_MODEL.parent / "ev_reducer.housing.npz", tmp_path)  # the shipped housing superelement
    m = load_model(path)
    assert len(m.surface.pinion.components) == 1 and m.surface.gear.waves_per_rev == 31
    names = {p.name: p for p in parameters_for(m)}
    assert names["waviness_2_pp"].key == "surface.pinion.components.0.pp_um"
    assert names["waviness_2_waves_per_rev"].integer and names["gear_waviness_pp"].key == "surface.gear.waviness_pp_um"
    fmu = build_fmu(path, tmp_path / "fmu")
    speed = 3000 * RPM
    spec = {"base": {"params": {}} | _constant(speed, 50.0, 150),
            "changed": {"params": {"waviness_2_pp": 2.0e-6, "waviness_2_angle": math.radians(15.0),
                                   "gear_waviness_pp": 1.0e-6, "channel_friction": False}} | _constant(speed, 50.0, 150)}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    info = json.loads(run_script(PARAMETER_RUN, fmu, tmp_path / "p.npz", tmp_path / "spec.json"))
    got = dict(np.load(tmp_path / "p.npz"))
    assert "excitation tables: recomputed" in "\n".join(msg for _, msg in info["changed"]["messages"])
    for name, over, channels in (("base", {}, None), ("changed", {"surface.pinion.components.0.pp_um": 2.0,
                                                                  "surface.pinion.components.0.angle_deg": 15.0,
                                                                  "surface.gear.waviness_pp_um": 1.0},
                                                      ("te", "load_centre"))):
        mm = with_overrides(m, **over) if over else m
        d = dynamics.build_dynamic_model(mm, excitation.build_tables(mm), channels=channels)
        _, y, _ = dynamics.simulate(d, spec[name]["speed"], spec[name]["torque"], H)
        assert rel_diff(got[name][:, :-1], y) <= 1e-12, name
    assert rel_diff(got["changed"][:, :12], got["base"][:, :12]) > 1e-3
