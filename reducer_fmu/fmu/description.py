"""FMI 2.0 model-description completion for pythonfmu slaves: variable metadata, ModelStructure.

pythonfmu 0.7.0 writes no ``UnitDefinitions``, no ``unit``/``min``/``max``/``nominal``
on variables and no ``InitialUnknowns``, so ``fmpy.validation.validate_fmu`` reports the
outputs as missing initial unknowns. A slave overrides ``to_xml()``, calls
``super().to_xml()`` and hands the tree to :func:`annotate_model_description` together
with a declarative table ``{variable name: VariableMeta}``; capabilities are declared
with :func:`reducer_fmu.fmu.cosim_capabilities.set_cosimulation_capabilities`. This module
knows nothing about gears. The unit table is :mod:`.fmi_units`'s, the element order
:mod:`.fmi_schema`'s.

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
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence
from xml.etree.ElementTree import Element, SubElement

from .fmi_schema import DescriptionError, sort_children, xml_float
from .fmi_units import SI_UNITS, Unit, unit_definitions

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
            v.type_node.set(attr, xml_float(value))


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
