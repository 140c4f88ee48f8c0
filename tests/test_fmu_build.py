"""The product FMU (issue 4): the build (bundle, package digest, build script, refusals), its
validation (fmpy, fmutool) and the model description (units, causality, start values,
outputs, model structure).

The FMU is built once per session (tests/conftest.py ``pythonfmu_fmu``).
"""
from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET
from io import BytesIO

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.fmu.build import build_fmu, read_build_info
from reducer_fmu.fmu.bundle import package_digest
from reducer_fmu.fmu.variables import STATUS_OUTPUTS, parameters_for

from conftest import DEFAULT_MODEL, ROOT
from fmu_helpers import OUTPUTS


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


def test_a_compile_is_reused_from_the_cache_for_the_same_inputs(tmp_path, monkeypatch):
    """compile_library's cache (the builds' C core and FMU binary): the same sources, headers, flags and
    compiler give the cached bytes without running the compiler, from any folder; a changed header or
    macro compiles again; ``cache=False`` always compiles."""
    from reducer_fmu.fmu.native import binding

    monkeypatch.setenv("REDUCER_FMU_CACHE", str(tmp_path / "cache"))
    runs = []
    real_run = subprocess.run

    def counted(cmd, *args, **kwargs):
        if "-o" in cmd:
            runs.append(cmd)
        return real_run(cmd, *args, **kwargs)

    monkeypatch.setattr(binding.subprocess, "run", counted)
    src = {"lib.c": '#include "lib.h"\n__attribute__((visibility("default"))) int evr_answer(void) { return ANSWER + EXTRA; }\n',
           "lib.h": "#define ANSWER 42\n#ifndef EXTRA\n#define EXTRA 0\n#endif\n"}
    for folder in ("a", "b"):
        for name, text in src.items():
            (tmp_path / folder / name).parent.mkdir(exist_ok=True)
            (tmp_path / folder / name).write_text(text)

    def build(folder, out, **kw):
        return binding.compile_library(tmp_path / out / "lib.so", ["lib.c"], tmp_path / folder, **kw).read_bytes()

    first = build("a", "1")
    assert len(runs) == 1
    assert build("b", "2") == first and len(runs) == 1  # another folder, the same inputs: the cache
    assert (tmp_path / "2" / "lib.so").stat().st_mode == (tmp_path / "1" / "lib.so").stat().st_mode
    assert build("a", "3", cache=False) == first and len(runs) == 2
    build("a", "4", defines=("EXTRA=1",))
    assert len(runs) == 3
    (tmp_path / "b" / "lib.h").write_text(src["lib.h"].replace("42", "43"))
    build("b", "5")
    assert len(runs) == 4
    (tmp_path / "a" / "lib.c").write_text(src["lib.c"] + "/* a comment is a change of the source */\n")
    build("a", "6")
    assert len(runs) == 5
    assert ctypes_answer(tmp_path / "5" / "lib.so") == 43 and ctypes_answer(tmp_path / "4" / "lib.so") == 43
    assert ctypes_answer(tmp_path / "2" / "lib.so") == 42


def ctypes_answer(lib) -> int:
    import ctypes

    return ctypes.CDLL(str(lib)).evr_answer()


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


def _script():
    """``build_fmu.py`` as a module: its ``main`` runs in this process."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("build_fmu_script", ROOT / "build_fmu.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


@pytest.mark.slow
def test_build_script_prints_the_fmu_path(tmp_path, built, default_modes, monkeypatch, capfd):
    """The script's main in this process for both kinds, each build given the session's tables and
    structure with its modes (the tables' and the structure's own computation in a build:
    test_fmu_parameters' waviness test, which checks that it prints nothing); capfd, not capsys: the
    C compiler and pythonfmu write to the file descriptors, not to sys.stdout. The script's exit
    status as a program: the refused model below."""
    from functools import partial

    from reducer_fmu.fmu import build, native_build

    script = _script()
    dist = tmp_path / "dist"
    given = {"tables": built["tables"], "structure": (default_modes["structure"], default_modes["modes"])}
    monkeypatch.setattr(build, "build_fmu", partial(build.build_fmu, **given))
    monkeypatch.setattr(native_build, "build_native_fmu", partial(native_build.build_native_fmu, **given))
    capfd.readouterr()
    assert script.main([str(DEFAULT_MODEL), "--out", str(dist)]) == 0
    out, err = capfd.readouterr()
    assert out == f"{dist / 'EVReducer.fmu'}\n"  # the only line on stdout
    assert "modal model check" in err  # the build stages went to stderr
    assert (dist / "EVReducer.fmu").is_file()
    # the native kind into the same folder: its own file; the pythonfmu FMU is untouched
    before = (dist / "EVReducer.fmu").read_bytes()
    assert script.main([str(DEFAULT_MODEL), "--native", "--out", str(dist)]) == 0
    assert capfd.readouterr().out == f"{dist / 'EVReducer_native.fmu'}\n"
    assert sorted(p.name for p in dist.iterdir()) == ["EVReducer.fmu", "EVReducer_native.fmu"]
    assert (dist / "EVReducer.fmu").read_bytes() == before
    assert read_build_info(dist / "EVReducer.fmu")["model_identifier"] == "EVReducer"
    bad = tmp_path / "bad.toml"
    bad.write_text("[meta]\nname = 1\n")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), str(bad), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2 and "bad.toml" in proc.stderr and proc.stdout == ""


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
