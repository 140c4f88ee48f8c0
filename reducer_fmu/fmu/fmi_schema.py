"""The FMI 2.0 model-description schema: element order, the lexical form of values, DescriptionError.

What ``fmi2ModelDescription.xsd`` fixes for every model description, whatever its
variables: the order of the top-level elements (:func:`sort_children`) and how a
Boolean and a double are written (:func:`xml_bool`, :func:`xml_float`). A table or a
variable that breaks an FMI 2.0 rule raises :class:`DescriptionError` here and in
:mod:`.fmi_units`, :mod:`.cosim_capabilities`, :mod:`.description`.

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
"""
from __future__ import annotations

from xml.etree.ElementTree import Element

SCHEMA_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
                "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
                "ModelStructure")


class DescriptionError(ValueError):
    """The metadata table and the variables pythonfmu declared break an FMI 2.0 rule."""


def xml_bool(value: bool) -> str:
    """FMI's lower-case Boolean."""
    return "true" if value else "false"


def xml_float(value: float) -> str:
    """A double as an XML attribute."""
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
