"""The solid FE housing: geometry and gmsh mesh, scikit-fem elasticity, couplings, Craig-Bampton,
the superelement and its files (method.md eq. 36, docs/structure.md).

* :mod:`.housing_solid`: the parametric die-cast housing and its mesh;
* :mod:`.solid_fe`: quadratic-tetrahedron elasticity and the seat/mount couplings;
* :mod:`.craig_bampton`: the reduction; :mod:`.housing_build`: the whole build;
* :mod:`.superelement`: the reduced housing as an assembly element, and its input hash;
* :mod:`.superelement_lookup`: a model's housing from its file, the shipped file, the cache or a build;
* :mod:`.superelement_io`, :mod:`.op4`: .npz, Matrix Market and Nastran OP4 files.

The file names of the four build modules enter the stored superelements' input hash
(:func:`.superelement.code_digest`): renaming one invalidates the shipped superelement.
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "superelement": ["Superelement"],
    "superelement_lookup": ["housing_superelement", "superelement_path"],
    "superelement_io": ["read_superelement", "write_superelement", "SuperelementError"],
    "housing_solid": ["mesh_housing", "SolidHousingGeometry"],
})
