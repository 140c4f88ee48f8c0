"""The co-simulation capabilities of a pythonfmu slave, as FMI 2.0 ``<CoSimulation>`` flags.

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

from dataclasses import dataclass
from xml.etree.ElementTree import Element

from .fmi_schema import DescriptionError, xml_bool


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
            "canHandleVariableCommunicationStepSize": xml_bool(self.variable_step),
            "canGetAndSetFMUstate": xml_bool(self.get_set_state),
            "canSerializeFMUstate": xml_bool(self.serialize_state),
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


def set_cosimulation_capabilities(root: Element, capabilities: CoSimCapabilities) -> Element:
    """Write the capability flags on ``<CoSimulation>`` in place and return ``root``."""
    cs = root.find("CoSimulation")
    if cs is None:
        raise DescriptionError("no <CoSimulation> element")
    for attr, value in capabilities.attributes().items():
        cs.set(attr, value)
    return root
