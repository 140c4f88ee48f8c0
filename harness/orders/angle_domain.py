"""Computed order tracking, first half: from the time domain to the shaft-angle domain.

Arrays in, arrays out, in the style of :mod:`scipy.signal`. The order spectra, cuts and
maps of the resampled signal are in :mod:`harness.orders.spectra`; docs/method.md
section 8 gives the processing chain and its settings.

Conventions
-----------
* Time ``t`` in s, shaft speed ``speed`` in rad/s (SI, strictly positive), shaft angle
  in rad. rpm appears only in outputs, in names ending in ``rpm``.
* Order ``O`` = cycles per shaft revolution: a component of frequency ``f`` (Hz) at
  shaft speed ``n`` (rpm) has order ``O = 60 f / n`` (eq. 43); conversely its
  excitation frequency is ``f = O n / 60`` (:func:`excitation_frequency_hz`). The
  pinion mesh order is the pinion tooth count (23 for the reference reducer).
* Signals ``x`` are ``(n_samples,)`` or ``(n_samples, n_channels)``: time (or angle)
  runs along axis 0, channels along the last axis. Outputs keep the channel axis last.

Computed order tracking (:func:`resample_angle`)
------------------------------------------------
The time signal is interpolated onto a grid uniform in shaft angle with
``samples_per_rev`` samples per revolution, so that an order is a fixed "frequency" of
the angle signal and an FFT over whole revolutions puts it on an exact bin, whatever
the speed does inside the block. The angular sampling has a Nyquist order
``samples_per_rev / 2``; content above it would fold onto lower orders, so the time
signal must be low-pass filtered first. In a run-up one fixed time-domain filter has
to serve all speeds, and a given time frequency ``f`` is order ``f / n``:

* to keep the tracked orders up to ``max_order`` at the HIGHEST speed ``n_max``, the
  pass band must reach ``f_pass = max_order * n_max``;
* to keep aliases out of the tracked orders at the LOWEST speed ``n_min``, the stop
  band must start at ``f_stop = (samples_per_rev - max_order) * n_min``. (An order
  ``O`` between ``S/2`` and ``S`` folds to ``S - O``; it lands among the tracked orders
  only if ``O >= S - max_order``. Content between the angular Nyquist and
  ``S - max_order`` folds into the untracked band ``(max_order, S/2]`` and is
  tolerated, as in a decimating analyser. Order spectra above ``max_order`` are
  therefore not to be trusted.)

A fixed cut-off at the tracked maximum order at the LOWEST speed (``max_order *
n_min``) would be wrong: it would remove the tracked orders at every higher speed.
A cut-off at the angular Nyquist at the highest speed (``S/2 * n_max``) would let
aliases through at low speed. Both conditions together need ``f_stop > f_pass``, i.e.
``samples_per_rev > max_order * (1 + n_max / n_min)``: a 10:1 run-up needs about 11
times the tracked maximum order in samples per revolution
(:func:`samples_per_rev_for`).

The band between ``f_pass`` and ``f_stop`` is narrow when the speed range is wide
(``f_stop / f_pass`` = 1.25 by default), which a Butterworth cannot use well: its
monotone roll-off reaches only ~31 dB at 1.25 times the cut-off even at order 8
applied forward-backward with ``sosfiltfilt``, and it is then already 6 dB down at
the cut-off, so the tracked orders would lose amplitude at the top speed. The filter is therefore a linear-phase FIR
(Kaiser window, :func:`scipy.signal.kaiserord`), pass-band ripple and stop-band
attenuation both ``attenuation_db`` (100 dB: 1e-5 relative ripple), applied centred so
that it is exactly zero-phase (a delay would shift the signal against the shaft
angle and smear the orders of a run-up). Edges are padded by odd reflection.

The filtered signal is then interpolated at the times the shaft passes the grid
angles with a quintic interpolating spline (:func:`scipy.interpolate.make_interp_spline`;
relative error ~3e-5 at 0.135 of the sample rate, cubic: 1.6e-3), and the times are
found by inverting the angle with a cubic spline.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
RPM_PER_RAD_S = 60.0 / TWO_PI


# --------------------------------------------------------------------------- small helpers
def excitation_frequency_hz(order, rpm):
    """Frequency (Hz) of order ``order`` at shaft speed ``rpm``: ``f = O n / 60`` (eq. 43)."""
    return np.asarray(order, dtype=float) * np.asarray(rpm, dtype=float) / 60.0


def order_of(frequency_hz, rpm):
    """Order of a component of frequency ``frequency_hz`` at ``rpm``: ``O = 60 f / n`` (eq. 43)."""
    return 60.0 * np.asarray(frequency_hz, dtype=float) / np.asarray(rpm, dtype=float)


def _as_signal(t, x):
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or x.ndim not in (1, 2) or x.shape[0] != t.size:
        raise ValueError(f"need t (n,) and x (n,) or (n, n_channels); got {t.shape} and {x.shape}")
    return t, x


def _sample_rate(t) -> float:
    dt = np.diff(t)
    if dt.size == 0 or np.any(dt <= 0):
        raise ValueError("t must be strictly increasing")
    if np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("t must be uniformly sampled")
    return 1.0 / dt.mean()


# --------------------------------------------------------------------------- shaft angle
def shaft_angle(t, speed):
    """Shaft angle (rad) from a shaft speed signal, starting at 0.

    Parameters
    ----------
    t : (n,) array, s, increasing.
    speed : (n,) array, rad/s.

    Returns
    -------
    angle : (n,) array, rad; ``angle[0] = 0``. Cumulative trapezoid, exact for a speed
        that is linear between samples (e.g. a linear ramp).
    """
    t = np.asarray(t, dtype=float)
    speed = np.asarray(speed, dtype=float)
    if t.shape != speed.shape or t.ndim != 1:
        raise ValueError(f"t and speed must be (n,) arrays of equal length; got {t.shape}, {speed.shape}")
    out = np.zeros_like(t)
    np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t), out=out[1:])
    return out


# --------------------------------------------------------------------------- anti-alias filter
@dataclass(frozen=True)
class AntiAliasDesign:
    """Time-domain low-pass that precedes the angular resampling (module docstring).

    All frequencies in Hz, speeds in rad/s. ``numtaps == 0`` means no filter is needed
    (``stop_hz`` is at or above the time-domain Nyquist: the data cannot alias into the
    tracked orders).
    """

    samples_per_rev: int
    max_order: float  # highest order kept intact at every speed of the record
    speed_min: float
    speed_max: float
    sample_rate_hz: float
    pass_hz: float  # max_order * n_max
    stop_hz: float  # (samples_per_rev - max_order) * n_min
    attenuation_db: float  # stop-band attenuation and pass-band ripple (Kaiser)
    numtaps: int
    beta: float

    @property
    def cutoff_hz(self) -> float:
        return 0.5 * (self.pass_hz + self.stop_hz)

    def taps(self) -> np.ndarray:
        """FIR coefficients (odd length, symmetric, unit DC gain)."""
        if self.numtaps == 0:
            return np.ones(1)
        from scipy import signal  # not at import: a DOE worker reads orders off its window, no filter

        return signal.firwin(self.numtaps, self.cutoff_hz, window=("kaiser", self.beta),
                             fs=self.sample_rate_hz)


def samples_per_rev_for(max_order: float, speed_min: float, speed_max: float,
                        stop_to_pass: float = 1.25, multiple: int = 8) -> int:
    """Smallest angular sampling (samples/rev, a multiple of ``multiple``) that tracks ``max_order``.

    From ``(S - max_order) n_min >= stop_to_pass * max_order * n_max`` (module
    docstring): ``S >= max_order (1 + stop_to_pass * n_max / n_min)``. Speeds in rad/s.
    """
    if not (0 < speed_min <= speed_max):
        raise ValueError(f"need 0 < speed_min <= speed_max, got {speed_min}, {speed_max}")
    s = max_order * (1.0 + stop_to_pass * speed_max / speed_min)
    return int(multiple * math.ceil(s / multiple - 1e-12))


def anti_alias_design(samples_per_rev: int, speed_min: float, speed_max: float,
                      sample_rate_hz: float, max_order: float | None = None,
                      attenuation_db: float = 100.0, stop_to_pass: float = 1.25) -> AntiAliasDesign:
    """Design the anti-alias FIR of an angular resampling (module docstring).

    Parameters
    ----------
    samples_per_rev : angular samples per revolution ``S`` of the resampled signal.
    speed_min, speed_max : lowest and highest shaft speed of the record, rad/s (> 0).
    sample_rate_hz : sample rate of the time signal, Hz.
    max_order : highest order to keep intact. Default: the largest order for which
        ``f_stop = stop_to_pass * f_pass``, ``S n_min / (n_min + stop_to_pass n_max)``
        (``S / 2.25`` at constant speed).
    attenuation_db : stop-band attenuation = pass-band ripple of the Kaiser design, dB.

    Raises
    ------
    ValueError if the pass band would reach the time-domain Nyquist (the tracked order
    is not in the data at the top speed) or if ``f_stop <= f_pass`` (``samples_per_rev``
    too small for this speed range; see :func:`samples_per_rev_for`).
    """
    if not (0 < speed_min <= speed_max):
        raise ValueError(f"need 0 < speed_min <= speed_max (rad/s), got {speed_min}, {speed_max}")
    s = int(samples_per_rev)
    n_min, n_max = speed_min / TWO_PI, speed_max / TWO_PI
    if max_order is None:
        max_order = s * n_min / (n_min + stop_to_pass * n_max)
    f_pass = max_order * n_max
    f_stop = (s - max_order) * n_min
    nyq = 0.5 * sample_rate_hz
    if f_pass >= nyq:
        raise ValueError(f"order {max_order:g} at {speed_max * RPM_PER_RAD_S:.0f} rpm is {f_pass:.0f} Hz, "
                         f"at or above the time-domain Nyquist {nyq:.0f} Hz")
    if f_stop <= f_pass:
        need = samples_per_rev_for(max_order, speed_min, speed_max)
        raise ValueError(f"samples_per_rev={s} cannot track order {max_order:g} over "
                         f"{speed_min * RPM_PER_RAD_S:.0f}-{speed_max * RPM_PER_RAD_S:.0f} rpm "
                         f"(stop edge {f_stop:.0f} Hz <= pass edge {f_pass:.0f} Hz); use >= {need}")
    if f_stop >= nyq:
        numtaps, beta = 0, 0.0
    else:
        from scipy import signal
        numtaps, beta = signal.kaiserord(attenuation_db, (f_stop - f_pass) / nyq)
        numtaps += 1 - numtaps % 2  # odd: integer group delay, so centring is exact
    return AntiAliasDesign(s, float(max_order), float(speed_min), float(speed_max), float(sample_rate_hz),
                           float(f_pass), float(f_stop), float(attenuation_db), int(numtaps), float(beta))


def anti_alias_filter(x, design: AntiAliasDesign):
    """Zero-phase FIR low-pass of ``x`` (axis 0) with ``design``; same shape as ``x``.

    The symmetric FIR is applied centred (delay ``(numtaps-1)/2`` removed exactly);
    the record is extended by odd reflection at both ends to limit edge transients.
    """
    x = np.asarray(x, dtype=float)
    if design.numtaps == 0:
        return x.copy()
    h = design.taps()
    p = (h.size - 1) // 2
    if x.shape[0] <= p:
        raise ValueError(f"record of {x.shape[0]} samples is shorter than the filter half-length {p}")
    pad = ((p, p),) + ((0, 0),) * (x.ndim - 1)
    xp = np.pad(x, pad, mode="reflect", reflect_type="odd")
    kernel = h.reshape((-1,) + (1,) * (x.ndim - 1))
    from scipy import signal
    return signal.oaconvolve(xp, kernel, mode="valid", axes=0)


# --------------------------------------------------------------------------- resampling
#: samples of the time signal filtered and interpolated at once (:func:`resample_angle`)
CHUNK_SAMPLES = 1 << 16
#: samples either side of a chunk its interpolating spline also passes through: the influence of
#: a quintic spline's end conditions decays by 0.43 per sample (the larger root of its
#: Euler-Frobenius polynomial), 1e-23 after 64
SPLINE_MARGIN = 64


def _filtered_segment(x, h, lo: int, hi: int):
    """Samples ``lo .. hi-1`` of ``anti_alias_filter(x)`` (odd reflection at the record's ends),
    computed from ``x[lo - p : hi + p]`` alone (``p`` the FIR half-length)."""
    n, p = x.shape[0], (h.size - 1) // 2
    idx = np.arange(lo - p, hi + p)
    seg = x[np.clip(np.abs(idx), 0, n - 1)]
    left, right = idx < 0, idx > n - 1
    if left.any():
        seg[left] = 2.0 * x[0] - seg[left]
    if right.any():
        seg[right] = 2.0 * x[n - 1] - x[2 * (n - 1) - idx[right]]
    kernel = h.reshape((-1,) + (1,) * (x.ndim - 1))
    from scipy import signal
    return signal.oaconvolve(seg, kernel, mode="valid", axes=0)


def resample_angle(t, x, angle, samples_per_rev: int, max_order: float | None = None, *,
                   anti_alias: bool = True, attenuation_db: float = 100.0, interp_order: int = 5,
                   chunk: int = CHUNK_SAMPLES):
    """Computed order tracking: resample a time signal onto a uniform shaft-angle grid.

    Parameters
    ----------
    t : (n,) array, s, uniformly sampled.
    x : (n,) or (n, n_channels) array, any unit (m/s2 for accelerations).
    angle : (n,) array, rad, strictly increasing shaft angle at ``t`` (:func:`shaft_angle`).
        The speed range used for the anti-alias design is taken from ``d angle / dt``.
    samples_per_rev : int, angular samples per revolution ``S``.
    max_order : highest order to keep intact and alias-free (default and conditions:
        :func:`anti_alias_design`; module docstring for the filter choice).
    anti_alias : False skips the low-pass (for diagnosis only: content above
        ``S - max_order`` then aliases onto the tracked orders).
    attenuation_db : alias rejection / pass-band ripple of the FIR, dB.
    interp_order : degree of the interpolating spline of ``x`` (5: quintic).
    chunk : the record is filtered and interpolated ``chunk`` samples at a time (each with the
        filter's and :data:`SPLINE_MARGIN` samples either side), so memory stays a few chunks
        whatever the record's length; the result equals the whole record's at once to rounding.

    Returns
    -------
    angle_grid : (m,) array, rad, ``angle[0] + k 2 pi / S`` up to ``angle[-1]``.
    x_resampled : (m,) or (m, n_channels) array, ``x`` at the grid angles.
    t_at_angle : (m,) array, s, time at which the shaft passes each grid angle.
    """
    t, x = _as_signal(t, x)
    angle = np.asarray(angle, dtype=float)
    if angle.shape != t.shape:
        raise ValueError(f"angle must have the shape of t {t.shape}, got {angle.shape}")
    if np.any(np.diff(angle) <= 0):
        raise ValueError("angle must be strictly increasing (speed > 0): trim any standstill")
    fs = _sample_rate(t)
    h = np.ones(1)
    if anti_alias:
        speed = np.gradient(angle, t)
        design = anti_alias_design(samples_per_rev, speed.min(), speed.max(), fs, max_order,
                                   attenuation_db=attenuation_db)
        h = design.taps()
        if x.shape[0] <= (h.size - 1) // 2:
            raise ValueError(f"record of {x.shape[0]} samples is shorter than the filter half-length "
                             f"{(h.size - 1) // 2}")
    step = TWO_PI / samples_per_rev
    m = int(math.floor((angle[-1] - angle[0]) / step * (1 + 1e-12))) + 1
    angle_grid = angle[0] + step * np.arange(m)
    from scipy.interpolate import make_interp_spline

    t_at_angle = make_interp_spline(angle, t, k=3)(angle_grid)
    np.clip(t_at_angle, t[0], t[-1], out=t_at_angle)
    n = t.size
    x_res = np.empty((m,) + x.shape[1:])
    for i0 in range(0, n, max(int(chunk), 1)):
        i1 = min(n, i0 + int(chunk))
        lo, hi = max(0, i0 - SPLINE_MARGIN), min(n, i1 + SPLINE_MARGIN)
        seg = _filtered_segment(x, h, lo, hi) if h.size > 1 else x[lo:hi]
        j0 = np.searchsorted(t_at_angle, t[i0], side="left") if i0 else 0
        j1 = np.searchsorted(t_at_angle, t[i1], side="left") if i1 < n else m
        if j1 > j0:
            x_res[j0:j1] = make_interp_spline(t[lo:hi], seg, k=interp_order, axis=0)(t_at_angle[j0:j1])
    return angle_grid, x_res, t_at_angle
