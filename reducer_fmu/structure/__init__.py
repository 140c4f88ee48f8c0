"""Structural model of the reducer (method.md section 7, eqs. 27-37).

Elements, each a small class with its own M, K, C and DOF map (:mod:`.beam` Timoshenko
shafts and frame beams, :mod:`.gear` gear bodies, :mod:`.bearing`, :mod:`.mesh` the mesh
element, :mod:`.driveline`, :mod:`.housing` the study's condensed frame housing, and the
solid FE housing reduced by Craig-Bampton in :mod:`.solid`); :mod:`.assembly` and
:mod:`.reducer_assembly` map them onto the global DOF; :mod:`.damping`, :mod:`.modal`
(modal analysis), :mod:`.calibration` and :mod:`.reducer_calibration` (model updating
against the study's modal table). SI throughout.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "assembly": ["build_structure"],
    "global_assembly": ["Structure", "SEAT_ORDER"],
    "mesh_stiffness": ["mean_mesh_stiffness"],
    "modal": ["modal_analysis", "ModalResult", "describe"],
    "calibration": ["apply_parameters", "Parameter"],
})
