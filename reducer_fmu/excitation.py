"""Mesh-excitation look-up tables: km, loaded STE and sliding loss over angle x torque x speed.

This is the preprocessor the FMU interpolates (method.md sections 3-6). For one
surface-error set it chains:

1. the contact grid of every slice of every tooth pair (geometry, slice method);
2. the whole-gear waviness separation at each contact (surface, eqs. 4-7);
3. per operating point (input torque T, pinion speed w1): friction along the path
   (friction, eqs. 2-3 or Xu 2007) -> friction-corrected slice stiffness (stiffness,
   eqs. 9-17) -> km (eq. 20) -> exact load sharing and loaded STE (eqs. 22-25) ->
   sliding power loss sum(mu F_n |v_s|).

Friction needs the load per unit length before the load sharing is known; it is taken
as the normal force over the mean total contact-line length, ``w = T / (rb1 b eps_alpha)``
(the normal force ``T / (rb1 cos(beta_b))`` over ``b eps_alpha / cos(beta_b)``).

The angle axis spans the excitation period of the surface errors
(:func:`reducer_fmu.surface.excitation_period`): one mesh cycle for ideal teeth, one
pinion revolution for pinion waviness, the hunting period when both members carry it.
Tables are saved as one ``.npz`` (:func:`save_tables`) that plain ``numpy.load`` reads.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import friction, stiffness, surface
from .geometry import ContactGrid, PairGeometry, contact_grid, pair_geometry
from .transmission_error import solve_load_sharing

TABLE_FORMAT = "reducer-fmu excitation tables v1"
PATH_POINTS = 257  # samples of the single-slice curves along the path of contact


@dataclass(frozen=True)
class MeshContext:
    """Everything about the mesh that does not depend on the operating point."""

    model: object
    g: PairGeometry
    grid: ContactGrid
    period: float  # excitation period, pinion rad
    eps: np.ndarray  # (n_angle, n_contacts) separation, m
    in_contact: np.ndarray  # (n_angle, n_contacts) bool
    s_path: np.ndarray  # (PATH_POINTS,) path positions, m
    sampling: stiffness.SliceSampling  # where the slices fall on the stiffness path grid

    @property
    def phi(self) -> np.ndarray:
        return self.grid.phi

    def load_per_length(self, torque: float) -> float:
        """Load per unit contact length used by the friction model, N/m (module docstring)."""
        g = self.g
        return torque / (g.rb1 * g.b * g.eps_alpha)


def mesh_context(model, positions_per_mesh_cycle: int | None = None, period: float | None = None,
                 with_waviness: bool = True) -> MeshContext:
    """Precompute the contact grid and the waviness separations for ``model``.

    ``period`` overrides the angle span (pinion rad; default: the excitation period);
    ``with_waviness=False`` gives the ideal-tooth mesh of the same geometry.
    """
    g = pair_geometry(model.pair)
    n_per = positions_per_mesh_cycle or model.numerics.positions_per_mesh_cycle
    if period is None:
        period = surface.excitation_period(g, model.surface) if with_waviness else g.mesh_angle
    n_cycles = max(1, round(period / g.mesh_angle))
    n_angle = n_cycles * n_per
    phi = np.arange(n_angle) * (period / n_angle)
    grid = contact_grid(g, phi, model.numerics.slices)
    n_c = grid.s.shape[1] * grid.s.shape[2]
    if with_waviness:
        eps = surface.mesh_separation(g, grid, model.surface).reshape(n_angle, n_c)
    else:
        eps = np.zeros((n_angle, n_c))
    in_contact = grid.in_contact.reshape(n_angle, n_c)
    s_path = np.linspace(g.s_start, g.s_end, PATH_POINTS)
    return MeshContext(model=model, g=g, grid=grid, period=period, eps=eps, in_contact=in_contact,
                       s_path=s_path, sampling=stiffness.slice_sampling(g, grid))


def friction_along_path(ctx: MeshContext, torque: float, omega1: float) -> np.ndarray:
    """Friction coefficient magnitude on ``ctx.s_path`` at an operating point."""
    m = ctx.model
    return friction.friction_coefficient(m.friction, m.lubricant, m.material, m.surface.ra,
                                         ctx.s_path, ctx.g, omega1, ctx.load_per_length(torque))


def slice_stiffness(ctx: MeshContext, mu_path: np.ndarray | None) -> np.ndarray:
    """Slice stiffness (n_angle, n_contacts), N/m, with friction ``mu_path`` on ``ctx.s_path`` (None = dry)."""
    m = ctx.model
    mu_of_s = None if mu_path is None else (lambda s: np.interp(s, ctx.s_path, mu_path))
    k = stiffness.slice_stiffness_on_grid(ctx.g, m.material, ctx.grid, mu_of_s=mu_of_s,
                                          n_quad=m.numerics.quadrature_points, sampling=ctx.sampling)
    return np.where(ctx.in_contact, k.reshape(ctx.in_contact.shape), 0.0)


def operating_state(ctx: MeshContext, torque: float, omega1: float, with_friction: bool = True) -> dict:
    """km, loaded STE, contact loads and sliding loss over ``ctx.phi`` at one operating point.

    Parameters
    ----------
    torque : float
        Input (pinion) torque, N.m (> 0, drive flank).
    omega1 : float
        Pinion speed, rad/s (> 0).

    Returns
    -------
    dict with ``km`` (N/m, eq. 20: every slice in geometric contact), ``km_loaded``
    (N/m, only the slices that carry load: the tangent stiffness of the loaded mesh,
    lower than ``km`` where waviness opens contacts), ``ste`` (m), ``power_loss`` (W), ``loads`` (N per contact,
    transverse), ``mu_path`` (friction coefficient on ``ctx.s_path``) and ``efficiency``.
    """
    if not (torque > 0.0 and omega1 > 0.0):
        raise ValueError(f"operating point needs torque > 0 and speed > 0, got {torque} N.m, {omega1} rad/s")
    g = ctx.g
    mu_path = friction_along_path(ctx, torque, omega1) if with_friction else np.zeros_like(ctx.s_path)
    k = slice_stiffness(ctx, mu_path if with_friction else None)
    load = torque / g.rb1
    x, loads = solve_load_sharing(k, ctx.eps, load)
    # sliding loss: mu * F_n * |v_s| per contact, F_n = transverse load / cos(beta_b)
    vs = friction.kinematics(g, ctx.s_path, omega1)["vs"]
    mu_vs = np.interp(ctx.grid.s.reshape(k.shape), ctx.s_path, mu_path * np.abs(vs))
    power_loss = (mu_vs * loads).sum(axis=1) / math.cos(g.beta_b)
    return {"km": k.sum(axis=1), "km_loaded": np.where(loads > 0.0, k, 0.0).sum(axis=1),
            "ste": x, "loads": loads, "power_loss": power_loss,
            "mu_path": mu_path,
            "efficiency": float(friction.mesh_efficiency(power_loss.mean(), torque, omega1))}


def build_tables(model, torques=None, speeds=None,
                 progress: Callable[[int, int], None] | None = None) -> dict:
    """The FMU's look-up tables for ``model``'s surface errors.

    Parameters
    ----------
    torques : sequence of float, optional
        Input torque axis, N.m (default: ``model.tables.torque``).
    speeds : sequence of float, optional
        Pinion speed axis, rad/s (default: ``model.tables.speed``).
    progress : callable(done, total), optional
        Called after each operating point.

    Returns
    -------
    dict of numpy arrays: ``angle`` (rad, pinion, over one excitation period),
    ``torque`` (N.m), ``speed`` (rad/s), ``km``, ``ste``, ``power_loss`` with shape
    (n_angle, n_torque, n_speed) in N/m, m, W; ``km_dry`` (n_angle,) without friction;
    and metadata (units, model hash, period, build time).
    """
    t0 = time.perf_counter()
    torques = np.asarray(model.tables.torque if torques is None else torques, dtype=float)
    speeds = np.asarray(model.tables.speed if speeds is None else speeds, dtype=float)
    ctx = mesh_context(model)
    shape = (len(ctx.phi), len(torques), len(speeds))
    out = {name: np.empty(shape) for name in ("km", "km_loaded", "ste", "power_loss")}
    total, done = len(torques) * len(speeds), 0
    for i, torque in enumerate(torques):
        for j, omega in enumerate(speeds):
            st = operating_state(ctx, float(torque), float(omega))
            for name in out:
                out[name][:, i, j] = st[name]
            done += 1
            if progress:
                progress(done, total)
    km_dry = slice_stiffness(ctx, None).sum(axis=1)
    units = {"angle": "rad", "torque": "N.m", "speed": "rad/s", "km": "N/m", "km_loaded": "N/m", "ste": "m",
             "power_loss": "W", "km_dry": "N/m", "period": "rad"}
    return {"angle": ctx.phi, "torque": torques, "speed": speeds, **out, "km_dry": km_dry,
            "period": np.float64(ctx.period), "format": np.str_(TABLE_FORMAT),
            "model_hash": np.str_(model.hash), "units": np.str_(json.dumps(units)),
            "surface": np.str_(json.dumps(model.raw["surface"], sort_keys=True)),
            "build_seconds": np.float64(time.perf_counter() - t0)}


def save_tables(path: str | Path, tables: dict) -> Path:
    """Write the tables as one compressed ``.npz`` (atomic: temp file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **tables)
    tmp.replace(path)
    return path


def load_tables(path: str | Path) -> dict:
    """Read tables written by :func:`save_tables` (only numpy needed); checks the format tag."""
    with np.load(path, allow_pickle=False) as data:
        tables = {k: data[k] for k in data.files}
    if str(tables.get("format", "")) != TABLE_FORMAT:
        raise ValueError(f"{path}: not a reducer-fmu excitation table file")
    return tables


# ------------------------------------------------------------------ one operating point (DOE)
def interpolation_columns(axis, value: float) -> tuple[list[int], list[int]]:
    """Indices of ``axis`` that linear interpolation at ``value`` reads: ``(all read,
    with nonzero weight)``, clamped at the ends as :mod:`reducer_fmu.dynamics` does."""
    axis = [float(a) for a in axis]
    if len(axis) == 1 or value <= axis[0]:
        return ([0, min(1, len(axis) - 1)], [0])
    if value >= axis[-1]:
        return ([len(axis) - 2, len(axis) - 1], [len(axis) - 1])
    i = int(np.searchsorted(axis, value, side="right")) - 1
    w = (value - axis[i]) / (axis[i + 1] - axis[i])
    return [i, i + 1], [j for j, wj in ((i, 1.0 - w), (i + 1, w)) if wj != 0.0]


_GEOMETRY_CACHE: dict = {}  # geometry key -> (MeshContext of that geometry, dry slice km)


def _geometry_key(model, period: float) -> str:
    from .model import model_hash

    return model_hash({"pair": model.raw["pair"], "material": model.raw["material"],
                       "numerics": model.raw["numerics"], "period": repr(period)})


def mesh_context_reusing_geometry(model) -> tuple[MeshContext, np.ndarray]:
    """:func:`mesh_context` of ``model`` and its dry slice-stiffness km, reusing the contact
    grid, slice sampling and dry stiffness of an earlier call with the same gear pair,
    material, numerics and excitation period (a DOE varies only the surface errors, which
    enter through the separations ``eps`` alone: those are recomputed). Keeps the last 4."""
    g = pair_geometry(model.pair)
    period = surface.excitation_period(g, model.surface)
    key = _geometry_key(model, period)
    hit = _GEOMETRY_CACHE.get(key)
    if hit is None:
        ctx = mesh_context(model, period=period)
        km_dry = slice_stiffness(ctx, None).sum(axis=1)
        while len(_GEOMETRY_CACHE) >= 4:
            _GEOMETRY_CACHE.pop(next(iter(_GEOMETRY_CACHE)))
        _GEOMETRY_CACHE[key] = (ctx, km_dry)
        return ctx, km_dry
    base, km_dry = hit
    n_angle = len(base.phi)
    eps = surface.mesh_separation(base.g, base.grid, model.surface).reshape(n_angle, -1)
    from dataclasses import replace

    return replace(base, model=model, eps=eps), km_dry


def build_tables_at(model, torque: float, speed: float, ctx: MeshContext | None = None) -> dict:
    """:func:`build_tables` computed only at the columns that interpolation at one
    operating point reads (input torque N.m, pinion speed rad/s): 1-4 operating points
    instead of the whole grid, for runs at a constant operating point (the DOE).

    Same keys and shapes as :func:`build_tables` (the full axes are kept, so the dynamic
    model, its sub-stepping and its outputs at this point are bit-identical to those
    from the full tables). Columns read with nonzero weight are computed; columns read
    with weight 0 hold a copy of a computed one (0 x value = 0 exactly); every other
    column is NaN. ``computed`` (n_torque, n_speed) bool marks the computed columns and
    ``operating_point`` = (torque, speed) the point they serve. ``ctx`` reuses a
    :func:`mesh_context` of the same surface and numerics (default:
    :func:`mesh_context_reusing_geometry`).
    """
    t0 = time.perf_counter()
    torques = np.asarray(model.tables.torque, dtype=float)
    speeds = np.asarray(model.tables.speed, dtype=float)
    t_read, t_used = interpolation_columns(torques, torque)
    s_read, s_used = interpolation_columns(speeds, speed)
    if ctx is None:
        ctx, km_dry = mesh_context_reusing_geometry(model)
    else:
        km_dry = slice_stiffness(ctx, None).sum(axis=1)
    shape = (len(ctx.phi), len(torques), len(speeds))
    out = {name: np.full(shape, np.nan) for name in ("km", "km_loaded", "ste", "power_loss")}
    computed = np.zeros(shape[1:], dtype=bool)
    for i in t_used:
        for j in s_used:
            st = operating_state(ctx, float(torques[i]), float(speeds[j]))
            for name in out:
                out[name][:, i, j] = st[name]
            computed[i, j] = True
    for i in t_read:  # zero-weight neighbours: finite copies of the nearest computed column
        for j in s_read:
            if not computed[i, j]:
                src_i = min(t_used, key=lambda a: abs(a - i))
                src_j = min(s_used, key=lambda a: abs(a - j))
                for name in out:
                    out[name][:, i, j] = out[name][:, src_i, src_j]
    units = {"angle": "rad", "torque": "N.m", "speed": "rad/s", "km": "N/m", "km_loaded": "N/m", "ste": "m",
             "power_loss": "W", "km_dry": "N/m", "period": "rad"}
    return {"angle": ctx.phi, "torque": torques, "speed": speeds, **out, "km_dry": km_dry,
            "period": np.float64(ctx.period), "format": np.str_(TABLE_FORMAT),
            "model_hash": np.str_(model.hash), "units": np.str_(json.dumps(units)),
            "surface": np.str_(json.dumps(model.raw["surface"], sort_keys=True)),
            "computed": computed, "operating_point": np.array([float(torque), float(speed)]),
            "build_seconds": np.float64(time.perf_counter() - t0)}
