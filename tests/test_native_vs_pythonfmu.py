"""The native FMU (issue 13) against the pythonfmu FMU: it validates, has the same interface,
and gives the same outputs over the run-up's speed range, with tunable parameters, and with the
channel switches and the validity warning.

FMU simulations run in fresh interpreters (as in tests/test_fmu_runs.py) and exit normally.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import textwrap
import zipfile

import numpy as np
import pytest

from harness.runup.ramp import input_signal
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.fmu import variables as iface
from reducer_fmu.model.units import RPM

from native_fmu_helpers import _variables, finish, rel_diff, start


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
    # the description names the model's 6 locations, the same in both kinds
    for root in (root_n, root_p):
        text = root.get("description")
        assert "at 6 locations: the 4 bearing seats (input_left, input_right, output_left, output_right) " \
               "and 2 sensors (output_bearing, side_wall)" in text, text
    cs = root_n.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false" and cs.get("canSerializeFMUstate") == "true"
    assert [f.get("name") for f in cs.find("SourceFiles")] == ["evr_model.c", "evr_core.c", "evr_mesh.c", "evr_contact.c",
                                                               "evr_periodic.c", "evr_fmi2.c", "evr_state.c"]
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


# the run-up job's host loop (harness.runup.host_loop.run_fmu: the FMI calls fmpy.simulate_fmu makes,
# inputs at t_k, doStep(t_k, h), the Real outputs, in a compiled loop) on the inputs in argv[2], with
# every FMU log message kept: the warnings and refusals a sweep must not have
RUNUP = textwrap.dedent('''
    import sys, numpy as np
    from fmpy import read_model_description
    from harness.runup.host_loop import run_fmu
    fmu, inputs, out = sys.argv[1:4]
    md = read_model_description(fmu)
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    u = np.load(inputs)
    statuses = []
    y, reached = run_fmu(fmu, u["speed"], u["torque"], float(u["h"]), outs,
                         logger=lambda env, instance, status, category, message: statuses.append(status))
    np.savez(out, y=y, reached=reached, worst_status=max(statuses, default=0))
''')


RUNUP_STEPS = 100_000  # a 2 s sweep at 50 kHz
INTERVAL_STEPS = 700  # the numpy path's sweep (~0.6 ms a step): steps between two speed columns


def numpy_sweep(speed_columns, rpm_from=600.0, rpm_to=6000.0):
    """The run-up's speed range (rad/s at each step), INTERVAL_STEPS from each table speed column (or
    the range's ends) to the next."""
    cuts = [rpm_from * RPM, *(c for c in speed_columns if rpm_from * RPM < c < rpm_to * RPM), rpm_to * RPM]
    return np.concatenate([np.linspace(a, b, INTERVAL_STEPS, endpoint=False) for a, b in zip(cuts[:-1], cuts[1:])]
                          + [cuts[-1:]])


@pytest.mark.slow
def test_native_equals_pythonfmu_over_the_runup_speed_range(fmus, model, default_tables, tmp_path):
    """The run-up job's speed range and load (600 -> 6000 rpm at 50 N.m, 50 kHz) with every excitation
    channel on (the default model's): the native FMU and the pythonfmu FMU (compiled core) agree to
    1e-12 over a 2 s sweep; the native FMU and the pythonfmu FMU without its core (numpy path) agree
    to 1e-12 over a sweep of the same range with INTERVAL_STEPS between each two speed columns; no FMU
    logs a warning or refuses a step; the sensors' outputs are there and filled.

    The sweeps are short (RUNUP_STEPS, 4 x INTERVAL_STEPS), not the job's default duration (~17 s,
    0.85 M steps: minutes on the pythonfmu FMU): the kinds step the same equations, so a difference
    between them shows in the first steps that reach it. What a sweep can reach that a few steps
    cannot is its speed range (every speed column of the tables, 500-6000 rpm: interpolation, the
    column switches) and many pinion revolutions (the mesh phase wrapped ~110 times in the 2 s sweep,
    twice in the numpy path's 0.056 s). The numpy path runs the shorter sweep, at the same number of
    steps in each interval between the speed columns (600-1000-2000-4000-6000 rpm): the job's linear
    ramp in 10 000 steps gave the first interval 740 and the last 3700 (a 1e-6 speed error planted in
    the numpy path above 4000 rpm moves the outputs by 3.4e-4 here, 2e-3 in those 10 000 steps)."""
    _, nat = _variables(fmus["native"])
    assert all(nat[f"channel_{c}"][1] == "parameter" for c in dynamics.mesh_forces.CHANNELS)
    assert dynamics.enabled_channels(model) == dynamics.mesh_forces.CHANNELS

    h = 1.0 / 50000.0
    ramp = input_signal(600.0, 6000.0, RUNUP_STEPS * h, 50.0, 1.0 / h)
    sweeps = {"runup": ramp["motor_speed"], "numpy": numpy_sweep(default_tables["speed"])}
    assert sweeps["numpy"].size == 4 * INTERVAL_STEPS + 1  # the columns 1000, 2000, 4000 rpm between the ends
    for name, speed in sweeps.items():
        np.savez(tmp_path / f"{name}_inputs.npz", speed=speed, torque=np.full(speed.size, 50.0), h=h)
    runs = {"native": ("native", "runup"), "python": ("python", "runup"),
            "native_fast": ("native", "numpy"), "numpy": ("numpy", "numpy")}
    procs = {k: start(RUNUP, fmus[kind], tmp_path / f"{sweep}_inputs.npz", tmp_path / f"{k}.npz")
             for k, (kind, sweep) in runs.items()}
    for p in procs.values():
        finish(p, timeout=900)
    r = {k: np.load(tmp_path / f"{k}.npz") for k in procs}
    for k, (_, sweep) in runs.items():
        n = sweeps[sweep].size - 1
        assert r[k]["y"].shape[0] == n + 1 and float(r[k]["reached"]) == n * h, k  # ran to the end
        assert r[k]["worst_status"] == 0, k  # no warning, no refusal in the FMU's log
    assert rel_diff(r["native"]["y"], r["python"]["y"]) <= 1e-12
    d = rel_diff(r["native_fast"]["y"], r["numpy"]["y"])
    print(f"native vs pythonfmu (numpy path) over the run-up's speed range: {d:.3g}")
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


H = 5e-5
# 25 N.m and below are flagged
RAMP = {"speed": list(np.linspace(2000 * RPM, 4000 * RPM, 250)), "torque": list(np.linspace(50.0, 90.0, 250))}
TUNED = {"mesh_damping_ratio": 0.12, "modal_damping_ratio": 0.035, "excitation_gain": 0.6}  # modal damping
# every channel on (the default), the load-centre and friction channels off, friction off, tuned
# parameters, and a torque ramp into the flagged 10 N.m column
CASES = {"all": {"params": {}} | RAMP,
         "te_only": {"params": {"channel_load_centre": False, "channel_friction": False}} | RAMP,
         "no_friction": {"params": {"channel_friction": False}} | RAMP,
         "tuned": {"params": TUNED} | RAMP,
         # the warning is the linear mesh's (the default model runs the nonlinear mesh, which models the loss)
         "flagged": {"params": {"nonlinear_mesh": False}, "speed": [3000 * RPM] * 250,
                     "torque": list(np.linspace(50.0, 10.0, 250))}}


@pytest.fixture(scope="module")
def case_runs(fmus, tmp_path_factory):
    """CASES through both kinds, one interpreter per kind: ``(outputs, info)`` per kind and case."""
    from fmu_helpers import PARAMETER_RUN, start_script
    from fmu_helpers import finish as finish_script

    d = tmp_path_factory.mktemp("cases")
    (d / "spec.json").write_text(json.dumps(CASES))
    procs = {k: start_script(PARAMETER_RUN, fmus[k], d / f"{k}.npz", d / "spec.json") for k in ("native", "python")}
    info = {k: json.loads(finish_script(p)) for k, p in procs.items()}
    return {k: dict(np.load(d / f"{k}.npz")) for k in procs}, info


@pytest.mark.slow
def test_tunable_parameters_equal_the_pythonfmu_fmu(case_runs):
    """Damping ratios and the excitation gain, changed before initialisation: the native FMU's
    affine damping update equals the pythonfmu FMU's rebuilt modal model."""
    got, _ = case_runs
    assert rel_diff(got["native"]["tuned"], got["python"]["tuned"]) <= 1e-12
    assert rel_diff(got["native"]["tuned"][:, :12], got["native"]["all"][:, :12]) > 1e-3  # they did change it


@pytest.mark.slow
def test_channel_switches_and_validity_warning_equal_the_pythonfmu_fmu(case_runs, model, default_tables):
    """The channel switches are tunable in the native FMU: every channel on (the default), the
    load-centre and friction channels off, friction off; native equals pythonfmu to 1e-12, and
    with the extra channels off both equal the model built with the TE channel alone. A torque
    ramp into the flagged 10 N.m column gives the same single validity warning in both FMUs."""
    assert dynamics.build_dynamic_model(model, default_tables).channel_names == dynamics.mesh_forces.CHANNELS
    got, info = case_runs
    for case in CASES:
        assert rel_diff(got["native"][case], got["python"][case]) <= 1e-12, case
    for case, channels in (("all", None), ("te_only", ("te",)), ("no_friction", ("te", "load_centre"))):
        d = dynamics.build_dynamic_model(model, default_tables, channels=channels)
        _, y, _ = dynamics.simulate(d, RAMP["speed"], RAMP["torque"], H)
        assert rel_diff(got["native"][case][:, :-1], y) <= 1e-12, case
    assert rel_diff(got["native"]["te_only"][:, :12], got["native"]["all"][:, :12]) > 1e-3
    assert rel_diff(got["native"]["no_friction"][:, :12], got["native"]["all"][:, :12]) > 1e-6
    warned = {k: [m for s_, m in info[k]["flagged"]["messages"] if s_ == 1 and "outside the linear model" in m]
              for k in info}
    assert len(warned["native"]) == 1 and "contact loss" in warned["native"][0], info["native"]["flagged"]
    # the same words, each '%' doubled by both kinds (FMI 2.0: the message is also a printf format)
    assert warned["native"] == warned["python"]
    for k in info:
        assert not any("outside the linear model" in m for case in ("all", "te_only", "no_friction", "tuned")
                       for _, m in info[k][case]["messages"]), k
