"""The mesh force as a function of the mesh approach: both flanks, per slice, with backlash.

This is the load-sharing solve of :mod:`reducer_fmu.excitation.transmission_error` (eqs. 23-25) turned
round: instead of the approach that carries a given load, the load that a given approach
carries. At a mesh position every contact ``i`` in geometric contact is a spring ``k_i``
(transverse, N/m) with an initial separation ``eps_i`` (m, positive = material missing):

    P(x) = sum_i k_i max(x - eps_i, 0)                      (eqs. 23-24)

``x`` the transverse approach of the flank (m, along its line of action, the loaded STE of
eq. 21 when ``P(x)`` is the transmitted force). ``P`` is continuous, convex, piecewise
linear and non-decreasing. With the contacts sorted by ``eps`` and cumulative sums
``K_m = sum_{i<m} k_i``, ``E_m = sum_{i<m} k_i eps_i``, ``P(x) = K_m x - E_m`` where ``m``
is the number of contacts with ``eps_i < x``: one binary search per evaluation, exact.

Both flanks (:class:`ContactLaw`). ``x`` is the drive flank's approach (``x = 0``: the drive
flanks of the error-free teeth touch). A rigid rotation that closes the drive flank opens
the coast flank, so the coast flank's own approach is ``x_c = -x - j_t`` for a pure
rotation, ``j_t`` the transverse backlash (``j_t = j_bn / cos(beta_b)``, ``j_bn`` the
normal backlash of the model file); in the dynamic model the two approaches come from the
two mesh vectors (:mod:`reducer_fmu.dynamics.nonlinear_mesh`), which also see the centre-distance
motion. The normal contact force of a flank is ``P / cos(beta_b)`` (the transverse force is
the transverse part of the normal one, :mod:`reducer_fmu.structure.mesh`).

Angle. The arrays are tabulated at the excitation tables' pinion angles (one excitation
period, periodic); between two table angles the law is the linear blend of the two rows,
``(1 - w) P_i(x) + w P_{i+1}(x)``, again convex piecewise linear in ``x``.

The contact stiffness is the dry slice stiffness: the law does not depend on the operating
point (the friction correction of eqs. 13-15 changes the slice stiffness by a few per cent;
the linear model's tables keep it).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

LAW_KEYS = ("law_eps", "law_k")  # drive flank; the coast flank's carry the prefix "coast_"
# the arrays: reducer_fmu.excitation.transmission_error.contact_law (sorted by separation, padded), in the tables


@dataclass(frozen=True, eq=False)
class FlankLaw:
    """One flank's law at the table angles: sorted ``eps`` (n_pos, n_max) and the cumulative sums.

    ``cum_k[p, m]`` = sum of the first m stiffnesses of row p (N/m), ``cum_ke[p, m]`` = sum
    of ``k eps`` (N): (n_pos, n_max + 1), so ``P_p(x) = cum_k[p, m] x - cum_ke[p, m]`` with
    ``m = #(eps_p < x)``.
    """

    eps: np.ndarray
    cum_k: np.ndarray
    cum_ke: np.ndarray
    # rows as Python lists: bisect on a list is ~5x faster than np.searchsorted on one row
    eps_rows: tuple
    cum_k_rows: tuple
    cum_ke_rows: tuple
    first: tuple  # each row's smallest separation: below it the row carries nothing
    n_pos: int

    @classmethod
    def from_arrays(cls, eps, k) -> "FlankLaw":
        eps = np.ascontiguousarray(eps, dtype=float)
        k = np.asarray(k, dtype=float)
        if eps.shape != k.shape or eps.ndim != 2:
            raise ValueError(f"contact-law arrays must be (n_pos, n_max) and alike, got {eps.shape} and {k.shape}")
        if np.any(np.diff(eps, axis=1) < 0.0):
            raise ValueError("contact-law separations must be sorted ascending along each row")
        zero = np.zeros((eps.shape[0], 1))
        cum_k = np.hstack([zero, np.cumsum(k, axis=1)])
        cum_ke = np.hstack([zero, np.cumsum(k * eps, axis=1)])
        return cls(eps=eps, cum_k=cum_k, cum_ke=cum_ke, eps_rows=tuple(r.tolist() for r in eps),
                   cum_k_rows=tuple(r.tolist() for r in cum_k), cum_ke_rows=tuple(r.tolist() for r in cum_ke),
                   first=tuple(eps[:, 0].tolist()), n_pos=eps.shape[0])

    def row(self, p: int, x: float) -> tuple[float, float]:
        """``(P, dP/dx)`` of row ``p`` at approach ``x``: transverse force (N) and stiffness (N/m)."""
        e = self.eps_rows[p]
        if x <= e[0]:
            return 0.0, 0.0
        m = bisect.bisect_left(e, x)
        kk = self.cum_k_rows[p][m]
        return kk * x - self.cum_ke_rows[p][m], kk

    def at(self, x: float, p: int, w: float) -> tuple[float, float]:
        """``(P, dP/dx)`` blended between rows ``p`` and ``p + 1`` (periodic) with weight ``w`` of the second."""
        q = p + 1 if p + 1 < self.n_pos else 0
        if x <= self.first[p] and x <= self.first[q]:  # the flank is open (the usual case of the idle flank)
            return 0.0, 0.0
        f0, k0 = self.row(p, x)
        if w == 0.0:
            return f0, k0
        f1, k1 = self.row(q, x)
        return f0 + w * (f1 - f0), k0 + w * (k1 - k0)

    def force(self, x, p) -> np.ndarray:
        """Vectorised ``P`` of rows ``p`` (int array) at approaches ``x`` (array), N."""
        x = np.asarray(x, dtype=float)
        p = np.asarray(p, dtype=np.intp)
        m = np.sum(self.eps[p] < x[..., None], axis=-1)
        return self.cum_k[p, m] * x - self.cum_ke[p, m]

    def approach_for(self, load: float, p: int, w: float) -> float:
        """The approach (m) that carries the transverse ``load`` (N, >= 0) blended between rows p, p + 1.

        The load-sharing solve of one blended position: Newton from the right of the root
        walks down the convex law and ends on the right linear piece. Zero load: the first touch.
        """
        q = p + 1 if p + 1 < self.n_pos else 0
        if not load > 0.0:
            return min(self.first[p], self.first[q])
        x = max(self.eps_rows[p][-1], self.eps_rows[q][-1]) + 1.5 * load / min(self.cum_k_rows[p][-1],
                                                                               self.cum_k_rows[q][-1])
        for _ in range(2 * len(self.eps_rows[p]) + 4):
            f, k = self.at(x, p, w)
            step = (f - load) / k
            x -= step
            if abs(step) <= 1e-15 * abs(x) + 1e-18:
                return x
        raise RuntimeError("contact-law load solve did not terminate")  # pragma: no cover - finite pieces


@dataclass(frozen=True, eq=False)
class ContactLaw:
    """Both flanks' laws, the transverse backlash and the table angle step (module docstring).

    ``drive``, ``coast``: :class:`FlankLaw` at the same table angles; ``backlash_t`` the
    transverse backlash j_t (m); ``d_angle`` the table angle step and ``period`` (rad).
    """

    drive: FlankLaw
    coast: FlankLaw
    backlash_t: float
    d_angle: float
    period: float

    def position(self, angle: float) -> tuple[int, float]:
        """Table row and blend weight of a pinion angle (rad)."""
        a = math.fmod(angle, self.period)
        if a < 0.0:
            a += self.period
        a /= self.d_angle
        p = int(a)
        return p % self.drive.n_pos, a - p

    def static_te(self, transverse_load: float, angle: float) -> float:
        """Loaded static TE (m, the drive flank's approach) under a signed transverse load (N) at ``angle``:
        the drive flank's approach for a positive load, ``-(j_t + coast approach)`` for a negative one."""
        p, w = self.position(angle)
        if transverse_load >= 0.0:
            return self.drive.approach_for(transverse_load, p, w)
        return -(self.backlash_t + self.coast.approach_for(-transverse_load, p, w))

    def forces(self, x_drive: float, x_coast: float, angle: float) -> tuple[float, float, float, float]:
        """``(P_d, k_d, P_c, k_c)``: transverse force (N) and stiffness (N/m) of each flank at its own approach."""
        p, w = self.position(angle)
        fd, kd = self.drive.at(x_drive, p, w)
        fc, kc = self.coast.at(x_coast, p, w)
        return fd, kd, fc, kc


def contact_law(tables: dict, normal_backlash: float, beta_b: float) -> ContactLaw:
    """:class:`ContactLaw` from the excitation tables' law arrays (``law_eps``, ``law_k``, ``coast_law_eps``, ``coast_law_k``) and the normal backlash (m)."""
    missing = [k for k in LAW_KEYS + tuple("coast_" + k for k in LAW_KEYS) if k not in tables]
    if missing:
        raise ValueError(f"the excitation tables have no contact-law arrays ({', '.join(missing)}): "
                         f"rebuild the tables for the nonlinear mesh")
    if not normal_backlash >= 0.0:
        raise ValueError(f"normal backlash must be >= 0 m, got {normal_backlash}")
    n_angle = len(tables["angle"])
    period = float(tables["period"])
    return ContactLaw(drive=FlankLaw.from_arrays(tables["law_eps"], tables["law_k"]),
                      coast=FlankLaw.from_arrays(tables["coast_law_eps"], tables["coast_law_k"]),
                      backlash_t=float(normal_backlash) / math.cos(beta_b), d_angle=period / n_angle,
                      period=period)
