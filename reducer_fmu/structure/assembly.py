"""Global structural model of the reducer: M, K, C over 180 DOF (method.md section 7, eqs. 27-38).

Global frame: both shaft axes run along +z; the gear planes of the two shafts coincide
and are the plane z = 0 (a shaft node at axial position ``z_local`` on its shaft sits at
``z = z_local - gear_position``). The pinion centre is the origin; the gear centre is at
``a (cos g, sin g, 0)``, ``a`` the operating centre distance and ``g`` the mounting angle
of the output shaft relative to the input shaft (``[structure].output_shaft_angle_deg``).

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
target modal damping ratios ``zeta_i = alpha / (2 w_i) + beta w_i / 2``.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reducer_fmu.excitation.geometry import PairGeometry, pair_geometry
from reducer_fmu.model.schema import ModelError
from .bearing import Bearing
from .beam import ShaftElement
from .stepped_shaft import node_positions, shaft_mesh
from .gear import blank_properties, gear_body
from .frame_housing import HousingParams, parametric_housing
from .housing import HousingSuperelement
from .housing_files import load_housing_matrices
from .mesh import MeshElement, mesh_element

DOF_NAMES = ("x", "y", "z", "thx", "thy", "thz")
SEAT_ORDER = ("input_left", "input_right", "output_left", "output_right")


@dataclass(frozen=True, eq=False)
class Structure:
    """The assembled structural model (SI).

    Attributes
    ----------
    M, K, C : (n_dof, n_dof) ndarray
        Mass (kg ...), stiffness including the mean mesh stiffness (N/m ...) and damping
        (Rayleigh on the structure plus mesh damping).
    K_mesh, C_mesh : (n_dof, n_dof) ndarray
        The mesh element's contributions alone (already inside K and C).
    mesh : MeshElement
        With ``nodes`` = (pinion node, gear node) and ``V`` (12,).
    coordinates : (n_nodes, 3) ndarray
        Undeformed node positions (m).
    node_groups : dict name -> ndarray of node ids ("input shaft", "output shaft", "housing").
    pinion_node, gear_node : int
    seat_nodes, bearing_nodes : (4,) int arrays (housing master nodes, shaft bearing nodes),
        in :data:`SEAT_ORDER`.
    k_mesh_transverse : float, mean mesh stiffness along the transverse line of action (N/m).
    rayleigh : (alpha, beta), 1/s and s (NaN with modal damping).
    elements : tuple of every element (for inspection).
    geometry : PairGeometry.
    acc_outputs : ((name, (dof_x, dof_y, dof_z)), ...), the acceleration outputs: the 4
        seats in :data:`SEAT_ORDER`, then the sensors (reducer form).
    dof_groups : dict name -> global DOF ids of DOFs that are not 6-DOF nodes' (reducer
        form: "housing" = every superelement DOF, "housing modes", "sensors",
        "driveline").
    superelement : the placed :class:`.superelement.Superelement` (reducer form) or None.
    form : "study" or "reducer".
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    K_mesh: np.ndarray
    C_mesh: np.ndarray
    mesh: MeshElement
    coordinates: np.ndarray
    node_groups: dict
    pinion_node: int
    gear_node: int
    seat_nodes: np.ndarray
    bearing_nodes: np.ndarray
    k_mesh_transverse: float
    rayleigh: tuple
    elements: tuple = field(repr=False)
    geometry: PairGeometry = field(repr=False)
    acc_outputs: tuple = ()  # ((name, (dof_x, dof_y, dof_z)), ...): seats first, then sensors
    dof_groups: dict = field(default_factory=dict)  # extra DOF groups (reducer form): name -> DOF ids
    superelement: object = None  # the placed housing superelement (reducer form)
    form: str = "study"

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof(self, node: int, name: str) -> int:
        """Global DOF index of DOF ``name`` (one of :data:`DOF_NAMES`) at ``node``."""
        return 6 * int(node) + DOF_NAMES.index(name)


# -------------------------------------------------------------------- generic assembly
def assemble(elements, n_dof: int):
    """Scatter-add every element's ``M(), K(), C()`` into global (n_dof, n_dof) arrays."""
    M, K, C = (np.zeros((n_dof, n_dof)) for _ in range(3))
    for el in elements:
        idx = el.dof_map()
        ix = np.ix_(idx, idx)
        M[ix] += el.M()
        K[ix] += el.K()
        C[ix] += el.C()
    return M, K, C


def rayleigh_coefficients(zeta1: float, omega1: float, zeta2: float, omega2: float) -> tuple[float, float]:
    """alpha (1/s), beta (s) with zeta(w) = alpha / (2 w) + beta w / 2 = zeta_i at w_i (rad/s)."""
    A = np.array([[1.0 / (2.0 * omega1), omega1 / 2.0], [1.0 / (2.0 * omega2), omega2 / 2.0]])
    alpha, beta = np.linalg.solve(A, [zeta1, zeta2])
    return float(alpha), float(beta)


# ---------------------------------------------------------------- model-file pieces
def mesh_cycle_angles(g: PairGeometry, n_positions: int) -> np.ndarray:
    """``n_positions`` pinion angles evenly over one mesh cycle (end point excluded), rad."""
    return np.arange(n_positions) * g.mesh_angle / n_positions


def mean_mesh_stiffness(model, g: PairGeometry | None = None) -> float:
    """Mean of km(phi) over one mesh cycle (eq. 39's mean mesh stiffness), N/m, transverse.

    Uses :func:`reducer_fmu.excitation.stiffness.mesh_stiffness` at the model's slices, quadrature
    points and ``positions_per_mesh_cycle``, without friction (friction changes km by a
    few % with the same mean shape, section 5; the modal model is the unloaded mean).
    """
    from reducer_fmu.excitation import stiffness  # imported here: the element library does not need it

    g = pair_geometry(model.pair) if g is None else g
    phi = mesh_cycle_angles(g, model.numerics.positions_per_mesh_cycle)
    km, _, _ = stiffness.mesh_stiffness(g, model.material, phi, model.numerics.slices,
                                        n_quad=model.numerics.quadrature_points)
    return float(np.mean(km))


def shaft_node_positions(shaft, n_nodes: int) -> np.ndarray:
    """Axial node positions (m, shaft-local) including ends, steps, bearings and gear."""
    req = list(shaft.section_bounds) + list(shaft.bearing_positions) + [shaft.gear_position]
    return node_positions(shaft.length, req, n_nodes)


def _shaft_sections(shaft):
    b = shaft.section_bounds
    return [(b[i], b[i + 1], shaft.section_D[i], shaft.section_d[i]) for i in range(len(b) - 1)]


@functools.lru_cache(maxsize=32)
def _shaft_matrices(shaft, n_nodes: int, shear_model: str, first_node: int):
    """Shaft elements (node ids from ``first_node``) and the shaft's own (6n x 6n) M and K.

    Cached on the (frozen, hashable) shaft table: re-assembling a model whose shafts did
    not change (model updating) skips the element matrices. The arrays are read-only.
    """
    z = shaft_node_positions(shaft, n_nodes)
    els = shaft_mesh(_shaft_sections(shaft), z, shaft.E, shaft.nu, shaft.rho, first_node=first_node,
                     shear_model=shear_model)
    M, K, _ = assemble([ShaftElement(tuple(k - first_node for k in e.nodes), e.length, e.outer_diameter,
                                     e.inner_diameter, e.E, e.nu, e.rho, shear_model=e.shear_model)
                        for e in els], 6 * n_nodes)
    M.setflags(write=False)
    K.setflags(write=False)
    return tuple(els), M, K


def _node_at(z: np.ndarray, value: float) -> int:
    k = int(np.argmin(np.abs(z - value)))
    if abs(z[k] - value) > 1e-9:
        raise ValueError(f"no shaft node at z = {value} m")
    return k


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


def shaft_centres(model) -> tuple[np.ndarray, np.ndarray]:
    """Centres (3,) of the input (origin) and output shafts on the gear plane z = 0, m."""
    a = pair_geometry(model.pair).a
    gam = model.structure.mounting_angle
    return np.zeros(3), a * np.array([math.cos(gam), math.sin(gam), 0.0])


def seat_positions(model) -> np.ndarray:
    """Bearing-seat centres (4, 3), m, in :data:`SEAT_ORDER` (the housing master nodes)."""
    seats = []
    for c, shaft in zip(shaft_centres(model), (model.shafts.input, model.shafts.output)):
        for zb in shaft.bearing_positions:
            seats.append(c + np.array([0.0, 0.0, zb - shaft.gear_position]))
    return np.array(seats)


def _require(model, names):
    missing = [n for n in names if getattr(model, n, None) is None]
    if missing:
        raise ModelError(f"{model.source or 'model'}: the structural model needs the tables "
                         + ", ".join(f"[{n}]" for n in missing))


@dataclass(frozen=True, eq=False)
class Drivetrain:
    """The shafts, gear bodies and their nodes, shared by both forms (global node ids)."""

    elements: tuple  # shaft elements (their matrices are in shaft_blocks)
    shaft_blocks: tuple  # (first node, M, K) per shaft
    coordinates: np.ndarray  # (2n, 3)
    gear_nodes: list
    bearing_nodes: list
    bodies: tuple  # the two gear-body elements
    blank_polar: tuple  # their polar inertias, kg m^2


def drivetrain(model, g: PairGeometry | None = None) -> Drivetrain:
    """Shaft elements (cached per shaft) and the rigid gear bodies of ``model`` (nodes 0 .. 2n-1)."""
    g = pair_geometry(model.pair) if g is None else g
    st = model.structure
    n = st.nodes_per_shaft
    centres = shaft_centres(model)
    elements, coords, gear_nodes, bearing_nodes, shaft_blocks = [], [], [], [], []
    for s_idx, shaft in enumerate((model.shafts.input, model.shafts.output)):
        z = shaft_node_positions(shaft, n)
        first = s_idx * n
        shaft_elements, Ms, Ks = _shaft_matrices(shaft, n, st.shear_model, first)
        elements += shaft_elements
        shaft_blocks.append((first, Ms, Ks))
        zg = z - shaft.gear_position
        coords.append(centres[s_idx][None, :] + zg[:, None] * np.array([0.0, 0.0, 1.0]))
        gear_nodes.append(first + _node_at(z, shaft.gear_position))
        bearing_nodes += [first + _node_at(z, zb) for zb in shaft.bearing_positions]
    bodies, polar = [], []
    for node, blank, r_ref in ((gear_nodes[0], model.gear_blanks.pinion, g.r1),
                               (gear_nodes[1], model.gear_blanks.gear, g.r2)):
        props = blank_properties(r_ref, g.b, blank.rim_inner_d / 2, blank.web_width, blank.hub_outer_d / 2,
                                 blank.hub_width, blank.bore_d / 2, model.material.rho)
        body = gear_body(node, props, blank.added_mass, blank.added_polar, blank.added_diametral)
        bodies.append(body)
        polar.append(body.polar_inertia)
    return Drivetrain(elements=tuple(elements), shaft_blocks=tuple(shaft_blocks), coordinates=np.vstack(coords),
                      gear_nodes=gear_nodes, bearing_nodes=bearing_nodes, bodies=tuple(bodies),
                      blank_polar=tuple(polar))


def add_blocks(M, K, shaft_blocks, n: int) -> None:
    """Add the cached shaft matrices into global M, K in place (nodes ``first .. first + n - 1``)."""
    for first, Ms, Ks in shaft_blocks:
        sl = slice(6 * first, 6 * (first + n))
        M[sl, sl] += Ms
        K[sl, sl] += Ks


def structural_damping(model, M, K_s, K_mesh):
    """``(C_s, (alpha, beta))``: Rayleigh (eq. 29) or the exact modal damping matrix of (K_s + K_mesh, M)."""
    d = model.damping
    if d.model == "modal":
        from .damping import modal_damping_matrix

        C, _, _ = modal_damping_matrix(K_s + K_mesh, M, d)
        return C, (float("nan"), float("nan"))
    if d.rayleigh_from == "coefficients":
        alpha, beta = d.alpha, d.beta
    else:
        alpha, beta = rayleigh_coefficients(d.ratio_1, d.omega_1, d.ratio_2, d.omega_2)
    return alpha * M + beta * K_s, (float(alpha), float(beta))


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
        builds it (:func:`.superelement.housing_superelement`).

    Returns
    -------
    Structure
    """
    _require(model, ("structure", "shafts", "gear_blanks", "bearings", "housing", "mounts", "damping"))
    if model.structure.form == "reducer":
        from .reducer_assembly import build_reducer_structure  # the reducer form builds on this module

        return build_reducer_structure(model, k_mesh=k_mesh, mounts=mounts, superelement=superelement)
    if superelement is not None:
        raise ValueError("a superelement housing needs [structure].form = \"reducer\"")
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
    M, K_s, C_el = assemble(elements[beams:], n_dof)
    add_blocks(M, K_s, shaft_blocks, n)

    k_t = mean_mesh_stiffness(model, g) if k_mesh is None else float(k_mesh)
    mesh = mesh_element(g, k_t, model.damping.zeta_m, tuple(polar), tuple(gear_nodes),
                        st.mounting_angle, st.pinion_hand, pinion_centre=centres[0])
    K_mesh, C_mesh = (np.zeros((n_dof, n_dof)) for _ in range(2))
    ix = np.ix_(mesh.dof_map(), mesh.dof_map())
    K_mesh[ix] = mesh.K()
    C_mesh[ix] = mesh.C()

    K = K_s + K_mesh
    C_s, (alpha, beta) = structural_damping(model, M, K_s, K_mesh)
    C = C_s + C_el + C_mesh
    sym = lambda A: 0.5 * (A + A.T)  # noqa: E731 - remove round-off asymmetry
    groups = {"input shaft": np.arange(0, n), "output shaft": np.arange(n, 2 * n), "housing": seat_nodes}
    return Structure(M=sym(M), K=sym(K), C=sym(C), K_mesh=K_mesh, C_mesh=C_mesh, mesh=mesh,
                     coordinates=coords, node_groups=groups, pinion_node=gear_nodes[0],
                     gear_node=gear_nodes[1], seat_nodes=seat_nodes,
                     bearing_nodes=np.array(bearing_nodes), k_mesh_transverse=k_t,
                     rayleigh=(float(alpha), float(beta)), elements=tuple(elements) + (mesh,), geometry=g,
                     acc_outputs=seat_outputs(seat_nodes))


def seat_outputs(seat_nodes) -> tuple:
    """``((name, (dof_x, dof_y, dof_z)), ...)`` of the 4 seats in :data:`SEAT_ORDER`."""
    return tuple((name, tuple(6 * int(node) + i for i in range(3))) for name, node in zip(SEAT_ORDER, seat_nodes))
