"""The excitation tables of a reducer at its own static misalignment (issue 21, item 2).

Under each table torque the shafts, bearings and housing deflect, and the two gears tilt
against each other (:mod:`.static_deflection`). That tilt is a lead slope of the mesh, so it
enters the drive flank's loaded contact analysis as the equivalent lead slope
(um; :func:`reducer_fmu.excitation.tables.build_tables`'s ``misalignment_um``). Sign: the tables
take it in the slice coordinate ``zeta`` (positive opens the flanks at ``zeta = +b/2``), which
runs along ``h e_z`` (a contact sits at ``X = P + s n_t + h zeta e_z``, :mod:`.mesh_stiffness`,
``h`` the helix sign, -1 for a right-hand pinion), while :func:`.static_deflection.lead_slope`
gives ``f_beta`` per global ``+z``: the tables' value is ``h f_beta``. (Before issue 21's second
round the factor ``h`` was missing: on the right-hand default pinion the tables carried the tilt
mirrored, and the pinion's lead-slope correction, sized to cancel it, doubled it instead.)

Applied once, from the tooth force at the pitch point. The load centre that the tilt moves
along the face would move the force's line of action and so the shaft moments; that second
pass is not made: the centre moves by a fraction of a millimetre (docs/excitation.md
section 10) against shaft spans of ~100 mm, a change of under 1 % in the bending moments
that set the tilt. With the slices' mesh coupling (``[structure] mesh_coupling = "slices"``, the
default models') the static solve carries the mesh's tilt stiffness (:class:`.mesh.MeshTilt`), the
linearised form of that second pass: the relative tilt moves the load centre and the moment
resists the tilt (compare ``mesh_misalignment_um`` with each coupling).

The study form has no static model (its bearings are the study's springs and its housing a
condensed frame): its tables carry no misalignment, as in the study. SI inside, um only in
``misalignment_um``, as the tables record it.
"""
from __future__ import annotations

import numpy as np

from reducer_fmu.excitation import tables as excitation

from .assembly import build_structure
from .mesh import coast_mesh_vector, helix_sign
from .static_deflection import lead_slope_um


def mesh_misalignment_um(model, torques=None, structure=None, flank: str = "drive") -> np.ndarray | None:
    """The mesh's static lead slope (um, signed, in the slice coordinate: ``h f_beta``, module
    docstring) at each input torque magnitude (N m; default the table axis).

    ``flank="coast"``: the coast flank's, under the coast load of each torque magnitude (the
    tooth force along the coast flank's normal, :func:`.mesh.coast_mesh_vector`), read along
    that normal; the coast contact grid has the same slice coordinate (:mod:`reducer_fmu.excitation.coast_flank`).
    None for a model without a static model (the study form). ``structure``: the model's
    :class:`.global_assembly.Structure` when already built (it is not rebuilt).
    """
    if getattr(getattr(model, "structure", None), "form", None) != "reducer":
        return None
    st = _structure(model) if structure is None else structure
    if st.static is None:
        return None
    torques = np.abs(np.asarray(model.tables.torque if torques is None else torques, dtype=float))
    V = None
    if flank == "coast":
        V = coast_mesh_vector(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                              pinion_centre=st.coordinates[st.pinion_node])
    elif flank != "drive":
        raise ValueError(f"flank must be 'drive' or 'coast', got {flank!r}")
    return helix_sign(model.structure.pinion_hand) * lead_slope_um(st.static, torques, V=V)


def _misalignments(model, torques, structure, kwargs) -> dict:
    """``kwargs`` with both flanks' misalignment (a given one wins over the computed one)."""
    if "misalignment_um" not in kwargs:
        kwargs["misalignment_um"] = mesh_misalignment_um(model, torques, structure)
    if "coast_misalignment_um" not in kwargs and kwargs.get("coast", True):
        kwargs["coast_misalignment_um"] = mesh_misalignment_um(model, torques, structure, flank="coast")
    return kwargs


def build_tables(model, structure=None, **kwargs) -> dict:
    """:func:`reducer_fmu.excitation.tables.build_tables` at the model's own misalignment.

    ``kwargs`` go to it (``torques``, ``speeds``, ``progress``, ``channels``, ``coast``); a
    given ``misalignment_um`` or ``coast_misalignment_um`` wins over the computed one.
    """
    if structure is None and getattr(getattr(model, "structure", None), "form", None) == "reducer":
        structure = _structure(model)  # one build for both flanks
    return excitation.build_tables(model, **_misalignments(model, kwargs.get("torques"), structure, kwargs))


def build_tables_at(model, torque: float, speed: float, structure=None, **kwargs) -> dict:
    """:func:`reducer_fmu.excitation.tables.build_tables_at` at the model's own misalignment (both flanks)."""
    if structure is None and getattr(getattr(model, "structure", None), "form", None) == "reducer":
        structure = _structure(model)
    return excitation.build_tables_at(model, torque, speed, **_misalignments(model, None, structure, kwargs))


def _structure(model):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # as every structure build: bit-stable
        return build_structure(model)
