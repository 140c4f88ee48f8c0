"""The mesh force as an input to the modal model: both flanks, contact loss, impact (issue 12).

The linear model (:mod:`reducer_fmu.dynamics.forced_response`) keeps the drive flank's mean mesh spring
``k_n V V^T`` and damper inside the modal model and drives it with the tabulated STE
fluctuation. Here the same modal model (same modes, same damping) carries the mesh force as
an input instead. With ``q`` the displacements, the generalised input is

    g = a V + b V_c + T e_rot + sum_x u_x Q_x
    a = k_n delta_d - F_d(x_d, phi)     (removes the linear spring, adds the drive flank)
    b = -F_c(x_c, phi)                  (the coast flank)

``delta_d = V q``, ``delta_c = V_c q`` the normal approaches of the two flanks (m, > 0
closes; ``V_c`` the coast mesh vector, :func:`reducer_fmu.structure.mesh.coast_mesh_vector`),
``x_d = delta_d / cos(beta_b)`` and ``x_c = delta_c / cos(beta_b) - j_t`` the transverse
approaches the contact laws take (:mod:`reducer_fmu.excitation.contact_law`; ``j_t`` the transverse
backlash), ``F = P / cos(beta_b)`` the normal contact forces, ``T`` the motor torque on the
rotor's angle (``e_rot``; the stator's reaction goes to ground through the motor mounts, not
into the reducer housing), ``u_x Q_x`` the tabulated load-centre and friction columns of the
flank in contact (:mod:`reducer_fmu.dynamics.mesh_forces`). ``q`` is now the whole displacement from
the unloaded structure, not the vibration about a static deflection: the torque winds the
driveline up through the mesh, and through zero torque the pinion crosses the backlash.

Modes. Per mode ``eta'' + 2 zeta w eta' + w^2 eta = phi^T g``, propagated exactly for a force
linear over each sub-step (:func:`reducer_fmu.dynamics.integrators.exact_coefficients`,
first-order hold). The truncated modes respond statically: their share of the approaches is
a residual compliance ``R`` (2 x inputs), exact from the full modal sum.

Scheme. The sub-steps of a communication step are those of the linear model (at most one
table increment per sub-step at the tables' top speed). At each sub-step end the
approaches are ``delta = D + S [a, b]`` with ``D`` known from the state and the other
inputs and ``S`` (2 x 2) the sub-step's dynamic compliance; with the laws ``a(delta_d)``,
``b(delta_c)`` that is 2 equations in ``delta``, solved by Newton's method. The laws are
piecewise linear, so Newton ends exactly on the right linear piece (like the load-sharing
solve); it is implicit in the contact force, so contact loss and impact need no event
location and no step refinement. The contact force stays continuous through a contact change
(only its slope jumps), so a change inside a sub-step costs an error of second order in the
sub-step: measured order 1.97-2.16 against an event-located reference integration
(tests/test_gear_pair_backlash.py) and about 1.9 on the default model (docs/nonlinear.md).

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
from dataclasses import dataclass, field

import numpy as np

from reducer_fmu.excitation.contact_law import ContactLaw
from .integrators import exact_coefficients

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
    A2 = np.stack([V, Vc])  # approaches are A2 q

    from reducer_fmu.structure.modal import residual_response  # scipy.linalg: model building only

    def resid(Q):
        return A2 @ residual_response(modal, keep, Q)

    def cols(Q):
        return np.zeros((2, 0)) if Q is None or Q.shape[1] == 0 else resid(Q)

    return MeshInput(gamma=np.ascontiguousarray((Phi.T @ G).T), v=np.ascontiguousarray(A2 @ Phi), r=resid(G),
                     r_x=cols(x_columns), r_cx=cols(cx_columns), k_n=mesh.k, c_n=mesh.c,
                     cos_beta_b=math.cos(mesh.beta_b), law=law)


@dataclass(frozen=True, eq=False)
class SubStep:
    """Per-mode first-order-hold coefficients of one sub-step and its 2 x 2 compliance ``S``.

    ``cache`` holds the communication step's collapsed matrices per set of further columns
    (:func:`step_matrices`).
    """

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
    S: np.ndarray  # (2, 2): approaches per unit [a, b] at a sub-step end
    v_b1e: np.ndarray  # (2, n): v * b1e, the approaches' share of the end force
    cache: dict = field(default_factory=dict, repr=False)


def sub_step(omega, zeta, mi: MeshInput, h: float, m: int) -> SubStep:
    c = exact_coefficients(omega, zeta, h / m, hold="foh").matrix
    v_b1e = mi.v * c[0, 3]
    S = v_b1e @ mi.gamma[:2].T + mi.r[:, :2]
    return SubStep(tau=h / m, m=m, a00=c[0, 0], a01=c[0, 1], a10=c[1, 0], a11=c[1, 1], b0e=c[0, 2], b1e=c[0, 3],
                   b0v=c[1, 2], b1v=c[1, 3], S=S, v_b1e=v_b1e)


@dataclass(frozen=True, eq=False)
class StepMatrices:
    """One communication step of ``m`` sub-steps collapsed into matrices (as the linear propagator).

    The inputs at the sub-step ends ``j = 0..m`` are ``w_j = [a_j, b_j, T, u_1..u_nx]``
    (``n_in`` each) and ``W`` their concatenation. ``Z`` (2 n, 2 n + (m + 1) n_in): the state
    at the step end, ``z_m = Z [z_0, W]``; ``P`` (m + 1, 2, 2 n) and ``Q`` (m + 1, 2, m + 1,
    n_in): the approaches at sub-step end j, ``delta_j = P_j z_0 + sum_i Q_ji w_i`` (``Q_ji = 0``
    for i > j; the residual compliance is in ``Q_jj``); ``gamma_in`` (n_in, n) the modal
    force per unit input.
    """

    Z: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    gamma_in: np.ndarray


def step_matrices(ss: SubStep, mi: MeshInput, gx: np.ndarray, rx: np.ndarray) -> StepMatrices:
    """:class:`StepMatrices` of a step with the further columns ``gx`` (n_x, n), ``rx`` (2, n_x); cached."""
    # the flanks' column arrays live as long as their DynamicModel, which owns this sub-step
    key = (ss.m, id(gx), gx.shape, id(rx), rx.shape)
    hit = ss.cache.get(key)
    if hit is not None:
        return hit
    n, m = mi.v.shape[1], ss.m
    gam = np.vstack([mi.gamma, gx])
    R = np.hstack([mi.r, rx])
    n_in = gam.shape[0]
    cols = 2 * n + (m + 1) * n_in
    Z = np.zeros((2 * n, cols))
    Z[:, :2 * n] = np.eye(2 * n)
    P = np.zeros((m + 1, 2, 2 * n))
    Q = np.zeros((m + 1, 2, m + 1, n_in))
    P[0, :, :n] = mi.v
    Q[0, :, 0] = R
    for j in range(m):
        eta, etad = Z[:n], Z[n:]
        new_eta = ss.a00[:, None] * eta + ss.a01[:, None] * etad
        new_etad = ss.a10[:, None] * eta + ss.a11[:, None] * etad
        c0 = slice(2 * n + j * n_in, 2 * n + (j + 1) * n_in)
        c1 = slice(2 * n + (j + 1) * n_in, 2 * n + (j + 2) * n_in)
        new_eta[:, c0] += ss.b0e[:, None] * gam.T
        new_etad[:, c0] += ss.b0v[:, None] * gam.T
        new_eta[:, c1] += ss.b1e[:, None] * gam.T
        new_etad[:, c1] += ss.b1v[:, None] * gam.T
        Z = np.vstack([new_eta, new_etad])
        vz = mi.v @ new_eta
        P[j + 1] = vz[:, :2 * n]
        Q[j + 1] = vz[:, 2 * n:].reshape(2, m + 1, n_in)
        Q[j + 1, :, j + 1] += R
    out = StepMatrices(Z=np.ascontiguousarray(Z), P=P, Q=Q, gamma_in=gam)
    if len(ss.cache) >= 8:
        ss.cache.clear()
    ss.cache[key] = out
    return out


def solve_contact(law_a, law_b, D, S, guess=None):
    """Solve ``delta = D + S [a(delta_0), b(delta_1)]`` for ``delta`` (2,) by Newton's method.

    ``law_a(d) -> (a, da/dd)`` and ``law_b`` likewise, both concave and piecewise linear (the
    negated convex contact laws); ``guess`` a start (default ``D``). A Newton step that lands
    where both slopes are those it was taken with is exact (slopes of a concave function are
    monotone, so the law is linear in between): the usual solve is one step. Returns
    ``(delta, a, b, iterations)``. Raises :class:`ContactSolveError` if Newton does not settle
    in :data:`NEWTON_MAX` steps.
    """
    d0, d1 = (float(D[0]), float(D[1])) if guess is None else (float(guess[0]), float(guess[1]))
    D0, D1 = float(D[0]), float(D[1])
    s00, s01, s10, s11 = float(S[0, 0]), float(S[0, 1]), float(S[1, 0]), float(S[1, 1])
    scale = max(abs(d0), abs(d1), 1e-9)
    a, da = law_a(d0)
    b, db = law_b(d1)
    for it in range(1, NEWTON_MAX + 1):
        r0 = d0 - D0 - s00 * a - s01 * b
        r1 = d1 - D1 - s10 * a - s11 * b
        j00, j01 = 1.0 - s00 * da, -s01 * db
        j10, j11 = -s10 * da, 1.0 - s11 * db
        det = j00 * j11 - j01 * j10
        step0 = (j11 * r0 - j01 * r1) / det
        step1 = (j00 * r1 - j10 * r0) / det
        d0 -= step0
        d1 -= step1
        a_new, da_new = law_a(d0)
        b_new, db_new = law_b(d1)
        if (da_new == da and db_new == db) or abs(step0) + abs(step1) <= 1e-13 * scale:
            return (d0, d1), a_new, b_new, it
        a, da, b, db = a_new, da_new, b_new, db_new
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


def _scaled(D, S, qx, f_nom: float | None, coast: bool, k_n: float):
    """``(D, S)`` of ``delta = D + S [a, b] + qx s`` with the columns' scale ``s = F / f_nom`` folded in.

    ``F`` the normal force of the flank whose columns act, linear in the unknowns, so the system
    keeps the form ``delta = D' + S' [a, b]``. Drive: ``F = k_n delta_d - a``, so ``M delta = D +
    (S - qx e_0^T / f_nom) [a, b]`` with ``M = I - (k_n / f_nom) qx e_0^T``. Coast: ``F = -b``, so
    ``delta = D + (S - qx e_1^T / f_nom) [a, b]``. ``f_nom`` None: ``s = 1``.
    """
    if f_nom is None:
        return D + qx, S
    S2 = np.array(S, dtype=float)
    if coast:
        S2[:, 1] -= qx / f_nom
        return np.asarray(D, float), S2
    S2[:, 0] -= qx / f_nom
    M = np.eye(2)
    M[:, 0] -= (k_n / f_nom) * qx
    Mi = np.linalg.inv(M)
    return Mi @ D, Mi @ S2


def column_scale(mi: MeshInput, delta, a: float, b: float, f_nom: float | None, coast: bool) -> float:
    """The columns' scale ``F / f_nom`` at a solved point (1 without ``f_nom``); ``F`` as in :func:`_scaled`."""
    if f_nom is None:
        return 1.0
    return (-b if coast else mi.k_n * float(delta[0]) - a) / f_nom


def advance(mi: MeshInput, ss: SubStep, z: np.ndarray, extra: np.ndarray, angles: np.ndarray, torque: float,
            ux: np.ndarray, gx: np.ndarray, rx: np.ndarray, mode: str, e_c=None, f_nom: float | None = None):
    """Advance the modal state ``z = [eta, eta']`` over one communication step of ``ss.m`` sub-steps.

    ``extra`` = ``[contact, loss_time, impacts]`` (:data:`STATE_EXTRA`, nonlinear mode; the
    linear coast passes zeros); ``angles`` the m + 1 sub-step pinion angles; ``torque`` the
    held motor torque (N.m; unused by the linear coast); ``ux`` (n_x, m + 1) the flank's
    further columns at the sub-step ends with ``gx`` (n_x, n) their modal forces and ``rx``
    (2, n_x) their residual approaches; ``e_c`` (m + 1,) the coast STE fluctuation along the
    normal (linear coast only); ``f_nom`` (N) the normal force the columns ``ux`` are per: they act
    scaled by the instantaneous normal force of the flank in contact over it (the drive flank's for
    ``torque >= 0``, the coast flank's for ``torque < 0``; zero in flight), solved with the contact
    (:func:`_scaled`); None (the linear coast) takes ``ux`` as given. Returns ``(z_new, extra_new,
    StepResult)``; the inputs are not modified. Sub-step end 0 is the step start: there the inputs ``a``, ``b`` follow from
    the state alone (the truncated modes' residual compliance is instantaneous), so the state
    carries no forces. The step runs on :func:`step_matrices`: the state enters the
    approaches once, the contact solves run on scalars, the new state is one product.
    """
    sm = step_matrices(ss, mi, gx, rx)
    m = ss.m
    n_in = sm.gamma_in.shape[0]
    contact, loss_time, impacts = (float(v) for v in extra)
    W = np.zeros((m + 1, n_in))
    W[:, 2] = torque if mode == NONLINEAR else 0.0
    base = (sm.P.reshape(2 * (m + 1), -1) @ z + sm.Q.reshape(2 * (m + 1), -1) @ W.ravel()).reshape(m + 1, 2)
    Qab = sm.Q[:, :, :, :2]  # (m + 1, 2, m + 1, 2): the approaches' response to the unknowns
    Qx = sm.Q[:, :, :, 3:]  # (m + 1, 2, m + 1, n_x): to the further columns
    ec = np.zeros(m + 1) if e_c is None else e_c
    ab = np.zeros((m + 1, 2))
    coast = torque < 0.0
    guess = None
    f_d = f_c = 0.0
    for j in range(m + 1):
        D = base[j] + (Qab[j, :, :j].reshape(2, -1) @ ab[:j].ravel() if j else 0.0)
        if ux.size:
            D = D + (Qx[j, :, :j].reshape(2, -1) @ W[:j, 3:].ravel() if j else 0.0)
            D, S = _scaled(D, Qab[j, :, j], Qx[j, :, j] @ ux[:, j], f_nom, coast, mi.k_n)
        else:
            S = Qab[j, :, j]
        la, lb = _laws(mi, mode, float(angles[j]), float(ec[j]))
        delta, a, b, _ = solve_contact(la, lb, D, S, guess)
        guess = delta
        ab[j] = a, b
        if ux.size:
            W[j, 3:] = ux[:, j] * column_scale(mi, delta, a, b, f_nom, coast)
        f_c = -b
        if mode == NONLINEAR:
            f_d = mi.k_n * delta[0] - a
            if j:  # the step start is the previous step's end, counted there
                new = 1.0 if f_d > 0.0 else (-1.0 if f_c > 0.0 else 0.0)
                if new == 0.0:
                    loss_time += ss.tau
                elif contact == 0.0:
                    impacts += 1.0
                contact = new
    W[:, :2] = ab
    z_new = sm.Z @ np.concatenate((z, W.ravel()))
    f = W[m] @ sm.gamma_in
    return z_new, np.array([contact, loss_time, impacts]), StepResult(f=f, delta=delta, forces=(f_d, f_c))


def static_state(mi: MeshInput, omega: np.ndarray, torque: float, angle: float, u0: np.ndarray, gx: np.ndarray,
                 rx: np.ndarray, mode: str, e_c: float = 0.0, f_nom: float | None = None):
    """Quasi-static modal displacement ``eta`` (n,), ``[a, b]`` and the approaches under the held torque at ``angle``.

    The static modal sum ``eta = phi^T g / w^2`` with the same laws as :func:`advance`
    (``u0`` (n_x,) the further columns at ``angle``). With the nonlinear mesh the open mesh
    leaves the rotor free to turn (the static compliance along V is then exactly ``1 / k_n``),
    so the static problem is solved from the loaded flank's side (Newton walks down the
    convex law from there, as in the load-sharing solve); at zero torque the drive flanks
    just touch, unloaded. ``f_nom`` as in :func:`advance`: the columns scale with the flank's force.
    """
    T = torque if mode == NONLINEAR else 0.0
    coast = torque < 0.0
    inv_w2 = 1.0 / omega**2
    fk = mi.gamma[2] * T
    fx = u0 @ gx if u0.size else np.zeros_like(fk)
    qx = mi.v @ (fx * inv_w2) + (rx @ u0 if u0.size else 0.0)
    D = mi.v @ (fk * inv_w2) + mi.r[:, 2] * T
    S = (mi.v * inv_w2) @ mi.gamma[:2].T + mi.r[:, :2]
    la, lb = _laws(mi, mode, angle, e_c)
    guess = None
    if mode == NONLINEAR:
        law, cb = mi.law, mi.cos_beta_b
        p, _ = law.position(angle)
        rows = [p, (p + 1) % law.drive.n_pos]
        flank = law.drive if T >= 0.0 else law.coast
        if T == 0.0:  # the drive flanks touch: any approach up to the first touch carries nothing
            d = cb * float(min(flank.eps[r, 0] for r in rows))
            a = mi.k_n * d
            s = 0.0 if f_nom is not None else 1.0  # no flank force: no columns
            f = fk + s * fx + a * mi.gamma[0]
            rx1 = float(rx[1] @ u0) if u0.size else 0.0
            delta = (d, float(mi.v[1] @ (f * inv_w2) + mi.r[1, 0] * a + D[1] + s * rx1))
            return f * inv_w2, np.array([a, 0.0]), delta
        # right of the root: with every contact loaded P(x) >= k_sum (x - eps_max); the transverse load is
        # cos(beta_b) k_n D_d, the linear spring's force under the same torque (the torque balance)
        k_min = float(min(flank.cum_k[r, -1] for r in rows))
        load = cb * mi.k_n * abs(float(D[0]))  # the torque's share, without the columns
        x0 = float(max(flank.eps[r, -1] for r in rows)) + 1.5 * load / k_min
        if T > 0.0:
            guess = (cb * x0, -cb * x0)
        else:
            guess = (-cb * (x0 + law.backlash_t), cb * (x0 + law.backlash_t))
    D2, S2 = _scaled(D, S, qx, f_nom, coast, mi.k_n)
    delta, a, b, _ = solve_contact(la, lb, D2, S2, guess)
    f = fk + column_scale(mi, delta, a, b, f_nom, coast) * fx + a * mi.gamma[0] + b * mi.gamma[1]
    return f * inv_w2, np.array([a, b]), delta
