"""The least-squares fit of whole-gear waviness components to measured flank traces.

The plane-wave model of a component is that of :mod:`reducer_fmu.excitation.waviness`:
``(PP/2) sin(kappa (u + sigma z tan(theta)) + phase)``, ``kappa = 2 pi q / (z pbt)``,
``sigma = +1`` for the pinion and ``-1`` for the gear, on the whole-gear coordinate ``u``
of the traces (:mod:`reducer_fmu.excitation.flank_traces`).

Each trace carries its own offset and slope (pitch, profile-slope and helix-slope
deviations: form errors, not waviness, and absent from the STE model); they are fitted
jointly as nuisance parameters, which amounts to detrending every trace and every basis
column linearly per trace. Components are found one at a time: the integer ``q`` with
the largest least-squares reduction of the profile residual (a periodogram over whole
waves per revolution), its angle from the lead traces by a scan of ``tan(theta)``, then
all angles refined jointly (variable projection: the amplitudes are linear). A component
is kept while its amplitude exceeds :data:`SIGNIFICANCE` standard errors. The standard
errors come from the Jacobian of the final fit; the quality figures are R^2 of the
waviness model on the detrended data, the RMS residual and the noise estimate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

from reducer_fmu.model.units import UM
from .flank_traces import FlankFileError, MemberGeometry, Traces, profile_spacing

Q_MAX_PER_TOOTH = 10  # default search: q up to 10 waves per tooth pitch
SIGNIFICANCE = 6.0  # a component is kept while PP / stderr(PP) exceeds this
MAX_ANGLE_DEG = 80.0  # waviness angles searched: |theta| <= this


class _Detrender:
    """Orthogonal projection removing an offset and a slope per trace (the nuisance parameters)."""

    def __init__(self, trace: np.ndarray, position: np.ndarray):
        _, self.trace = np.unique(trace, return_inverse=True)  # traces numbered within this subset
        n = int(self.trace.max()) + 1
        self.n = n
        self.S = scipy.sparse.csr_matrix((np.ones(trace.size), (self.trace, np.arange(trace.size))),
                                         shape=(n, trace.size))
        cnt = np.asarray(self.S.sum(axis=1)).ravel()
        self.x = position - (self.S @ position / cnt)[self.trace]  # centred: offset and slope orthogonal
        self.cnt = cnt
        self.sxx = self.S @ self.x**2

    def __call__(self, a: np.ndarray) -> np.ndarray:
        """Detrend the columns of ``a`` (n_points,) or (n_points, k) per trace."""
        a2 = a.reshape(a.shape[0], -1)
        mean = (self.S @ a2) / self.cnt[:, None]
        slope = np.divide(self.S @ (self.x[:, None] * a2), self.sxx[:, None],
                          out=np.zeros((self.n, a2.shape[1])), where=self.sxx[:, None] > 0)
        return (a2 - mean[self.trace] - self.x[:, None] * slope[self.trace]).reshape(a.shape)


def _pair_sums(B: np.ndarray) -> tuple:
    """The columns (cos_j, sin_j) of ``B`` (n, 2k) and their sums of squares and products."""
    k = B.shape[1] // 2
    c, s = B[:, :k], B[:, k:]
    return c, s, (c * c).sum(0), (s * s).sum(0), (c * s).sum(0)


def _best_single(B: np.ndarray, y: np.ndarray, sums: tuple | None = None) -> np.ndarray:
    """Least-squares reduction of ``y @ y`` by each pair of columns (cos_j, sin_j) of ``B`` (n, 2k).

    ``sums``: :func:`_pair_sums` of ``B``, when kept from an earlier call (then ``B`` is unused)."""
    c, s, cc, ss, cs = _pair_sums(B) if sums is None else sums
    k = cc.size
    cy, sy = c.T @ y, s.T @ y
    det = cc * ss - cs * cs
    ok = det > 1e-30 * np.maximum(cc * ss, 1e-300)
    a = np.divide(ss * cy - cs * sy, det, out=np.zeros(k), where=ok)
    b = np.divide(cc * sy - cs * cy, det, out=np.zeros(k), where=ok)
    return a * cy + b * sy


def _basis(u, z, q, t, geo: MemberGeometry):
    """cos and sin columns of plane waves q (k,) at angles tan(theta) = t (k,): (n, 2k)."""
    kappa = 2.0 * math.pi * np.asarray(q, dtype=float) / geo.circumference
    arg = kappa[None, :] * (u[:, None] + geo.sigma * z[:, None] * np.asarray(t, dtype=float)[None, :])
    return np.concatenate([np.cos(arg), np.sin(arg)], axis=1)


def _lstsq(B, y):
    # normal equations: a handful of nearly orthogonal sinusoid columns over thousands of points
    coef, *_ = np.linalg.lstsq(B.T @ B, B.T @ y, rcond=None)
    return coef, y - B @ coef


def _periodogram(u, y, detrend, q_max, geo, blocks=None):
    """Least-squares reduction of ``sum y^2`` by one plane wave of each q = 0..q_max (profile points).

    Returns ``(reduction, blocks)``: ``blocks`` are the detrended basis columns and their sums,
    which depend on the points only; pass them back for another ``y`` on the same points (each
    component's search repeats the periodogram on the residual)."""
    if blocks is None:
        blocks = []
        for q0 in range(1, q_max + 1, 128):  # blocks of q keep the basis matrix small
            qs = np.arange(q0, min(q0 + 128, q_max + 1))
            B = detrend(_basis(u, np.zeros_like(u), qs, np.zeros(qs.size), geo))
            blocks.append((qs, _pair_sums(B)))
    reduction = np.zeros(q_max + 1)
    for qs, sums in blocks:
        reduction[qs] = _best_single(None, y, sums)
    return reduction, blocks


def _angle_scan(u, z, y, q, detrend, geo):
    """tan(theta) of a new component q that best explains ``y`` on the lead points.

    A wave q runs along a lead trace at ``kappa tan(theta)`` rad/m; its least-squares peak
    in ``t = tan(theta)`` is ``2 pi / (kappa b)`` wide, so ``t`` is scanned uniformly at a
    quarter of that (|theta| <= :data:`MAX_ANGLE_DEG`); the joint fit refines it.
    """
    kappa = 2.0 * math.pi * q / geo.circumference
    step = 0.25 * 2.0 * math.pi / (kappa * geo.b)
    t_max = math.tan(math.radians(MAX_ANGLE_DEG))
    t = np.linspace(-t_max, t_max, int(math.ceil(2 * t_max / step)) + 1)
    red = np.concatenate([_best_single(detrend(_basis(u, z, np.full(tb.size, q), tb, geo)), y)
                          for tb in np.array_split(t, max(1, t.size // 128))])
    return float(t[int(np.argmax(red))])


@dataclass(frozen=True)
class FittedComponent:
    """One fitted waviness component, with the attribute names of a model component (SI).

    ``pp`` (m), ``waves_per_rev`` q, ``theta`` (rad), ``phase`` (rad) as in
    :func:`reducer_fmu.excitation.waviness.waviness`; ``*_stderr`` their standard errors; ``kind``
    ``"tooth-periodic"`` (q a multiple of z) or ``"ghost"``.
    """

    pp: float
    waves_per_rev: int
    theta: float
    phase: float
    pp_stderr: float
    theta_stderr: float
    phase_stderr: float
    kind: str


@dataclass(frozen=True)
class FlankFit:
    """Result of :func:`fit_waviness`: components and fit quality (SI)."""

    path: str
    member: int
    components: tuple
    r2: float  # share of the detrended variance the components explain
    rms_residual: float  # m
    noise_estimate: float  # m, residual standard deviation (dof-corrected)
    n_points: int
    n_traces: int
    teeth_measured: tuple
    teeth_missing: tuple
    periodogram: np.ndarray  # first search: reduction of the profile sum of squares per q (m^2)

    def to_dict(self) -> dict:
        """Plain numbers in the file units of the model (um, deg), for reports and JSON."""
        return {
            "file": self.path, "member": "pinion" if self.member == 1 else "gear",
            "components": [{
                "pp_um": c.pp / UM, "pp_stderr_um": c.pp_stderr / UM, "waves_per_rev": c.waves_per_rev,
                "angle_deg": math.degrees(c.theta), "angle_stderr_deg": math.degrees(c.theta_stderr),
                "phase_deg": math.degrees(c.phase), "phase_stderr_deg": math.degrees(c.phase_stderr),
                "kind": c.kind} for c in self.components],
            "r2": self.r2, "rms_residual_um": self.rms_residual / UM, "noise_estimate_um": self.noise_estimate / UM,
            "n_points": self.n_points, "n_traces": self.n_traces, "teeth_measured": list(self.teeth_measured),
            "teeth_missing": list(self.teeth_missing),
            "definitions": {
                "r2": "1 - SS(residual) / SS(data), both after removing an offset and a slope per trace",
                "stderr": "standard errors from the Jacobian of the least-squares fit, noise_estimate as sigma",
                "eps": "waviness = material missing = -deviation; plane waves (PP/2) sin(kappa (u + sigma z tan"
                       " theta) + phase), kappa = 2 pi q / (z pbt), u = tooth pbt + roll length"}}


def _solve(tr: Traces, detrend, y, qs, ts):
    """Amplitudes (linear) for fixed q, tan(theta): coefficients and residual."""
    B = detrend(_basis(tr.u, tr.z, qs, ts, tr.geometry))
    return _lstsq(B, y)


def _refine(tr, detrend, y, qs, ts):
    """Joint least-squares refinement of every tan(theta) (variable projection)."""
    if not qs:
        return ts

    def resid(t):
        return _solve(tr, detrend, y, qs, t)[1] / UM

    sol = scipy.optimize.least_squares(resid, np.asarray(ts, dtype=float), method="lm", xtol=1e-12, ftol=1e-12)
    return list(sol.x)


def _uncertainties(tr, detrend, y, qs, ts, coef, sigma):
    """Standard errors of (PP, theta, phase) of each component from the full Jacobian."""
    k = len(qs)
    geo = tr.geometry
    B = detrend(_basis(tr.u, tr.z, qs, ts, geo))
    kappa = 2.0 * math.pi * np.asarray(qs, dtype=float) / geo.circumference
    arg = kappa[None, :] * (tr.u[:, None] + geo.sigma * tr.z[:, None] * np.asarray(ts)[None, :])
    c, s = coef[:k], coef[k:]
    # d model / d t_j = (-c sin + s cos) * kappa sigma z
    dT = (-c[None, :] * np.sin(arg) + s[None, :] * np.cos(arg)) * (kappa[None, :] * geo.sigma * tr.z[:, None])
    J = np.concatenate([B, detrend(dT)], axis=1)
    cov = sigma**2 * np.linalg.pinv(J.T @ J)
    out = []
    for j in range(k):
        cj, sj, tj = c[j], s[j], ts[j]
        a = math.hypot(cj, sj)
        idx = [j, k + j, 2 * k + j]
        C = cov[np.ix_(idx, idx)]
        g_pp = np.array([2 * cj / a, 2 * sj / a, 0.0])  # PP = 2 sqrt(c^2 + s^2)
        g_ph = np.array([sj / a**2, -cj / a**2, 0.0])  # phase = atan2(c, s)
        g_th = np.array([0.0, 0.0, 1.0 / (1.0 + tj**2)])  # theta = atan(t)
        out.append(tuple(math.sqrt(max(float(gv @ C @ gv), 0.0)) for gv in (g_pp, g_th, g_ph)))
    return out



def fit_waviness(tr: Traces, max_components: int = 6, q_max: int | None = None) -> FlankFit:
    """Fit the sinusoidal components of the whole-gear waviness to measured traces.

    Parameters
    ----------
    tr : Traces
        From :func:`read_traces`.
    max_components : int
        Most components to fit (fewer when a further one is not significant).
    q_max : int, optional
        Largest waves per revolution searched (default: :data:`Q_MAX_PER_TOOTH` z,
        bounded by the profile sampling's Nyquist limit).

    Returns
    -------
    FlankFit
        Components sorted by amplitude, and the quality figures (module docstring).
    """
    geo = tr.geometry
    detrend = _Detrender(tr.trace, tr.position)
    y = detrend(tr.eps)
    prof = tr.kind == 0
    lead = tr.kind == 1
    if not prof.any() or not lead.any():
        raise FlankFileError(f"{tr.path}: the fit needs profile and lead traces (angles come from the leads); "
                             f"got {int(prof.sum())} profile and {int(lead.sum())} lead points")
    nyquist = int(geo.circumference / (2.0 * profile_spacing(tr)))
    q_max = min(q_max or Q_MAX_PER_TOOTH * geo.z_teeth, max(nyquist, 1))
    det_prof = _Detrender(tr.trace[prof], tr.position[prof])
    det_lead = _Detrender(tr.trace[lead], tr.position[lead])
    qs, ts = [], []
    coef, res = np.zeros(0), y.copy()
    first_periodogram = None
    kept = None
    blocks = None
    for _ in range(max_components):
        red, blocks = _periodogram(tr.u[prof], res[prof], det_prof, q_max, geo, blocks)
        red[qs] = 0.0
        if first_periodogram is None:
            first_periodogram = red.copy()
        q = int(np.argmax(red))
        if red[q] <= 0.0:
            break
        t = _angle_scan(tr.u[lead], tr.z[lead], res[lead], q, det_lead, geo)
        trial_q, trial_t = qs + [q], _refine(tr, detrend, y, qs + [q], ts + [t])
        trial_coef, trial_res = _solve(tr, detrend, y, trial_q, trial_t)
        dof = max(len(y) - 2 * detrend.n - 3 * len(trial_q), 1)
        sigma = math.sqrt(float(trial_res @ trial_res) / dof)
        errs = _uncertainties(tr, detrend, y, trial_q, trial_t, trial_coef, sigma)
        k = len(trial_q)
        pp_new = 2.0 * math.hypot(trial_coef[k - 1], trial_coef[2 * k - 1])
        if not pp_new > SIGNIFICANCE * errs[-1][0]:
            break
        qs, ts, coef, res = trial_q, trial_t, trial_coef, trial_res
        kept = (sigma, errs)
    k = len(qs)
    ss = float(y @ y)
    dof = max(len(y) - 2 * detrend.n - 3 * k, 1)
    sigma, errs = kept if kept is not None else (math.sqrt(ss / dof), [])
    comps = []
    for j in range(k):
        c, s = coef[j], coef[k + j]
        theta = math.atan(ts[j])
        comps.append(FittedComponent(
            pp=2.0 * math.hypot(c, s), waves_per_rev=int(qs[j]), theta=theta, phase=math.atan2(c, s),
            pp_stderr=errs[j][0], theta_stderr=errs[j][1], phase_stderr=errs[j][2],
            kind="tooth-periodic" if qs[j] % geo.z_teeth == 0 else "ghost"))
    comps.sort(key=lambda c: -c.pp)
    return FlankFit(path=tr.path, member=geo.member, components=tuple(comps),
                    r2=1.0 - float(res @ res) / ss if ss > 0 else 0.0,
                    rms_residual=math.sqrt(float(res @ res) / len(res)), noise_estimate=sigma,
                    n_points=len(y), n_traces=detrend.n, teeth_measured=tr.teeth_measured,
                    teeth_missing=tr.teeth_missing,
                    periodogram=first_periodogram if first_periodogram is not None else np.zeros(1))


def fitted_values(tr: Traces, fit: FlankFit) -> tuple[np.ndarray, np.ndarray]:
    """The data and the fitted components at every point, both detrended per trace (m)."""
    detrend = _Detrender(tr.trace, tr.position)
    y = detrend(tr.eps)
    qs = [c.waves_per_rev for c in fit.components]
    if not qs:
        return y, np.zeros_like(y)
    return y, y - _solve(tr, detrend, y, qs, [math.tan(c.theta) for c in fit.components])[1]
