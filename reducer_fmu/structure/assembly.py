"""Global structural model of the reducer: M, K, C over 180 DOF (method.md section 7, eqs. 27-38).

Global frame, shafts and gear bodies: :mod:`.gear_train` (both forms).

Node and DOF numbering (``n`` = ``[structure].nodes_per_shaft``, 13 in the study; eq. 37):

===========  ===================================  ==========================
nodes        what                                 DOF (n = 13)
===========  ===================================  ==========================
0 .. n-1     input shaft, increasing z            0 .. 77
n .. 2n-1    output shaft, increasing z           78 .. 155
2n .. 2n+3   housing master nodes (bearing        156 .. 179
             seats): input left, input right,
             output left, output right
===========  ===================================  ==========================

Each node has 6 DOF ``[x, y, z, thx, thy, thz]`` (m, rad), global DOF ``6 node + i``;
for n = 13 that is ``13 + 13 + 4 = 30`` nodes and 180 DOF. Shaft nodes include both
ends, every diameter step, both bearing centres and the gear centre; the remaining
nodes are spread to keep the longest element short (:func:`.stepped_shaft.node_positions`).

Elements: Timoshenko shaft elements (:mod:`.beam`), a rigid gear body on each gear
node (:mod:`.gear`), the mesh element between the two gear nodes (:mod:`.mesh`, with
the *mean* of :func:`reducer_fmu.excitation.stiffness.mesh_stiffness` over one mesh cycle at the
model's slices, eq. 39), four bearings from the shaft bearing nodes to the housing
master nodes (:mod:`.bearing`, eq. 35), the condensed housing (:mod:`.housing`, eq. 36)
and mounts: diagonal springs from each housing master node to ground
(``[mounts]``; the condensed housing has no other node to mount on).

Rigid-body content: unmounted, the reducer has exactly the 6 rigid-body modes of the
whole assembly when the bearings' ``k_rr`` (rotation about the shaft axis, eq. 35) is
non-zero; with ``k_rr = 0`` a 7th zero mode appears, the gear train turning freely
with ``theta_out = -theta_in z1/z2`` (the only torsion the mesh does not resist), and it
survives mounting. The default model uses ``k_rr`` as the driveline's torsional
restraint (motor rotor, half shafts: not part of the 180-DOF model), so the mounted
model has no zero-frequency mode.

Damping: ``C = alpha M + beta K_s + C_m`` (eqs. 29 and 32) where ``K_s`` is the
stiffness of the structure *without* the mesh (the mesh has its own damping ratio
zeta_m) and ``C_m = c_n V V^T``. ``alpha, beta`` are either given or solved from two
target modal damping ratios ``zeta_i = alpha / (2 w_i) + beta w_i / 2`` (:mod:`.damping`).

:func:`build_structure` assembles this study form, or hands ``[structure].form = "reducer"``
to :mod:`.reducer_assembly`; both build on :mod:`.global_assembly` (the :class:`Structure`
they return), :mod:`.gear_train`, :mod:`.mesh_stiffness` and :mod:`.damping`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.model.conversion import ModelError
from .bearing import Bearing
from .beam import ShaftElement
from .damping import structural_damping
from .frame_housing import HousingParams, parametric_housing
from .gear_train import add_blocks, drivetrain, seat_positions, shaft_centres
from .global_assembly import SEAT_ORDER, Structure, assemble, seat_outputs
from .housing import HousingSuperelement
from .housing_files import load_housing_matrices
from .mesh import mesh_element
from .mesh_stiffness import mean_mesh_stiffness
from .reducer_assembly import build_reducer_structure


def housing_params(housing) -> HousingParams:
    """:class:`.frame_housing.HousingParams` from the model's ``[housing]`` table (SI)."""
    h = housing
    return HousingParams(youngs_modulus=h.E, poisson_ratio=h.nu, density=h.rho,
                         wall_outer_diameter=h.wall_outer_diameter,
                         wall_inner_diameter=h.wall_inner_diameter,
                         plate_outer_diameter=h.plate_outer_diameter,
                         plate_inner_diameter=h.plate_inner_diameter,
                         plate_margin=h.plate_margin, lumped_mass=h.lumped_mass,
                         wall_stiffness_scale=h.wall_stiffness_scale,
                         plate_stiffness_scale=h.plate_stiffness_scale,
                         mass_scale=h.mass_scale, wall_divisions=h.wall_divisions)


def housing_matrices(model, seat_positions) -> tuple[np.ndarray, np.ndarray]:
    """(K_h, M_h), 24 x 24, from the parametric housing or from the files of ``[housing]``.

    File paths are relative to the model file's directory.
    """
    h = model.housing
    if h.source == "parametric":
        K_h, M_h, _, _ = parametric_housing(seat_positions, housing_params(h))
        return K_h, M_h
    base = Path(model.source).parent if model.source else Path(".")
    pK = base / h.stiffness_file
    pM = base / h.mass_file if h.mass_file else None
    return load_housing_matrices(pK, pM)


def _require(model, names):
    missing = [n for n in names if getattr(model, n, None) is None]
    if missing:
        raise ModelError(f"{model.source or 'model'}: the structural model needs the tables "
                         + ", ".join(f"[{n}]" for n in missing))


def build_structure(model, k_mesh: float | None = None, mounts: bool = True,
                    housing: tuple[np.ndarray, np.ndarray] | None = None, superelement=None) -> Structure:
    """Assemble the reducer's M, K, C from a model (SI :class:`reducer_fmu.model.schema.Model`).

    Parameters
    ----------
    model : Model
        Needs ``[structure]``, ``[shafts]``, ``[gear_blanks]``, ``[bearings]``,
        ``[housing]``, ``[mounts]``, ``[damping]``.
    k_mesh : float or None
        Mean mesh stiffness along the transverse line of action (N/m); None computes it
        with :func:`mean_mesh_stiffness` (pass it to skip that when re-assembling).
    mounts : bool
        False leaves the housing free (for the rigid-body check).
    housing : (K_h, M_h) or None
        Study form: precomputed housing matrices (24 x 24); None builds them from ``[housing]``.
    superelement : Superelement or None
        Reducer form: the housing superelement (at the model's E and rho); None finds or
        builds it (:func:`.solid.superelement_lookup.housing_superelement`).

    Returns
    -------
    Structure
    """
    _require(model, ("structure", "shafts", "gear_blanks", "bearings", "housing", "mounts", "damping"))
    if model.structure.form == "reducer":
        return build_reducer_structure(model, k_mesh=k_mesh, mounts=mounts, superelement=superelement)
    if superelement is not None:
        raise ValueError("a superelement housing needs [structure].form = \"reducer\"")
    a = _study_assembly(model, k_mesh, mounts, housing, damping=True)
    M, K_s, C_el, K_mesh, mesh, n = a["M"], a["K_s"], a["C_el"], a["K_mesh"], a["mesh"], a["n"]
    C_mesh = np.zeros_like(K_mesh)
    ix = np.ix_(mesh.dof_map(), mesh.dof_map())
    C_mesh[ix] = mesh.C()

    K = K_s + K_mesh
    C_s, (alpha, beta) = structural_damping(model, M, K_s, K_mesh)
    C = C_s + C_el + C_mesh
    groups = {"input shaft": np.arange(0, n), "output shaft": np.arange(n, 2 * n), "housing": a["seat_nodes"]}
    return Structure(M=_sym(M), K=_sym(K), C=_sym(C), K_mesh=K_mesh, C_mesh=C_mesh, mesh=mesh,
                     coordinates=a["coords"], node_groups=groups, pinion_node=a["gear_nodes"][0],
                     gear_node=a["gear_nodes"][1], seat_nodes=a["seat_nodes"],
                     bearing_nodes=np.array(a["bearing_nodes"]), k_mesh_transverse=a["k_t"],
                     rayleigh=(float(alpha), float(beta)), elements=tuple(a["elements"]) + (mesh,),
                     geometry=a["g"], acc_outputs=seat_outputs(a["seat_nodes"]))


def mass_and_stiffness(model, k_mesh: float | None = None,
                       housing: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(M, K)`` of :func:`build_structure` (mounted), bit for bit, without its damping.

    For eigenvalue searches (a calibration solves ~1500 of these): the study form skips the
    damping (the elements' and the mesh's C, the structural damping, their symmetrisation) and
    the Structure's bookkeeping: 1.5 - 1.7 instead of 4.4 - 5.2 CPU-ms for the study model. The
    reducer form builds the whole structure."""
    _require(model, ("structure", "shafts", "gear_blanks", "bearings", "housing", "mounts", "damping"))
    if model.structure.form == "reducer":
        st = build_structure(model, k_mesh=k_mesh)
        return st.M, st.K
    a = _study_assembly(model, k_mesh, True, housing, damping=False)
    return _sym(a["M"]), _sym(a["K_s"] + a["K_mesh"])


def _sym(A):
    return 0.5 * (A + A.T)  # remove round-off asymmetry


def _study_assembly(model, k_mesh, mounts, housing, damping: bool) -> dict:
    """The study form's element assembly: M, K_s (structure without the mesh), C_el (None without
    ``damping``), K_mesh and what the Structure records; shared by :func:`build_structure` and
    :func:`mass_and_stiffness`, so that both sum the same floats in the same order."""
    g = pair_geometry(model.pair)
    st = model.structure
    n = st.nodes_per_shaft
    centres = shaft_centres(model)
    dt = drivetrain(model, g)
    elements, gear_nodes, bearing_nodes, shaft_blocks = (list(dt.elements), dt.gear_nodes, dt.bearing_nodes,
                                                         dt.shaft_blocks)
    seat_nodes = np.arange(2 * n, 2 * n + 4)
    seat_xyz = seat_positions(model)
    coords = np.vstack([dt.coordinates, seat_xyz])
    n_dof = 6 * coords.shape[0]

    # gear bodies: rim up to the reference radius (gear module docstring). Their polar
    # inertias J_i give the mesh damping's equivalent masses J_i / rb_i^2 (eq. 32); the
    # shafts' own polar inertia is left out of that estimate (the study form keeps this;
    # the reducer form uses the whole gear body, reducer_assembly).
    polar = list(dt.blank_polar)
    elements += dt.bodies

    for seat, (bnode, hnode) in enumerate(zip(bearing_nodes, seat_nodes)):
        b = getattr(model.bearings, SEAT_ORDER[seat])
        elements.append(Bearing((bnode, int(hnode)), (b.kxx, b.kyy, b.kzz, b.k_thx, b.k_thy, b.k_rr)))

    K_h, M_h = housing if housing is not None else housing_matrices(model, seat_xyz)
    elements.append(HousingSuperelement(tuple(int(s) for s in seat_nodes), K_h, M_h))
    if mounts:
        km = tuple(model.mounts.translational) + tuple(model.mounts.rotational)
        elements += [Bearing((int(s),), km) for s in seat_nodes]

    beams = sum(isinstance(e, ShaftElement) for e in elements)
    M, K_s, C_el = assemble(elements[beams:], n_dof, damping=damping)
    add_blocks(M, K_s, shaft_blocks, n)

    k_t = mean_mesh_stiffness(model, g) if k_mesh is None else float(k_mesh)
    mesh = mesh_element(g, k_t, model.damping.zeta_m, tuple(polar), tuple(gear_nodes),
                        st.mounting_angle, st.pinion_hand, pinion_centre=centres[0])
    K_mesh = np.zeros((n_dof, n_dof))
    K_mesh[np.ix_(mesh.dof_map(), mesh.dof_map())] = mesh.K()
    return {"M": M, "K_s": K_s, "C_el": C_el, "K_mesh": K_mesh, "mesh": mesh, "n": n, "g": g,
            "elements": elements, "gear_nodes": gear_nodes, "bearing_nodes": bearing_nodes,
            "seat_nodes": seat_nodes, "coords": coords, "k_t": k_t}
