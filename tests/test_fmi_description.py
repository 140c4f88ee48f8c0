"""FMI 2.0 model-description helper: schema order, units, variable rules, ModelStructure.

Independent references: the FMI 2.0 XSD bundled with fmpy (via lxml), fmpy's own
model-description validator, unit exponents recomposed from F = m a here, the rpm
constant of reducer_fmu.model.schema, and pythonfmu's own table of builder options.
"""
import importlib.util
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, tostring

import pytest
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

from reducer_fmu.fmu import fmi_units as fd
from reducer_fmu.fmu.cosim_capabilities import CoSimCapabilities, set_cosimulation_capabilities
from reducer_fmu.fmu.description import VariableMeta, annotate_model_description
from reducer_fmu.fmu.fmi_schema import SCHEMA_ORDER, DescriptionError, sort_children
from reducer_fmu.fmu.fmi_units import SI_UNITS
from reducer_fmu.model.units import RPM, UM

ROOT = Path(__file__).resolve().parent.parent
C, V = Fmi2Causality, Fmi2Variability


def _slave_xml(variables, default_experiment=True):
    """pythonfmu's own to_xml() for a throw-away slave declaring ``variables``.

    ``variables``: list of (name, causality, variability, start, initial).
    """
    from pythonfmu import DefaultExperiment

    class Slave(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            if default_experiment:
                self.default_experiment = DefaultExperiment(0.0, 1.0, 1e-3)
            for name, causality, variability, start, initial in variables:
                setattr(self, name, 0.0 if start is None else start)
                self.register_variable(Real(name, causality=causality, variability=variability,
                                            initial=initial))

        def do_step(self, t, h):
            return True

    return Slave(instance_name="test").to_xml()


BASIC = [
    ("speed", C.input, V.continuous, 0.0, None),
    ("torque", C.input, V.continuous, 0.0, None),
    ("gain", C.parameter, V.tunable, 2.0, None),
    ("acc", C.output, V.continuous, None, None),
    ("force", C.output, V.continuous, None, None),
]

BASIC_TABLE = {
    "speed": VariableMeta(unit="rad/s", display_unit="rpm", min=0.0, nominal=500.0,
                          description="motor speed"),
    "torque": VariableMeta(unit="N.m", min=-400.0, max=400.0),
    "gain": VariableMeta(unit="s", min=0.0, max=10.0),
    "acc": VariableMeta(unit="m/s2", dependencies=("speed",), initial_dependencies=("gain",)),
    "force": VariableMeta(unit="N", dependencies=()),
}


def _write_md(root, folder):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "modelDescription.xml").write_bytes(
        parseString(tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8"))
    return folder


def _xsd_errors(root):
    """Errors of the tree against the official FMI 2.0 XSD shipped with fmpy."""
    import fmpy
    from lxml import etree

    schema = etree.XMLSchema(file=os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi2",
                                               "fmi2ModelDescription.xsd"))
    doc = etree.fromstring(tostring(root, "UTF-8"))
    return [] if schema.validate(doc) else [str(e) for e in schema.error_log]


def _index(root, name):
    for i, sv in enumerate(root.find("ModelVariables").findall("ScalarVariable"), start=1):
        if sv.get("name") == name:
            return i
    raise KeyError(name)


# ------------------------------------------------------------------ element order, schema
def test_annotated_description_is_in_schema_order_and_validates(tmp_path):
    root = annotate_model_description(_slave_xml(BASIC), BASIC_TABLE)
    tags = [c.tag for c in root]
    assert tags == ["CoSimulation", "UnitDefinitions", "LogCategories", "DefaultExperiment",
                    "ModelVariables", "ModelStructure"]
    assert [c.tag for c in root.find("ModelStructure")] == ["Outputs", "InitialUnknowns"]
    assert _xsd_errors(root) == []
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(_write_md(root, tmp_path / "md"))) == []


def test_plain_pythonfmu_description_is_incomplete(tmp_path):
    # what the helper is for: fmpy rejects pythonfmu 0.7.0's own output
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(_write_md(_slave_xml(BASIC), tmp_path / "raw")))
    assert any("InitialUnknowns" in p for p in problems)


def test_sort_children_restores_schema_order():
    root = Element("fmiModelDescription")
    for tag in reversed(SCHEMA_ORDER[2:]):
        SubElement(root, tag)
    SubElement(root, "CoSimulation")
    SubElement(root, "ModelExchange")
    sort_children(root)
    # ModelExchange/CoSimulation keep their relative order; the rest follows the XSD
    assert [c.tag for c in root] == ["CoSimulation", "ModelExchange"] + list(SCHEMA_ORDER[2:])
    SubElement(root, "Bogus")
    with pytest.raises(DescriptionError, match="Bogus"):
        sort_children(root)


def test_unit_definitions_are_replaced_not_duplicated():
    root = annotate_model_description(_slave_xml(BASIC), BASIC_TABLE)
    annotate_model_description(root, BASIC_TABLE)
    assert len(root.findall("UnitDefinitions")) == 1
    assert len(root.findall("ModelStructure")) == 1
    assert _xsd_errors(root) == []


# ------------------------------------------------------------------ units
def _mul(*factors):
    out = {}
    for exps, power in factors:
        for k, e in exps.items():
            out[k] = out.get(k, 0) + power * e
    return {k: e for k, e in out.items() if e}


M, S, KG, RAD = {"m": 1}, {"s": 1}, {"kg": 1}, {"rad": 1}
ACC = _mul((M, 1), (S, -2))
NEWTON = _mul((KG, 1), (ACC, 1))  # F = m a
EXPECTED_EXPONENTS = {
    "m": M, "s": S, "kg": KG, "rad": RAD,
    "m/s2": ACC,
    "rad/s": _mul((RAD, 1), (S, -1)),
    "N": NEWTON,
    "N.m": _mul((NEWTON, 1), (M, 1)),
    "N/m": _mul((NEWTON, 1), (M, -1)),
    "W": _mul((NEWTON, 1), (M, 1), (S, -1)),  # work per time
    "Pa": _mul((NEWTON, 1), (M, -2)),
    "Hz": _mul((S, -1)),
}


def test_base_unit_exponents_follow_from_newtons_law():
    assert set(SI_UNITS) == set(EXPECTED_EXPONENTS)
    node = fd.unit_definitions(list(SI_UNITS))
    for unit in node.findall("Unit"):
        base = unit.find("BaseUnit")
        exps = {k: int(v) for k, v in base.attrib.items() if k in fd.BASE_UNIT_NAMES}
        assert exps == EXPECTED_EXPONENTS[unit.get("name")], unit.get("name")
        # SI units on the interface: no factor, no offset
        assert "factor" not in base.attrib and "offset" not in base.attrib


def _display_unit(unit_name, display_name):
    node = fd.unit_definitions([unit_name])
    (d,) = [d for d in node.find("Unit").findall("DisplayUnit") if d.get("name") == display_name]
    return float(d.get("factor", 1.0)), float(d.get("offset", 0.0))


def test_rpm_display_unit_factor_and_offset():
    factor, offset = _display_unit("rad/s", "rpm")
    assert offset == 0.0
    # display = factor * value + offset: 1 rpm (in rad/s, model.RPM) must display as 1
    assert factor * RPM == pytest.approx(1.0, rel=1e-15)
    assert factor * (2 * math.pi) + offset == pytest.approx(60.0, rel=1e-15)


def test_length_and_angle_display_units():
    factor, offset = _display_unit("m", "um")
    assert (factor * UM, offset) == (pytest.approx(1.0, rel=1e-15), 0.0)
    factor, _ = _display_unit("rad", "deg")
    assert factor * math.pi == pytest.approx(180.0, rel=1e-15)


def test_only_used_units_are_written_in_first_use_order():
    root = annotate_model_description(_slave_xml(BASIC), BASIC_TABLE)
    names = [u.get("name") for u in root.find("UnitDefinitions")]
    assert names == ["rad/s", "N.m", "s", "m/s2", "N"]


def test_unit_rejects_unknown_base_unit():
    with pytest.raises(DescriptionError, match="unknown base units"):
        fd.Unit("bad", {"ft": 1})


# ------------------------------------------------------------------ variables
def test_variable_attributes_land_on_real_and_scalar_variable():
    root = annotate_model_description(_slave_xml(BASIC), BASIC_TABLE)
    sv = root.find("ModelVariables")[_index(root, "speed") - 1]
    real = sv.find("Real")
    assert sv.get("description") == "motor speed"
    assert (real.get("unit"), real.get("displayUnit")) == ("rad/s", "rpm")
    assert (float(real.get("min")), float(real.get("nominal"))) == (0.0, 500.0)
    assert real.get("max") is None
    assert float(real.get("start")) == 0.0  # pythonfmu's start kept


@pytest.mark.parametrize("variables,table,message", [
    (BASIC, {"nope": VariableMeta(unit="m")}, "undeclared"),
    (BASIC, {"acc": VariableMeta(unit="furlong")}, "not in the unit table"),
    (BASIC, {"acc": VariableMeta(unit="m/s2", display_unit="rpm")}, "not a display unit"),
    (BASIC, {"acc": VariableMeta(display_unit="rpm")}, "without a unit"),
    (BASIC, {"torque": VariableMeta(min=1.0, max=0.0)}, "max"),
    (BASIC, {"torque": VariableMeta(nominal=0.0)}, "nominal"),
    (BASIC, {"gain": VariableMeta(max=1.0)}, "outside"),  # start 2.0 > max
    (BASIC, {"acc": VariableMeta(dependencies=("force",))}, "not a known"),
    (BASIC, {"acc": VariableMeta(initial_dependencies=("force",))}, "not a known"),
    (BASIC, {"speed": VariableMeta(dependencies=())}, "outputs only"),
    (BASIC, {"gain": VariableMeta(initial_dependencies=())}, "initial unknowns only"),
    ([("u", C.input, V.tunable, 0.0, None)], {}, "not allowed"),
    ([("p", C.parameter, V.continuous, 1.0, None)], {}, "not allowed"),
    ([("p", C.parameter, V.fixed, 1.0, Fmi2Initial.calculated)], {}, "initial"),
])
def test_rule_violations_raise(variables, table, message):
    root = _slave_xml(variables)
    with pytest.raises(DescriptionError, match=message):
        annotate_model_description(root, table)


def test_start_rules():
    # an output with initial=exact needs a start value; pythonfmu writes one from the getter
    root = _slave_xml([("y", C.output, V.continuous, 1.5, Fmi2Initial.exact)])
    annotate_model_description(root, {})
    # ... and an output with initial=calculated must not have one
    root = _slave_xml([("y", C.output, V.continuous, None, None)])
    root.find("ModelVariables")[0].find("Real").set("start", "1.0")
    with pytest.raises(DescriptionError, match="start value is not allowed"):
        annotate_model_description(root, {})


# ------------------------------------------------------------------ ModelStructure
def test_initial_unknowns_list_every_calculated_output_and_calculated_parameter(tmp_path):
    variables = [
        ("u", C.input, V.continuous, 0.0, None),
        ("y1", C.output, V.continuous, None, None),
        ("k", C.calculatedParameter, V.fixed, None, None),
        ("y_exact", C.output, V.continuous, 3.0, Fmi2Initial.exact),
        ("y2", C.output, V.discrete, None, None),
        ("y3", C.output, V.continuous, 1.0, Fmi2Initial.approx),
    ]
    root = annotate_model_description(_slave_xml(variables), {})
    outputs = [int(u.get("index")) for u in root.find("ModelStructure/Outputs")]
    initial = [int(u.get("index")) for u in root.find("ModelStructure/InitialUnknowns")]
    idx = {n: _index(root, n) for n, *_ in variables}
    assert outputs == [idx["y1"], idx["y_exact"], idx["y2"], idx["y3"]]
    # exact outputs are knowns, calculated parameters are unknowns; index order
    assert initial == [idx["y1"], idx["k"], idx["y2"], idx["y3"]]
    assert all(u.get("dependencies") is None for u in root.find("ModelStructure/Outputs"))
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(_write_md(root, tmp_path / "md"))) == []


def test_dependencies_are_sorted_one_based_indices():
    variables = BASIC + [("acc2", C.output, V.continuous, None, None)]
    table = dict(BASIC_TABLE, acc2=VariableMeta(dependencies=("torque", "speed")))
    root = annotate_model_description(_slave_xml(variables), table)
    deps = {int(u.get("index")): u.get("dependencies")
            for u in root.find("ModelStructure/Outputs")}
    assert deps[_index(root, "acc2")] == f"{_index(root, 'speed')} {_index(root, 'torque')}"
    assert deps[_index(root, "acc")] == str(_index(root, "speed"))
    assert deps[_index(root, "force")] == ""  # declared: depends on no input
    init = {int(u.get("index")): u.get("dependencies")
            for u in root.find("ModelStructure/InitialUnknowns")}
    assert init[_index(root, "acc")] == str(_index(root, "gain"))
    assert init[_index(root, "acc2")] is None  # not declared: depends on all knowns


# ------------------------------------------------------------------ capabilities
def test_capabilities_match_pythonfmu_builder_options():
    from pythonfmu.fmi2slave import FMI2_MODEL_OPTIONS

    options = {o.name: o for o in FMI2_MODEL_OPTIONS}
    for caps in (CoSimCapabilities(), CoSimCapabilities(False, True, False),
                 CoSimCapabilities(True, True, True)):
        flags = caps.cli_flags()
        for name, value in caps.builder_options().items():
            # pythonfmu's CLI flag flips the option's default
            assert (f"--{options[name].cli}" in flags) == (value != options[name].value)
        root = set_cosimulation_capabilities(_slave_xml(BASIC), caps)
        cs = root.find("CoSimulation")
        assert {k: cs.get(k) for k in caps.attributes()} == {
            k: str(v).lower() for k, v in caps.builder_options().items()}
    with pytest.raises(DescriptionError, match="requires"):
        CoSimCapabilities(serialize_state=True)


# ------------------------------------------------------------------ end to end
def _load_null_build():
    spec = importlib.util.spec_from_file_location(
        "null_fmu_build", ROOT / "benchmarks" / "null_fmu" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_RUN_NULL = textwrap.dedent("""
    import json, sys
    import numpy as np
    from fmpy import read_model_description, simulate_fmu
    fmu = sys.argv[1]
    md = read_model_description(fmu)
    sig = np.array([(0.0, 100.0, 50.0), (1e-3, 200.0, 60.0)],
                   dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    res = simulate_fmu(fmu, stop_time=5e-4, output_interval=5e-5, input=sig, output=outs)
    print(json.dumps({"time": res["time"].tolist(),
                      "max_abs": max(float(np.abs(res[n]).max()) for n in outs),
                      "vars": [(v.name, v.causality, v.unit, v.displayUnit)
                               for v in md.modelVariables]}))
""")


@pytest.mark.slow
def test_null_fmu_builds_validates_and_runs(tmp_path):
    import json
    from fmpy.validation import validate_fmu

    fmu = _load_null_build().build_null_fmu(tmp_path / "out")
    assert fmu.is_file()
    assert validate_fmu(str(fmu)) == []
    # a fresh interpreter: this one imported the slave script while building, and
    # pythonfmu would reuse that module instead of the FMU's copy
    run = subprocess.run([sys.executable, "-c", _RUN_NULL, str(fmu)], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["time"] == pytest.approx([k * 5e-5 for k in range(11)])
    assert result["max_abs"] == 0.0  # do_step does nothing: outputs stay at their zero start
    seats = ("input_left", "input_right", "output_left", "output_right")
    expected = ([("motor_speed", "input", "rad/s", "rpm"), ("motor_torque", "input", "N.m", None)]
                + [(f"housing.{s}.{a}", "output", "m/s2", None) for s in seats
                   for a in ("ax", "ay", "az")]
                + [("dte", "output", "m", "um"), ("mesh_force", "output", "N", None),
                   ("output_speed", "output", "rad/s", "rpm"),
                   ("output_torque", "output", "N.m", None),
                   ("mesh_power_loss", "output", "W", None)])
    assert [tuple(v) for v in result["vars"]] == expected
