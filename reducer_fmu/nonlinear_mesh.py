"""The mesh force as an input to the modal model: both flanks, contact loss, impact (issue 12).

The linear model (:mod:`reducer_fmu.dynamics`) keeps the drive flank's mean mesh spring
``k_n V V^T`` and damper inside the modal model and drives it with the tabulated STE
fluctuation. Here the same modal model (same modes, same damping) carries the mesh force as
an input instead. With ``q`` the displacements, the generalised input is

    g = a V + b V_c + T e_rot + sum_x u_x Q_x
    a = k_n delta_d - F_d(x_d, phi)     (removes the linear spring, adds the drive flank)
    b = -F_c(x_c, phi)                  (the coast flank)

``delta_d = V q``, ``delta_c = V_c q`` the normal approaches of the two flanks (m, > 0
closes; ``V_c`` the coast mesh vector, :func:`reducer_fmu.structure.mesh.coast_mesh_vector`),
``x_d = delta_d / cos(beta_b)`` and ``x_c = delta_c / cos(beta_b) - j_t`` the transverse
approaches the contact laws take (:mod:`reducer_fmu.contact_law`; ``j_t`` the transverse
backlash), ``F = P / cos(beta_b)`` the normal contact forces, ``T`` the motor torque on the
rotor's angle (``e_rot``; the stator's reaction goes to ground through the motor mounts, not
into the reducer housing), ``u_x Q_x`` the tabulated load-centre and friction columns of the
flank in contact (:mod:`reducer_fmu.mesh_forces`). ``q`` is now the whole displacement from
the unloaded structure, not the vibration about a static deflection: the torque winds the
driveline up through the mesh, and through zero torque the pinion crosses the backlash.

Modes. Per mode ``eta'' + 2 zeta w eta' + w^2 eta = phi^T g``, propagated exactly for a force
linear over each sub-step (:func:`reducer_fmu.structure.integrators.exact_coefficients`,
first-order hold). The truncated modes respond statically: their share of the approaches is
a residual compliance ``R`` (2 x inputs), exact from the full modal sum.

Scheme. The sub-steps of a communication step are those of the linear model (at most one
table increment per sub-step at the tables' top speed). At each sub-step end the
approaches are ``delta = D + S [a, b]`` with ``D`` known from the state and the other
inputs and ``S`` (2 x 2) the sub-step's dynamic compliance; with the laws ``a(delta_d)``,
``b(delta_c)`` that is 2 equations in ``delta``, solved by Newton's method. The laws are
piecewise linear, so Newton ends exactly on the right linear piece (like the load-sharing
solve); it is implicit in the contact force, so contact loss and impact need no event
location and no step refinement: a contact change inside a sub-step costs an error of the
order of the sub-step (first order in it), shown by the convergence study in docs/nonlinear.md.

Mesh damping. The mesh damper stays inside the modal damping through contact loss (as in
the classical gear-pair models with backlash, Kahraman and Singh 1990): an ASSUMPTION.

Linear coast. The linear model's coast flank (torque < 0 with ``mesh_model = "linear"``) uses
the same scheme with linear laws about the coast flank's static state: ``a = k_n delta_d``
(the drive spring removed), ``b = -k_n (delta_c - e_c)``, ``e_c`` the coast STE fluctuation
in the normal direction; ``q`` is then the vibration about the static deflection, as in the
linear drive model, and the torque column is not used.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contact_law import ContactLaw
from .structure.integrators import exact_coefficients

NEWTON_MAX = 60
STATE_EXTRA = 3  # nonlinear mode: contact state (+1, 0, -1), contact-loss time (s), impacts


class ContactSolveError(RuntimeError):
    """The implicit contact solve did not converge (a bug or a non-physical input)."""


@dataclass(frozen=True, eq=False)
class MeshInput:
    """Modal data of the mesh-input formulation (module docstring), SI.

    ``gamma`` (3, n): modal force per unit ``a`` (N along V), ``b`` (N along V_c) and ``T``
    (N.m on the rotor); ``v`` (2, n): normal approaches delta_d, delta_c per unit modal
    coordinate; ``r`` (2, 3): the truncated modes' approaches per unit a, b, T; ``r_x``
    (2, n_x) and ``r_cx`` (2, n_cx): per unit of the drive and coast flanks' further
    columns; ``k_n`` the modal model's normal mesh stiffness; ``law`` the contact laws.
    """

    gamma: np.ndarray
    v: np.ndarray
    r: np.ndarray
    r_x: np.ndarray
    r_cx: np.ndarray
    k_n: float
    c_n: float
    cos_beta_b: float
    law: ContactLaw | None


def mesh_input(structure, modal, keep, V_c, rotor_dof, x_columns, cx_columns, law) -> MeshInput:
    """:class:`MeshInput` of a structure: ``modal`` its full modal result, ``keep`` the kept modes.

    ``x_columns``, ``cx_columns``: generalised-force vectors (n_dof, n_x) of the drive and
    coast flanks' further columns (or None); ``rotor_dof`` the motor torque's DOF (None: no
    torque input, as in the study form without a driveline).
    """
    mesh = structure.mesh
    n_dof = structure.n_dof
    V = np.zeros(n_dof)
    V[mesh.dof_map()] = mesh.V
    Vc = np.zeros(n_dof)
    Vc[mesh.dof_map()] = V_c
    e_rot = np.zeros(n_dof)
    if rotor_dof is not None:
        e_rot[rotor_dof] = 1.0
    G = np.stack([V, Vc, e_rot], axis=1)  # (n_dof, 3): the inputs' generalised forces
    Phi = modal.Phi[:, keep]
    drop = ~keep
    Phi_d, w2_d = modal.Phi[:, drop], modal.omega2[drop]
    A2 = np.stack([V, Vc])  # approaches are A2 q

    def resid(Q):
        return A2 @ (Phi_d @ ((Phi_d.T @ Q) / w2_d[:, None]))

    def cols(Q):
        return np.zeros((2, 0)) if Q is None or Q.shape[1] == 0 else resid(Q)

    return MeshInput(gamma=np.ascontiguousarray((Phi.T @ G).T), v=np.ascontiguousarray(A2 @ Phi), r=resid(G),
                     r_x=cols(x_columns), r_cx=cols(cx_columns), k_n=mesh.k, c_n=mesh.c,
                     cos_beta_b=math.cos(mesh.beta_b), law=law)


@dataclass(frozen=True, eq=False)
class SubStep:
    """Per-mode first-order-hold coefficients of one sub-step and its 2 x 2 compliance ``S``."""

    tau: float
    m: int
    a00: np.ndarray
    a01: np.ndarray
    a10: np.ndarray
    a11: np.ndarray
    b0e: np.ndarray
    b1e: np.ndarray
    b0v: np.ndarray
    b1v: np.ndarray
    S: np.ndarray  # (2, 2): approaches per unit [a, b] at the sub-step end
    v_b1e: np.ndarray  # (2, n): v * b1e, the approaches' share of the end force


def sub_step(omega, zeta, mi: MeshInput, h: float, m: int) -> SubStep:
    c = exact_coefficients(omega, zeta, h / m, hold="foh").matrix
    v_b1e = mi.v * c[0, 3]
    S = v_b1e @ mi.gamma[:2].T + mi.r[:, :2]
    return SubStep(tau=h / m, m=m, a00=c[0, 0], a01=c[0, 1], a10=c[1, 0], a11=c[1, 1], b0e=c[0, 2], b1e=c[0, 3],
                   b0v=c[1, 2], b1v=c[1, 3], S=S, v_b1e=v_b1e)


def solve_contact(law_a, law_b, D, S):
    """Solve ``delta = D + S [a(delta_0), b(delta_1)]`` for ``delta`` (2,) by Newton's method.

    ``law_a(d) -> (a, da/dd)`` and ``law_b`` likewise. Returns ``(delta, a, b, iterations)``.
    Raises :class:`ContactSolveError` if Newton does not settle in :data:`NEWTON_MAX` steps.
    """
    d0, d1 = float(D[0]), float(D[1])
    s00, s01, s10, s11 = float(S[0, 0]), float(S[0, 1]), float(S[1, 0]), float(S[1, 1])
    scale = max(abs(d0), abs(d1), 1e-9)
    for it in range(1, NEWTON_MAX + 1):
        a, da = law_a(d0)
        b, db = law_b(d1)
        r0 = d0 - D[0] - s00 * a - s01 * b
        r1 = d1 - D[1] - s10 * a - s11 * b
        j00, j01 = 1.0 - s00 * da, -s01 * db
        j10, j11 = -s10 * da, 1.0 - s11 * db
        det = j00 * j11 - j01 * j10
        step0 = (j11 * r0 - j01 * r1) / det
        step1 = (j00 * r1 - j10 * r0) / det
        d0 -= step0
        d1 -= step1
        # relative to the solution too: with D = 0 (the linear coast's static state) the steps
        # stall at its last bits, far above 1e-13 of D's floor
        if abs(step0) + abs(step1) <= 1e-13 * max(scale, abs(d0), abs(d1)):
            a, _ = law_a(d0)
            b, _ = law_b(d1)
            return (d0, d1), a, b, it
    raise ContactSolveError(f"contact solve did not converge in {NEWTON_MAX} Newton steps "
                            f"(approaches {d0:.6g}, {d1:.6g} m)")


NONLINEAR, LINEAR_COAST = "nonlinear", "linear_coast"


def _laws(mi: MeshInput, mode: str, angle: float, e_c: float):
    """The two laws ``a(delta_d)``, ``b(delta_c)`` at a pinion angle (module docstring)."""
    kn, cb = mi.k_n, mi.cos_beta_b
    if mode == LINEAR_COAST:
        return (lambda d: (kn * d, kn)), (lambda d: (-kn * (d - e_c), -kn))
    law = mi.law
    p, w = law.position(angle)
    jt, cb2 = law.backlash_t, cb * cb
    drive, coast = law.drive, law.coast

    def la(d):
        P, k = drive.at(d / cb, p, w)
        return kn * d - P / cb, kn - k / cb2

    def lb(d):
        P, k = coast.at(d / cb - jt, p, w)
        return -P / cb, -k / cb2

    return la, lb


@dataclass
class StepResult:
    """End of a communication step: the modal force ``f`` (n,), the approaches ``delta`` (2,)
    and the flanks' normal contact forces ``forces`` (drive, coast; N; the linear coast's
    is its fluctuation about the static force)."""

    f: np.ndarray
    delta: tuple
    forces: tuple


def _start_inputs(mi: MeshInput, mode: str, eta, angle, fk0, rk0, e_c0):
    """``(delta, a, b)`` at the step start: the laws at the state's approaches (the residual modes respond at once)."""
    la, lb = _laws(mi, mode, angle, e_c0)
    D = mi.v @ eta + rk0
    delta, a, b, _ = solve_contact(la, lb, D, mi.r[:, :2])
    return delta, a, b


def advance(mi: MeshInput, ss: SubStep, z: np.ndarray, extra: np.ndarray, angles: np.ndarray, torque: float,
            ux: np.ndarray, gx: np.ndarray, rx: np.ndarray, mode: str, e_c=None):
    """Advance the modal state ``z = [eta, eta']`` over one communication step of ``ss.m`` sub-steps.

    ``extra`` = ``[contact, loss_time, impacts]`` (:data:`STATE_EXTRA`, nonlinear mode; the
    linear coast passes zeros); ``angles`` the m + 1 sub-step pinion angles; ``torque`` the
    held motor torque (N.m; unused by the linear coast); ``ux`` (n_x, m + 1) the flank's
    further columns at the sub-step ends with ``gx`` (n_x, n) their modal forces and ``rx``
    (2, n_x) their residual approaches; ``e_c`` (m + 1,) the coast STE fluctuation along the
    normal (linear coast only). Returns ``(z_new, extra_new, StepResult)``; the inputs are
    not modified. The inputs ``a``, ``b`` at the step start follow from the state (the
    truncated modes' residual compliance is instantaneous), so the state carries no forces.
    """
    n = mi.v.shape[1]
    eta, etad = z[:n], z[n:]
    contact, loss_time, impacts = (float(v) for v in extra)
    T = torque if mode == NONLINEAR else 0.0
    g0, g1 = mi.gamma[0], mi.gamma[1]
    fk = np.broadcast_to(mi.gamma[2] * T + (ux.T @ gx if ux.size else 0.0), (ss.m + 1, n))
    rk = np.broadcast_to(mi.r[:, 2:3] * T + (rx @ ux if ux.size else 0.0), (2, ss.m + 1))
    ec = np.zeros(ss.m + 1) if e_c is None else e_c
    delta, a, b = _start_inputs(mi, mode, eta, float(angles[0]), fk[0], rk[:, 0], float(ec[0]))
    f = fk[0] + a * g0 + b * g1
    f_c = -b
    f_d = mi.k_n * delta[0] - a if mode == NONLINEAR else 0.0
    for j in range(1, ss.m + 1):
        pe = ss.a00 * eta + ss.a01 * etad + ss.b0e * f
        pv = ss.a10 * eta + ss.a11 * etad + ss.b0v * f
        D = mi.v @ pe + ss.v_b1e @ fk[j] + rk[:, j]
        la, lb = _laws(mi, mode, float(angles[j]), float(ec[j]))
        delta, a, b, _ = solve_contact(la, lb, D, ss.S)
        f = fk[j] + a * g0 + b * g1
        eta = pe + ss.b1e * f
        etad = pv + ss.b1v * f
        f_c = -b
        if mode == NONLINEAR:
            f_d = mi.k_n * delta[0] - a
            new = 1.0 if f_d > 0.0 else (-1.0 if f_c > 0.0 else 0.0)
            if new == 0.0:
                loss_time += ss.tau
            elif contact == 0.0:
                impacts += 1.0
            contact = new
    z_new = np.concatenate((eta, etad))
    return z_new, np.array([contact, loss_time, impacts]), StepResult(f=f, delta=delta, forces=(f_d, f_c))


def static_state(mi: MeshInput, omega: np.ndarray, torque: float, angle: float, u0: np.ndarray, gx: np.ndarray,
                 rx: np.ndarray, mode: str, e_c: float = 0.0):
    """Quasi-static modal displacement ``eta`` (n,) and ``[a, b]`` under the held torque at ``angle``.

    The static modal sum ``eta = phi^T g / w^2`` with the same laws as :func:`advance`
    (``u0`` (n_x,) the further columns at ``angle``).
    """
    T = torque if mode == NONLINEAR else 0.0
    inv_w2 = 1.0 / omega**2
    fk = mi.gamma[2] * T + (u0 @ gx if u0.size else 0.0)
    D = mi.v @ (fk * inv_w2) + mi.r[:, 2] * T + (rx @ u0 if u0.size else 0.0)
    S = (mi.v * inv_w2) @ mi.gamma[:2].T + mi.r[:, :2]
    la, lb = _laws(mi, mode, angle, e_c)
    delta, a, b, _ = solve_contact(la, lb, D, S)
    f = fk + a * mi.gamma[0] + b * mi.gamma[1]
    return f * inv_w2, np.array([a, b]), delta
