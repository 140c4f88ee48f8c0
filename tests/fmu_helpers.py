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
