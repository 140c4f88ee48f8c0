"""Model updating: identify stiffness/mass parameters from a table of natural frequencies.

The study gives its model's first 20 natural frequencies but no mode shapes, so the
model's modes are paired with the targets **by order**. With ``f_i(p)`` the model's
i-th natural frequency (rigid modes excluded) and ``f*_i`` the target, the residual
is the relative error scaled by its tolerance,

    r_i(p) = (f_i(p) / f*_i - 1) / tol_i,

``tol_i`` = ``strict_tolerance`` (3 %) for the first ``strict_modes`` (8) and
``tolerance`` (10 %) for the rest ([calibration] of the model file), so that the
strict modes weigh proportionally more. The unknowns are a few physically tied
groups of model-file values (:data:`DEFAULT_PARAMETERS`, :mod:`.model_parameters`; every
key of a group takes the same value, e.g. kxx = kyy of both input bearings), searched in
log10 space within physical bounds:

1. a global stage: a Latin hypercube (scipy.stats.qmc) over the log box,
2. a local stage: :func:`scipy.optimize.least_squares` (trust-region reflective with
   bounds) from the best few distinct hypercube points and from the file's own values,
   each for a short budget, the two best continued to convergence (successive halving),

and the best local optimum is kept. The mean mesh stiffness is computed once (it does
not depend on the parameters) and housing matrices are cached by housing parameters.

Order pairing is what the study's table allows; it makes ``r`` continuous but kinked
where two model modes cross, and it cannot tell a housing mode from a shaft mode of
the same order: a good frequency fit does not prove the mode shapes match.
"""
from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from reducer_fmu.model.schema import Model
from .assembly import housing_matrices, mass_and_stiffness
from .gear_train import seat_positions
from .mesh_stiffness import mean_mesh_stiffness
from .model_parameters import (BEARING_PARAMETERS, Parameter, _bearing_keys, _split_key, apply_parameters,
                               parameter_values)
from .reducer_calibration import REDUCER_PARAMETERS, LinearObjective, identifiability, reducer_parameters

CALIBRATED_MARK = "CALIBRATED by reducer calibrate against the study's modal table"


# The study form's further parameters (file units; the bearings': .model_parameters): the
# housing's Young's-modulus scales 0.2-5 (equivalent beam sections are uncertain by that
# much) and its mass 0.5-2 x nominal; bolted-flange mounts 1e6-1e10 N/m and 1e3-1e8 N m/rad
# per seat. k_rr stands in for the torsional restraint of the driveline (motor rotor, half
# shafts) that the 180-DOF model leaves out; 1e2-1e6 N m/rad.
DEFAULT_PARAMETERS = BEARING_PARAMETERS + (
    Parameter("driveline torsional restraint k_rr",
              _bearing_keys("input", ("k_rr_nm_per_rad",)) + _bearing_keys("output", ("k_rr_nm_per_rad",)),
              1e2, 1e6, "N m/rad"),
    Parameter("housing wall stiffness scale", ("housing.wall_stiffness_scale",), 0.2, 5.0),
    Parameter("housing plate stiffness scale", ("housing.plate_stiffness_scale",), 0.2, 5.0),
    Parameter("housing mass scale", ("housing.mass_scale",), 0.5, 2.0),
    Parameter("mount radial stiffness", ("mounts.translational_stiffness_n_per_m[0]",
                                         "mounts.translational_stiffness_n_per_m[1]"), 1e6, 1e10, "N/m"),
    Parameter("mount axial stiffness", ("mounts.translational_stiffness_n_per_m[2]",), 1e6, 1e10, "N/m"),
    Parameter("mount rotational stiffness", ("mounts.rotational_stiffness_nm_per_rad[0]",
                                             "mounts.rotational_stiffness_nm_per_rad[1]",
                                             "mounts.rotational_stiffness_nm_per_rad[2]"), 1e3, 1e8, "N m/rad"),
)


# ---------------------------------------------------------------------- objective
def elastic_frequencies(model: Model, k_mesh: float, housing=None, n: int | None = None) -> np.ndarray:
    """Natural frequencies (Hz) of the elastic modes (rigid ones dropped), ascending."""
    M, K = mass_and_stiffness(model, k_mesh=k_mesh, housing=housing)
    w2 = scipy.linalg.eigvalsh(K, M)
    w2 = w2[w2 > 1e-10 * w2.max()]
    f = np.sqrt(w2) / (2.0 * math.pi)
    return f if n is None else f[:n]


def paired_frequencies(model: Model, params=None, n: int = 20) -> np.ndarray:
    """The model's frequencies (Hz) as the calibration pairs them with the table (first ``n``)."""
    params = tuple(default_parameters(model) if params is None else params)
    targets = np.asarray(model.calibration.target_frequencies)[:n] / (2.0 * math.pi)
    k_mesh = mean_mesh_stiffness(model)
    if model.structure.form == "reducer":
        obj = LinearObjective(model, params, targets, tolerances(model, targets.size), k_mesh)
        return obj.frequencies(np.log10(parameter_values(model, params)))
    return elastic_frequencies(model, k_mesh, n=n)


def tolerances(model: Model, n: int) -> np.ndarray:
    c = model.calibration
    tol = np.full(n, c.tolerance)
    tol[: min(c.strict_modes, n)] = c.strict_tolerance
    return tol


@dataclass
class Objective:
    """Relative-frequency residuals r(log10 p) of a model (module docstring).

    Call with log10 parameter values; ``evaluations`` counts model solves.
    """

    model: Model
    params: tuple
    targets_hz: np.ndarray
    tol: np.ndarray
    k_mesh: float
    evaluations: int = 0
    _housing_cache: dict = field(default_factory=dict, repr=False)

    def frequencies(self, log_values) -> np.ndarray:
        m = apply_parameters(self.model, self.params, 10.0 ** np.asarray(log_values, dtype=float))
        h = m.housing
        key = (h.source, h.E, h.nu, h.rho, h.wall_outer_diameter, h.wall_inner_diameter,
               h.plate_outer_diameter, h.plate_inner_diameter, h.plate_margin, h.lumped_mass,
               h.wall_stiffness_scale, h.plate_stiffness_scale, h.mass_scale, h.wall_divisions,
               h.stiffness_file, h.mass_file)
        if key not in self._housing_cache:
            if len(self._housing_cache) > 64:
                self._housing_cache.clear()
            self._housing_cache[key] = housing_matrices(m, seat_positions(m))
        self.evaluations += 1
        return elastic_frequencies(m, self.k_mesh, self._housing_cache[key], n=len(self.targets_hz))

    def __call__(self, log_values) -> np.ndarray:
        f = self.frequencies(log_values)
        n = len(self.targets_hz)
        if f.size < n:  # fewer elastic modes than targets: penalise, keep finite
            f = np.concatenate([f, np.full(n - f.size, 10.0 * self.targets_hz.max())])
        return (f / self.targets_hz - 1.0) / self.tol


# ------------------------------------------------------------------------ search
@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    ``values`` (file units) per parameter, the frequencies before/after (Hz), the
    relative errors ``f / f* - 1`` after, the cost ``0.5 sum r^2`` and bookkeeping.
    """

    params: tuple
    values: np.ndarray
    start_values: np.ndarray
    targets_hz: np.ndarray
    start_hz: np.ndarray
    frequencies_hz: np.ndarray
    errors: np.ndarray
    tol: np.ndarray
    cost: float
    evaluations: int
    seconds: float
    at_bounds: tuple
    singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))  # of d r / d log10 p
    intervals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # 95 % (file units)

    @property
    def meets_goal(self) -> bool:
        return bool(np.all(np.abs(self.errors) <= self.tol))

    def key_values(self) -> dict:
        """Every calibrated model-file key and its value (file units)."""
        return {k: float(v) for p, v in zip(self.params, self.values) for k in p.keys}


def _lhs_starts(lo, hi, n, seed):
    sampler = qmc.LatinHypercube(d=lo.size, seed=seed)
    return qmc.scale(sampler.random(n), lo, hi)


def default_parameters(model: Model) -> tuple:
    """The parameter set of the model's form (study: :data:`DEFAULT_PARAMETERS`)."""
    if model.structure is not None and model.structure.form == "reducer":
        return reducer_parameters(model)
    return DEFAULT_PARAMETERS


def calibrate(model: Model, params=None, n_global: int = 64, n_local: int = 6,
              max_nfev: int = 80, seed: int = 0, rounds: int = 3, stop_at_goal: bool = True,
              k_mesh: float | None = None, progress: Callable[[str], None] | None = None) -> CalibrationResult:
    """Identify ``params`` so the model's first natural frequencies match ``[calibration]``.

    Parameters
    ----------
    model : Model
        Full structural model with a ``[calibration]`` table.
    params : sequence of Parameter or None
        None: :func:`default_parameters` of the model's form.
    n_global : int
        Latin-hypercube points per round (0: local search from the file's values only).
    n_local : int
        Local least-squares runs per round from the best distinct hypercube points (the
        first round adds one from the file's values). Each start first gets
        ``max_nfev // 4`` steps; the two best of the round are then continued with up
        to ``max_nfev`` (successive halving).
    max_nfev : int
        Residual evaluations allowed per full local run (each step costs one 180-DOF
        eigensolve plus one per parameter for the finite-difference Jacobian).
    seed : int
        Hypercube seed of the first round; round k uses ``seed + k`` (reproducible).
    rounds : int
        The order-paired objective has many local minima (modes swap order): if a round
        ends without every error inside its tolerance, another round with a fresh
        hypercube is tried, up to ``rounds``. The best solution over all rounds is kept.
    stop_at_goal : bool
        Stop after the first round whose best solution meets every tolerance (default);
        False runs all ``rounds`` and keeps the lowest cost.
    k_mesh : float or None
        Mean mesh stiffness (N/m, transverse); None computes it once.
    progress : callable(str) or None
        Receives one line per stage/run.
    """
    if model.calibration is None:
        raise ValueError(f"{model.source}: calibration needs a [calibration] table")
    # One BLAS thread: every solve is a 180-DOF (study) or small reduced eigenproblem, for
    # which threaded BLAS only adds hand-off and spin-wait (measured 17x more CPU per solve
    # on 2 busy cores, same result to rounding).
    with threadpool_limits(limits=1, user_api="blas"):
        return _calibrate(model, params, n_global, n_local, max_nfev, seed, rounds, stop_at_goal,
                          k_mesh, progress)


def _calibrate(model, params, n_global, n_local, max_nfev, seed, rounds, stop_at_goal, k_mesh,
               progress) -> CalibrationResult:
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    params = tuple(default_parameters(model) if params is None else params)
    targets = np.asarray(model.calibration.target_frequencies) / (2.0 * math.pi)
    tol = tolerances(model, targets.size)
    k_mesh = mean_mesh_stiffness(model) if k_mesh is None else k_mesh
    if model.structure.form == "reducer":
        obj = LinearObjective(model, params, targets, tol, k_mesh)
    else:
        obj = Objective(model, params, targets, tol, k_mesh)
    lo = np.log10([p.lower for p in params])
    hi = np.log10([p.upper for p in params])
    x_file = np.clip(np.log10(parameter_values(model, params)), lo, hi)
    start_hz = obj.frequencies(np.log10(parameter_values(model, params)))

    def local(x0, nfev, label):
        sol = scipy.optimize.least_squares(obj, x0, bounds=(lo, hi), method="trf", x_scale=1.0,
                                           diff_step=1e-3, max_nfev=nfev)
        say(f"{label}: cost {sol.cost:.4g}, max |error| {np.abs(sol.fun * tol).max() * 100:.2f} %, "
            f"{obj.evaluations} solves, {time.perf_counter() - t0:.1f} s")
        return sol

    best = None
    short = max(2, max_nfev // 4)
    for rnd in range(max(1, rounds)):
        tag = f"round {rnd + 1}/{rounds}"
        starts = [("file values", x_file)] if rnd == 0 else []
        if n_global > 0:
            X = _lhs_starts(lo, hi, n_global, seed + rnd)
            costs = np.empty(n_global)
            for i, x in enumerate(X):
                r = obj(x)
                costs[i] = 0.5 * float(r @ r)
            say(f"{tag} global stage: {n_global} hypercube points, best cost {costs.min():.4g}, "
                f"{time.perf_counter() - t0:.1f} s")
            picked = []
            for j in np.argsort(costs):  # distinct basins: at least 0.5 decade apart (rms)
                if all(np.sqrt(np.mean((X[j] - X[k]) ** 2)) > 0.5 for k in picked):
                    picked.append(j)
                if len(picked) >= n_local:
                    break
            starts += [("hypercube", X[j]) for j in picked]
        if not starts:
            break
        # successive halving: every start gets a short local run, the best two a full one
        sols = [local(x0, short, f"{tag} local run {i + 1}/{len(starts)} ({what}, {short} steps)")
                for i, (what, x0) in enumerate(starts)]
        ranked = sorted(sols, key=lambda r: r.cost)
        for k, sol in enumerate(ranked[:2]):
            if max_nfev > short and sol.status == 0:  # stopped by the step budget: continue it
                sol = local(sol.x, max_nfev, f"{tag} continued run {k + 1}/2 ({max_nfev} steps)")
            ranked.append(sol)
        round_best = min(ranked, key=lambda r: r.cost)
        if best is None or round_best.cost < best.cost:
            best = round_best
        if np.all(np.abs(best.fun) <= 1.0):
            say(f"{tag}: every frequency within its tolerance (best cost so far {best.cost:.4g})")
            if stop_at_goal:
                break
            continue
        if rnd + 1 < rounds:
            say(f"{tag}: goal not met (max |error/tolerance| {np.abs(best.fun).max():.2f}), new round")
    values = 10.0 ** best.x
    f = obj.frequencies(best.x)
    errors = f / targets - 1.0
    at_bounds = tuple(p.name for p, x, a, b in zip(params, best.x, lo, hi)
                      if x - a < 1e-3 or b - x < 1e-3)
    sv, intervals = identifiability(np.asarray(best.jac), np.asarray(best.fun), best.x)
    return CalibrationResult(params=params, values=values, start_values=10.0 ** x_file,
                             targets_hz=targets, start_hz=start_hz, frequencies_hz=f, errors=errors,
                             tol=tol, cost=float(best.cost), evaluations=obj.evaluations,
                             seconds=time.perf_counter() - t0, at_bounds=at_bounds, singular_values=sv,
                             intervals=intervals)


# ------------------------------------------------------------------ writing back
def _format(v: float) -> str:
    return f"{v:.9g}" if ("e" in f"{v:.9g}" or "." in f"{v:.9g}") else f"{v:.9g}.0"


_HEADER = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
_ASSIGN = re.compile(r"^(\s*)([A-Za-z0-9_]+)(\s*=\s*)(.*?)$")


def _split_comment(rest: str) -> tuple[str, str]:
    """Value text and trailing comment of a TOML line's right-hand side (no strings with '#')."""
    quote = None
    for i, ch in enumerate(rest):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return rest[:i].rstrip(), rest[i:]
    return rest.rstrip(), ""


def rewrite_values(text: str, values: dict) -> str:
    """TOML ``text`` with the given keys' values replaced, all else (comments, order) kept.

    ``values`` maps dotted keys (``"a.b.key"``, ``"a.key[i]"`` for an array item) to
    floats (file units). A rewritten line gets the comment
    ``# CALIBRATED by reducer calibrate against the study's modal table; start value
    <old value>, <old comment>``; on a line calibrated before, the mark is not repeated
    and the first start value and comment are kept. Raises KeyError naming a key that
    is not found.
    """
    wanted: dict[tuple[str, str], dict] = {}
    for dotted, v in values.items():
        tables, key, index = _split_key(dotted)
        wanted.setdefault((".".join(tables), key), {})[index] = float(v)
    lines = text.splitlines(keepends=True)
    table = ""
    done = set()
    for n, line in enumerate(lines):
        body = line.rstrip("\r\n")
        eol = line[len(body):]
        h = _HEADER.match(body)
        if h:
            table = h.group(1).strip()
            continue
        a = _ASSIGN.match(body)
        if not a or (table, a.group(2)) not in wanted:
            continue
        indent, key, eq, rest = a.groups()
        value_text, comment = _split_comment(rest)
        items = wanted[(table, key)]
        if None in items:
            new_value = _format(items[None])
        else:
            arr = [float(x) for x in value_text.strip().strip("[]").split(",") if x.strip()]
            for i, v in items.items():
                arr[i] = v
            new_value = "[" + ", ".join(_format(x) for x in arr) + "]"
        old = comment.lstrip("#").strip()
        if old.startswith(CALIBRATED_MARK):  # re-calibration: keep the first start value's note
            old = old[len(CALIBRATED_MARK):].lstrip(" ;")
        else:
            old = f"start value {value_text.strip()}" + (f", {old}" if old else "")
        new_comment = f"# {CALIBRATED_MARK}" + (f"; {old}" if old else "")
        head = f"{indent}{key}{eq}{new_value}"
        column = body.index(comment) if comment else 0  # keep the comment column when it fits
        lines[n] = f"{head}{' ' * max(2, column - len(head))}{new_comment}{eol}"
        done.add((table, key))
    missing = [f"{t}.{k}" for (t, k) in wanted if (t, k) not in done]
    if missing:
        raise KeyError(f"keys not found in the model file: {', '.join(missing)}")
    return "".join(lines)


def write_calibrated(source: str | Path, target: str | Path, result: CalibrationResult) -> Path:
    """Write ``source`` with the calibrated values to ``target`` (may be the same file)."""
    text = Path(source).read_text(encoding="utf-8")
    out = rewrite_values(text, result.key_values())
    target = Path(target)
    target.write_text(out, encoding="utf-8")
    return target


def report_lines(result: CalibrationResult) -> list[str]:
    """Human-readable table of parameters and per-mode errors."""
    out = ["parameter                              start          calibrated     95 % interval              bounds"]
    iv = result.intervals if len(result.intervals) else np.full((len(result.params), 2), np.nan)
    for p, v0, v, (a, b) in zip(result.params, result.start_values, result.values, iv):
        flag = "  (AT BOUND)" if p.name in result.at_bounds else ""
        out.append(f"  {p.name:<36s} {v0:<14.4g} {v:<14.4g} [{a:<10.4g}, {b:<10.4g}]  "
                   f"[{p.lower:g}, {p.upper:g}] {p.unit}{flag}")
    if len(result.singular_values):
        sv = result.singular_values
        out.append("Jacobian singular values (d residual / d log10 parameter): "
                   + ", ".join(f"{v:.3g}" for v in sv) + f"; condition number {sv[0] / max(sv[-1], 1e-300):.3g}")
    out.append("mode  target Hz   start Hz    model Hz   error %  tolerance %")
    for i, (ft, f0, f, e, t) in enumerate(zip(result.targets_hz, result.start_hz, result.frequencies_hz,
                                              result.errors, result.tol)):
        mark = "" if abs(e) <= t else "  <-- outside"
        out.append(f"{i + 1:4d} {ft:10.2f} {f0:10.2f} {f:10.2f} {e * 100:+8.2f}   {t * 100:5.1f}{mark}")
    n_strict = int(np.sum(result.tol == result.tol.min()))
    out.append(f"max |error|: first {n_strict} modes {np.abs(result.errors[:n_strict]).max() * 100:.2f} %, "
               f"all {result.errors.size} {np.abs(result.errors).max() * 100:.2f} %; goal "
               f"{'met' if result.meets_goal else 'NOT met'}; {result.evaluations} solves in {result.seconds:.1f} s")
    return out
