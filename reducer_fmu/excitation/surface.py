"""Tooth-surface roughness: Ra (eq. 1, Table 1), the ISO 16610-21 filter, measured profiles.

Roughness of a measured profile (method.md section 2): the ISO 4288 sampling length
for a given Ra (Table 1), Ra as the mean absolute departure from the least-squares
mean line (eq. 1), the ISO 16610-21 Gaussian profile filter that splits a primary
profile into waviness and roughness, a CSV reader for measured profiles and the ISO
4288 procedure that picks the cut-off from a first estimate.

The whole-gear waviness (method.md section 4, eqs. 4-7) lives in
:mod:`reducer_fmu.excitation.waviness` and measured flank traces in
:mod:`reducer_fmu.excitation.measured_flanks`; the waviness names are re-exported at the end of
this module for the code that imported them from here.

Units are SI (m, rad) everywhere except the CSV columns, which are labelled
``position_mm`` and ``deviation_um``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.integrate import trapezoid

from reducer_fmu.model.csv_data import data_rows


MM = 1e-3
UM = 1e-6

# ------------------------------------------------------------------ roughness (section 2)
#: Table 1 (ISO 4288, non-periodic profiles): upper Ra bound of each band (m) and its
#: sampling length l (m); the evaluation length is 5 l. Bands are (lo, hi].
RA_MIN = 0.006 * UM
RA_BANDS: tuple[tuple[float, float], ...] = (
    (0.02 * UM, 0.08 * MM),
    (0.1 * UM, 0.25 * MM),
    (2.0 * UM, 0.8 * MM),
    (10.0 * UM, 2.5 * MM),
)
SAMPLING_LENGTHS_PER_EVALUATION = 5
# A value converted from um to m may land an ulp above a band edge (0.02 * 1e-6 is
# not the double nearest 2e-8); such a value belongs to the band it was meant for.
_EDGE_RTOL = 1e-9
#: alpha of the ISO 16610-21 Gaussian weighting function: 50 % transmission at lc.
GAUSS_ALPHA = math.sqrt(math.log(2.0) / math.pi)


def _band(ra: float) -> int:
    """Index of the Table 1 band holding ``ra`` (m); ValueError outside (0.006, 10] um."""
    if not math.isfinite(ra) or ra <= RA_MIN * (1.0 + _EDGE_RTOL) or \
            ra > RA_BANDS[-1][0] * (1.0 + _EDGE_RTOL):
        raise ValueError(f"Ra = {ra / UM:.6g} um is outside Table 1 (ISO 4288), which covers "
                         f"{RA_MIN / UM:g} um < Ra <= {RA_BANDS[-1][0] / UM:g} um")
    for i, (hi, _) in enumerate(RA_BANDS):
        if ra <= hi * (1.0 + _EDGE_RTOL):
            return i
    raise AssertionError(ra)


def sampling_length(ra: float) -> tuple[float, float]:
    """Sampling and evaluation length for a profile of roughness ``ra`` (Table 1).

    Parameters
    ----------
    ra : float
        Arithmetic mean roughness Ra, m.

    Returns
    -------
    l, ln : float
        Sampling length (= Gaussian filter cut-off lc) and evaluation length
        ``ln = 5 l``, m. ISO 4288 bands, intervals (lo, hi] in um:
        (0.006, 0.02] -> 0.08 mm, (0.02, 0.1] -> 0.25 mm, (0.1, 2] -> 0.8 mm,
        (2, 10] -> 2.5 mm. A band edge is matched with a relative tolerance of 1e-9
        so that e.g. ``0.02 * 1e-6`` falls in the first band.

    Raises
    ------
    ValueError
        If ``ra`` is not finite or outside (0.006 um, 10 um].

    Notes
    -----
    method.md's Table 1 starts its first band at 0.008 um; ISO 4288 Table 1, which
    the table restates, starts it at 0.006 um ("(0.006) < Ra <= 0.02"). The ISO
    value is used.
    """
    l = RA_BANDS[_band(float(ra))][1]
    return l, SAMPLING_LENGTHS_PER_EVALUATION * l


def _mean_abs(r: np.ndarray, dx: float) -> float:
    """(1/l) int_0^l |r| dx by the trapezoid rule over uniformly spaced samples."""
    return float(trapezoid(np.abs(r), dx=dx) / ((r.size - 1) * dx))


def _detrend(profile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split ``profile`` into its least-squares straight line and the residual."""
    t = np.arange(profile.size, dtype=float)
    coef = np.polynomial.polynomial.polyfit(t, profile, 1)
    line = coef[0] + coef[1] * t
    return line, profile - line


def _as_profile(profile, dx: float, name: str = "profile") -> np.ndarray:
    p = np.asarray(profile, dtype=float)
    if p.ndim != 1 or p.size < 3:
        raise ValueError(f"{name} must be a 1-D array of at least 3 samples, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} contains non-finite values")
    if not (math.isfinite(dx) and dx > 0.0):
        raise ValueError(f"sample spacing dx must be > 0, got {dx}")
    return p


def ra(profile, dx: float) -> float:
    """Arithmetic mean roughness Ra of one sampling length (eq. 1).

    ``Ra = (1/l) int_0^l |Delta(x)| dx`` with ``Delta`` the departure from the
    least-squares straight mean line over the profile, integrated by the trapezoid
    rule.

    Parameters
    ----------
    profile : array_like, shape (n,)
        Profile heights at uniform spacing, m (n >= 3).
    dx : float
        Sample spacing, m.

    Returns
    -------
    float
        Ra, m.

    Notes
    -----
    A sine is not orthogonal to a straight line over whole periods, so the mean line
    takes a small slope out of it: over ``n`` whole periods ``Ra = (2A/pi)
    (1 - c/n^2 + O(n^-3))``, ``c = 3/4 - 3/(2 pi^2)``. A cosine (symmetric about the
    middle) gives exactly ``2A/pi``.
    """
    p = _as_profile(profile, dx)
    return _mean_abs(_detrend(p)[1], dx)


def gaussian_kernel(dx: float, cutoff: float) -> np.ndarray:
    """Sampled ISO 16610-21 weighting function, normalised to unit sum.

    ``s(x) = exp(-pi (x/(alpha lc))^2)/(alpha lc)``, ``alpha = sqrt(ln 2/pi)``, sampled at
    ``x = i dx`` for ``|x| <= lc`` (where s has fallen to exp(-pi/alpha^2) = 6.5e-7 of its
    peak), times ``dx`` and renormalised so that a constant passes unchanged.
    """
    half = int(math.floor(cutoff / dx))
    x = np.arange(-half, half + 1) * dx
    w = np.exp(-np.pi * (x / (GAUSS_ALPHA * cutoff)) ** 2)
    return w / w.sum()


def gaussian_filter(profile, dx: float, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """ISO 16610-21 Gaussian profile filter: split a profile into waviness and roughness.

    The waviness (mean line) is the convolution with the Gaussian weighting function
    ``s(x) = exp(-pi (x/(alpha lc))^2)/(alpha lc)``, ``alpha = sqrt(ln 2/pi)``; its
    amplitude transmission is ``exp(-pi (alpha lc/lambda)^2)``, 50 % at the cut-off
    wavelength ``lambda = lc``. The roughness is the remainder.

    Parameters
    ----------
    profile : array_like, shape (n,)
        Primary profile at uniform spacing, m.
    dx : float
        Sample spacing, m.
    cutoff : float
        Cut-off wavelength lc, m (at least 10 samples).

    Returns
    -------
    waviness, roughness : ndarray, shape (n,)
        Mean line and roughness profile, m; ``waviness + roughness == profile``.

    Notes
    -----
    Ends: the least-squares straight line of the profile is taken out first and added
    back to the waviness (a Gaussian passes a line unchanged, so this is exact in the
    interior and keeps a tilted profile from bending at the ends); the residual is
    convolved with ``scipy.ndimage.convolve1d(mode='reflect')`` (half-sample
    symmetric extension). The first and last ``lc/2`` still carry end effects of
    whatever is not a line; :func:`measured_roughness` discards them (ISO run-in and
    run-out).
    """
    p = _as_profile(profile, dx)
    if not (math.isfinite(cutoff) and cutoff >= 10.0 * dx):
        raise ValueError(f"cut-off {cutoff:g} m must span at least 10 samples of {dx:g} m "
                         "(fewer than ~2 samples per kernel standard deviation)")
    line, rest = _detrend(p)
    waviness = line + ndimage.convolve1d(rest, gaussian_kernel(dx, cutoff), mode="reflect")
    return waviness, p - waviness


def load_profile_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a measured profile: CSV with header columns ``position_mm, deviation_um``.

    Lines that are blank or start with ``#`` are skipped (instrument metadata). The
    header must name both columns (other columns are ignored); every data row must
    give a finite number in both; at least 2 rows; positions strictly increasing.

    Parameters
    ----------
    path : str or Path
        CSV file.

    Returns
    -------
    x, deviation : ndarray, shape (n,)
        Position and profile deviation, m.

    Raises
    ------
    ValueError
        On any defect, naming the file and the line (1-based, as an editor counts)
        and column.
    """
    path = Path(path)
    header, body, header_line = data_rows(path, "profile file", "'position_mm,deviation_um'")
    cols = {}
    for name in ("position_mm", "deviation_um"):
        if header.count(name) != 1:
            what = "missing" if name not in header else "repeated"
            raise ValueError(f"{path}: line {header_line}: header column {name!r} {what} "
                             f"(header is {header}; need position_mm and deviation_um)")
        cols[name] = header.index(name)
    data = np.empty((len(body), 2))
    for r, (lineno, row) in enumerate(body):
        for c, name in enumerate(("position_mm", "deviation_um")):
            j = cols[name]
            cell = row[j].strip() if j < len(row) else ""
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"{path}: line {lineno}, column {name}: "
                                 f"expected a finite number, got {cell!r}")
            data[r, c] = v
    if data.shape[0] < 2:
        raise ValueError(f"{path}: need at least 2 data rows, got {data.shape[0]}")
    bad = np.flatnonzero(np.diff(data[:, 0]) <= 0.0)
    if bad.size:
        r = bad[0] + 1
        raise ValueError(f"{path}: line {body[r][0]}, column position_mm: positions must "
                         f"increase strictly, got {data[r, 0]:g} after {data[r - 1, 0]:g}")
    return data[:, 0] * MM, data[:, 1] * UM


def _uniform_spacing(x: np.ndarray) -> float:
    d = np.diff(x)
    dx = float(d.mean())
    # the filter assumes uniform sampling; positions written with few digits jitter
    if not np.all(d > 0) or np.max(np.abs(d - dx)) > 0.01 * dx:
        raise ValueError("profile positions must be uniformly spaced (within 1 % of the mean "
                         f"spacing {dx:g} m); resample the profile first")
    return dx


def _evaluate(dev: np.ndarray, dx: float, lc: float) -> dict:
    """Filter at ``lc`` and take Ra over the central whole sampling lengths (<= 5)."""
    n = dev.size
    length = (n - 1) * dx
    n_sampling = min(SAMPLING_LENGTHS_PER_EVALUATION, int(math.floor((length - lc) / lc + 1e-9)))
    if n_sampling < 1:
        raise ValueError(f"profile of {length / MM:.4g} mm is too short for the cut-off "
                         f"{lc / MM:g} mm: need at least 2 lc (lc/2 run-in and run-out plus "
                         f"one sampling length), ideally 6 lc")
    waviness, roughness = gaussian_filter(dev, dx, lc)
    m = int(round(n_sampling * lc / dx))  # samples spanned by the evaluation length
    i0 = (n - 1 - m) // 2
    evaluated = np.zeros(n, dtype=bool)
    evaluated[i0:i0 + m + 1] = True
    # the filter's mean line is the reference here: no further line is fitted
    ra_value = _mean_abs(roughness[evaluated], dx)
    return dict(ra=ra_value, cutoff=lc, evaluation_length=m * dx, n_sampling=n_sampling,
                roughness=roughness, waviness=waviness, evaluated=evaluated)


def measured_roughness(x, deviation) -> dict:
    """Ra of a measured profile by the ISO 4288 procedure with the Table 1 cut-off.

    1. First estimate: Ra of the whole primary profile about its least-squares line
       (eq. 1; it includes the waviness, so it errs high), clipped into Table 1.
    2. Filter (:func:`gaussian_filter`) at the cut-off of that band, drop ``lc/2`` at
       each end, take Ra of the roughness profile over the central whole sampling
       lengths (5 if the trace is long enough, fewer otherwise; reported).
    3. If that Ra lies in another band, repeat once with that band's cut-off.

    Parameters
    ----------
    x : array_like, shape (n,)
        Positions, m, uniformly spaced (within 1 %).
    deviation : array_like, shape (n,)
        Profile deviation, m.

    Returns
    -------
    dict
        ``ra`` (m), ``cutoff`` (m), ``evaluation_length`` (m), ``n_sampling`` (sampling
        lengths evaluated), ``roughness`` and ``waviness`` (m, shape (n,), the whole
        trace), ``evaluated`` (bool mask of the evaluation length), ``first_estimate``
        (m) and ``cutoffs_tried`` (m).

    Raises
    ------
    ValueError
        If the spacing is not uniform, the trace is shorter than 2 cut-offs, or the
        measured Ra is outside Table 1.
    """
    x = np.asarray(x, dtype=float)
    dev = np.asarray(deviation, dtype=float)
    if x.shape != dev.shape or x.ndim != 1 or x.size < 3:
        raise ValueError(f"x and deviation must be 1-D of equal length >= 3, got {x.shape}, "
                         f"{dev.shape}")
    dx = _uniform_spacing(x)
    estimate = ra(dev, dx)
    lo, hi = RA_MIN * 1.0001, RA_BANDS[-1][0]
    band0 = _band(min(max(estimate, lo), hi))
    res = _evaluate(dev, dx, RA_BANDS[band0][1])
    tried = [res["cutoff"]]
    band1 = _band(res["ra"])
    if band1 != band0:
        res = _evaluate(dev, dx, RA_BANDS[band1][1])
        tried.append(res["cutoff"])
        _band(res["ra"])  # still inside Table 1, or ValueError
    res["first_estimate"] = estimate
    res["cutoffs_tried"] = tuple(tried)
    return res


# ------------------------------------------------------- waviness (moved to its own module)
from .waviness import (LineAverage, active_profile, contact_line_average, excitation_period,  # noqa: E402,F401
                       flank_map, mesh_separation, waviness)
