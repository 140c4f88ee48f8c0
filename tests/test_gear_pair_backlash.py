"""The nonlinear mesh scheme (reducer_fmu.dynamics.nonlinear_mesh) on a single gear pair with backlash.

Model: two inertias J1 (pinion), J2 (gear) on base radii rb1, rb2, each tied to ground by a
soft torsional spring (so the modal model has no rigid mode), a mesh spring of transverse
stiffness k_t on both flanks with the transverse backlash j_t, proportional damping
``C = alpha M + beta K`` (K with the mean mesh spring, as the FMU's modal model: the mesh
damper stays through contact loss, the ASSUMPTION of nonlinear_mesh) and the motor torque T
on the pinion. With ``u = [rb1, -rb2]`` the transverse approach of the drive flank is
``x_d = u . theta``, the coast flank's ``x_c = -x_d - j_t``, and

    M theta'' + C theta' + Kg theta = T e_1 + (P_c(x_c, phi) - P_d(x_d, phi)) u

with ``P`` the per-slice laws of reducer_fmu.excitation.contact_law (one slice per flank here, the
separation a function of the kinematic pinion angle ``phi = Omega t``, blended linearly
between the table rows). The reference integrates these equations in physical
coordinates with scipy's DOP853 (rtol 1e-12), restarted at every contact change (terminal
events on each slice's ``x - eps``, with the contact set held fixed in between, so the
right-hand side is smooth where the integrator works), at every table-row crossing and at
every torque change. The scheme under test sees the same system only through a modal
result and a structure-like object, as the FMU's dynamic model does.

Tolerances. The scheme integrates each mode exactly for a force linear over a sub-step
``tau`` with the force at the sub-step end solved implicitly from the law. Where the
force is smooth that is second order in ``tau``; a contact change (a kink of the force in
time) inside a sub-step breaks the linear-force assumption, an O(tau^2) impulse error
per event. The measured order is asserted (least-squares >= 1.5 over tau = 8 -> 0.5 us, and
the error falling at every halving) and the error at the finest sub-step is bounded by a stated fraction
of each signal's range (values measured and given in docs/nonlinear.md).
"""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from scipy.optimize import brentq

from reducer_fmu.excitation.contact_law import ContactLaw, FlankLaw
from reducer_fmu.dynamics.nonlinear_mesh import NONLINEAR, advance, mesh_input, static_state, sub_step

J1, J2 = 1.0e-3, 5.0e-3  # kg m^2
RB1, RB2 = 0.020, 0.055  # m
KG1, KG2 = 1000.0, 3600.0  # N m/rad: the low (rigid-like) mode at ~150 Hz
K_T = 2.0e8  # N/m, transverse
BETA_B = 0.35  # rad: a helical pair, so the normal/transverse conversions are exercised
ALPHA, BETA = 40.0, 6.0e-6  # 1/s, s: ~2 % on the low mode, ~4 % on the mesh mode (2.26 kHz)
U = np.array([RB1, -RB2])
Z1 = 23
PERIOD = 2.0 * math.pi / Z1  # one mesh cycle of pinion angle
N_POS = 24  # law rows per period


def pair():
    """(structure-like, modal-like, M, C, Kg, zeta) of the gear pair."""
    cb = math.cos(BETA_B)
    k_n = K_T / cb**2
    V = cb * U
    M = np.diag([J1, J2])
    Kg = np.diag([KG1, KG2])
    K = Kg + k_n * np.outer(V, V)
    C = ALPHA * M + BETA * K
    w2, Phi = eigh(K, M)  # mass-normalised
    omega = np.sqrt(w2)
    zeta = 0.5 * (ALPHA / omega + BETA * omega)
    mesh = SimpleNamespace(V=V, k=k_n, c=BETA * k_n, beta_b=BETA_B, dof_map=lambda: np.array([0, 1]))
    st = SimpleNamespace(mesh=mesh, n_dof=2)
    modal = SimpleNamespace(Phi=Phi, omega2=w2)
    return st, modal, M, C, Kg, omega, zeta


def harmonic_rows(amp: float, k_var: float = 0.0):
    """One slice per flank: separation ``amp (1 - cos)/2`` over the mesh cycle, stiffness ``K_T (1 + k_var sin)``."""
    a = 2.0 * math.pi * np.arange(N_POS) / N_POS
    eps = 0.5 * amp * (1.0 - np.cos(a))
    k = K_T * (1.0 + k_var * np.sin(a))
    return eps[:, None], k[:, None]


def make_law(jt: float, drive, coast) -> ContactLaw:
    return ContactLaw(drive=FlankLaw.from_arrays(*drive), coast=FlankLaw.from_arrays(*coast), backlash_t=jt,
                      d_angle=PERIOD / N_POS, period=PERIOD)


class Scheme:
    """The scheme under test: mesh_input / sub_step / advance on the pair, m sub-steps per step h."""

    def __init__(self, law: ContactLaw):
        st, modal, *_, self.omega, self.zeta = pair()
        self.Phi = modal.Phi
        self.mi = mesh_input(st, modal, np.ones(2, bool), -st.mesh.V, 0, None, None, law)

    def static(self, torque: float):
        eta, _, _ = static_state(self.mi, self.omega, torque, 0.0, np.zeros(0), np.zeros((0, 2)), np.zeros((2, 0)),
                                 NONLINEAR)
        return eta

    def run(self, torque_of, speed: float, h: float, m: int, t_end: float, z0=None, ss=None):
        """Step to ``t_end``; returns dict of arrays at the step ends (row 0: the start)."""
        ss = sub_step(self.omega, self.zeta, self.mi, h, m) if ss is None else ss
        n_steps = int(round(t_end / h))
        z = np.concatenate((self.static(torque_of(0.0)), np.zeros(2))) if z0 is None else z0
        extra = np.array([1.0, 0.0, 0.0])
        ux = np.zeros((0, m + 1))
        gx, rx = np.zeros((0, 2)), np.zeros((2, 0))
        out = {k: [] for k in ("t", "theta", "omega", "f_d", "f_c", "contact", "loss", "impacts")}
        for k in range(n_steps + 1):
            t = k * h
            if k:
                angles = speed * (t - h + (h / m) * np.arange(m + 1))
                z, extra, res = advance(self.mi, ss, z, extra, angles, torque_of(t - h), ux, gx, rx, NONLINEAR)
                fd, fc = res.forces
            else:
                fd = fc = math.nan
            out["t"].append(t)
            out["theta"].append(self.Phi @ z[:2])
            out["omega"].append(self.Phi @ z[2:])
            out["f_d"].append(fd)
            out["f_c"].append(fc)
            out["contact"].append(extra[0])
            out["loss"].append(extra[1])
            out["impacts"].append(extra[2])
        return {k: np.array(v) for k, v in out.items()}


def law_value(eps_k, p, w, x):
    """Independent evaluation of one flank's one-slice law blended between rows p and p + 1 (weight w): P (N)."""
    eps, k = eps_k
    n = eps.shape[0]
    e0, e1 = eps[p % n, 0], eps[(p + 1) % n, 0]
    k0, k1 = k[p % n, 0], k[(p + 1) % n, 0]
    return (1.0 - w) * k0 * max(x - e0, 0.0) + w * k1 * max(x - e1, 0.0)


class Reference:
    """DOP853 on the physical equations (module docstring), restarted at every kink of the force."""

    def __init__(self, jt, drive, coast, speed):
        _, _, self.M, self.C, self.Kg, _, _ = pair()
        self.Minv = np.linalg.inv(self.M)
        self.jt, self.drive, self.coast, self.speed = jt, drive, coast, speed
        self.d_angle = PERIOD / N_POS
        self.events = []  # (time, flank, row, closing)
        self.timeline = []  # (start time, any slice in contact) of every interval between restarts

    def static(self, torque: float):
        """Static equilibrium at phi = 0 (row 0), by bracketing the scalar approach."""
        def resid(x):
            F = law_value(self.drive, 0, 0.0, x) - law_value(self.coast, 0, 0.0, -x - self.jt)
            return x - (RB1 * (torque - RB1 * F) / KG1 - RB2 * RB2 * F / KG2)
        x = brentq(resid, -self.jt - 1e-3, 1e-3, xtol=1e-18, rtol=1e-15)
        F = law_value(self.drive, 0, 0.0, x) - law_value(self.coast, 0, 0.0, -x - self.jt)
        return np.array([(torque - RB1 * F) / KG1, RB2 * F / KG2])

    def _eps(self, law, p):
        n = law[0].shape[0]
        return law[0][p % n, 0], law[0][(p + 1) % n, 0], law[1][p % n, 0], law[1][(p + 1) % n, 0]

    def run(self, torque_of, t_out, breaks=()):
        """States at the times ``t_out`` (sorted, from 0) and the contact forces there."""
        t_end = float(t_out[-1])
        rows = np.arange(1, int(self.speed * t_end / self.d_angle) + 2) * self.d_angle / self.speed
        knots = np.unique(np.concatenate(([0.0], rows[rows < t_end], np.asarray(breaks, float), t_out)))
        knots = knots[knots <= t_end]
        y = np.concatenate((self.static(torque_of(0.0)), np.zeros(2)))
        out = [y.copy()]
        for t0, t1 in zip(knots[:-1], knots[1:]):
            y = self._segment(t0, t1, y, torque_of(t0))
            out.append(y.copy())
        states = np.array(out)
        idx = np.searchsorted(knots, t_out)
        states = states[idx]
        forces = np.array([self.forces(t, s) for t, s in zip(t_out, states)])
        return states, forces

    def forces(self, t, y):
        p, w = self._pos(t)
        x = U @ y[:2]
        return law_value(self.drive, p, w, x), law_value(self.coast, p, w, -x - self.jt)

    def _pos(self, t):
        a = self.speed * t / self.d_angle
        p = int(math.floor(a + 1e-12))
        return p, max(a - p, 0.0)

    def _segment(self, t0, t1, y, T):
        """Integrate one row interval/torque hold from t0 to t1, restarting at each contact change."""
        p, _ = self._pos(0.5 * (t0 + t1))
        ed0, ed1, kd0, kd1 = self._eps(self.drive, p)
        ec0, ec1, kc0, kc1 = self._eps(self.coast, p)
        eps = np.array([ed0, ed1, ec0, ec1])
        kk = np.array([kd0, kd1, kc0, kc1])
        sign = np.array([1.0, 1.0, -1.0, -1.0])  # x of each slice = sign * x_d - (jt for the coast)
        shift = np.array([0.0, 0.0, self.jt, self.jt])
        g = sign * (U @ y[:2]) - shift - eps
        active = (g > 0.0) | ((g == 0.0) & (sign * (U @ y[2:]) > 0.0))
        t = t0
        while t < t1:
            # in contact: an event when the slice opens; not: when it closes. After an event the
            # slice's state flips (not re-read from the sign of x - eps, which is ~0 there)

            def rhs(tt, s, active=active):
                a = self.speed * tt / self.d_angle - p
                wts = np.array([1.0 - a, a, 1.0 - a, a])
                xs = sign * (U @ s[:2]) - shift - eps
                P = np.where(active, wts * kk * xs, 0.0)
                F = (P[2] + P[3]) - (P[0] + P[1])
                acc = self.Minv @ (T * np.array([1.0, 0.0]) - self.C @ s[2:] - self.Kg @ s[:2] + F * U)
                return np.concatenate((s[2:], acc))

            self.timeline.append((t, bool(active.any())))
            evs = []
            for i in range(4):
                def ev(tt, s, i=i):
                    return sign[i] * (U @ s[:2]) - shift[i] - eps[i]
                ev.terminal = True
                ev.direction = -1.0 if active[i] else 1.0
                evs.append(ev)
            sol = solve_ivp(rhs, (t, t1), y, method="DOP853", rtol=1e-12, atol=[1e-16, 1e-16, 1e-13, 1e-13],
                            events=evs)
            if sol.status == 1:
                te = min(ts[0] for ts in sol.t_events if len(ts))
                i = next(j for j, ts in enumerate(sol.t_events) if len(ts) and ts[0] == te)
                y = sol.y_events[i][0]
                self.events.append((te, "drive" if i < 2 else "coast", p + i % 2, not active[i]))
                active = active.copy()
                active[i] = not active[i]
                t = te
            else:
                y = sol.y[:, -1]
                t = t1
        return y


def reversal_case():
    """Torque +5 N.m, at 1 ms reversed to -5 N.m: drive-flank loss, flight across 40 um, coast impact(s)."""
    drive = harmonic_rows(0.3e-6, 0.2)
    coast = harmonic_rows(0.2e-6, -0.1)
    return dict(jt=40e-6, drive=drive, coast=coast, speed=2.0 * math.pi * 1500.0 / Z1,
                torque_of=lambda t: 5.0 if t < 1.0e-3 - 1e-12 else -5.0, t_end=4.0e-3)


def rattle_case():
    """Light load (2 N.m), a 4 um separation harmonic at 1530 Hz mesh frequency (table-row times never on a sub-step end), 2 um backlash: rattle on both flanks."""
    drive = harmonic_rows(4.0e-6)
    coast = harmonic_rows(4.0e-6)
    return dict(jt=2e-6, drive=drive, coast=coast, speed=2.0 * math.pi * 1530.0 / Z1,
                torque_of=lambda t: 2.0, t_end=3.0e-3)


_REF_CACHE = {}


def reference(name, case, t_out):
    """The reference run of a case on the grid ``t_out`` (cached per process): the Reference with
    ``states`` (len(t_out), 4) and transverse ``forces`` (len(t_out), 2) set."""
    key = (name, len(t_out))
    if key not in _REF_CACHE:
        ref = Reference(case["jt"], case["drive"], case["coast"], case["speed"])
        ref.states, ref.forces = ref.run(case["torque_of"], t_out, breaks=[1.0e-3])
        _REF_CACHE[key] = ref
    return _REF_CACHE[key]


def errors(run, states, forces):
    """Max errors over time relative to the reference signal's range: theta, theta' (each DOF), the
    approach x and its rate, and each flank's normal contact force (relative to the range of the signed
    mesh force drive - coast: a grazing touch of one flank carries a tiny range of its own)."""
    fr = forces / math.cos(BETA_B)  # normal forces
    f_range = float(np.ptp(fr[:, 0] - fr[:, 1]))  # of the signed mesh force (drive - coast)
    e_th = np.max(np.abs(run["theta"] - states[:, :2]), axis=0) / np.ptp(states[:, :2], axis=0)
    e_om = np.max(np.abs(run["omega"] - states[:, 2:]), axis=0) / np.ptp(states[:, 2:], axis=0)
    e_x = np.max(np.abs(run["theta"] @ U - states[:, :2] @ U)) / np.ptp(states[:, :2] @ U)
    e_xd = np.max(np.abs(run["omega"] @ U - states[:, 2:] @ U)) / np.ptp(states[:, 2:] @ U)
    e_fd = np.max(np.abs(run["f_d"][1:] - fr[1:, 0])) / f_range
    e_fc = np.max(np.abs(run["f_c"][1:] - fr[1:, 1])) / f_range
    return dict(theta=float(e_th.max()), omega=float(e_om.max()), x=e_x, xdot=e_xd, f_drive=e_fd, f_coast=e_fc)


H = 8.0e-6  # communication step of the comparison; the sub-step is H / m
M_LIST = (1, 2, 4, 8, 16)


_CONV_CACHE = {}


def convergence(name, case):
    """``([(tau, errors, run) per m in M_LIST], reference)`` of a case (cached per process)."""
    if name not in _CONV_CACHE:
        sch = Scheme(make_law(case["jt"], case["drive"], case["coast"]))
        t_out = np.arange(int(round(case["t_end"] / H)) + 1) * H
        ref = reference(name, case, t_out)
        table = []
        for m in M_LIST:
            run = sch.run(case["torque_of"], case["speed"], H, m, case["t_end"])
            table.append((H / m, errors(run, ref.states, ref.forces), run))
        _CONV_CACHE[name] = (table, ref)
    return _CONV_CACHE[name]


def test_static_state_is_the_equilibrium():
    """nonlinear_mesh.static_state against the pair's static equilibrium found by bracketing."""
    case = reversal_case()
    law = make_law(case["jt"], case["drive"], case["coast"])
    sch = Scheme(law)
    ref = Reference(case["jt"], case["drive"], case["coast"], case["speed"])
    for T in (5.0, -5.0, 0.0):
        theta = sch.Phi @ sch.static(T)
        want = ref.static(T)
        np.testing.assert_allclose(theta, want, rtol=1e-9, atol=1e-12 * np.abs(want).max() + 1e-18)


@pytest.mark.parametrize("name", ["reversal", "rattle"])
def test_pair_matches_event_driven_reference(name):
    """Displacements, velocities and both contact forces against DOP853 with events, and the order in tau."""
    case = {"reversal": reversal_case, "rattle": rattle_case}[name]()
    table, ref = convergence(name, case)
    # the reference really goes through contact loss and impact on the coast flank
    opened = [e for e in ref.events if not e[3]]
    closed_coast = [e for e in ref.events if e[1] == "coast" and e[3]]
    assert opened and closed_coast, ref.events
    keys = ("theta", "omega", "x", "xdot", "f_drive", "f_coast")
    errs = np.array([[row[1][k] for k in keys] for row in table])  # (n_tau, 4)
    orders = np.log2(errs[:-1] / errs[1:])
    print(name, "tau (us):", [round(t * 1e6, 3) for t, _, _ in table])
    for j, k in enumerate(keys):
        print(f"  {k:8s} errors {np.array2string(errs[:, j], precision=3)} orders {np.array2string(orders[:, j], precision=2)}")
    # the error falls with every halving of the sub-step, and its least-squares order over
    # tau = 8 -> 0.5 us is at least 1.5 (measured 2.0-2.6: the force is continuous through a
    # contact change, only its slope jumps, so a change inside a sub-step costs O(tau^2))
    taus = np.array([t for t, _, _ in table])
    slope = np.polyfit(np.log(taus), np.log(errs), 1)[0]
    print("  least-squares orders", np.array2string(slope, precision=2))
    assert np.all(orders > 0.0), orders
    assert np.all(slope >= 1.5), slope
    # finest sub-step (0.5 us, 1/1300 of the mesh period): within 1e-4 of each signal's range
    assert np.all(errs[-1] < 1e-4), errs[-1]


@pytest.mark.parametrize("name", ["reversal", "rattle"])
def test_contact_counts_match_reference(name):
    """Impacts (re-engagements after a loss) and contact-loss time against the reference's located events."""
    case = {"reversal": reversal_case, "rattle": rattle_case}[name]()
    table, ref = convergence(name, case)
    starts = np.array([t for t, _ in ref.timeline] + [case["t_end"]])
    on = np.array([c for _, c in ref.timeline])
    impacts_ref = int(np.sum(on[1:] & ~on[:-1]))
    loss_ref = float(np.sum(np.diff(starts)[~on]))
    assert impacts_ref >= 2
    tau, _, run = table[-1]
    assert run["impacts"][-1] == impacts_ref
    # the scheme counts the loss on sub-steps: within one sub-step per contact change
    assert abs(run["loss"][-1] - loss_ref) <= 2 * impacts_ref * tau + 1e-12


def cycle_case():
    """Torque +5 -> -5 N.m (1 ms) -> +5 N.m (2.5 ms), 30 um backlash, an angle-independent law (energy is conserved)."""
    flat = (np.zeros((N_POS, 1)), np.full((N_POS, 1), K_T))
    return dict(jt=30e-6, drive=flat, coast=flat, speed=2.0 * math.pi * 1500.0 / Z1,
                torque_of=lambda t: -5.0 if 1.0e-3 - 1e-12 <= t < 2.5e-3 - 1e-12 else 5.0, t_end=4.0e-3)


def potential(flank: FlankLaw, x: float) -> float:
    """Contact potential ``U(x) = int P dx`` (J) of row 0 of a flank's law, by quadrature of the law itself."""
    from scipy.integrate import quad

    e0 = flank.eps[0, 0]
    if x <= e0:
        return 0.0
    return quad(lambda s: flank.row(0, s)[0], e0, x, points=list(flank.eps[0][flank.eps[0] < x]), epsabs=0.0,
                epsrel=1e-12)[0]


def energy_residual(run, law, torque_of, M, C, Kg):
    """``(motor work - dissipation - change of stored energy, motor work |sum|)`` from a run's sub-step ends."""
    t, th, om = run["t"], run["theta"], run["omega"]
    T = np.array([torque_of(tt) for tt in t[:-1]])
    work = np.sum(T * np.diff(th[:, 0]))
    p = np.einsum("ti,ij,tj->t", om, C, om)
    dissipated = np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t))

    def stored(k):
        x = U @ th[k]
        return (0.5 * om[k] @ M @ om[k] + 0.5 * th[k] @ Kg @ th[k] + potential(law.drive, x)
                + potential(law.coast, -x - law.backlash_t))

    return work - dissipated - (stored(-1) - stored(0)), np.sum(np.abs(T * np.diff(th[:, 0])))


ENERGY_TOL = 1e-5


def test_energy_balance_over_a_torque_cycle():
    """Motor work = damping dissipation + change of kinetic + ground-spring + contact energy, from the scheme's output.

    Through two contact losses, flights across the backlash and impacts on both flanks. The
    balance closes to O(tau^2) (the scheme's error and the trapezoid rule of the dissipation);
    Stated tolerance ENERGY_TOL of the motor work (sum of |T dtheta_1|) at tau = 1 us; measured
    3e-8 (1.8e-6 at 2 us: how far the residual falls depends on where the impacts land in their
    sub-steps).
    """
    case = cycle_case()
    law = make_law(case["jt"], case["drive"], case["coast"])
    sch = Scheme(law)
    _, _, M, C, Kg, _, _ = pair()
    res = {}
    for tau in (2e-6, 1e-6):
        run = sch.run(case["torque_of"], case["speed"], tau, 1, case["t_end"])
        assert run["impacts"][-1] >= 2 and run["loss"][-1] > 0.5e-3  # really through the backlash, both ways
        r, w = energy_residual(run, law, case["torque_of"], M, C, Kg)
        res[tau] = r / w
    print("energy residual / motor work:", res)
    assert abs(res[1e-6]) < ENERGY_TOL
    assert abs(res[1e-6]) < 0.5 * abs(res[2e-6])  # it converges


@pytest.mark.parametrize("bug", ["no end-of-sub-step force", "linear mesh spring kept"])
def test_energy_balance_catches_a_planted_bug(bug):
    """The balance above fails for a scheme with a planted bug (so it can fail).

    Measured: the b1 terms dropped (force held from the sub-step start, explicit): 0.19 of the
    motor work; the mean mesh spring left in the modal model (a = -F_d): 7.6e-4. The second is a
    wrong but conservative force, so the balance sees only its energy at the two ends; the
    comparison with the event-driven reference is the test that catches that kind of bug.
    """
    case = cycle_case()
    law = make_law(case["jt"], case["drive"], case["coast"])
    sch = Scheme(law)
    _, _, M, C, Kg, _, _ = pair()
    tau = 1e-6
    ss = sub_step(sch.omega, sch.zeta, sch.mi, tau, 1)
    if bug == "no end-of-sub-step force":  # the b1 terms dropped: the force held from the sub-step start
        ss = replace(ss, b1e=0.0 * ss.b1e, b1v=0.0 * ss.b1v, v_b1e=0.0 * ss.v_b1e, S=sch.mi.r[:, :2].copy())
    else:  # the modal model's mean mesh spring not taken out of the input: a = -F_d
        sch.mi = replace(sch.mi, k_n=0.0)
    run = sch.run(case["torque_of"], case["speed"], tau, 1, case["t_end"], ss=ss)
    r, w = energy_residual(run, law, case["torque_of"], M, C, Kg)
    print(bug, "energy residual / motor work:", r / w)
    assert abs(r / w) > 10 * ENERGY_TOL
