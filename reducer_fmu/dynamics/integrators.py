"""Step-by-step time integrators for decoupled, mass-normalised modal equations.

The forced response is computed in truncated modal coordinates ``q = Phi eta``
(method.md eq. 40). With mass-normalised modes and modal damping each modal
coordinate obeys (eq. 41)::

    eta_i'' + 2 zeta_i w_i eta_i' + w_i**2 eta_i = f_i(t),    f_i = phi_i^T F(t)

where ``w_i`` is the natural circular frequency (rad/s), ``zeta_i`` the modal
damping ratio (-) and ``f_i`` the modal force (N/sqrt(kg) for mass-normalised
``phi``, i.e. units of ``eta`` times s^-2); the mesh force of eq. 42 enters only
through ``f``. Every function here works on all modes at once: ``w``, ``zeta``
and each state row are arrays of shape ``(n_modes,)``; the time step ``h`` (s) is
constant.

Two integrators, both as pure step functions (state in, new state out; no
hidden state) so that an FMU can call them once per communication step and
save, restore or serialise the state as one small float64 array:

* Newmark-beta, average acceleration (gamma = 1/2, beta = 1/4), the scheme
  named in method.md section 7: :func:`newmark_coefficients`,
  :func:`newmark_step`. State ``(3, n_modes)``: rows ``eta, eta', eta''``.
  Unconditionally stable, no numerical damping, and for ``zeta = 0`` and no
  force it conserves ``0.5 (eta'**2 + w**2 eta**2)`` exactly. It is the
  trapezoidal rule, i.e. the bilinear (Tustin) map of the continuous modal
  system: its discrete frequency response at ``Omega`` is the continuous one
  at ``(2/h) tan(Omega h / 2)``, so it has a period error (free vibration)
  ``T_num / T = w h / (2 arctan(w h / 2))`` and a frequency-warping error near
  resonance. At 20 steps per period the warping is +0.83 %: a steady-state
  response at 0.4 x the natural frequency is 0.32 % high, but at a
  ``zeta = 0.02`` resonance the amplitude is 8.4 % low and the phase 0.39 rad
  off; 0.5 % (complex amplitude) there needs ~180 steps per period.
* Exact discrete-time propagation (not in method.md; added because it has no
  period error): :func:`exact_coefficients`, :func:`exact_step`. The 2x2
  modal system is propagated with its closed-form matrix exponential; the
  force is held constant over a step (``hold="zoh"``) or taken linear between
  the step's end values (``hold="foh"``, the interpolation ``scipy.signal.lsim``
  uses). The result is exact, to rounding, for such a force, at any step
  size. State ``(2, n_modes)``: rows ``eta, eta'``. The only error left is
  the hold itself: for a sampled sinusoid FOH is sinc^2(1/N) low at N steps
  per period (0.82 % at N = 20, any frequency ratio, no phase error; 0.5 %
  needs N >= 26); ZOH adds a half-step delay.

:func:`modal_acceleration` gives ``eta''`` from the equation of motion, so both
integrators report accelerations the same way.

Conventions
-----------
* States are C-contiguous float64 arrays; ``state.tobytes()`` and
  ``np.frombuffer(b).reshape(k, n_modes)`` give a bit-exact round trip. A
  tuple of row arrays is accepted as input too (it is copied).
* Step functions never modify their inputs; they return a new array.
* Coefficients are frozen dataclasses of read-only arrays, computed once per
  ``(w, zeta, h)``; they are not part of the state (rebuild them from the
  parameters after a restore).
* Rigid-body modes (``w = 0``; their damping term ``2 zeta w`` is then zero)
  are handled by both integrators: ``eta'' = f``. Negative or non-finite
  ``w`` or ``zeta`` raise ``ValueError``.

Accuracy of the exact coefficients: each entry is computed from whichever
expression has no cancellation: a Taylor series in ``w h`` when
``w h max(1, 2 zeta) < 1`` (includes ``w = 0`` and covers the whole small-step
range), the two-real-exponential form for strongly overdamped modes, and the
trigonometric/hyperbolic form otherwise (including ``zeta = 1`` exactly and
``zeta`` within rounding of 1). Tested against an 80-digit (mpmath) matrix
exponential of the augmented (Van Loan) matrix: < 1e-13 row-wise relative
error over ``zeta`` 0..100 and ``w h`` 1e-5..100.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "NewmarkCoefficients",
    "ExactCoefficients",
    "newmark_coefficients",
    "newmark_step",
    "exact_coefficients",
    "exact_step",
    "modal_acceleration",
]

# Contraction of the per-mode coefficient matrix with the stacked inputs:
# new[i, m] = sum_j matrix[i, j, m] * x[j, m]. One einsum is the cheapest
# numpy expression for this (measured: ~3 us for 80 modes vs ~6 us for the
# equivalent sequence of elementwise multiply/add calls).
_CONTRACT = "ijm,jm->im"

_SERIES_TERMS = 26  # |rho| < 1: last term < 1/25! ~ 6e-26, far below rounding
_PHI2_TERMS = 20  # |z| < 1: last term < 1/21! ~ 2e-20 relative to phi2 ~ 1/2


# --------------------------------------------------------------------------- helpers
def _modal_parameters(w, zeta, h):
    """Validate and broadcast (w, zeta, h) -> float64 arrays (n,), (n,), float."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    if w.ndim != 1:
        raise ValueError(f"w must be a scalar or 1-D array of rad/s, got shape {w.shape}")
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), w.shape).copy()
    h = float(h)
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"time step h must be finite and > 0 s, got {h}")
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ValueError("w (rad/s) must be finite and >= 0 (w = 0: rigid-body mode)")
    if not np.all(np.isfinite(zeta)) or np.any(zeta < 0.0):
        raise ValueError("zeta must be finite and >= 0")
    return w, zeta, h


def _readonly(a):
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _phi1(z):
    """(exp(z) - 1) / z for z != 0 (real)."""
    return np.expm1(z) / z


def _phi2(z):
    """(exp(z) - 1 - z) / z**2 (real), series where the direct form cancels."""
    out = np.empty_like(z)
    small = np.abs(z) < 1.0
    zs = z[small]
    acc = np.zeros_like(zs)
    for k in range(_PHI2_TERMS + 2, 1, -1):  # Horner: P_k = (1 + z P_{k+1}) / k
        acc = (1.0 + zs * acc) / k
    out[small] = acc  # P_2 = sum_{k>=2} z^(k-2) / k!
    zl = z[~small]
    out[~small] = (_phi1(zl) - 1.0) / zl
    return out


def _sdof_functions(w, zeta, h):
    """Free and forced responses of one mass-normalised SDOF after one step.

    Returns ``(y, g, gd, s, r)`` at ``t = h``, arrays like ``w``:

    * ``g`` (s): response to a unit impulse (g(0) = 0, g'(0) = 1); ``gd = g'`` (-),
    * ``y`` (-): free response with y(0) = 1, y'(0) = 0,
    * ``s = int_0^h g`` (s^2): response to a unit step force,
    * ``r = int_0^h s`` (s^3): response to a unit ramp force ``f = t``.

    Then ``expm(A h) = [[y, g], [-w**2 g, gd]]`` for ``A = [[0, 1], [-w**2,
    -2 zeta w]]``, and the hold integrals of the input follow from ``s`` and
    ``r`` (see :func:`exact_coefficients`).
    """
    tau = w * h
    rho = tau * np.maximum(1.0, 2.0 * zeta)
    y, g, gd, s, r = (np.empty_like(w) for _ in range(5))

    # (a) Small step (and rigid-body modes): power series of g in t, written
    # in the dimensionless coefficients c_n = a_n h^(n-1) of g = sum a_n t^n.
    # g'' + 2 zeta w g' + w^2 g = 0 gives
    #   (n+1) n c_{n+1} = -2 zeta tau n c_n - tau^2 c_{n-1},  c_0 = 0, c_1 = 1.
    # All terms shrink like rho^n / n!, so nothing cancels for rho < 1.
    ser = rho < 1.0
    if np.any(ser):
        t, z2 = tau[ser], 2.0 * zeta[ser] * tau[ser]
        c_prev, c = np.zeros_like(t), np.ones_like(t)  # c_0, c_1
        sg, sgd, ss, sr = (np.zeros_like(t) for _ in range(4))
        for n in range(1, _SERIES_TERMS + 1):
            sg += c
            sgd += n * c
            ss += c / (n + 1)
            sr += c / ((n + 1) * (n + 2))
            c_prev, c = c, (-z2 * n * c - t * t * c_prev) / (n * (n + 1))  # c_{n+1}
        g[ser] = h * sg
        gd[ser] = sgd
        s[ser] = h * h * ss
        r[ser] = h**3 * sr
        y[ser] = 1.0 - t * t * ss  # y = 1 - w^2 s, without forming 1 - y

    # (b) Overdamped: two real exponentials, roots l1 (slow) and l2 (fast),
    # l1 l2 = w^2, l1 + l2 = -2 zeta w. Taken where the roots are apart over
    # one step (l1 h - l2 h = 2 k h >= 1/2), so the divided differences
    # (f(l1 h) - f(l2 h)) / (l1 - l2) lose at most ~1 digit; the
    # phi-function forms keep the slow root's integrals exact when l1 h is
    # small (zeta >> 1), where forming s, r from y and g as in (c) would cancel.
    q2 = (zeta - 1.0) * (zeta + 1.0)  # zeta^2 - 1 without cancellation near 1
    over = (~ser) & (q2 > 0.0) & (tau * np.sqrt(np.maximum(q2, 0.0)) >= 0.25)
    if np.any(over):
        wo, zo = w[over], zeta[over]
        q = np.sqrt(q2[over])
        l1 = -wo / (zo + q)  # stable form of -w (zeta - q)
        l2 = -wo * (zo + q)
        dl = 2.0 * wo * q  # l1 - l2
        z1, z2 = l1 * h, l2 * h
        e1, e2 = np.exp(z1), np.exp(z2)
        g[over] = (e1 - e2) / dl
        gd[over] = (l1 * e1 - l2 * e2) / dl
        y[over] = (l1 * e2 - l2 * e1) / dl
        s[over] = h * (_phi1(z1) - _phi1(z2)) / dl
        r[over] = h * h * (_phi2(z1) - _phi2(z2)) / dl

    # (c) Everything else: underdamped, critically damped and mildly
    # overdamped, with S = sin(wd h)/wd (-> h as wd -> 0, computed as a ratio
    # of two small accurate numbers, so zeta near 1 is fine) and the
    # hyperbolic analogue for zeta > 1 (reached only for zeta < 1.16 given
    # k h < 1/4 and rho >= 1). Here w h >= 0.43, so forming s and r from y
    # and g costs at most ~12 zeta / (w h)^3 < 200 ulp.
    rest = ~(ser | over)
    if np.any(rest):
        wr, zr, qr = w[rest], zeta[rest], q2[rest]
        sig = zr * wr
        S, C = np.full_like(wr, h), np.ones_like(wr)  # zeta == 1 exactly
        und = qr < 0.0
        wd = wr[und] * np.sqrt(-qr[und])
        S[und], C[und] = np.sin(wd * h) / wd, np.cos(wd * h)
        ovr = qr > 0.0
        kd = wr[ovr] * np.sqrt(qr[ovr])  # kd h < 1/4 here: cosh, sinh bounded
        S[ovr], C[ovr] = np.sinh(kd * h) / kd, np.cosh(kd * h)
        e = np.exp(-sig * h)
        gr = e * S
        yr = e * (C + sig * S)
        sr_ = (1.0 - yr) / wr**2
        g[rest] = gr
        gd[rest] = e * (C - sig * S)
        y[rest] = yr
        s[rest] = sr_
        r[rest] = (h - gr - 2.0 * sig * sr_) / wr**2  # ramp: r'' + 2 sig r' + w^2 r = t
    return y, g, gd, s, r


# --------------------------------------------------------------------------- Newmark
@dataclass(frozen=True)
class NewmarkCoefficients:
    """Precomputed average-acceleration Newmark step for a set of modes.

    Attributes
    ----------
    w : ndarray (n_modes,)
        Natural circular frequencies, rad/s.
    zeta : ndarray (n_modes,)
        Modal damping ratios, -.
    h : float
        Time step, s.
    matrix : ndarray (3, 4, n_modes)
        ``new[i] = sum_j matrix[i, j] * [eta, eta', eta'', f_next][j]``; rows
        of ``new`` are ``eta, eta', eta''`` at ``t + h``.
    """

    w: np.ndarray
    zeta: np.ndarray
    h: float
    matrix: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.matrix.shape[2]


def newmark_coefficients(w, zeta, h) -> NewmarkCoefficients:
    """Coefficients of the average-acceleration Newmark step (method.md eq. 41).

    Parameters
    ----------
    w : array_like (n_modes,)
        Natural circular frequencies ``w_i`` (rad/s), >= 0 (0: rigid-body mode).
    zeta : array_like, broadcastable to ``w``
        Modal damping ratios (-), >= 0.
    h : float
        Constant time step (s), > 0.

    Returns
    -------
    NewmarkCoefficients

    Notes
    -----
    gamma = 1/2, beta = 1/4, unit modal mass, c = 2 zeta w, k = w**2. With the
    predictors ``u* = u + h v + h**2/4 a`` and ``v* = v + h/2 a``::

        a1 = (f1 - c v* - k u*) / (1 + c h/2 + k h**2/4)
        u1 = u* + h**2/4 a1,    v1 = v* + h/2 a1

    which is linear in ``(u, v, a, f1)``; the step applies that 3x4 map.
    """
    w, zeta, h = _modal_parameters(w, zeta, h)
    c = 2.0 * zeta * w
    k = w * w
    d = 1.0 + 0.5 * c * h + 0.25 * k * h * h
    n = w.size
    m = np.zeros((3, 4, n))
    ra = m[2]
    ra[0] = -k / d
    ra[1] = -(c + k * h) / d
    ra[2] = -(0.5 * c * h + 0.25 * k * h * h) / d
    ra[3] = 1.0 / d
    m[0] = 0.25 * h * h * ra
    m[0, 0] += 1.0
    m[0, 1] += h
    m[0, 2] += 0.25 * h * h
    m[1] = 0.5 * h * ra
    m[1, 1] += 1.0
    m[1, 2] += 0.5 * h
    return NewmarkCoefficients(w=_readonly(w), zeta=_readonly(zeta), h=h, matrix=_readonly(m))


def newmark_step(coeffs: NewmarkCoefficients, state, f_next) -> np.ndarray:
    """Advance the modal state by one Newmark step.

    Parameters
    ----------
    coeffs : NewmarkCoefficients
        From :func:`newmark_coefficients`.
    state : ndarray (3, n_modes)
        Rows ``eta, eta', eta''`` at time ``t`` (a 3-tuple of rows is accepted).
        ``eta''`` must be consistent with the equation of motion; start from
        ``modal_acceleration(w, zeta, (eta0, eta_dot0), f0)``.
    f_next : ndarray (n_modes,)
        Modal force at ``t + h``.

    Returns
    -------
    ndarray (3, n_modes)
        New state at ``t + h`` (a new array; inputs are not modified).
    """
    m = coeffs.matrix
    x = np.empty((4, m.shape[2]))
    x[:3] = state
    x[3] = f_next
    return np.einsum(_CONTRACT, m, x)


# --------------------------------------------------------------------------- exact
@dataclass(frozen=True)
class ExactCoefficients:
    """Precomputed exact (ZOH or FOH) discrete-time propagator for a set of modes.

    Attributes
    ----------
    w, zeta, h
        As for :class:`NewmarkCoefficients` (rad/s, -, s).
    hold : str
        ``"zoh"`` or ``"foh"``.
    matrix : ndarray (2, 3, n_modes) for ZOH, (2, 4, n_modes) for FOH
        ``new[i] = sum_j matrix[i, j] * [eta, eta', f_now(, f_next)][j]``.
    """

    w: np.ndarray
    zeta: np.ndarray
    h: float
    hold: str
    matrix: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.matrix.shape[2]


def exact_coefficients(w, zeta, h, hold: str = "foh") -> ExactCoefficients:
    """Coefficients of the exact discrete-time propagator of eq. 41.

    Parameters
    ----------
    w : array_like (n_modes,)
        Natural circular frequencies (rad/s), >= 0. Rigid-body modes
        (``w = 0``) are handled (double integrator).
    zeta : array_like, broadcastable to ``w``
        Modal damping ratios (-), >= 0; under-, critically and overdamped
        modes are all exact.
    h : float
        Constant time step (s), > 0; any size (no stability or period limit).
    hold : {"foh", "zoh"}
        Force between samples: ``"zoh"`` constant ``f(t) = f_k`` on
        ``[t_k, t_k + h)``; ``"foh"`` linear from ``f_k`` to ``f_{k+1}``
        (as ``scipy.signal.lsim``).

    Returns
    -------
    ExactCoefficients

    Notes
    -----
    With ``x = [eta, eta']``, ``A = [[0, 1], [-w**2, -2 zeta w]]``,
    ``B = [0, 1]`` and ``Phi = expm(A h) = [[y, g], [-w**2 g, gd]]``
    (see ``_sdof_functions``)::

        zoh: x1 = Phi x0 + [s, g] f0
        foh: x1 = Phi x0 + [s - r/h, g - s/h] f0 + [r/h, s/h] f1

    since ``int_0^h expm(A (h - t)) B (t/h) dt = [r, s] / h`` (the ramp
    response and its derivative).
    """
    if hold not in ("zoh", "foh"):
        raise ValueError(f"hold must be 'zoh' or 'foh', got {hold!r}")
    w, zeta, h = _modal_parameters(w, zeta, h)
    y, g, gd, s, r = _sdof_functions(w, zeta, h)
    ncol = 3 if hold == "zoh" else 4
    m = np.zeros((2, ncol, w.size))
    m[0, 0], m[0, 1] = y, g
    m[1, 0], m[1, 1] = -w * w * g, gd
    if hold == "zoh":
        m[0, 2], m[1, 2] = s, g
    else:
        m[0, 2], m[1, 2] = s - r / h, g - s / h
        m[0, 3], m[1, 3] = r / h, s / h
    return ExactCoefficients(
        w=_readonly(w), zeta=_readonly(zeta), h=h, hold=hold, matrix=_readonly(m)
    )


def exact_step(coeffs: ExactCoefficients, state, f_now, f_next=None) -> np.ndarray:
    """Advance the modal state by one exact step.

    Parameters
    ----------
    coeffs : ExactCoefficients
        From :func:`exact_coefficients`.
    state : ndarray (2, n_modes)
        Rows ``eta, eta'`` at time ``t`` (a 2-tuple of rows is accepted).
    f_now, f_next : ndarray (n_modes,)
        Modal force at ``t`` and ``t + h``. ``f_next`` is not used with
        ``hold="zoh"`` (may be None).

    Returns
    -------
    ndarray (2, n_modes)
        New state at ``t + h`` (a new array; inputs are not modified).
    """
    m = coeffs.matrix
    ncol = m.shape[1]
    x = np.empty((ncol, m.shape[2]))
    x[:2] = state
    x[2] = f_now
    if ncol == 4:
        x[3] = f_next
    return np.einsum(_CONTRACT, m, x)


# --------------------------------------------------------------------------- shared
def modal_acceleration(w, zeta, state, f) -> np.ndarray:
    """Modal acceleration from the equation of motion (eq. 41).

    ``eta'' = f - 2 zeta w eta' - w**2 eta``.

    Parameters
    ----------
    w : array_like (n_modes,)
        Natural circular frequencies, rad/s.
    zeta : array_like, broadcastable to ``w``
        Modal damping ratios, -.
    state : array_like (k >= 2, n_modes)
        Rows 0 and 1 are ``eta`` and ``eta'`` (either integrator's state).
    f : array_like (n_modes,)
        Modal force at the state's time.

    Returns
    -------
    ndarray (n_modes,)
        ``eta''``; physical accelerations follow as ``Phi @ eta''`` (eq. 40).
    """
    w = np.asarray(w, dtype=float)
    return np.asarray(f, dtype=float) - 2.0 * np.asarray(zeta) * w * state[1] - w * w * state[0]
