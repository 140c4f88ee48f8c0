"""Measured flanks: metrology traces -> whole-gear waviness map -> fitted sinusoidal components.

Gear measuring machines export, for every measured tooth and flank, a profile trace
(deviation along the roll length at one face position) and a lead trace (deviation
across the face width at one roll length). This module reads such traces from one
documented CSV layout (docs/excitation.md, README), unwraps all teeth into the
whole-gear coordinate of the waviness model (method.md eqs. 4-7) and fits the
sinusoidal components of the waviness by least squares.

CSV layout (one row per measured point; blank lines and lines starting with ``#`` are
skipped; header names, any order, extra columns ignored):

===============  ==========================================================================
column           meaning
===============  ==========================================================================
``tooth``        tooth number 1..z, counted in the order the teeth enter the mesh
``flank``        ``left`` or ``right``; the model says which is the drive flank
``trace``        ``profile`` or ``lead``
``position_mm``  profile: roll length from the base-circle tangent point (``rho = rb x roll
                 angle``; from a diameter d: ``rho = sqrt((d/2)^2 - rb^2)``);
                 lead: face position from the face end that enters contact first (0..b)
``deviation_um`` deviation from the nominal flank, positive = material added (ISO 1328)
``at_mm``        optional: the trace's other coordinate (face position of a profile trace,
                 roll length of a lead trace); default mid face / mid active profile
===============  ==========================================================================

Conventions. The waviness ``eps`` of the model is material *missing* (eq. 23), so
``eps = -deviation``. A point of tooth ``t`` (0-based) at roll length ``rho`` and face
position ``z`` has the whole-gear coordinate ``u = t pbt + rho`` (the study's unwrapping
of all teeth into one closed curve: the profile traces of consecutive teeth follow each
other around the base circle of length ``z pbt``, eq. 4's helix twist being absorbed in
the roll length measured on each section). The plane-wave model of a component is that
of :mod:`reducer_fmu.excitation.waviness`: ``(PP/2) sin(kappa (u + sigma z tan(theta)) + phase)``,
``kappa = 2 pi q / (z pbt)``, ``sigma = +1`` for the pinion and ``-1`` for the gear.

Fit. Each trace carries its own offset and slope (pitch, profile-slope and helix-slope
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

import functools
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.sparse

from reducer_fmu.model.csv_data import data_rows
from .geometry import PairGeometry

MM = 1e-3
UM = 1e-6
REQUIRED_COLUMNS = ("tooth", "flank", "trace", "position_mm", "deviation_um")
FLANKS = ("left", "right")
TRACES = ("profile", "lead")
Q_MAX_PER_TOOTH = 10  # default search: q up to 10 waves per tooth pitch
SIGNIFICANCE = 6.0  # a component is kept while PP / stderr(PP) exceeds this
MAX_ANGLE_DEG = 80.0  # waviness angles searched: |theta| <= this


class FlankFileError(ValueError):
    """A measured-flank CSV is malformed; the message names the file and the line."""


@dataclass(frozen=True)
class MemberGeometry:
    """What the traces of one member need: tooth count, base pitch, face width, roll range (m)."""

    member: int
    z_teeth: int
    pbt: float
    b: float
    rho_min: float  # start of the active profile (roll length), m
    rho_max: float  # end of the active profile, m
    rho_tip: float  # roll length of the tip circle, m

    @property
    def sigma(self) -> int:
        """Sign of the helix term of the plane-wave model (+1 pinion, -1 gear)."""
        return 1 if self.member == 1 else -1

    @property
    def circumference(self) -> float:
        """Length of the whole-gear coordinate u, ``z pbt`` (m)."""
        return self.z_teeth * self.pbt


def member_geometry(g: PairGeometry, member: int) -> MemberGeometry:
    """:class:`MemberGeometry` of member 1 (pinion) or 2 (gear) of pair ``g``."""
    t = math.tan(g.alpha_wt)
    if member == 1:
        lo, hi = g.rb1 * t + g.s_start, g.rb1 * t + g.s_end
        return MemberGeometry(1, g.z1, g.pbt, g.b, lo, hi, math.sqrt(g.ra1**2 - g.rb1**2))
    if member == 2:
        lo, hi = g.rb2 * t - g.s_end, g.rb2 * t - g.s_start
        return MemberGeometry(2, g.z2, g.pbt, g.b, lo, hi, math.sqrt(g.ra2**2 - g.rb2**2))
    raise ValueError(f"member must be 1 (pinion) or 2 (gear), got {member!r}")


@dataclass(frozen=True)
class Traces:
    """The drive-flank points of one member's measured traces (SI, see the module docstring).

    ``tooth`` is 0-based; ``kind`` 0 = profile, 1 = lead; ``trace`` numbers each trace
    (one tooth, one kind) 0..n_traces-1; ``position`` is the coordinate along the trace
    (roll length or face position, m); ``rho``, ``z`` the point's roll length and face
    position; ``eps`` the waviness (m, material missing).
    """

    path: str
    geometry: MemberGeometry
    tooth: np.ndarray
    kind: np.ndarray
    trace: np.ndarray
    position: np.ndarray
    rho: np.ndarray
    z: np.ndarray
    eps: np.ndarray
    other_flank_rows: int

    @property
    def u(self) -> np.ndarray:
        """Whole-gear coordinate ``tooth pbt + rho`` (m): all teeth on one closed curve."""
        return self.tooth * self.geometry.pbt + self.rho

    @property
    def teeth_measured(self) -> tuple:
        return tuple(int(t) + 1 for t in np.unique(self.tooth))

    @property
    def teeth_missing(self) -> tuple:
        have = set(self.teeth_measured)
        return tuple(t for t in range(1, self.geometry.z_teeth + 1) if t not in have)


def _fail(path, line, message):
    raise FlankFileError(f"{path}: line {line}: {message}")


def read_traces(path, geometry: MemberGeometry, drive_flank: str) -> Traces:
    """Read a measured-flank CSV (module docstring) and keep the drive flank's points.

    Raises :class:`FlankFileError` naming the file and the (1-based) line on any defect:
    missing header column, a cell that is not a number or not one of the allowed words,
    a tooth outside 1..z, a position outside the flank, a trace with fewer than 3 points,
    or no drive-flank point at all.
    """
    if drive_flank not in FLANKS:
        raise ValueError(f"drive_flank must be one of {FLANKS}, got {drive_flank!r}")
    path = Path(path)
    header, body, header_line = data_rows(path, "measured-flank file", ",".join(REQUIRED_COLUMNS), FlankFileError)
    col = {}
    for name in REQUIRED_COLUMNS + ("at_mm",):
        if header.count(name) > 1:
            _fail(path, header_line, f"header column {name!r} repeated")
        if name in header:
            col[name] = header.index(name)
        elif name != "at_mm":
            _fail(path, header_line, f"header column {name!r} missing (header is {header}; need "
                                     f"{', '.join(REQUIRED_COLUMNS)}, optionally at_mm)")
    geo = geometry
    mid = {"profile": 0.5 * geo.b, "lead": 0.5 * (geo.rho_min + geo.rho_max)}
    out = {k: [] for k in ("tooth", "kind", "position", "at", "dev")}
    trace_lines: dict = {}
    other = 0
    for lineno, row in body:
        def cell(name):
            j = col[name]
            return row[j].strip() if j < len(row) else ""

        tooth_s = cell("tooth")
        try:
            tooth = int(tooth_s)
        except ValueError:
            _fail(path, lineno, f"column tooth: expected an integer 1..{geo.z_teeth}, got {tooth_s!r}")
        if not 1 <= tooth <= geo.z_teeth:
            _fail(path, lineno, f"column tooth: {tooth} is outside 1..{geo.z_teeth} (teeth of this member)")
        flank = cell("flank").lower()
        if flank not in FLANKS:
            _fail(path, lineno, f"column flank: expected left or right, got {cell('flank')!r}")
        kind = cell("trace").lower()
        if kind not in TRACES:
            _fail(path, lineno, f"column trace: expected profile or lead, got {cell('trace')!r}")
        values = {}
        for name in ("position_mm", "deviation_um") + (("at_mm",) if "at_mm" in col and cell("at_mm") else ()):
            try:
                v = float(cell(name))
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                _fail(path, lineno, f"column {name}: expected a finite number, got {cell(name)!r}")
            values[name] = v
        if flank != drive_flank:
            other += 1
            continue
        pos = values["position_mm"] * MM
        at = values["at_mm"] * MM if "at_mm" in values else mid[kind]
        rho, z = (pos, at) if kind == "profile" else (at, pos)
        tol = 1e-6
        if not 0.0 < rho <= geo.rho_tip * (1 + tol):
            _fail(path, lineno, f"roll length {rho / MM:g} mm is off the flank (0 .. "
                                f"{geo.rho_tip / MM:.4g} mm, the tip's roll length)")
        if not -tol * geo.b <= z <= geo.b * (1 + tol):
            _fail(path, lineno, f"face position {z / MM:g} mm is off the face width (0 .. {geo.b / MM:g} mm)")
        key = (tooth, kind)
        trace_lines.setdefault(key, []).append(lineno)
        out["tooth"].append(tooth - 1)
        out["kind"].append(TRACES.index(kind))
        out["position"].append(pos)
        out["at"].append(at)
        out["dev"].append(values["deviation_um"] * UM)
    if not out["tooth"]:
        raise FlankFileError(f"{path}: no point on the drive flank ({drive_flank}); "
                             f"{other} rows of the other flank")
    for (tooth, kind), where in trace_lines.items():
        if len(where) < 3:
            _fail(path, where[0], f"the {kind} trace of tooth {tooth} has {len(where)} point(s), need >= 3")
    tooth = np.array(out["tooth"], dtype=int)
    kind = np.array(out["kind"], dtype=int)
    keys = tooth * 2 + kind
    _, trace = np.unique(keys, return_inverse=True)
    pos = np.array(out["position"])
    at = np.array(out["at"])
    rho = np.where(kind == 0, pos, at)
    z = np.where(kind == 0, at, pos)
    return Traces(path=str(path), geometry=geo, tooth=tooth, kind=kind, trace=trace, position=pos,
                  rho=rho, z=z, eps=-np.array(out["dev"]), other_flank_rows=other)


# ------------------------------------------------------------------ least squares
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


def _best_single(B: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares reduction of ``y @ y`` by each pair of columns (cos_j, sin_j) of ``B`` (n, 2k)."""
    k = B.shape[1] // 2
    c, s = B[:, :k], B[:, k:]
    cc, ss, cs = (c * c).sum(0), (s * s).sum(0), (c * s).sum(0)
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


def _periodogram(u, y, detrend, q_max, geo):
    """Least-squares reduction of ``sum y^2`` by one plane wave of each q = 0..q_max (profile points)."""
    reduction = np.zeros(q_max + 1)
    for q0 in range(1, q_max + 1, 128):  # blocks of q keep the basis matrix small
        qs = np.arange(q0, min(q0 + 128, q_max + 1))
        B = detrend(_basis(u, np.zeros_like(u), qs, np.zeros(qs.size), geo))
        reduction[qs] = _best_single(B, y)
    return reduction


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


def _spacing(tr: Traces) -> float:
    """Typical distance between the points of a profile trace (m)."""
    prof = tr.kind == 0
    d = np.diff(np.unique(tr.position[prof]))
    return float(np.median(d)) if d.size else tr.geometry.pbt / 100.0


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
    nyquist = int(geo.circumference / (2.0 * _spacing(tr)))
    q_max = min(q_max or Q_MAX_PER_TOOTH * geo.z_teeth, max(nyquist, 1))
    det_prof = _Detrender(tr.trace[prof], tr.position[prof])
    det_lead = _Detrender(tr.trace[lead], tr.position[lead])
    qs, ts = [], []
    coef, res = np.zeros(0), y.copy()
    first_periodogram = None
    kept = None
    for _ in range(max_components):
        red = _periodogram(tr.u[prof], res[prof], det_prof, q_max, geo)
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


# ------------------------------------------------------------------ the measured map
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
    n = max(16, int(round(geo.circumference / _spacing(tr))))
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


# ------------------------------------------------------------------ writing traces
def trace_points(geometry: MemberGeometry, teeth, n_profile: int = 200, n_lead: int = 200,
                 profile_face: float | None = None, lead_roll: float | None = None) -> dict:
    """Where a measuring machine samples one profile and one lead trace per tooth (SI).

    ``teeth`` 1-based; profile over the active profile at ``profile_face`` (default mid
    face), lead over the face width at ``lead_roll`` (default mid active profile).
    Returns arrays ``tooth`` (1-based), ``trace`` ("profile"/"lead"), ``position``,
    ``at``, ``rho``, ``z`` (m), one entry per point.
    """
    geo = geometry
    zf = 0.5 * geo.b if profile_face is None else profile_face
    rl = 0.5 * (geo.rho_min + geo.rho_max) if lead_roll is None else lead_roll
    rho_p = np.linspace(geo.rho_min, geo.rho_max, n_profile)
    z_l = np.linspace(0.0, geo.b, n_lead)
    out = {k: [] for k in ("tooth", "trace", "position", "at", "rho", "z")}
    for t in teeth:
        for kind, pos, at, rho, z in (("profile", rho_p, zf, rho_p, np.full(n_profile, zf)),
                                      ("lead", z_l, rl, np.full(n_lead, rl), z_l)):
            out["tooth"] += [int(t)] * len(pos)
            out["trace"] += [kind] * len(pos)
            out["position"] += list(pos)
            out["at"] += [at] * len(pos)
            out["rho"] += list(rho)
            out["z"] += list(z)
    return {k: np.array(v) for k, v in out.items()}


def write_traces(path, points: dict, deviation, flank: str = "left", header: str = "") -> Path:
    """Write traces in the layout of :func:`read_traces` (``deviation`` in m, material added positive)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines.append(",".join(REQUIRED_COLUMNS + ("at_mm",)))
    for t, kind, pos, at, dev in zip(points["tooth"], points["trace"], points["position"], points["at"],
                                     np.asarray(deviation, dtype=float)):
        lines.append(f"{t},{flank},{kind},{pos / MM:.6f},{dev / UM:.6f},{at / MM:.6f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
