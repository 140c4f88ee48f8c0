"""Static deflection of the structure under the operating torque's mesh force: bearing loads, gear tilt.

The load: the tooth force of input torque ``T`` (N m, on the pinion), ``F_n = T / (rb1 cos beta_b)``
along the contact normal at the pitch point, on the gear ``+F_n n`` and on the pinion
``-F_n n`` with their moments about the gear nodes, i.e. the generalised force ``-F_n V``
(:mod:`.mesh`; ``V q`` is the mesh approach). Its torques about the shaft axes (the ``thz``
entries) are taken off: the motor and the load react them at the shaft ends, and a shaft's
torsion does not bend it, so the bearing loads are the same. The mesh spring is not in the
stiffness (the force is given, the mesh's own compliance is the transmission error), only
the structure's ``K_s``: shafts, housing, mounts, driveline and the bearings.

Bearings (:class:`Support`): a diagonal spring (the study's eq. 35) or a ball bearing from
its geometry (:mod:`.ball_bearing`), whose load follows its ring displacement
nonlinearly; the static state is then Newton's solution of
``K_nb q + sum_b T_b^T W_b(T_b q) = f`` (``K_nb`` the structure without bearings, ``T_b q``
the inner-ring displacement relative to the seat). A floating bearing's outer ring slides
in its bore: no axial load, its axial stiffness condensed out; the locating one of a shaft
takes the thrust.

Gear tilt as a lead slope (:func:`lead_slope`): the relative rotation of the two gear
bodies about axes across the shaft changes the mesh approach along the face width,
``d delta / dz = n . ((theta_1 - theta_2) x e_z)``. Given as the equivalent lead (helix)
slope deviation over the face width ``b``, in the transverse plane along the base tangent
(the measuring direction of ISO 1328-1):

    f_beta = -b n . ((theta_1 - theta_2) x e_z) / cos(beta_b)          (m; um at the edges)

**Sign: positive = more separation (less approach) of the flanks at the face end at +z**
than at the end at -z. SI throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from .ball_bearing import BallBearing, load_and_stiffness, released, stiffness_6x6

AXIAL = 2  # index of the axial component in a bearing's 5 ring DOFs [x y z thx thy]


@dataclass(frozen=True, eq=False)
class Support:
    """A bearing between global DOFs ``shaft_dofs`` (6,) and ``housing_dofs`` (6,) (its seat).

    Either ``diagonal`` (6 terms, N/m, N m/rad) or ``ball`` (:class:`.ball_bearing.BallBearing`);
    ``floating``: the outer ring slides axially (ball bearings only).
    """

    name: str
    shaft_dofs: np.ndarray
    housing_dofs: np.ndarray
    diagonal: tuple | None = None
    ball: BallBearing | None = None
    floating: bool = False

    @property
    def free(self) -> tuple:
        return (AXIAL,) if self.floating else ()

    def relative(self, q) -> np.ndarray:
        """Inner-ring displacement relative to the seat, [x y z thx thy] (m, rad)."""
        return q[self.shaft_dofs[:5]] - q[self.housing_dofs[:5]]

    def load_stiffness(self, d) -> tuple[np.ndarray, np.ndarray]:
        """Load (6,) the shaft puts on the seat and the 6 x 6 stiffness at relative displacement ``d`` (5,)."""
        if self.ball is None:
            K = np.diag(np.asarray(self.diagonal, dtype=float))
            return K[:, :5] @ d, K
        d = np.array(d, dtype=float)
        if self.floating:
            d[AXIAL] = 0.0
        W, K = load_and_stiffness(self.ball, d)
        if self.floating:
            W[AXIAL] = 0.0
        return np.append(W, 0.0), stiffness_6x6(released(K, self.free))


@dataclass(frozen=True, eq=False)
class StaticModel:
    """What a static solve needs: ``K_nb`` (the structure's K_s without the bearings), the
    supports, the mesh element (``V``, ``nodes``, ``beta_b``) and the pair geometry."""

    K_nb: np.ndarray
    supports: tuple
    mesh: object
    geometry: object


@dataclass(frozen=True, eq=False)
class StaticState:
    """The static solution at input torque ``torque`` (N m): displacements ``q``, per bearing its
    relative ring displacement ``d`` (5,), load ``W`` (6,) on the seat and stiffness ``K`` (6, 6)."""

    torque: float
    q: np.ndarray
    d: tuple
    W: tuple
    K: tuple
    iterations: int


def mesh_load(model_static: StaticModel, torque: float, V=None) -> np.ndarray:
    """Generalised static force (n_dof,) of input torque ``torque`` (N m) at the mesh, thz parts removed.

    ``V`` (12,): the mesh vector of the loaded flank (default the drive flank's, ``mesh.V``); the
    coast flank's (:func:`.mesh.coast_mesh_vector`) with the torque magnitude for a coast load.
    """
    g, mesh = model_static.geometry, model_static.mesh
    F_n = float(torque) / (g.rb1 * math.cos(g.beta_b))
    f = np.zeros(model_static.K_nb.shape[0])
    local = -F_n * np.asarray(mesh.V if V is None else V, dtype=float)
    local[[5, 11]] = 0.0
    f[mesh.dof_map()] = local
    return f


def _start_stiffness(s: Support) -> np.ndarray:
    """A first linear stiffness: diagonal as given, a ball bearing's at a few um past its clearance."""
    if s.ball is None:
        return np.diag(np.asarray(s.diagonal, dtype=float))
    b = s.ball
    d = np.zeros(5)
    d[0] = 0.5 * max(b.clearance, 0.0) + 5e-6
    _, Kx = load_and_stiffness(b, d)
    k_r = Kx[0, 0]
    diag = [k_r, k_r, 0.0 if s.floating else 0.25 * k_r, 1e-3 * k_r * b.moment_radius**2,
            1e-3 * k_r * b.moment_radius**2, 0.0]
    return np.diag(diag)


def _scatter(K, s: Support, Kb):
    idx = np.concatenate([s.shaft_dofs, s.housing_dofs])
    K[np.ix_(idx, idx)] += np.block([[Kb, -Kb], [-Kb, Kb]])


def solve(sm: StaticModel, torque: float, tol: float = 1e-10, max_iter: int = 60, V=None) -> StaticState:
    """Static state under input torque ``torque`` (N m): Newton on the bearings' load laws.

    Diagonal bearings only: one linear solve. Converged when the residual force is below
    ``tol`` of the applied load. ``V``: the loaded flank's mesh vector (:func:`mesh_load`).
    """
    # one BLAS thread whatever the caller's (a job's own process runs at the machine's count): a
    # second thread gains no time on these small solves and spin-waits (both flanks' misalignment of
    # the default model: 2.8 - 3.1 against 1.4 CPU-s at the same wall time, 2 cores), and the state
    # is then the same on any machine, as the structure build's
    with threadpool_limits(limits=1, user_api="blas"):
        return _newton(sm, torque, tol, max_iter, V)


def _newton(sm: StaticModel, torque: float, tol: float, max_iter: int, V) -> StaticState:
    f = mesh_load(sm, torque, V)
    K_nb = _torsion_held(sm)
    K0 = K_nb.copy()
    for s in sm.supports:
        _scatter(K0, s, _start_stiffness(s))
    q = scipy.linalg.solve(K0, f, assume_a="sym")
    # the tangent keeps a trace of the start stiffness: a bearing whose balls all lie inside
    # the clearance at an iterate has none of its own (it changes the path, not the solution)
    K_hold = K0 - K_nb
    linear = all(s.ball is None for s in sm.supports)
    scale = max(np.linalg.norm(f), 1e-30)
    it = 0
    for it in range(0 if linear else max_iter):
        r = f - K_nb @ q
        Kt = K_nb + 1e-4 * K_hold
        for s in sm.supports:
            W, Kb = s.load_stiffness(s.relative(q))
            idx = np.concatenate([s.shaft_dofs, s.housing_dofs])
            r[idx] -= np.concatenate([W, -W])
            _scatter(Kt, s, Kb)
        res = np.linalg.norm(r) / scale
        if res < tol:
            break
        dq = scipy.linalg.solve(Kt, r, assume_a="sym")
        # halve the step while it increases the residual (a clearance opening and closing)
        step = 1.0
        for _ in range(20):
            if _residual(sm, K_nb, f, q + step * dq) <= res * scale or step < 1e-3:
                break
            step *= 0.5
        q = q + step * dq
    else:
        if not linear:
            raise RuntimeError(f"static deflection: no convergence in {max_iter} iterations at {torque} N m")
    d, W, K = [], [], []
    for s in sm.supports:
        di = s.relative(q)
        Wi, Ki = s.load_stiffness(di)
        d.append(di)
        W.append(Wi)
        K.append(Ki)
    return StaticState(torque=float(torque), q=q, d=tuple(d), W=tuple(W), K=tuple(K), iterations=it)


def _torsion_held(sm: StaticModel) -> np.ndarray:
    """``K_nb`` with a light torsional spring to ground at both gear nodes.

    Without the mesh the input train (rotor, coupling, shaft) turns freely on bearings
    without torsional stiffness; the load has no torque about the shaft axes, so the springs
    (1e-6 of the largest diagonal term) carry nothing and only make the solve well posed.
    """
    K = sm.K_nb.copy()
    for node in sm.mesh.nodes:
        K[6 * node + 5, 6 * node + 5] += 1e-6 * np.abs(np.diag(K)).max()
    return K


def _residual(sm, K_nb, f, q) -> float:
    r = f - K_nb @ q
    for s in sm.supports:
        W, _ = s.load_stiffness(s.relative(q))
        idx = np.concatenate([s.shaft_dofs, s.housing_dofs])
        r[idx] -= np.concatenate([W, -W])
    return float(np.linalg.norm(r))


def lead_slope(sm: StaticModel, q, normal=None) -> float:
    """Equivalent lead slope deviation ``f_beta`` (m) of the gear tilt in static displacements ``q``.

    Module docstring: transverse plane, over the face width; positive = more separation at
    the face end at +z. ``normal``: the flank's contact normal (default the drive flank's; the
    coast flank's ``m_c`` for its own slope).
    """
    mesh, g = sm.mesh, sm.geometry
    n = np.asarray(mesh.V[:3] if normal is None else normal, dtype=float)
    th1 = q[6 * mesh.nodes[0] + np.arange(3, 6)]
    th2 = q[6 * mesh.nodes[1] + np.arange(3, 6)]
    slope = float(n @ np.cross(th1 - th2, [0.0, 0.0, 1.0]))
    return -g.b * slope / math.cos(g.beta_b)


def lead_slope_um(sm: StaticModel, torques, V=None) -> np.ndarray:
    """``f_beta`` (um, signed, module docstring) at each input torque of ``torques`` (N m).

    ``V``: the loaded flank's mesh vector (default the drive flank's); with the coast flank's,
    its own slope under the coast load of each torque magnitude.
    """
    normal = None if V is None else V[:3]
    return np.array([lead_slope(sm, solve(sm, T, V=V).q, normal) * 1e6 for T in np.atleast_1d(torques)])
