"""FMI 2.0 model-description completion for pythonfmu slaves: units, variable metadata, ModelStructure.

pythonfmu 0.7.0 writes no ``UnitDefinitions``, no ``unit``/``min``/``max``/``nominal``
on variables and no ``InitialUnknowns``, so ``fmpy.validation.validate_fmu`` reports the
outputs as missing initial unknowns. A slave overrides ``to_xml()``, calls
``super().to_xml()`` and hands the tree to :func:`annotate_model_description` together
with a declarative table ``{variable name: VariableMeta}``; capabilities are declared
with :func:`set_cosimulation_capabilities`. This module knows nothing about gears.

Units (FMI 2.0 section 2.2.2, ``fmi2Unit.xsd``)
-------------------------------------------------
Every value exchanged through ``fmi2GetReal``/``fmi2SetReal`` is in the variable's
``unit``; this project uses SI units only there. Each ``<Unit>`` carries a ``<BaseUnit>``
with the integer exponents of the SI base units ``kg m s A K mol cd rad`` and

    BaseUnit_value = factor * Unit_value + offset

and any number of ``<DisplayUnit>`` with

    DisplayUnit_value = factor * Unit_value + offset

so rpm as a display unit of rad/s has ``factor = 60 / (2 pi)``, ``offset = 0``, and um
as a display unit of m has ``factor = 1e6``. Display units are for tools' plots and
dialogs; the FMU never sees them.

Element order (FMI 2.0 ``fmi2ModelDescription.xsd``; an XSD sequence, so order matters)
------------------------------------------------------------------------------------------
``<fmiModelDescription>`` children, each at most once unless stated:

1. ``ModelExchange`` and/or ``CoSimulation`` (at least one);
2. ``UnitDefinitions`` (``Unit`` 1..n; inside a ``Unit``: ``BaseUnit`` 0..1, then
   ``DisplayUnit`` 0..n);
3. ``TypeDefinitions``;
4. ``LogCategories``;
5. ``DefaultExperiment``;
6. ``VendorAnnotations``;
7. ``ModelVariables`` (required; ``ScalarVariable`` 1..n, each with exactly one of
   ``Real``/``Integer``/``Boolean``/``String``/``Enumeration``, then ``Annotations``);
8. ``ModelStructure`` (required; children in the order ``Outputs``, ``Derivatives``,
   ``InitialUnknowns``, each with ``Unknown`` 1..n).

``Unknown/@index`` and ``@dependencies`` are 1-based ``ScalarVariable`` indices (the
position in ``ModelVariables``, not the value reference); dependencies are listed in
increasing order. A missing ``dependencies`` attribute means "depends on all knowns", an
empty one "depends on none".

Variable rules enforced here (FMI 2.0 section 2.2.7, table of causality x variability x
initial)
----------------------------------------------------------------------------------------
* Allowed ``initial`` per (causality, variability), default first: parameter fixed/tunable
  -> exact; calculatedParameter fixed/tunable -> calculated, approx; input -> none (no
  ``initial`` attribute); output constant -> exact; output discrete/continuous ->
  calculated, exact, approx; local constant -> exact; local fixed/tunable -> calculated,
  approx; local discrete/continuous -> calculated, exact, approx; independent continuous
  -> none. Every other combination (e.g. a tunable input, a continuous parameter) is
  illegal.
* ``start`` is required when ``initial`` is exact or approx and for inputs; it is
  forbidden when ``initial`` is calculated and for the independent variable.
* ``unit`` must be defined in ``UnitDefinitions``; ``displayUnit`` needs a ``unit`` and
  must be one of that unit's ``DisplayUnit``; ``max >= min``; ``nominal > 0``;
  ``min <= start <= max``.
* ``ModelStructure/Outputs`` lists exactly the outputs. ``InitialUnknowns`` lists, in
  index order, the outputs with initial approx or calculated, every calculatedParameter,
  and (Model Exchange only; not produced here) states and derivatives with initial approx
  or calculated. Outputs with ``initial="exact"`` are knowns, not initial unknowns.
* Knowns an output may depend on at a co-simulation communication point: inputs (states
  are not exposed by a co-simulation FMU). Knowns of an initial unknown: inputs and
  variables with ``initial="exact"`` (parameters).

``rad`` is one of FMI's base units, so torque (N.m) times speed (rad/s) has ``rad=1`` while
W has none; SI treats the radian as dimensionless (fmpy and fmutool check no unit
consistency between variables, so nothing flags it).

Capabilities (``<CoSimulation>`` attributes)
---------------------------------------------
pythonfmu 0.7.0 writes ``canGetAndSetFMUstate="false"`` and ``canSerializeFMUstate="false"``
unless told otherwise, although its binary does implement the six state functions by
calling the slave's ``_get_fmu_state``, ``_set_fmu_state``, ``_fmu_state_to_bytes`` and
``_fmu_state_from_bytes`` (the last two as class-level/static methods). Its builder
applies ``FmuBuilder.build_FMU(..., canGetAndSetFMUstate=True, canSerializeFMUstate=True)``
(command line ``--handle-state --serialize-state``; ``--no-variable-step`` clears
``canHandleVariableCommunicationStepSize``) *after* calling ``to_xml()``, so builder
options override what :func:`set_cosimulation_capabilities` wrote; without builder
options the slave's own declaration stands.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence
from xml.etree.ElementTree import Element, SubElement

BASE_UNIT_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

SCHEMA_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
                "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
                "ModelStructure")

_TYPE_TAGS = ("Real", "Integer", "Boolean", "String", "Enumeration")

# (causality, variability) -> allowed values of `initial`, the default first; an empty
# tuple means the combination is legal but `initial` must not be given.
_INITIAL_RULES: dict[tuple[str, str], tuple[str, ...]] = {
    ("parameter", "fixed"): ("exact",),
    ("parameter", "tunable"): ("exact",),
    ("calculatedParameter", "fixed"): ("calculated", "approx"),
    ("calculatedParameter", "tunable"): ("calculated", "approx"),
    ("input", "discrete"): (),
    ("input", "continuous"): (),
    ("output", "constant"): ("exact",),
    ("output", "discrete"): ("calculated", "exact", "approx"),
    ("output", "continuous"): ("calculated", "exact", "approx"),
    ("local", "constant"): ("exact",),
    ("local", "fixed"): ("calculated", "approx"),
    ("local", "tunable"): ("calculated", "approx"),
    ("local", "discrete"): ("calculated", "exact", "approx"),
    ("local", "continuous"): ("calculated", "exact", "approx"),
    ("independent", "continuous"): (),
}


class DescriptionError(ValueError):
    """The metadata table and the variables pythonfmu declared break an FMI 2.0 rule."""


@dataclass(frozen=True)
class DisplayUnit:
    """A display unit of a :class:`Unit`: ``display = factor * value + offset``."""

    name: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Unit:
    """An FMI 2.0 unit: SI base-unit exponents and display units.

    ``exponents`` maps names of :data:`BASE_UNIT_NAMES` to integer powers (zeros may be
    omitted); ``factor``/``offset`` give ``BaseUnit_value = factor * value + offset``
    (1 and 0 for the SI units this project exchanges).
    """

    name: str
    exponents: Mapping[str, int]
    factor: float = 1.0
    offset: float = 0.0
    display_units: tuple[DisplayUnit, ...] = ()

    def __post_init__(self):
        unknown = set(self.exponents) - set(BASE_UNIT_NAMES)
        if unknown:
            raise DescriptionError(f"unit {self.name!r}: unknown base units {sorted(unknown)}")
        if any(int(e) != e for e in self.exponents.values()):
            raise DescriptionError(f"unit {self.name!r}: base-unit exponents must be integers")


def _units(*units: Unit) -> dict[str, Unit]:
    return {u.name: u for u in units}


SI_UNITS: Mapping[str, Unit] = _units(
    Unit("m", {"m": 1}, display_units=(DisplayUnit("mm", 1e3), DisplayUnit("um", 1e6))),
    Unit("s", {"s": 1}),
    Unit("kg", {"kg": 1}),
    Unit("rad", {"rad": 1}, display_units=(DisplayUnit("deg", 180.0 / math.pi),)),
    Unit("rad/s", {"rad": 1, "s": -1}, display_units=(DisplayUnit("rpm", 60.0 / (2.0 * math.pi)),)),
    Unit("m/s2", {"m": 1, "s": -2}),
    Unit("N", {"kg": 1, "m": 1, "s": -2}),
    Unit("N.m", {"kg": 1, "m": 2, "s": -2}),
    Unit("N/m", {"kg": 1, "s": -2}),
    Unit("W", {"kg": 1, "m": 2, "s": -3}),
    Unit("Pa", {"kg": 1, "m": -1, "s": -2}),
    Unit("Hz", {"s": -1}),
)
"""The SI units this project exchanges, with the edge units (mm, um, deg, rpm) as display units."""


@dataclass(frozen=True)
class VariableMeta:
    """Metadata of one variable, written on its ``<ScalarVariable>``/``<Real>``.

    ``unit``, ``display_unit`` are names from the unit table; ``min``, ``max``,
    ``nominal`` are in ``unit``. ``dependencies`` (outputs only) names the inputs the
    output depends on at a communication point; ``initial_dependencies`` (initial unknowns
    only) names the inputs and exact-initial variables it depends on in initialization
    mode. ``None`` leaves the attribute out (= depends on all knowns); ``()`` writes an
    empty list (= depends on none).
    """

    unit: str | None = None
    display_unit: str | None = None
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    description: str | None = None
    quantity: str | None = None
    dependencies: tuple[str, ...] | None = None
    initial_dependencies: tuple[str, ...] | None = None


@dataclass(frozen=True)
class CoSimCapabilities:
    """What a co-simulation slave supports, as FMI 2.0 ``<CoSimulation>`` flags.

    Declare state support only if the slave's ``_get_fmu_state``/``_set_fmu_state``
    capture and restore its whole internal state, and serialisation only if it also has
    a safe ``_fmu_state_to_bytes``/``_fmu_state_from_bytes``.
    """

    variable_step: bool = True
    get_set_state: bool = False
    serialize_state: bool = False

    def __post_init__(self):
        if self.serialize_state and not self.get_set_state:
            raise DescriptionError("canSerializeFMUstate requires canGetAndSetFMUstate")

    def attributes(self) -> dict[str, str]:
        """The ``<CoSimulation>`` attributes, as FMI's lower-case booleans."""
        return {
            "canHandleVariableCommunicationStepSize": _xml_bool(self.variable_step),
            "canGetAndSetFMUstate": _xml_bool(self.get_set_state),
            "canSerializeFMUstate": _xml_bool(self.serialize_state),
        }

    def builder_options(self) -> dict[str, bool]:
        """Keyword options for ``pythonfmu.FmuBuilder.build_FMU(..., **options)``."""
        return {
            "canHandleVariableCommunicationStepSize": self.variable_step,
            "canGetAndSetFMUstate": self.get_set_state,
            "canSerializeFMUstate": self.serialize_state,
        }

    def cli_flags(self) -> list[str]:
        """The same for ``pythonfmu build``: pythonfmu's flags only flip its defaults."""
        flags = []
        if not self.variable_step:
            flags.append("--no-variable-step")
        if self.get_set_state:
            flags.append("--handle-state")
        if self.serialize_state:
            flags.append("--serialize-state")
        return flags


def _xml_bool(value: bool) -> str:
    return "true" if value else "false"


def _xml_float(value: float) -> str:
    # repr is the shortest string that reads back to the same double
    return repr(float(value))


def sort_children(root: Element) -> Element:
    """Reorder the children of ``<fmiModelDescription>`` into the FMI 2.0 schema order.

    The sort is stable, so the relative order of ``ModelExchange``/``CoSimulation`` is
    kept. Raises :class:`DescriptionError` for an element the schema does not know.
    """
    rank = {tag: i for i, tag in enumerate(SCHEMA_ORDER)}
    # the XSD repeats the (ModelExchange?, CoSimulation?) sequence twice: either order is valid
    rank["ModelExchange"] = rank["CoSimulation"]
    children = list(root)
    unknown = [c.tag for c in children if c.tag not in rank]
    if unknown:
        raise DescriptionError(f"unknown top-level elements {unknown}")
    root[:] = sorted(children, key=lambda c: rank[c.tag])
    return root


def unit_definitions(names: Sequence[str], units: Mapping[str, Unit] = SI_UNITS) -> Element:
    """Build ``<UnitDefinitions>`` for the named units, in the given order.

    Base-unit exponents equal to zero, ``factor = 1`` and ``offset = 0`` are left out
    (they are the schema defaults).
    """
    node = Element("UnitDefinitions")
    for name in names:
        if name not in units:
            raise DescriptionError(f"unit {name!r} is not in the unit table")
        u = units[name]
        unit_node = SubElement(node, "Unit", {"name": u.name})
        base = {k: str(int(u.exponents[k])) for k in BASE_UNIT_NAMES if u.exponents.get(k, 0)}
        if u.factor != 1.0:
            base["factor"] = _xml_float(u.factor)
        if u.offset != 0.0:
            base["offset"] = _xml_float(u.offset)
        SubElement(unit_node, "BaseUnit", base)
        for d in u.display_units:
            attrib = {"name": d.name, "factor": _xml_float(d.factor)}
            if d.offset != 0.0:
                attrib["offset"] = _xml_float(d.offset)
            SubElement(unit_node, "DisplayUnit", attrib)
    return node


@dataclass(frozen=True)
class _Var:
    index: int  # 1-based ScalarVariable index
    node: Element
    type_node: Element
    causality: str
    variability: str
    initial: str | None  # effective value, the default filled in
    name: str = field(default="")


def _scan_variables(root: Element) -> dict[str, _Var]:
    model_variables = root.find("ModelVariables")
    if model_variables is None:
        raise DescriptionError("no <ModelVariables>")
    out: dict[str, _Var] = {}
    for i, sv in enumerate(model_variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        if name in out:
            raise DescriptionError(f"variable name {name!r} is not unique")
        type_nodes = [c for c in sv if c.tag in _TYPE_TAGS]
        if len(type_nodes) != 1:
            raise DescriptionError(f"{name}: expected one type element, got {len(type_nodes)}")
        causality = sv.get("causality", "local")
        variability = sv.get("variability", "continuous")
        key = (causality, variability)
        if key not in _INITIAL_RULES:
            raise DescriptionError(f"{name}: causality={causality!r} with variability="
                                   f"{variability!r} is not allowed")
        allowed = _INITIAL_RULES[key]
        initial = sv.get("initial")
        if initial is not None and initial not in allowed:
            raise DescriptionError(f"{name}: initial={initial!r} is not allowed with causality="
                                   f"{causality!r}, variability={variability!r} (allowed: {allowed})")
        effective = initial if initial is not None else (allowed[0] if allowed else None)
        out[name] = _Var(i, sv, type_nodes[0], causality, variability, effective, name)
    return out


def _check_start(v: _Var) -> None:
    has_start = v.type_node.get("start") is not None
    if v.causality == "input" or v.initial in ("exact", "approx"):
        if not has_start:
            raise DescriptionError(f"{v.name}: a start value is required "
                                   f"(causality={v.causality}, initial={v.initial})")
    elif (v.initial == "calculated" or v.causality == "independent") and has_start:
        raise DescriptionError(f"{v.name}: a start value is not allowed "
                               f"(causality={v.causality}, initial={v.initial})")


def _apply_meta(v: _Var, meta: VariableMeta, units: Mapping[str, Unit]) -> None:
    numeric = (meta.unit, meta.display_unit, meta.min, meta.max, meta.nominal, meta.quantity)
    if v.type_node.tag != "Real" and any(x is not None for x in numeric):
        raise DescriptionError(f"{v.name}: unit/min/max/nominal are written for Real variables "
                               f"only, this one is {v.type_node.tag}")
    if meta.display_unit is not None:
        if meta.unit is None:
            raise DescriptionError(f"{v.name}: displayUnit {meta.display_unit!r} without a unit")
        names = [d.name for d in units[meta.unit].display_units]
        if meta.display_unit not in names:
            raise DescriptionError(f"{v.name}: {meta.display_unit!r} is not a display unit of "
                                   f"{meta.unit!r} (has {names})")
    if meta.min is not None and meta.max is not None and meta.max < meta.min:
        raise DescriptionError(f"{v.name}: max {meta.max} < min {meta.min}")
    if meta.nominal is not None and not meta.nominal > 0.0:
        raise DescriptionError(f"{v.name}: nominal must be > 0, got {meta.nominal}")
    start = v.type_node.get("start")
    if start is not None and v.type_node.tag == "Real":
        s = float(start)
        if (meta.min is not None and s < meta.min) or (meta.max is not None and s > meta.max):
            raise DescriptionError(f"{v.name}: start {s} outside [{meta.min}, {meta.max}]")
    if meta.description is not None:
        v.node.set("description", meta.description)
    for attr, value in (("quantity", meta.quantity), ("unit", meta.unit),
                        ("displayUnit", meta.display_unit)):
        if value is not None:
            v.type_node.set(attr, value)
    for attr, value in (("min", meta.min), ("max", meta.max), ("nominal", meta.nominal)):
        if value is not None:
            v.type_node.set(attr, _xml_float(value))


def _dependency_list(owner: str, names: Sequence[str], variables: Mapping[str, _Var],
                     allowed: str, ok) -> str:
    indices = []
    for n in names:
        if n not in variables:
            raise DescriptionError(f"{owner}: dependency {n!r} is not a variable")
        if not ok(variables[n]):
            raise DescriptionError(f"{owner}: dependency {n!r} is not a known here ({allowed})")
        indices.append(variables[n].index)
    return " ".join(str(i) for i in sorted(set(indices)))


def _is_initial_unknown(v: _Var) -> bool:
    return ((v.causality == "output" and v.initial in ("approx", "calculated"))
            or v.causality == "calculatedParameter")


def model_structure(variables: Mapping[str, _Var], table: Mapping[str, VariableMeta]) -> Element:
    """Build ``<ModelStructure>`` with ``Outputs`` and ``InitialUnknowns`` (index order)."""
    structure = Element("ModelStructure")
    ordered = sorted(variables.values(), key=lambda v: v.index)
    outputs = [v for v in ordered if v.causality == "output"]
    initial_unknowns = [v for v in ordered if _is_initial_unknown(v)]

    def is_input(k: _Var) -> bool:
        return k.causality == "input"

    def is_initial_known(k: _Var) -> bool:
        return k.causality == "input" or k.initial == "exact"

    if outputs:
        node = SubElement(structure, "Outputs")
        for v in outputs:
            attrib = {"index": str(v.index)}
            deps = table.get(v.name, VariableMeta()).dependencies
            if deps is not None:
                attrib["dependencies"] = _dependency_list(
                    f"{v.name} (Outputs)", deps, variables, "inputs", is_input)
            SubElement(node, "Unknown", attrib)
    if initial_unknowns:
        node = SubElement(structure, "InitialUnknowns")
        for v in initial_unknowns:
            attrib = {"index": str(v.index)}
            deps = table.get(v.name, VariableMeta()).initial_dependencies
            if deps is not None:
                attrib["dependencies"] = _dependency_list(
                    f"{v.name} (InitialUnknowns)", deps, variables,
                    "inputs and initial=exact variables", is_initial_known)
            SubElement(node, "Unknown", attrib)
    return structure


def annotate_model_description(root: Element, table: Mapping[str, VariableMeta],
                               units: Mapping[str, Unit] = SI_UNITS) -> Element:
    """Complete a pythonfmu model description in place and return it.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        ``<fmiModelDescription>`` as built by ``pythonfmu.Fmi2Slave.to_xml``.
    table : mapping of str to VariableMeta
        Metadata by variable name. Every name must be a declared variable; variables not
        in the table keep what pythonfmu wrote.
    units : mapping of str to Unit
        The unit table; only the units the table uses are written, in first-use order.

    Returns
    -------
    root, with ``UnitDefinitions`` added, the variables' attributes set, ``ModelStructure``
    rewritten (``Outputs`` and ``InitialUnknowns``; an existing ``Derivatives`` is kept)
    and the children in schema order (see the module docstring).

    Raises
    ------
    DescriptionError
        On an unknown variable or unit, or any rule of the module docstring broken.
    """
    variables = _scan_variables(root)
    unknown = [n for n in table if n not in variables]
    if unknown:
        raise DescriptionError(f"metadata for undeclared variables {unknown}")
    for v in variables.values():
        _check_start(v)
    used: list[str] = []
    for name, meta in table.items():
        if meta.unit is not None:
            if meta.unit not in units:
                raise DescriptionError(f"{name}: unit {meta.unit!r} is not in the unit table")
            if meta.unit not in used:
                used.append(meta.unit)
        _apply_meta(variables[name], meta, units)
        v = variables[name]
        if meta.dependencies is not None and v.causality != "output":
            raise DescriptionError(f"{name}: dependencies are for outputs only")
        if meta.initial_dependencies is not None and not _is_initial_unknown(v):
            raise DescriptionError(f"{name}: initial_dependencies are for initial unknowns only "
                                   f"(outputs with initial approx/calculated, calculatedParameters)")

    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if used:
        root.append(unit_definitions(used, units))

    old_structure = root.find("ModelStructure")
    structure = model_structure(variables, table)
    if old_structure is not None:
        derivatives = old_structure.find("Derivatives")
        if derivatives is not None:
            structure.insert(1 if structure.find("Outputs") is not None else 0, derivatives)
        root.remove(old_structure)
    root.append(structure)
    return sort_children(root)


def set_cosimulation_capabilities(root: Element, capabilities: CoSimCapabilities) -> Element:
    """Write the capability flags on ``<CoSimulation>`` in place and return ``root``."""
    cs = root.find("CoSimulation")
    if cs is None:
        raise DescriptionError("no <CoSimulation> element")
    for attr, value in capabilities.attributes().items():
        cs.set(attr, value)
    return root
