"""Structural model of the reducer (method.md section 7, eqs. 27-37).

Elements, each a small class with its own M, K, C and DOF map (:mod:`.beam` Timoshenko
shafts and frame beams, with :mod:`.beam_section`, :mod:`.beam_matrices` and
:mod:`.stepped_shaft`; :mod:`.gear` gear bodies, :mod:`.bearing`, :mod:`.mesh` the mesh
element, :mod:`.driveline`, :mod:`.housing` the study's condensed housing: from
:mod:`.housing_files` or the built-in :mod:`.frame_housing`, reduced by
:mod:`.condensation`; and the solid FE housing reduced by Craig-Bampton in :mod:`.solid`).
:mod:`.global_assembly` (the assembled :class:`Structure`), :mod:`.gear_train` (shafts and
gear bodies in the global frame), :mod:`.mesh_stiffness` and :mod:`.damping` serve both
forms: :mod:`.assembly` (the study form, and :func:`build_structure` for either) and
:mod:`.reducer_assembly`. :mod:`.modal` (modal analysis); model updating against the
study's modal table: :mod:`.model_parameters` (what is identified), :mod:`.reducer_calibration`
(the reducer form's objective) and :mod:`.calibration` (the search). SI throughout.
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "assembly": ["build_structure", "mass_and_stiffness"],
    "global_assembly": ["Structure", "SEAT_ORDER"],
    "mesh_stiffness": ["mean_mesh_stiffness"],
    "modal": ["modal_analysis", "ModalResult", "describe"],
    "model_parameters": ["apply_parameters", "Parameter"],
})
