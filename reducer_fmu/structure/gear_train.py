"""The gear train both forms share: shafts, gear bodies and bearing seats in the global frame.

Global frame: both shaft axes run along +z; the gear planes of the two shafts coincide
and are the plane z = 0 (a shaft node at axial position ``z_local`` on its shaft sits at
``z = z_local - gear_position``). The pinion centre is the origin; the gear centre is at
``a (cos g, sin g, 0)``, ``a`` the operating centre distance and ``g`` the mounting angle
of the output shaft relative to the input shaft (``[structure].output_shaft_angle_deg``).

Shafts (``[shafts]``): nodes 0 .. n-1 on the input shaft and n .. 2n-1 on the output shaft
(``n = [structure].nodes_per_shaft``), each shaft's nodes including both ends, every
diameter step, both bearing centres and the gear centre (:mod:`.stepped_shaft`); their
Timoshenko elements and matrices are cached per shaft table. A rigid gear body sits on
each gear node (:mod:`.gear`, ``[gear_blanks]``). The bearing seats (the housing's master
nodes) lie on the shaft axes at the bearing centres, in :data:`.global_assembly.SEAT_ORDER`.
SI throughout.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reducer_fmu.excitation.geometry import PairGeometry, pair_geometry
from .beam import ShaftElement
from .gear import blank_properties, gear_body
from .global_assembly import assemble
from .stepped_shaft import node_positions, shaft_mesh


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
