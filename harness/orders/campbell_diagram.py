"""Campbell diagram of a run-up: short-time Fourier transform against shaft speed.

Arrays in, arrays out, in the style of :mod:`scipy.signal` (conventions in
:mod:`harness.orders.angle_domain`). Orders appear as rays ``f = O n / 60`` (eq. 43),
fixed-frequency content (structural resonances) as horizontal lines. Each segment stands
for the shaft speed at its centre time ``t[start] + N / (2 fs)``, the centre of weight of
the (periodic) window.
"""
from __future__ import annotations

import numpy as np

from .angle_domain import RPM_PER_RAD_S, _as_signal, _sample_rate
from .spectra import _amplitude, _frame_spectra, _hop


def campbell(t, x, speed, nperseg: int | None = None, overlap: float = 0.5, window="hann",
             scaling: str = "rms", max_frequency_hz: float | None = None):
    """Time-frequency map (short-time Fourier transform) of a run-up against shaft speed.

    Parameters
    ----------
    t : (n,) array, s, uniform. x : (n,) or (n, n_channels) array. speed : (n,) rad/s.
    nperseg : samples per segment; default ``round(fs / 10 Hz)`` (10 Hz resolution).
    overlap, window, scaling : as :func:`harness.orders.spectra.order_spectra`, in the
        time domain (same amplitude correction: an on-bin steady sinusoid reads its RMS
        or peak).
    max_frequency_hz : drop bins above (default: keep up to the Nyquist).

    Returns
    -------
    frequency_hz : (n_freq,) array, Hz.
    rpm : (n_segments,) array, shaft speed at the segment centres, rpm.
    amplitude : (n_freq, n_segments[, n_channels]) array: FREQUENCY FIRST, then rpm.
    """
    t, x = _as_signal(t, x)
    speed = np.asarray(speed, dtype=float)
    fs = _sample_rate(t)
    if nperseg is None:
        nperseg = int(round(fs / 10.0))
    z, starts, _ = _frame_spectra(x, nperseg, _hop(nperseg, overlap), window)
    freq = np.fft.rfftfreq(nperseg, d=1.0 / fs)
    t_centre = t[0] + (starts + 0.5 * nperseg) / fs  # the periodic window's centre of weight
    rpm = np.interp(t_centre, t, speed) * RPM_PER_RAD_S
    amp = _amplitude(z, nperseg, scaling)
    if max_frequency_hz is not None:
        keep = freq <= max_frequency_hz
        freq, amp = freq[keep], amp[:, keep]
    return freq, rpm, np.swapaxes(amp, 0, 1)
