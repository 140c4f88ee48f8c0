"""The compiled core and the native FMU with the mesh force as an input (issue 12).

The C mesh-input step (``reducer_fmu/fmu/native/evr_mesh.c``) against its specification, the
numpy modules :mod:`reducer_fmu.dynamics.mesh_step` / :mod:`reducer_fmu.dynamics.nonlinear_mesh`: a torque
reversal through zero in the nonlinear mesh, the linear coast flank and back, constant drive
in the nonlinear mesh; the refusals' messages; the native FMU's ``nonlinear_mesh`` parameter
through fmpy, with the FMU state saved and restored in the nonlinear mesh; the pythonfmu
slave stepping the nonlinear mesh in the compiled core.

The default model's tables carry both flanks (the coast flank's own tables and contact law,
its load-centre and friction columns). FMU runs go through fresh interpreters (as in
tests/test_native_fmu.py); the FMUs, the compiled core, the structure and its modes are the
session's (tests/conftest.py).
"""
from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from reducer_fmu.fmu.native import resource as core_resource, binding as native_core
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.model.units import RPM

from conftest import ROOT
from native_fmu_helpers import rel_diff

H = 2e-5  # the FMUs' default communication step (50 kHz)
SPEED = 3000.0 * RPM


def reversal(n_hold=200, n_ramp=2000, n_after=1000):
    """+50 N.m held, a ramp to -50 N.m, -50 N.m held (N.m per communication step)."""
    return np.concatenate([np.full(n_hold, 50.0), np.linspace(50.0, -50.0, n_ramp), np.full(n_after, -50.0)])


@pytest.fixture(scope="module")
def dm_nl(model, default_tables, default_modes):
    assert "coast_ste" in default_tables and "coast_law_eps" in default_tables  # both flanks' tables
    return dynamics.build_dynamic_model(model, default_tables, mesh_model="nonlinear", **default_modes)


@pytest.fixture(scope="module")
def dm_lin(dm_nl):
    # the linear mesh model of the same build: its coast flank uses the mesh input's vectors
    # and not the contact law (reducer_fmu.dynamics.both_flanks.with_flanks builds the same mesh input)
    return dataclasses.replace(dm_nl, mesh_model="linear")


def _both(dm, core_lib, torque, h=H, mesh_model=None):
    """numpy and the C core over a torque trace at 3000 rpm: (y numpy, y C, state numpy, state C)."""
    speed = np.full(torque.size, SPEED)
    _, y, x = dynamics.simulate(dm, speed, torque, h)
    core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
    if mesh_model is not None:
        core.set_mesh_model(mesh_model)
    _, yc, xc = native_core.simulate(core, speed, torque, h)
    return y, yc[:, :-1], x, xc  # the C core's last output is pinion_angle, not in dm.output_names


@pytest.mark.slow  # 1.4 CPU-s (3.6 with its own core build, round 6); the linear coast-and-back and nonlinear drive cases of this file are quick
# ----------------------------------------------------------------- C core against numpy
def test_c_core_equals_numpy_through_a_torque_reversal(dm_nl, core_lib):
    torque = reversal()
    y, yc, x, xc = _both(dm_nl, core_lib, torque)
    assert xc.size == x.size == 2 + 2 * dm_nl.n_modes + 3  # [phi, t, eta, eta', contact, loss time, impacts]
    d_out, d_state = rel_diff(yc, y), float(np.max(np.abs(xc - x)) / np.max(np.abs(x)))
    print(f"nonlinear reversal, C vs numpy: outputs {d_out:.3g}, state {d_state:.3g}")
    assert d_out <= 1e-10 and d_state <= 1e-10
    na = dm_nl.n_acc
    force, contact = y[:, na + 1], y[:, na + 6]
    assert np.all(np.isfinite(yc))
    assert force[1] > 0.0 and force[-1] < 0.0 and contact[1] == 1.0 and contact[-1] == -1.0
    assert y[-1, na + 8] >= 1 and yc[-1, na + 8] == y[-1, na + 8]  # impacts counted, equal
    assert yc[-1, na + 7] == pytest.approx(y[-1, na + 7], rel=1e-12, abs=1e-15)


def test_c_core_equals_numpy_on_the_linear_coast_and_back(dm_lin, core_lib):
    # the nonlinear build's resource run in the linear mesh model: the mode set on the core
    torque = np.concatenate([np.full(1000, -50.0), np.full(300, 50.0), np.full(300, -80.0)])
    y, yc, x, xc = _both(dm_lin, core_lib, torque)
    assert xc.size == x.size == 2 + 2 * dm_lin.n_modes
    d = rel_diff(yc, y)
    print(f"linear coast, C vs numpy: outputs {d:.3g}")
    assert d <= 1e-10 and float(np.max(np.abs(xc - x)) / np.max(np.abs(x))) <= 1e-10
    na = dm_lin.n_acc
    assert np.all(y[1:1001, na + 6] == -1.0) and np.all(y[1001:1301, na + 6] == 1.0)
    assert np.all(y[1:1001, na + 1] < 0.0) and np.all(y[1001:1301, na + 1] > 0.0)  # signed mesh force


@pytest.mark.parametrize("h", [H, 1e-4])
def test_c_core_equals_numpy_in_the_nonlinear_drive(dm_nl, core_lib, h):
    torque = np.full(600 if h == H else 150, 50.0)
    y, yc, x, xc = _both(dm_nl, core_lib, torque, h=h)
    d = rel_diff(yc, y)
    print(f"nonlinear drive (h = {h:g} s), C vs numpy: outputs {d:.3g}")
    assert d <= 1e-10
    assert np.all(y[:, dm_nl.n_acc + 6] == 1.0) and y[-1, dm_nl.n_acc + 8] == 0.0


def test_refusals_mirror_numpy(dm_nl, dm_lin, default_dm, core_lib):
    lo, hi = float(dm_nl.torque[0]), float(dm_nl.torque[-1])
    default_dm = dataclasses.replace(default_dm, mesh_model="linear")  # the override of the default nonlinear mesh
    # tables without the coast flank (written before it existed): no mesh input in the linear model
    drive_only = dataclasses.replace(default_dm, mesh_input=None, coast=None)
    cases = [(drive_only, "linear", -10.0), (drive_only, "linear", 0.0), (default_dm, "linear", 0.5 * lo),
             (dm_lin, "linear", 0.5 * lo), (default_dm, "linear", -0.5 * lo),
             (dm_lin, "linear", 0.0), (dm_nl, "nonlinear", 1.5 * hi), (dm_nl, "nonlinear", -1.5 * hi),
             (dm_lin, "linear", 1.5 * hi)]
    for dm, mode, torque in cases:
        with pytest.raises(dynamics.InputError) as ref:
            dynamics.check_inputs(dm, SPEED, torque)
        core = native_core.Core(core_lib, core_resource.write_core_resource(dm))
        assert core.mesh_model == mode
        with pytest.raises(native_core.CoreError) as got:
            core.init(SPEED, torque)
        assert str(got.value) == str(ref.value), (mode, torque)
    # the nonlinear mesh on a resource without the contact law: refused with the reason
    core = native_core.Core(core_lib, core_resource.write_core_resource(drive_only))
    with pytest.raises(native_core.CoreError, match="contact law"):
        core.set_mesh_model("nonlinear")
    # a resource file of the former format names it
    data = bytearray(core_resource.write_core_resource(dm_nl))
    data[:8] = b"EVRCORE2"
    with pytest.raises(native_core.CoreError, match="another format \\(EVRCORE2.*rebuild the FMU"):
        native_core.Core(core_lib, bytes(data))


# ----------------------------------------------------------------- FMUs through fmpy
FMU_RUN = textwrap.dedent('''
    import json, sys, numpy as np
    from fmpy import calloc, extract, free, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    fmu, out, h, speed, nonlinear = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), sys.argv[5] == "1"
    torque = np.load(sys.argv[6])
    k_save, k_back = int(sys.argv[7]), int(sys.argv[8])
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzipped = extract(fmu)
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: log.append([int(status), msg.decode()]))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    def new(name, nl):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="EVReducer", instanceName=name)
        f.instantiate(callbacks=cb, loggingOn=True)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.setBoolean([vr["nonlinear_mesh"]], [nl])
        f.setReal([vr["motor_speed"], vr["motor_torque"]], [speed, float(torque[0])])
        f.exitInitializationMode()
        return f
    f = new("a", nonlinear)
    res = {"nonlinear_read": bool(f.getBoolean([vr["nonlinear_mesh"]])[0])}
    rows, t, saved = [f.getReal(outs)], 0.0, None
    for k, T in enumerate(torque):
        if k == k_save:
            saved, t_saved = f.getFMUstate(), t
            blob = f.serializeFMUstate(saved)
        f.setReal([vr["motor_torque"]], [float(T)])
        f.doStep(t, h)
        t += h
        rows.append(f.getReal(outs))
    # replay k_save .. k_back from the saved state, and from its serialised copy
    replays = []
    for state in (saved, f.deSerializeFMUstate(blob)):
        f.setFMUstate(state)
        t, again = t_saved, []
        for T in torque[k_save:k_back]:
            f.setReal([vr["motor_torque"]], [float(T)])
            f.doStep(t, h)
            t += h
            again.append(f.getReal(outs))
        replays.append(again)
    res["ints"] = f.getInteger([vr["status"], vr["refused_steps"]])
    res["log"] = list(log)
    # the state of one mesh model refused by an instance of the other
    if sys.argv[9] == "1":
        g = new("b", not nonlinear)
        del log[:]
        try:
            g.setFMUstate(saved)
            res["other_mode"] = 0
        except FMICallException as exc:
            res["other_mode"] = int(exc.status)
        res["other_mode_log"] = list(log)
        g.terminate(); g.freeInstance()
    f.freeFMUstate(saved)
    f.terminate(); f.freeInstance()
    np.savez(out, y=np.array(rows), replay=np.array(replays))
    print(json.dumps(res))
''')


def _run_fmu(fmu, tmp_path, torque, nonlinear=True, k_save=1000, k_back=1300, other_mode=False, h=H):
    np.save(tmp_path / "torque.npy", torque)
    out = tmp_path / f"run_{fmu.parent.name}.npz"
    proc = subprocess.run([sys.executable, "-c", FMU_RUN, str(fmu), str(out), repr(h), repr(SPEED),
                           "1" if nonlinear else "0", str(tmp_path / "torque.npy"), str(k_save), str(k_back),
                           "1" if other_mode else "0"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    data = np.load(out)
    return json.loads(proc.stdout), data["y"], data["replay"]


@pytest.mark.slow
def test_native_fmu_nonlinear_reversal_and_state(fmus, dm_nl, core_lib, tmp_path):
    torque = reversal()
    res, y, replay = _run_fmu(fmus["native"], tmp_path, torque, other_mode=True)
    assert res["nonlinear_read"] is True and res["ints"] == [0, 0]
    assert any("nonlinear mesh" in m for _, m in res["log"])
    names = dm_nl.output_names
    na = dm_nl.n_acc
    assert np.all(np.isfinite(y))
    force, contact, impacts = y[:, na + 1], y[:, na + 6], y[:, na + 8]
    assert force[1] > 0.0 and force[-1] < 0.0 and contact[-1] == -1.0 and impacts[-1] >= 1
    # the FMU steps the C core of the same model: equal to the core (and so to numpy) run here
    core = native_core.Core(core_lib, core_resource.write_core_resource(dm_nl))
    _, yc, _ = native_core.simulate(core, np.full(torque.size, SPEED), torque, H)
    assert rel_diff(y[:, :len(names)], yc[:, :len(names)]) <= 1e-12
    # save/restore and serialise/deserialise in the nonlinear mesh: the replay is bit-identical
    assert np.array_equal(replay[0], y[1001:1301]) and np.array_equal(replay[1], y[1001:1301])
    assert res["other_mode"] == 3 and any("other mesh model" in m for _, m in res["other_mode_log"])


@pytest.mark.slow
def test_pythonfmu_steps_the_nonlinear_mesh_in_the_compiled_core(pythonfmu_fmu, dm_nl, tmp_path):
    torque = reversal(100, 1000, 300)
    res, y, replay = _run_fmu(pythonfmu_fmu, tmp_path, torque, k_save=900, k_back=1100)
    assert any("nonlinear mesh" in m and "numerical core: compiled C" in m for _, m in res["log"]), res["log"]
    _, yn, _ = dynamics.simulate(dm_nl, np.full(torque.size, SPEED), torque, H)
    d = rel_diff(y[:, :yn.shape[1]], yn)
    print(f"pythonfmu (compiled core) vs numpy, nonlinear reversal: {d:.3g}")
    assert d <= 1e-10 and y[-1, dm_nl.n_acc + 8] >= 1
    assert np.array_equal(replay[0], y[901:1101]) and np.array_equal(replay[1], y[901:1101])
