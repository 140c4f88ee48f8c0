"""Measured flanks: metrology traces -> whole-gear waviness map -> fitted sinusoidal components.

The chain of a model's ``[surface.<member>.measured]`` table (:func:`member_measurement`,
cached per file content): the trace file (:mod:`reducer_fmu.excitation.flank_traces`:
layout, reading, conventions), the fit of the sinusoidal components
(:mod:`reducer_fmu.excitation.waviness_fit`) and, with ``use = "map"``, the whole-gear map
reconstructed from the traces and the fit (:class:`MeasuredMap`, here).
"""
from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .flank_traces import MemberGeometry, Traces, member_geometry, profile_spacing, read_traces
from .geometry import PairGeometry
from .waviness_fit import FlankFit, fit_waviness, fitted_values


@dataclass(frozen=True, eq=False)
class MeasuredMap:
    """The whole-gear waviness map reconstructed from the traces (eqs. 4-7), callable as ``map(u, z)``.

    The fitted plane waves plus the part of the measured profile closed curve they do
    not explain (``residual`` on a periodic grid of ``u``, zero where no tooth was
    measured), the latter continued across the face along the crests of the largest
    component (eq. 6: each row of the map is the closed curve shifted by the row's phase
    step), starting from the profile traces' face position ``z0``.
    """

    geometry: MemberGeometry
    components: tuple
    u_grid: np.ndarray
    residual: np.ndarray
    z0: float
    tan_theta: float

    def __call__(self, u, z) -> np.ndarray:
        geo = self.geometry
        u = np.asarray(u, dtype=float)
        z = np.asarray(z, dtype=float)
        out = np.zeros(np.broadcast_shapes(u.shape, z.shape))
        for c in self.components:
            kappa = 2.0 * math.pi * c.waves_per_rev / geo.circumference
            out = out + 0.5 * c.pp * np.sin(kappa * (u + geo.sigma * z * math.tan(c.theta)) + c.phase)
        shifted = u + geo.sigma * (z - self.z0) * self.tan_theta
        return out + np.interp(np.mod(shifted, geo.circumference), self.u_grid, self.residual,
                               period=geo.circumference)


def measured_map(tr: Traces, fit: FlankFit) -> MeasuredMap:
    """Reconstruct the whole-gear map from the profile traces and the fit (:class:`MeasuredMap`)."""
    geo = tr.geometry
    prof = tr.kind == 0
    ts = [math.tan(c.theta) for c in fit.components]
    y, fitted = fitted_values(tr, fit)
    res = y - fitted
    n = max(16, int(round(geo.circumference / profile_spacing(tr))))
    edges = np.linspace(0.0, geo.circumference, n + 1)
    u = np.mod(tr.u[prof], geo.circumference)
    idx = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, n - 1)
    cnt = np.bincount(idx, minlength=n)
    tot = np.bincount(idx, res[prof], minlength=n)
    resid = np.divide(tot, cnt, out=np.zeros(n), where=cnt > 0)
    z0 = float(np.mean(tr.z[prof]))
    tan_theta = ts[int(np.argmax([c.pp for c in fit.components]))] if ts else 0.0
    return MeasuredMap(geometry=geo, components=fit.components, u_grid=0.5 * (edges[1:] + edges[:-1]),
                       residual=resid, z0=z0, tan_theta=tan_theta)


# ------------------------------------------------------------------ from a model table
def _digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@functools.lru_cache(maxsize=8)
def _fitted(path: str, digest: str, geometry: MemberGeometry, drive_flank: str, max_components: int):
    tr = read_traces(path, geometry, drive_flank)
    return tr, fit_waviness(tr, max_components)


@functools.lru_cache(maxsize=8)
def _load(path: str, digest: str, geometry: MemberGeometry, drive_flank: str, max_components: int, use: str):
    tr, fit = _fitted(path, digest, geometry, drive_flank, max_components)
    return fit, (measured_map(tr, fit) if use == "map" else None)


def member_measurement(g: PairGeometry, measured, member: int):
    """``(fit, map or None)`` of a model's ``[surface.<member>.measured]`` table (cached per file content).

    ``measured.file`` is the CSV (an absolute path after model loading), ``use`` "fit"
    or "map", ``drive_flank``, ``max_components``.
    """
    path = Path(measured.file)
    return _load(str(path), _digest(path), member_geometry(g, member), measured.drive_flank,
                 int(measured.max_components), measured.use)
