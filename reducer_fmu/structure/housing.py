"""Housing superelement: static condensation onto the 4 bearing seats (method.md eq. 36).

The housing enters the structural model as a 24 x 24 stiffness ``K_h`` and mass
``M_h`` on 4 master nodes, the bearing seats, in this order::

    0 input shaft, left seat     1 input shaft, right seat
    2 output shaft, left seat    3 output shaft, right seat

and, node by node, DOF ``[x, y, z, thx, thy, thz]`` in the global frame (m, rad;
"left" = smaller z, the shafts run along global z), i.e. row ``6 k + i`` is DOF i of
seat k. **This is the order and the unit system (SI: N/m, N/rad, N.m/rad, kg, kg.m,
kg.m^2) a user must export from an FE tool** (for example a Craig-Bampton / Guyan
reduction with the 4 seat centres as retained nodes, each tied to its bore by an
RBE2/RBE3-type coupling) to use :func:`load_housing_matrices`.

Mounts: the condensed housing is free-free (6 rigid-body modes). The assembly grounds
it through mount springs acting on the master nodes (the simplest contract: there are
no other housing DOF left after condensation); :func:`parametric_housing` does not
add mounts.

Static condensation (Guyan, eq. 36): with masters m and slaves s,
``T = [I; -K_ss^-1 K_sm]``, ``K_r = T^T K T = K_mm - K_ms K_ss^-1 K_sm``,
``M_r = T^T M T``. It is exact for loads on the masters (statics) and a Ritz
approximation dynamically: every reduced natural frequency is an upper bound of the
full model's of the same rank.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import scipy.io
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .beam import BeamElement
from .beam_matrices import local_matrices, rotation_matrix, to_global
from .beam_section import section_properties, shear_coefficient

N_MASTER_NODES = 4
N_MASTER_DOF = 6 * N_MASTER_NODES
SEAT_NAMES = ("input left", "input right", "output left", "output right")


# ------------------------------------------------------------------ condensation
def _split(K, M, master_dofs):
    """Validated master and slave index arrays and a solver ``X -> K_ss^-1 X``."""
    n = K.shape[0]
    if K.shape != (n, n) or M.shape != (n, n):
        raise ValueError(f"K and M must be square and of equal size, got {K.shape} and {M.shape}")
    m = np.asarray(master_dofs).ravel()
    if m.size == 0 or not np.issubdtype(m.dtype, np.integer):
        raise ValueError("master_dofs must be a non-empty sequence of integers")
    if np.unique(m).size != m.size or m.min() < 0 or m.max() >= n:
        raise ValueError(f"master_dofs must be distinct indices in [0, {n})")
    s = np.setdiff1d(np.arange(n), m)
    if s.size == 0:
        return m, s, lambda X: X
    if sp.issparse(K):
        Kc = sp.csc_matrix(K)
        try:
            lu = spla.splu(Kc[s][:, s].tocsc())
        except RuntimeError as exc:
            raise ValueError(f"K_ss is singular: the masters do not restrain every slave DOF ({exc})") from None
        return m, s, lu.solve
    K = np.asarray(K, dtype=float)
    try:
        cf = sla.cho_factor(K[np.ix_(s, s)])
    except sla.LinAlgError:
        raise ValueError("K_ss is not positive definite: the masters do not restrain "
                         "every slave DOF (mechanism) or K is indefinite") from None
    return m, s, lambda X: sla.cho_solve(cf, X)


def _project(K, M, T):
    """Symmetrised ``T^T K T`` and ``T^T M T`` (K, M dense or sparse, T dense)."""
    K_r = T.T @ (K @ T)
    M_r = T.T @ (M @ T)
    return 0.5 * (K_r + K_r.T), 0.5 * (M_r + M_r.T)


def guyan_reduce(K, M, master_dofs):
    """Static (Guyan) condensation of K and M onto master DOFs (eq. 36).

    Parameters
    ----------
    K, M : (n, n) ndarray or scipy.sparse matrix
        Symmetric stiffness and mass of the full model (any consistent units).
    master_dofs : (m,) array_like of int
        Retained DOF indices, distinct; the reduced matrices follow this order.

    Returns
    -------
    K_r, M_r : (m, m) ndarray
        Condensed stiffness ``K_mm - K_ms K_ss^-1 K_sm`` and mass ``T^T M T``
        (symmetrised).
    T : (n, m) ndarray
        Full displacements from master displacements, ``q = T q_m``; identity on the
        master rows, ``-K_ss^-1 K_sm`` on the slave rows.

    Raises
    ------
    ValueError
        if the master set is invalid or ``K_ss`` is not positive definite (the slave
        DOF are not restrained by the masters: a mechanism).
    """
    m, s, solve = _split(K, M, master_dofs)
    T = np.zeros((K.shape[0], m.size))
    T[m, np.arange(m.size)] = 1.0
    if s.size:
        if sp.issparse(K):
            Ksm = sp.csr_matrix(K)[s][:, m].toarray()
        else:
            Ksm = np.asarray(K, dtype=float)[np.ix_(s, m)]
        T[s] = -solve(Ksm)
    return (*_project(K, M, T), T)


def irs_reduce(K, M, master_dofs):
    """Improved Reduced System (O'Callahan 1989) on the same masters as Guyan.

    Not the study's method (eq. 36 is plain static condensation): an option that keeps
    the 24 x 24 size but corrects the Guyan shapes for the slaves' inertia,
    ``T_IRS = T_G + S M T_G M_G^-1 K_G`` with ``S = diag(0, K_ss^-1)``; then
    ``K_r = T^T K T``, ``M_r = T^T M T``. Rigid-body modes and the total mass are kept
    (``K_G`` annihilates rigid master motion), reduced frequencies remain upper bounds,
    but the static response at the masters is no longer exact.

    Parameters and returns as :func:`guyan_reduce` (T is ``T_IRS``).
    """
    m, s, solve = _split(K, M, master_dofs)
    K_g, M_g, T_g = guyan_reduce(K, M, m)
    T = T_g.copy()
    if s.size:
        MT = M @ T_g
        T[s] += solve(MT[s]) @ np.linalg.solve(M_g, K_g)
    return (*_project(K, M, T), T)


# ----------------------------------------------------------------- superelement
@dataclass(frozen=True, eq=False)
class HousingSuperelement:
    """Condensed housing on the 4 bearing-seat master nodes (eq. 36).

    Parameters
    ----------
    nodes : tuple of 4 int
        Global node ids of the seats, in the order input left, input right,
        output left, output right (module docstring).
    K_h, M_h : (24, 24) ndarray
        Stiffness and mass, DOF node by node ``[x y z thx thy thz]`` (SI).
    C_h : (24, 24) ndarray or None
        Own damping of the housing (N.s/m ...); None gives zeros (then only the global
        Rayleigh damping, eq. 29, acts).
    """

    nodes: tuple
    K_h: np.ndarray
    M_h: np.ndarray
    C_h: np.ndarray | None = None

    def __post_init__(self):
        nodes = tuple(int(n) for n in self.nodes)
        if len(nodes) != N_MASTER_NODES or len(set(nodes)) != N_MASTER_NODES or min(nodes) < 0:
            raise ValueError(f"the housing needs 4 distinct non-negative seat node ids, got {self.nodes!r}")
        object.__setattr__(self, "nodes", nodes)
        for name in ("K_h", "M_h", "C_h"):
            a = getattr(self, name)
            if a is None:
                continue
            a = np.array(a, dtype=float)
            if a.shape != (N_MASTER_DOF, N_MASTER_DOF) or not np.all(np.isfinite(a)):
                raise ValueError(f"housing {name} must be a finite 24 x 24 matrix, got shape {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def M(self) -> np.ndarray:
        """Mass, 24 x 24 (kg, kg.m, kg.m^2)."""
        return self.M_h.copy()

    def K(self) -> np.ndarray:
        """Stiffness, 24 x 24 (N/m, N/rad, N.m/rad)."""
        return self.K_h.copy()

    def C(self) -> np.ndarray:
        """Own damping, 24 x 24 (zeros when none was given)."""
        return np.zeros((N_MASTER_DOF, N_MASTER_DOF)) if self.C_h is None else self.C_h.copy()

    def dof_map(self) -> np.ndarray:
        """Global DOF indices ``6 n + i``, shape (24,)."""
        return (6 * np.asarray(self.nodes)[:, None] + np.arange(6)).ravel()


# ----------------------------------------------------------------------- loading
def _read_matrix(path: Path, key: str, single: bool) -> np.ndarray:
    """One matrix from .mtx or .npz; ``key`` names the array in an .npz (a single-array
    .npz is accepted as is when ``single``)."""
    suffix = path.suffix.lower()
    if suffix not in (".mtx", ".npz"):
        raise ValueError(f"{path}: unsupported file type {suffix!r} (use .mtx or .npz)")
    try:
        if suffix == ".mtx":
            a = scipy.io.mmread(str(path))
            return a.toarray() if sp.issparse(a) else np.asarray(a)
        with np.load(path, allow_pickle=False) as z:
            names = list(z.files)
            chosen = key if key in names else (names[0] if single and len(names) == 1 else None)
            if chosen is not None:
                return np.asarray(z[chosen])
    except Exception as exc:  # unreadable or malformed file
        raise ValueError(f"{path}: cannot read the matrix: {exc}") from None
    raise ValueError(f"{path}: no array named {key!r} (arrays: {', '.join(names) or 'none'})")


def _check_matrix(a: np.ndarray, path: Path, name: str, rtol: float, definite: bool, n: int = N_MASTER_DOF,
                  size_text: str = "24 x 24 (4 seats x 6 DOF)", error=ValueError) -> np.ndarray:
    """``a`` symmetrised, after checks that raise ``error`` naming ``path``: shape (n, n), real,
    finite, not all zero, symmetric to ``rtol``, positive (semi-)definite (the superelement
    reader uses it too, with its own size and error class)."""
    where = f"{path}: housing {name}"
    if a.ndim != 2 or a.shape != (n, n):
        raise error(f"{where} must be {size_text}, got shape {a.shape}")
    if np.iscomplexobj(a):
        raise error(f"{where} must be real")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise error(f"{where} has {np.count_nonzero(~np.isfinite(a))} non-finite entries (NaN/inf)")
    scale = np.abs(a).max()
    if scale == 0.0:
        raise error(f"{where} is all zeros")
    asym = np.abs(a - a.T).max() / scale
    if asym > rtol:
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise error(f"{where} is not symmetric: max |A - A^T| / max |A| = {asym:.3g} > {rtol:g} "
                         f"(at row {i}, column {j})")
    a = 0.5 * (a + a.T)
    w = np.linalg.eigvalsh(a)
    if definite and not w[0] > 1e-12 * w[-1]:
        raise error(f"{where} is not positive definite: smallest eigenvalue {w[0]:.6g}, largest {w[-1]:.6g}")
    if not definite and w[0] < -max(rtol, 1e-8) * w[-1]:
        raise error(f"{where} is not positive semi-definite: smallest eigenvalue {w[0]:.6g}, "
                         f"largest {w[-1]:.6g}")
    return a


def load_housing_matrices(path_K, path_M=None, symmetry_rtol=1e-6):
    """Read and check a condensed housing (24 x 24 K_h, M_h) exported from an FE tool.

    Parameters
    ----------
    path_K : str or Path
        ``.mtx`` (Matrix Market, dense or sparse, general or symmetric) or ``.npz``
        holding the stiffness as array ``K`` (or as its only array).
    path_M : str or Path or None
        The mass, likewise (array ``M``). None: ``path_K`` is one ``.npz`` holding both
        ``K`` and ``M``.
    symmetry_rtol : float
        Allowed ``max |A - A^T| / max |A|`` (exported matrices carry rounding); the
        returned matrices are symmetrised.

    Returns
    -------
    K, M : (24, 24) ndarray
        SI, DOF order of the module docstring (seat by seat ``[x y z thx thy thz]``).

    Raises
    ------
    ValueError
        naming the file and the defect: unreadable, missing array, shape not 24 x 24,
        non-finite entries, not symmetric, K not positive semi-definite (smallest
        eigenvalue below ``-max(symmetry_rtol, 1e-8)`` times the largest: the same
        rounding allowance), M not positive definite.
    """
    pK = Path(path_K)
    if path_M is None:
        if pK.suffix.lower() != ".npz":
            raise ValueError(f"{pK}: with no mass file, the stiffness file must be an .npz holding K and M")
        K = _read_matrix(pK, "K", single=False)
        M = _read_matrix(pK, "M", single=False)
        pM = pK
    else:
        pM = Path(path_M)
        K = _read_matrix(pK, "K", single=True)
        M = _read_matrix(pM, "M", single=True)
    return (_check_matrix(K, pK, "stiffness K", symmetry_rtol, definite=False),
            _check_matrix(M, pM, "mass M", symmetry_rtol, definite=True))


# -------------------------------------------------------------- built-in housing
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
    elements: tuple
    master_nodes: np.ndarray
    K: np.ndarray
    M: np.ndarray
    lumped_nodes: np.ndarray
    lumped_mass_per_node: float
    total_mass: float
    params: HousingParams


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


def parametric_housing(seat_positions, params, reduction="guyan"):
    """Built-in housing: a 3-D beam-frame box condensed onto the 4 bearing seats.

    Model: two end plates, each a rectangular rim of 12 nodes around its two seats
    with spokes from each seat to the rim and a web between the seats (plate
    section); 12 longitudinal wall strips join the rims, divided into
    ``wall_divisions`` elements with a hoop (wall section) at every intermediate
    station; the lumped mass is spread over all rim and hoop nodes. All members are
    :class:`~reducer_fmu.structure.beam.BeamElement` (Timoshenko, hollow circular
    equivalent sections). The full model is Guyan-reduced (:func:`guyan_reduce`,
    eq. 36) to the seats, 6 DOF each. Guyan is exact statically but, with the frame's
    mass away from the seats, puts the free-housing modes 20-60 % high (its fixed-seat
    fundamental, ~1 kHz for typical parameters, lies below them); ``reduction="irs"``
    brings them within ~2 %. No mounts: the result is free-free; mounts act
    on the master nodes (module docstring).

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
        :func:`irs_reduce`, same 24 DOF, much closer free-housing frequencies.

    Returns
    -------
    K_h, M_h : (24, 24) ndarray
        Condensed stiffness and mass on the seats (SI), module-docstring DOF order.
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
    p_in, p_out = seats[[0, 1], :2].mean(axis=0), seats[[2, 3], :2].mean(axis=0)
    a = np.linalg.norm(p_out - p_in)
    if not a > 0:
        raise ValueError("the input and output seats must not be coaxial")
    u = (p_out - p_in) / a
    v = np.array([-u[1], u[0]])  # z x u, in the plate plane

    nd = int(p.wall_divisions)
    m = p.plate_margin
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
    D = np.where(kinds == 1, p.plate_outer_diameter, p.wall_outer_diameter)
    d = np.where(kinds == 1, p.plate_inner_diameter, p.wall_inner_diameter)
    E = p.youngs_modulus * np.where(kinds == 1, p.plate_stiffness_scale, p.wall_stiffness_scale)
    rho = p.density * p.mass_scale
    elements = tuple(BeamElement(tuple(ij), float(Le), float(Do), float(di), float(Ee), p.poisson_ratio,
                                 rho, axis=tuple(ax))
                     for ij, Le, Do, di, Ee, ax in zip(links, L, D, d, E, vec / L[:, None]))

    # matrices of all members at once (same formulas as BeamElement.M/K)
    A, I, J = section_properties(D, d)
    kap = shear_coefficient(D, d, p.poisson_ratio)
    Ml, Kl = local_matrices(L, A, I, J, E, E / (2 * (1 + p.poisson_ratio)), rho, kap)
    R = np.stack([rotation_matrix(ax) for ax in vec])
    Me, Ke = to_global(Ml, R), to_global(Kl, R)
    n_dof = 6 * coords.shape[0]
    idx = (6 * links[:, :, None] + np.arange(6)).reshape(-1, 12)
    rows, cols = np.broadcast_to(idx[:, :, None], Ke.shape), np.broadcast_to(idx[:, None, :], Ke.shape)
    K = np.zeros((n_dof, n_dof))
    M = np.zeros((n_dof, n_dof))
    np.add.at(K, (rows, cols), Ke)
    np.add.at(M, (rows, cols), Me)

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
    fe = HousingFE(coordinates=coords, elements=elements, master_nodes=masters, K=K, M=M,
                   lumped_nodes=lumped_nodes, lumped_mass_per_node=float(m_node), total_mass=total,
                   params=p)
    return K_h, M_h, T, fe

