"""The built-in frame housing: a 3-D beam-frame box condensed onto the 4 bearing seats (eq. 36).

Two end plates (a rim around the two seats, spokes, a web between the seats) joined by
longitudinal wall strips with hoops, every member a Timoshenko beam (:mod:`.beam`) with a
hollow circular equivalent section; the full frame is condensed onto the seats
(:mod:`.condensation`) in the DOF order of :mod:`.housing`. Parameters (SI) from the model
file's ``[housing]`` table (:class:`HousingParams`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cached_property

import numpy as np

from .beam import BeamElement
from .beam_matrices import local_matrices, rotation_matrix, to_global
from .beam_section import section_properties, shear_coefficient
from .condensation import guyan_reduce, irs_reduce
from .housing import N_MASTER_NODES


@dataclass(frozen=True)
class HousingParams:
    """Physical parameters of the built-in frame housing (SI). All values are model
    data (the model file's housing section); the three ``*_scale`` knobs are for model
    updating and are 1 for the nominal housing.

    Attributes
    ----------
    youngs_modulus : float
        E of the housing material (Pa), e.g. 7.1e10 for die-cast aluminium.
    poisson_ratio : float
        nu (-).
    density : float
        rho (kg/m^3).
    wall_outer_diameter, wall_inner_diameter : float
        Equivalent tube (m) of one of the 12 longitudinal wall strips and of the
        intermediate hoops: choose its area close to the strip's (wall thickness times
        perimeter / 12) and its second moment to match the wall's local bending.
    plate_outer_diameter, plate_inner_diameter : float
        Equivalent tube (m) of the end-plate grillage (plate rim, spokes from the
        seats, web between the seats).
    plate_margin : float
        Distance (m) from a seat centre to the plate edge, in the plate plane: the
        plate is a rectangle ``(a + 2 margin) x (2 margin)``, a the distance between
        the input and output axes. It must clear the gear tip radius.
    lumped_mass : float
        Non-structural mass (kg) - oil, covers, bosses, fasteners - spread evenly over
        the rim and hoop nodes (translation only).
    wall_stiffness_scale, plate_stiffness_scale : float
        Multipliers of E (hence of EA, EI, GJ) of the wall and of the plate beams.
    mass_scale : float
        Multiplier of the density and of the lumped mass.
    wall_divisions : int
        Elements along each wall strip (>= 1; hoops at the intermediate stations).
    """

    youngs_modulus: float
    poisson_ratio: float
    density: float
    wall_outer_diameter: float
    wall_inner_diameter: float
    plate_outer_diameter: float
    plate_inner_diameter: float
    plate_margin: float
    lumped_mass: float = 0.0
    wall_stiffness_scale: float = 1.0
    plate_stiffness_scale: float = 1.0
    mass_scale: float = 1.0
    wall_divisions: int = 4

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "wall_divisions":
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                    raise ValueError(f"housing wall_divisions must be an integer >= 1, got {v!r}")
                continue
            if not np.isfinite(v):
                raise ValueError(f"housing {f.name} must be finite, got {v!r}")
        positive = ("youngs_modulus", "density", "wall_outer_diameter", "plate_outer_diameter",
                    "plate_margin", "wall_stiffness_scale", "plate_stiffness_scale", "mass_scale")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"housing {name} must be > 0, got {getattr(self, name)!r}")
        if not -1.0 < self.poisson_ratio < 0.5:
            raise ValueError(f"housing poisson_ratio must be in (-1, 0.5), got {self.poisson_ratio!r}")
        if self.lumped_mass < 0:
            raise ValueError(f"housing lumped_mass must be >= 0, got {self.lumped_mass!r}")
        for part in ("wall", "plate"):
            D, d = getattr(self, f"{part}_outer_diameter"), getattr(self, f"{part}_inner_diameter")
            if not 0 <= d < D:
                raise ValueError(f"housing {part}: need 0 <= inner diameter < outer diameter, got {d!r}, {D!r}")


@dataclass(frozen=True, eq=False)
class HousingFE:
    """The full frame FE model behind :func:`parametric_housing` (for checks and plots).

    Attributes
    ----------
    coordinates : (n, 3) ndarray
        Node positions (m); nodes 0-3 are the seats (masters) in seat order.
    elements : tuple of BeamElement
        Frame beams (node ids index ``coordinates``).
    master_nodes : (4,) ndarray of int
        ``[0, 1, 2, 3]``.
    K, M : (6n, 6n) ndarray
        Full stiffness and mass (SI), DOF ``6 node + i``.
    lumped_nodes : ndarray of int
        Nodes carrying the lumped mass, ``lumped_mass_per_node`` (kg) each.
    lumped_mass_per_node : float
    total_mass : float
        Beam mass plus lumped mass (kg).
    params : HousingParams
    """

    coordinates: np.ndarray
    master_nodes: np.ndarray
    K: np.ndarray
    M: np.ndarray
    lumped_nodes: np.ndarray
    lumped_mass_per_node: float
    total_mass: float
    params: HousingParams
    _beams: tuple = field(default=(), repr=False)  # (links, L, D, d, E, rho, unit axes): see elements

    @cached_property
    def elements(self) -> tuple:
        """The frame's beams (:class:`~reducer_fmu.structure.beam.BeamElement`)."""
        # made when first read: the matrices come from the arrays, and a calibration builds ~500
        # housings whose beams nobody reads (making their 128 BeamElements was a third of a build)
        links, L, D, d, E, rho, axes = self._beams
        return tuple(BeamElement(tuple(ij), float(Le), float(Do), float(di), float(Ee), self.params.poisson_ratio,
                                 rho, axis=tuple(ax)) for ij, Le, Do, di, Ee, ax in zip(links, L, D, d, E, axes))


# Plate rim, counter-clockwise seen from +z, as (c_a, c_m, c_t): in-plane position
# s = c_a a + c_m margin along the input -> output axis, t = c_t margin across it
# (seats at s = 0 and s = a). Rim nodes 1/9 and 3/7 face the seats, 2/8 the web.
_RIM = np.array([
    (0.0, -1.0, -1.0), (0.0, 0.0, -1.0), (0.5, 0.0, -1.0), (1.0, 0.0, -1.0), (1.0, 1.0, -1.0),
    (1.0, 1.0, 0.0), (1.0, 1.0, 1.0), (1.0, 0.0, 1.0), (0.5, 0.0, 1.0), (0.0, 0.0, 1.0),
    (0.0, -1.0, 1.0), (0.0, -1.0, 0.0)])
_N_RIM = _RIM.shape[0]
# plate grillage: (from, to) with "in"/"out" the seats, "c" the web centre, ints rim nodes
_PLATE_LINKS = (("in", 1), ("in", 9), ("in", 11), ("out", 3), ("out", 7), ("out", 5),
                ("in", "c"), ("c", "out"), ("c", 2), ("c", 8))


_FRAMES: dict = {}  # _frame's memo: (seat bytes, margin, divisions) -> arrays (read-only)


def _frame(seats, plate_margin, wall_divisions):
    """Nodes, members (links, kinds 0 wall / 1 plate), member vectors, lengths and rotations of the
    frame on ``seats``: they depend on the geometry only, which a calibration keeps while it varies the
    stiffness and mass scales, so they are kept for the next build (the same arrays, bit for bit)."""
    key = (seats.tobytes(), float(plate_margin), int(wall_divisions))
    if key in _FRAMES:
        return _FRAMES[key]
    z_left, z_right = seats[[0, 2], 2].mean(), seats[[1, 3], 2].mean()
    p_in, p_out = seats[[0, 1], :2].mean(axis=0), seats[[2, 3], :2].mean(axis=0)
    a = np.linalg.norm(p_out - p_in)
    if not a > 0:
        raise ValueError("the input and output seats must not be coaxial")
    u = (p_out - p_in) / a
    v = np.array([-u[1], u[0]])  # z x u, in the plate plane

    nd = wall_divisions
    m = plate_margin
    s = _RIM[:, 0] * a + _RIM[:, 1] * m
    t = _RIM[:, 2] * m
    rim_xy = p_in + s[:, None] * u + t[:, None] * v
    stations = z_left + (z_right - z_left) * np.arange(nd + 1) / nd
    # node ids: seats 0-3, web centres 4 (left) and 5 (right), rims 6 + 12 k + r
    centre_xy = 0.5 * (p_in + p_out)
    coords = np.vstack([
        seats,
        [[*centre_xy, z_left], [*centre_xy, z_right]],
        np.column_stack([np.tile(rim_xy, (nd + 1, 1)), np.repeat(stations, _N_RIM)]),
    ])
    rim = lambda k, r: 6 + _N_RIM * k + (r % _N_RIM)  # noqa: E731

    links, kinds = [], []  # kinds: 0 wall, 1 plate
    for k in range(nd + 1):
        plate = k in (0, nd)
        links += [(rim(k, r), rim(k, r + 1)) for r in range(_N_RIM)]
        kinds += [1 if plate else 0] * _N_RIM
    for k in range(nd):
        links += [(rim(k, r), rim(k + 1, r)) for r in range(_N_RIM)]
        kinds += [0] * _N_RIM
    for k, ids in ((0, {"in": 0, "out": 2, "c": 4}), (nd, {"in": 1, "out": 3, "c": 5})):
        for i, j in _PLATE_LINKS:
            links.append((ids[i] if isinstance(i, str) else rim(k, i),
                          ids[j] if isinstance(j, str) else rim(k, j)))
            kinds.append(1)
    links = np.array(links)
    kinds = np.array(kinds)

    vec = coords[links[:, 1]] - coords[links[:, 0]]
    L = np.linalg.norm(vec, axis=1)
    if np.any(L < 1e-6):
        raise ValueError("housing geometry has coincident nodes: check seat_positions and plate_margin")
    R = np.stack([rotation_matrix(ax) for ax in vec])
    out = (coords, links, kinds, vec, L, R)
    for arr in out:
        arr.flags.writeable = False
    if len(_FRAMES) >= 16:
        _FRAMES.clear()
    _FRAMES[key] = out
    return out


def parametric_housing(seat_positions, params, reduction="guyan"):
    """Built-in housing: a 3-D beam-frame box condensed onto the 4 bearing seats.

    Model: two end plates, each a rectangular rim of 12 nodes around its two seats
    with spokes from each seat to the rim and a web between the seats (plate
    section); 12 longitudinal wall strips join the rims, divided into
    ``wall_divisions`` elements with a hoop (wall section) at every intermediate
    station; the lumped mass is spread over all rim and hoop nodes. All members are
    :class:`~reducer_fmu.structure.beam.BeamElement` (Timoshenko, hollow circular
    equivalent sections). The full model is Guyan-reduced (:func:`.condensation.guyan_reduce`,
    eq. 36) to the seats, 6 DOF each. Guyan is exact statically but, with the frame's
    mass away from the seats, puts the free-housing modes 20-60 % high (its fixed-seat
    fundamental, ~1 kHz for typical parameters, lies below them); ``reduction="irs"``
    brings them within ~2 %. No mounts: the result is free-free; mounts act
    on the master nodes (:mod:`.housing`).

    Parameters
    ----------
    seat_positions : (4, 3) array_like
        Seat centres (m): input left, input right, output left, output right. Left
        seats lie on the plate at smaller z; each plate is the plane z = mean of its
        two seats' z (a seat off that plane is joined by slightly oblique spokes).
    params : HousingParams or dict
        Physical parameters (SI), see :class:`HousingParams`.
    reduction : {"guyan", "irs"}
        ``"guyan"``: static condensation, eq. 36 (the study's method). ``"irs"``:
        :func:`.condensation.irs_reduce`, same 24 DOF, much closer free-housing frequencies.

    Returns
    -------
    K_h, M_h : (24, 24) ndarray
        Condensed stiffness and mass on the seats (SI), the DOF order of :mod:`.housing`.
    T : (6n, 24) ndarray
        Reduction matrix: full-model displacements from seat displacements.
    fe_data : HousingFE
        The full model (nodes, elements, K, M, mass bookkeeping).
    """
    p = params if isinstance(params, HousingParams) else HousingParams(**dict(params))
    seats = np.asarray(seat_positions, dtype=float)
    if seats.shape != (4, 3) or not np.all(np.isfinite(seats)):
        raise ValueError(f"seat_positions must be a finite (4, 3) array (m), got shape {seats.shape}")
    z_left, z_right = seats[[0, 2], 2].mean(), seats[[1, 3], 2].mean()
    if not z_right - z_left > 0:
        raise ValueError("the right seats (rows 1, 3) must lie at larger z than the left seats (rows 0, 2)")
    coords, links, kinds, vec, L, R = _frame(seats, p.plate_margin, int(p.wall_divisions))
    D = np.where(kinds == 1, p.plate_outer_diameter, p.wall_outer_diameter)
    d = np.where(kinds == 1, p.plate_inner_diameter, p.wall_inner_diameter)
    E = p.youngs_modulus * np.where(kinds == 1, p.plate_stiffness_scale, p.wall_stiffness_scale)
    rho = p.density * p.mass_scale

    # matrices of all members at once (same formulas as BeamElement.M/K)
    A, I, J = section_properties(D, d)
    kap = shear_coefficient(D, d, p.poisson_ratio)
    Ml, Kl = local_matrices(L, A, I, J, E, E / (2 * (1 + p.poisson_ratio)), rho, kap)
    Me, Ke = to_global(Ml, R), to_global(Kl, R)
    n_dof = 6 * coords.shape[0]
    idx = (6 * links[:, :, None] + np.arange(6)).reshape(-1, 12)
    flat = (n_dof * idx[:, :, None] + idx[:, None, :]).ravel()
    # bincount sums each entry's members in their order from 0.0, as np.add.at into zeros did (the
    # same floats), at a fifth of its cost
    K = np.bincount(flat, weights=Ke.ravel(), minlength=n_dof * n_dof).reshape(n_dof, n_dof)
    M = np.bincount(flat, weights=Me.ravel(), minlength=n_dof * n_dof).reshape(n_dof, n_dof)

    lumped_nodes = np.arange(6, coords.shape[0])
    m_node = p.lumped_mass * p.mass_scale / lumped_nodes.size
    trans = (6 * lumped_nodes[:, None] + np.arange(3)).ravel()
    M[trans, trans] += m_node
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)

    masters = np.arange(N_MASTER_NODES)
    reduce = {"guyan": guyan_reduce, "irs": irs_reduce}.get(reduction)
    if reduce is None:
        raise ValueError(f"reduction must be 'guyan' or 'irs', got {reduction!r}")
    K_h, M_h, T = reduce(K, M, (6 * masters[:, None] + np.arange(6)).ravel())
    total = float(np.sum(rho * A * L) + p.lumped_mass * p.mass_scale)
    fe = HousingFE(coordinates=coords, master_nodes=masters, K=K, M=M, lumped_nodes=lumped_nodes,
                   lumped_mass_per_node=float(m_node), total_mass=total, params=p,
                   _beams=(links, L, D, d, E, rho, vec / L[:, None]))
    return K_h, M_h, T, fe
