"""The housing superelement of the reducer form: reduced K, M on interface nodes + modal coordinates.

DOF order (what a file must hold, and what the assembly maps): the interface nodes one
after the other, each with its DOF ``[x, y, z, thx, thy, thz]`` (6: seats and mount
points) or ``[x, y, z]`` (3: sensors), global frame, SI; then ``n_modal`` modal
coordinates (Craig-Bampton fixed-interface modes, mass-normalised: their M block is
the identity and their K block ``diag(w^2)``; a static reduction has none). Node kinds:

* ``seat``: the 4 bearing seats, named as :data:`SEAT_NAMES` (each must be present);
* ``mount``: points where the housing is bolted; ``[mounts]`` springs act on them;
* ``sensor``: accelerometer points; the FMU outputs ``housing.<name>.a<x,y,z>``.

:class:`SuperelementElement` is its assembly element (``M()``, ``K()``, ``C()``,
``dof_map()``, the convention of :mod:`.beam`) once :meth:`Superelement.placed` has
given it its global DOF indices.

Built-in housing (:func:`housing_superelement`): the solid FE of :mod:`.housing_solid` /
:mod:`.solid_fe` reduced by :mod:`.craig_bampton`. The solve is expensive (minutes at
the default mesh), so the result is stored by an **input hash**: SHA-256 of every input
that changes the reduced matrices other than E and rho (geometry, mesh size, Poisson's
ratio, couplings, sensors, reduction and cut-off) and of the source of the modules that
compute it. E and rho only scale them: ``K_r ~ E``, ``M_r ~ rho`` exactly (the
constraint and fixed-interface shapes do not depend on them), so the stored matrices
carry their reference ``E_ref, rho_ref`` and are rescaled on load
(:meth:`Superelement.rescaled`); calibrating the housing's modulus or density needs no
new solve. Look-up order: the model's ``[housing].superelement_file`` (the default
model ships one in ``models/``), then the cache folder (``$REDUCER_FMU_CACHE`` or
``~/.cache/reducer-fmu``) ``housing/<hash>.npz``; a miss builds and writes the cache.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

SEAT_NAMES = ("input_left", "input_right", "output_left", "output_right")
KINDS = ("seat", "mount", "sensor")
COMPONENTS = ("x", "y", "z", "thx", "thy", "thz")
FORMAT = "reducer-fmu superelement v1"
# sources whose code decides the reduced matrices (their digest enters the input hash)
_BUILD_MODULES = ("housing_solid.py", "solid_fe.py", "craig_bampton.py", "housing_build.py")


@dataclass(frozen=True)
class InterfaceNode:
    """An interface node: ``name``, ``kind`` (seat/mount/sensor), ``xyz`` (m), ``n_dof`` (6 or 3)."""

    name: str
    kind: str
    xyz: tuple
    n_dof: int


@dataclass(frozen=True, eq=False)
class Superelement:
    """Reduced housing (module docstring). ``K``, ``M`` (n, n), SI."""

    K: np.ndarray
    M: np.ndarray
    nodes: tuple
    n_modal: int
    reduction: str
    omega_fixed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    E_ref: float = float("nan")
    rho_ref: float = float("nan")
    input_hash: str = ""
    info: dict = field(default_factory=dict)
    global_dofs: np.ndarray | None = None

    def __post_init__(self):
        n = sum(nd.n_dof for nd in self.nodes) + self.n_modal
        for name in ("K", "M"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n, n):
                raise ValueError(f"superelement {name} must be {n} x {n} (interface DOF + modal), got {a.shape}")
            a = np.array(a)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n_dof(self) -> int:
        return self.K.shape[0]

    @property
    def n_interface(self) -> int:
        return self.n_dof - self.n_modal

    def rows(self, name: str) -> np.ndarray:
        """Local DOF indices of interface node ``name``."""
        start = 0
        for nd in self.nodes:
            if nd.name == name:
                return np.arange(start, start + nd.n_dof)
            start += nd.n_dof
        raise KeyError(f"no interface node {name!r} (nodes: {', '.join(n.name for n in self.nodes)})")

    def of_kind(self, kind: str) -> tuple:
        return tuple(nd for nd in self.nodes if nd.kind == kind)

    @property
    def top_fixed_interface_hz(self) -> float:
        return float(self.omega_fixed.max() / (2 * math.pi)) if self.omega_fixed.size else 0.0

    def rescaled(self, E: float, rho: float) -> "Superelement":
        """The same housing with Young's modulus ``E`` and density ``rho`` (exact, module docstring)."""
        if not (math.isfinite(self.E_ref) and math.isfinite(self.rho_ref)):
            if E is None and rho is None:
                return self
            raise ValueError("this superelement has no reference E/rho (imported): it cannot be rescaled")
        sE, sr = E / self.E_ref, rho / self.rho_ref
        if sE == 1.0 and sr == 1.0:
            return self
        return replace(self, K=self.K * sE, M=self.M * sr, omega_fixed=self.omega_fixed * math.sqrt(sE / sr),
                       E_ref=E, rho_ref=rho)

    # assembly element -------------------------------------------------------------
    def placed(self, global_dofs) -> "Superelement":
        g = np.asarray(global_dofs, dtype=np.int64)
        if g.shape != (self.n_dof,):
            raise ValueError(f"need {self.n_dof} global DOF indices, got {g.shape}")
        return replace(self, global_dofs=g)

    def dof_map(self) -> np.ndarray:
        if self.global_dofs is None:
            raise ValueError("superelement not placed in an assembly (call placed())")
        return self.global_dofs


class SuperelementElement:
    """Assembly view of a placed :class:`Superelement` (M(), K(), C(), dof_map())."""

    def __init__(self, se: Superelement):
        self.se = se

    def M(self):
        return np.array(self.se.M)

    def K(self):
        return np.array(self.se.K)

    def C(self):
        return np.zeros_like(self.se.K)

    def dof_map(self):
        return self.se.dof_map()


# ---------------------------------------------------------------------- hashing
@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the code that builds the housing: the syntax trees of :data:`_BUILD_MODULES`
    without docstrings (comments and docstrings can change without a rebuild). Once per
    process (parsing the four modules is ~0.1 s, most of a cached look-up)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in _BUILD_MODULES:
        tree = ast.parse((here / name).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
        h.update(name.encode() + b"\0" + ast.dump(tree).encode() + b"\0")
    return h.hexdigest()[:16]


def _rounded(v):
    if isinstance(v, float):
        return float(f"{v:.12g}")
    if isinstance(v, (list, tuple)):
        return [_rounded(x) for x in v]
    return v


def input_hash(spec: dict) -> str:
    """SHA-256 (16 hex) of a housing build spec (plain data) and of the build code."""
    blob = json.dumps({"spec": _rounded(spec), "code": code_digest(), "format": FORMAT}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("REDUCER_FMU_CACHE")
    return Path(base) if base else Path.home() / ".cache" / "reducer-fmu"


# ------------------------------------------------------------------- npz storage
def save_npz(se: Superelement, path) -> Path:
    """Write ``se`` as one .npz (atomically: temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    np.savez_compressed(
        tmp, format=np.str_(FORMAT), K=se.K, M=se.M,
        node_names=np.array([n.name for n in se.nodes], dtype=str),
        node_kinds=np.array([n.kind for n in se.nodes], dtype=str),
        node_xyz=np.array([n.xyz for n in se.nodes], dtype=float).reshape(-1, 3),
        node_ndof=np.array([n.n_dof for n in se.nodes], dtype=np.int64),
        n_modal=np.int64(se.n_modal), reduction=np.str_(se.reduction), omega_fixed=se.omega_fixed,
        E_ref=np.float64(se.E_ref), rho_ref=np.float64(se.rho_ref), input_hash=np.str_(se.input_hash),
        info=np.str_(json.dumps(se.info, sort_keys=True)))
    os.replace(tmp, path)
    return path


def stored_hash(path) -> str | None:
    """The input hash recorded in a superelement .npz, or None if unreadable."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["input_hash"]) if "input_hash" in z.files else None
    except Exception:  # noqa: BLE001 - any unreadable file is simply not a cache hit
        return None


# ----------------------------------------------------------------- from a model
_MEMO: dict = {}  # input hash -> Superelement at its reference E, rho (this process)


def solid_geometry(model):
    """:class:`.housing_solid.SolidHousingGeometry` of a model with ``[housing] source = "solid"``."""
    from reducer_fmu.excitation.geometry import pair_geometry
    from reducer_fmu.structure.assembly import seat_positions, shaft_centres
    from .housing_solid import SolidHousingGeometry

    s = model.housing.solid
    g = pair_geometry(model.pair)
    return SolidHousingGeometry(
        seats=tuple(tuple(float(v) for v in row) for row in seat_positions(model)),
        bore_radius=tuple(d / 2 for d in s.seat_bore_diameter), seat_width=tuple(s.seat_width),
        tip_radius_input=float(g.ra1), tip_radius_output=float(g.ra2), wall_thickness=s.wall_thickness,
        end_wall_thickness=s.end_wall_thickness, boss_wall_thickness=s.boss_wall_thickness,
        cavity_margin=s.cavity_margin, foot_size=s.foot_size, foot_height=s.foot_height,
        element_size=s.element_size, origin=tuple(float(v) for v in shaft_centres(model)[0]),
        angle=float(model.structure.mounting_angle))


def solid_input_hash(model) -> str:
    """Input hash of the model's built-in housing (module docstring)."""
    from .housing_build import solid_spec

    geom = solid_geometry(model)
    return input_hash(solid_spec(model, geom.seats, geom))


def housing_superelement(model, progress=None, use_cache: bool = True) -> Superelement:
    """The model's housing superelement at its ``[housing]`` E and rho (module docstring).

    ``source = "file"``: read it (:func:`.superelement_io.read_superelement`, paths relative
    to the model file). ``source = "solid"``: the shipped file or the cache when the input
    hash matches, otherwise built (and written to the cache when ``use_cache``).
    """
    from .housing_build import build_solid, solid_spec
    from .superelement_io import read_superelement

    h = model.housing
    base = Path(model.source).parent if model.source else Path(".")
    if h.source == "file":
        return read_superelement(base / h.stiffness_file, base / h.mass_file if h.mass_file else None)
    if h.source != "solid":
        raise ValueError(f"{model.source}: [housing].source = {h.source!r} has no superelement (use solid or file)")
    geom = solid_geometry(model)
    spec = solid_spec(model, geom.seats, geom)
    key = input_hash(spec)
    se = _MEMO.get(key)
    if se is None:
        candidates = ([base / h.superelement_file] if h.superelement_file else []) \
            + [cache_dir() / "housing" / f"{key}.npz"]
        for p in candidates:
            if p.exists() and stored_hash(p) == key:
                se = read_superelement(p)
                break
        if se is None:
            se = build_solid(geom, h.E, h.nu, h.rho, h.seat_coupling,
                             [(s.name, s.position, s.patch_diameter) for s in model.sensors], h.reduction,
                             h.mode_cutoff, spec_hash=key, progress=progress)
            if use_cache:
                save_npz(se, cache_dir() / "housing" / f"{key}.npz")
        _MEMO[key] = se
    return se.rescaled(h.E, h.rho)


def superelement_path(model) -> Path | None:
    """The file :func:`housing_superelement` reads for ``model`` (None: not yet built)."""
    h = model.housing
    base = Path(model.source).parent if model.source else Path(".")
    if h.source == "file":
        return base / h.stiffness_file
    key = solid_input_hash(model)
    for p in ([base / h.superelement_file] if h.superelement_file else []) + [cache_dir() / "housing" / f"{key}.npz"]:
        if p.exists() and stored_hash(p) == key:
            return p
    return None
