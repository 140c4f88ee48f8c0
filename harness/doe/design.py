"""Design of the surface-error sensitivity study (method.md section 9; docs/doe.md).

Factors are plain ``{name: (low, high)}`` dicts in the units written in the name
(``ra_um``, ``waviness_pp_um``, ``waviness_angle_deg``): this module works at the
edge, before any conversion to SI (:class:`Factor` carries the FMU parameter and its
SI scale, :func:`resolve_factors`).

The study's design is :func:`nested_design`: the first ``n`` points of a scrambled
Sobol' sequence (``scipy.stats.qmc.Sobol``, seeded). Every prefix of it is the design
of a smaller study, so a study extends in batches (:func:`batch_sizes`) without losing
a run, and at every power of two the points are a (0, m, 1)-net in each coordinate:
exactly one point in each of the ``n`` equal strata of every factor, i.e. a Latin
hypercube, with a lower discrepancy than a random one. :func:`latin_hypercube` (a
single, not extensible, LHS) is kept for comparison and tests.

Three coordinates of one design point are used:

* unit ``u`` in [0, 1): what the sampler produces,
* physical ``v = low + u (high - low)``: what the simulation receives,
* coded ``x = 2 (v - low) / (high - low) - 1`` in [-1, 1]: what the response
  surface of :mod:`harness.doe.contributions` is fitted on.

Each design point carries a run id, a short hash of its rounded factor values and
the design seed, so that a resumed study can match runs already finished.
"""
from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from typing import Iterable, Mapping, NamedTuple

import numpy as np

#: The study's factor ranges (method.md section 4): Ra 0.4-1.6 um, waviness
#: peak-to-valley 2.5-10 um, waviness angle 10-40 deg.
DEFAULT_FACTORS: dict[str, tuple[float, float]] = {
    "ra_um": (0.4, 1.6),
    "waviness_pp_um": (2.5, 10.0),
    "waviness_angle_deg": (10.0, 40.0),
}

#: Significant digits kept when hashing factor values into a run id: far above the
#: precision a design needs, far below float noise from a CSV/JSON round trip.
RUN_ID_DIGITS = 10


class StudyError(ValueError):
    """A study that cannot run or resume as asked; the message says why and what to do."""


class Design(NamedTuple):
    """Result of :func:`nested_design` or :func:`latin_hypercube` (a tuple: ``unit, samples, cd = ...``).

    unit_samples : (n, k) array in [0, 1)
    samples : (n, k) array in physical units, columns in the order of the factors
    centred_discrepancy : centred L2 discrepancy of ``unit_samples`` (lower = more
        uniform), ``scipy.stats.qmc.discrepancy(method="CD")``
    """

    unit_samples: np.ndarray
    samples: np.ndarray
    centred_discrepancy: float


def _check_factors(factors: dict) -> tuple[list[str], np.ndarray, np.ndarray]:
    if not factors:
        raise ValueError("at least one factor is needed")
    names = list(factors)
    low = np.array([float(factors[n][0]) for n in names])
    high = np.array([float(factors[n][1]) for n in names])
    bad = [n for n, lo, hi in zip(names, low, high) if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi)]
    if bad:
        raise ValueError(f"factor range must be finite with low < high: {bad}")
    return names, low, high


def _lhs_engine(k: int, seed: int, optimization):
    from scipy.stats import qmc

    try:
        return qmc.LatinHypercube(k, optimization=optimization, rng=seed)
    except TypeError:  # scipy < 1.15 names the keyword `seed`
        return qmc.LatinHypercube(k, optimization=optimization, seed=seed)


def latin_hypercube(factors: dict[str, tuple[float, float]], n: int, seed: int,
                    optimization: str | None = "random-cd") -> Design:
    """Latin-hypercube sample of ``n`` points over the box given by ``factors``.

    Parameters
    ----------
    factors : dict name -> (low, high), units as written in the name.
    n : number of design points (>= 2).
    seed : integer seed; the same (factors, n, seed, optimization) gives the same design.
    optimization : ``"random-cd"`` (default) permutes coordinates within columns to
        lower the centred discrepancy, which keeps one point per stratum;
        ``"lloyd"`` moves points towards equal spacing and does NOT keep the
        Latin-hypercube stratification; ``None`` leaves the plain random LHS.

    Returns
    -------
    Design(unit_samples, samples, centred_discrepancy)
    """
    names, low, high = _check_factors(factors)
    if int(n) != n or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    unit = _lhs_engine(len(names), int(seed), optimization).random(int(n))
    return _design(unit, low, high)


def _design(unit, low, high) -> Design:
    from scipy.stats import qmc

    return Design(unit, low + unit * (high - low), float(qmc.discrepancy(unit, method="CD")))


#: What :func:`nested_design` is, for study.json and the report.
NESTED_DESIGN = "scrambled Sobol' sequence (scipy.stats.qmc.Sobol, LMS + digital shift), nested"


def nested_design(factors: dict[str, tuple[float, float]], n: int, seed: int) -> Design:
    """The first ``n`` points of the seeded scrambled Sobol' sequence over the factor box.

    The first ``n1 < n`` points are the ``nested_design`` of ``n1``: a study extends by
    asking for a larger ``n``. At ``n = 2^m`` each factor has exactly one point per
    stratum of width ``1/n`` (a Latin hypercube, module docstring); other sizes are
    valid designs without that exact balance.
    """
    from scipy.stats import qmc

    names, low, high = _check_factors(factors)
    if int(n) != n or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    try:
        eng = qmc.Sobol(len(names), scramble=True, rng=int(seed))
    except TypeError:  # scipy < 1.15 names the keyword `seed`
        eng = qmc.Sobol(len(names), scramble=True, seed=int(seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "balance properties ... power of 2": see above
        unit = eng.random(int(n))
    return _design(unit, low, high)


def is_power_of_two(n: int) -> bool:
    return n >= 1 and n & (n - 1) == 0


def batch_sizes(initial: int, max_samples: int) -> list[int]:
    """Design sizes of an adaptive study: ``initial``, then the powers of two above it
    (each batch doubles the design and keeps its stratification), ending at ``max_samples``.

    ``batch_sizes(24, 100) == [24, 32, 64, 100]``; ``batch_sizes(32, 32) == [32]``.
    """
    if int(initial) != initial or initial < 2:
        raise ValueError(f"the initial sample count must be an integer >= 2, got {initial!r}")
    if int(max_samples) != max_samples or max_samples < initial:
        raise ValueError(f"--max-samples ({max_samples}) must be an integer >= --samples ({initial})")
    sizes = [int(initial)]
    nxt = 1 << int(initial).bit_length()  # next power of two above
    while nxt < max_samples:
        sizes.append(nxt)
        nxt *= 2
    if sizes[-1] != max_samples:
        sizes.append(int(max_samples))
    return sizes


def code_inputs(samples, factors: dict[str, tuple[float, float]]) -> np.ndarray:
    """Physical samples (n, k) -> coded x in [-1, 1] (columns in factor order)."""
    _, low, high = _check_factors(factors)
    return 2.0 * (np.asarray(samples, dtype=float) - low) / (high - low) - 1.0


def decode_inputs(coded, factors: dict[str, tuple[float, float]]) -> np.ndarray:
    """Coded x in [-1, 1] (n, k) -> physical samples (inverse of :func:`code_inputs`)."""
    _, low, high = _check_factors(factors)
    return low + 0.5 * (np.asarray(coded, dtype=float) + 1.0) * (high - low)


def run_id(point: dict[str, float], seed: int, digits: int = RUN_ID_DIGITS) -> str:
    """Stable 12-hex-digit id of one design point.

    SHA-1 of the factor names, their values rounded to ``digits`` significant
    digits, and the design seed. Independent of dict order; insensitive to float
    noise below the rounding (e.g. a CSV round trip), so finished runs are found
    again when a study is resumed.
    """
    canon = {str(k): format(float(v), f".{digits}g") for k, v in point.items()}
    blob = json.dumps({"factors": canon, "seed": int(seed)}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def design_points(factors: dict[str, tuple[float, float]], samples, seed: int) -> list[dict]:
    """One record per design point: ``{"run_id": ..., name: value, ...}`` (physical units)."""
    names, _, _ = _check_factors(factors)
    samples = np.atleast_2d(np.asarray(samples, dtype=float))
    if samples.shape[1] != len(names):
        raise ValueError(f"samples have {samples.shape[1]} columns, factors {len(names)}")
    out = []
    for row in samples:
        point = {n: float(v) for n, v in zip(names, row)}
        out.append({"run_id": run_id(point, seed), **point})
    return out


@dataclass(frozen=True)
class Factor:
    """A design factor: range in the unit of its name, FMU parameter = value x ``scale`` (SI)."""

    name: str
    low: float
    high: float
    parameter: str
    scale: float


def resolve_factors(specs: Iterable[str], fmu_parameters: Mapping[str, str] | None,
                    aliases: Mapping[str, tuple[str, float]],
                    base: Mapping[str, tuple[float, float]] | None = None) -> list[Factor]:
    """The study's factors from ``base`` and ``--factor NAME=LOW:HIGH`` options.

    Parameters
    ----------
    specs : ``--factor`` texts (:func:`harness.doe.design.parse_factor`).
    fmu_parameters : the FMU's parameters, name -> FMI type ("Real", "Integer", ...);
        None accepts the names of ``aliases`` only.
    aliases : factor name in display units -> (FMU parameter, SI per unit), e.g.
        ``{"ra_um": ("Ra", 1e-6)}`` (:data:`harness.doe.job.FACTOR_PARAMETERS`); any
        Real FMU parameter is also a factor under its own name, in SI.
    base : default factors (None: the study's three,
        :data:`harness.doe.design.DEFAULT_FACTORS`).

    A spec overrides the range of a factor of the same name; a raw FMU parameter name
    (SI) that sets the parameter of a default factor replaces that factor (``Ra=4e-7:1.6e-6``
    replaces ``ra_um``); any other known name adds a factor. Unknown names, Integer
    parameters (a Latin hypercube is continuous), a name given twice, and two factors
    that set one parameter raise :class:`StudyError`.
    """
    base = DEFAULT_FACTORS if base is None else base
    params = dict(fmu_parameters) if fmu_parameters is not None else None

    def mapping(name: str) -> tuple[str, float]:
        if name in aliases:
            target = tuple(aliases[name])
        elif params is not None and name in params:
            if params[name] != "Real":
                raise StudyError(f"factor {name!r}: the FMU parameter is {params[name]}, not Real "
                                 f"(a Latin hypercube samples continuous values)")
            target = (name, 1.0)
        else:
            known = list(aliases) + sorted(n for n, t in (params or {}).items() if t == "Real")
            raise StudyError(f"factor {name!r} unknown; known factors: {', '.join(known)}")
        if params is not None and target[0] not in params:
            raise StudyError(f"factor {name!r} sets FMU parameter {target[0]!r}, which this FMU does not have")
        return target

    factors: dict[str, Factor] = {}
    for name, (low, high) in base.items():
        p, s = mapping(name)
        factors[name] = Factor(name, float(low), float(high), p, s)
    explicit: set[str] = set()
    for spec in specs or ():
        try:
            name, (low, high) = parse_factor(spec)
        except ValueError as exc:
            raise StudyError(str(exc)) from None
        if name in explicit:
            raise StudyError(f"factor {name!r} given twice")
        p, s = mapping(name)
        clash = [f for f in factors.values() if f.parameter == p and f.name != name]
        for other in clash:
            if other.name in explicit:
                raise StudyError(f"factors {other.name!r} and {name!r} both set FMU parameter {p!r}")
        new = Factor(name, low, high, p, s)
        if clash:  # replace the default factor in its place
            factors = {(name if k == clash[0].name else k): (new if k == clash[0].name else f)
                       for k, f in factors.items()}
        else:
            factors[name] = new
        explicit.add(name)
    return list(factors.values())




def parse_factor(spec: str) -> tuple[str, tuple[float, float]]:
    """Parse a ``--factor NAME=LOW:HIGH`` option, e.g. ``"ra_um=0.4:1.6"``.

    Returns ``(name, (low, high))``. Raises ValueError with the offending text for
    a missing ``=`` or ``:``, an empty or non-identifier name, non-numeric or
    non-finite bounds, or ``low >= high``.
    """
    if not isinstance(spec, str) or spec.count("=") != 1:
        raise ValueError(f"factor {spec!r}: expected NAME=LOW:HIGH, e.g. ra_um=0.4:1.6")
    name, rng = (s.strip() for s in spec.split("="))
    if not name.isidentifier():
        raise ValueError(f"factor {spec!r}: name {name!r} must be an identifier such as ra_um")
    if rng.count(":") != 1:
        raise ValueError(f"factor {spec!r}: range {rng!r} must be LOW:HIGH")
    bounds = []
    for text in rng.split(":"):
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"factor {spec!r}: bound {text.strip()!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"factor {spec!r}: bound {text.strip()!r} is not finite")
        bounds.append(value)
    low, high = bounds
    if low >= high:
        raise ValueError(f"factor {spec!r}: low ({low:g}) must be < high ({high:g})")
    return name, (low, high)


def factors_from_specs(specs, base: dict[str, tuple[float, float]] | None = None) -> dict[str, tuple[float, float]]:
    """Factor dict from repeated ``--factor`` options overriding the ranges in ``base``.

    ``base`` defaults to :data:`DEFAULT_FACTORS`. Each spec replaces the range of the
    factor of the same name; an unknown name or a name given twice is an error
    (the simulation only knows how to apply the factors of ``base``).
    """
    base = dict(DEFAULT_FACTORS if base is None else base)
    seen = set()
    for spec in specs or ():
        name, bounds = parse_factor(spec)
        if name not in base:
            raise ValueError(f"factor {name!r} unknown; known factors: {', '.join(base)}")
        if name in seen:
            raise ValueError(f"factor {name!r} given twice")
        seen.add(name)
        base[name] = bounds
    return base
