"""FMI 2.0 units: the SI units this project exchanges, their display units, ``<UnitDefinitions>``.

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

``rad`` is one of FMI's base units, so torque (N.m) times speed (rad/s) has ``rad=1`` while
W has none; SI treats the radian as dimensionless (fmpy and fmutool check no unit
consistency between variables, so nothing flags it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence
from xml.etree.ElementTree import Element, SubElement

from .fmi_schema import DescriptionError, xml_float

BASE_UNIT_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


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
            base["factor"] = xml_float(u.factor)
        if u.offset != 0.0:
            base["offset"] = xml_float(u.offset)
        SubElement(unit_node, "BaseUnit", base)
        for d in u.display_units:
            attrib = {"name": d.name, "factor": xml_float(d.factor)}
            if d.offset != 0.0:
                attrib["offset"] = xml_float(d.offset)
            SubElement(unit_node, "DisplayUnit", attrib)
    return node
