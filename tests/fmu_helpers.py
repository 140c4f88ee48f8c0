"""The pythonfmu FMU tests' shared pieces: the default model's outputs, the scripts' step and
their prelude (one FMU instance through fmpy's low-level ``FMU2Slave``, every call's status
and logged message seen), the parameter-run script (also run on the native FMU), how a script
runs in a fresh interpreter, and the relative difference of two output arrays.

FMU simulations run in fresh interpreters: building imports the slave module in the test
process, and pythonfmu would otherwise be served the build's copy of the module; a fatal
FMU error can also not take pytest down with it.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np

from reducer_fmu.fmu.variables import model_outputs
from reducer_fmu.model.schema import load_model

from conftest import DEFAULT_MODEL, ROOT

OUTPUTS = model_outputs(load_model(DEFAULT_MODEL))  # the default model's: seats, its sensors, the scalars

H = 5e-5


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


# a test's torque ramps in one interpreter, on one extraction (the later runs reuse the instance's modal model)
TORQUE_RAMPS = textwrap.dedent('''
    import json, sys
    import numpy as np
    from fmpy import extract, simulate_fmu
    fmu, out, runs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    unzipped = extract(fmu)
    w = 3000 * 2 * np.pi / 60
    messages = []
    for i, run in enumerate(runs):
        print(f"=== run {i}", file=sys.stderr, flush=True)
        (t_a, t_b, stop), (t_hi, t_lo) = run["times"], run["torques"]
        sig = np.array([(0.0, w, t_hi), (t_a, w, t_hi), (t_b, w, t_lo), (stop, w, t_lo)],
                       dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
        msgs = []
        res = simulate_fmu(unzipped, stop_time=stop, output_interval=2e-5, input=sig, output=run["outputs"],
                           start_values={"motor_torque": t_hi, "motor_speed": w, **run["start"]},
                           logger=lambda *a: msgs.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])),
                           debug_logging=True)
        np.savez(f"{out}{i}.npz", time=res["time"], **{k: res[k] for k in run["outputs"]})
        messages.append(msgs)
    print(json.dumps({"messages": messages}))
''')


def torque_ramps(fmu, folder, outputs, *runs, timeout=600):
    """Each run ``(t_a, t_b, stop, t_hi, t_lo, start_values)`` at 3000 rpm through ``fmpy.simulate_fmu``
    (2e-5 s steps, debug logging): ``t_hi`` N.m until ``t_a``, a ramp to ``t_lo`` at ``t_b``, held to
    ``stop`` (s); all of a test's runs in one fresh interpreter on one extraction.
    Returns ``[(outputs by name with 'time', logged messages, the run's stderr)]``."""
    import json
    from pathlib import Path

    specs = [{"times": [t_a, t_b, stop], "torques": [t_hi, t_lo], "start": start, "outputs": list(outputs)}
             for t_a, t_b, stop, t_hi, t_lo, start in runs]
    proc = subprocess.run([sys.executable, "-c", TORQUE_RAMPS, str(fmu), str(Path(folder) / "r"), json.dumps(specs)],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    messages = json.loads(proc.stdout.splitlines()[-1])["messages"]
    errs = proc.stderr.split("=== run ")[1:]
    assert len(errs) == len(runs) == len(messages)
    return [(dict(np.load(Path(folder) / f"r{i}.npz")), messages[i], errs[i]) for i in range(len(runs))]
