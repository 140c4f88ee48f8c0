"""Computed order tracking, second half: order spectra, order cuts and order maps of a run-up.

Arrays in, arrays out, in the style of :mod:`scipy.signal`. The time signal is first
resampled to a grid uniform in shaft angle (:mod:`harness.orders.angle_domain`, which also states
the unit and order conventions); this module reads orders off that angle-domain signal in
blocks of whole revolutions. docs/method.md section 8 describes the chain and its
settings.

Blocks
------
A block is ``revs_per_block`` revolutions (``N = samples_per_rev * revs_per_block``
samples) multiplied by a window (Hann by default). Consecutive blocks start
``hop_revs`` revolutions apart (default 1 revolution: an order cut has one point per
revolution, so a resonance crossed quickly is not stepped over). A block stands for the
speed at its centre angle, which the symmetric window weights most; the speed changes
by ``rpm_end - rpm_start`` over it (the *speed smear*, :class:`OrderCut`). The first block
centre is half a block after the start of the record and the last one half a block
before its end: an order cut covers the ramp only between those speeds, and the plots
mark the rest as a gap rather than extrapolating.

Amplitude of an order (:func:`order_amplitudes`)
------------------------------------------------
Each block is correlated with the complex exponential of the exact order,
``Z(O) = sum_n w_n x_n exp(-i 2 pi O n / S) / sum_n w_n`` (a single-frequency DFT), and
the amplitude of a sinusoidal order is ``2 |Z|`` (peak) or ``sqrt(2) |Z|`` (RMS). The
division by ``sum(w)`` (coherent gain) makes a stationary order read its true value
whatever the window. When ``O * revs_per_block`` is an integer the order sits on a bin
of the block's FFT and ``Z`` is that bin exactly; orders off the bins (a gear's
waviness orders ``q2 z1 / z2``) are read at their own frequency rather than at the
nearest bin. The same function reads a constant-speed record (one block, e.g. whole
excitation periods with ``window="boxcar"``, where every harmonic of the period is exact).

``scaling="rms"`` (the default everywhere) gives the RMS of a sinusoidal component,
``scaling="peak"`` its amplitude (``sqrt(2)`` times the RMS); units are those of ``x``
(m/s2 for accelerations).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .angle_domain import RPM_PER_RAD_S, TWO_PI, _as_signal, resample_angle, samples_per_rev_for, shaft_angle

SCALINGS = ("rms", "peak")
_CHUNK_BLOCKS = 32  # blocks correlated at once: bounds the copy of overlapping frames


def _check_scaling(scaling: str) -> None:
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")


# --------------------------------------------------------------------------- block spectra
def _get_window(window, nperseg: int) -> np.ndarray:
    """:func:`scipy.signal.get_window` (periodic form); the boxcar of a DOE window (ones, as
    scipy's) without importing scipy.signal, ~0.8 CPU-s in each DOE worker process."""
    if isinstance(window, str) and window == "boxcar":
        return np.ones(nperseg)
    from scipy import signal

    return signal.get_window(window, nperseg, fftbins=True)


def _frame_spectra(x, nperseg: int, hop: int, window):
    """Windowed rfft of overlapping frames of ``x`` along axis 0.

    Returns ``Z`` of shape ``(n_frames, nperseg//2 + 1[, n_channels])`` normalised by
    ``sum(window)`` (so an on-bin sinusoid of amplitude A gives ``|Z| = A/2``; this is
    ``scipy.signal.stft(..., scaling="spectrum", boundary=None, padded=False)``), the
    frame start indices and the window.
    """
    if x.shape[0] < nperseg:
        raise ValueError(f"record of {x.shape[0]} samples is shorter than one block of {nperseg}")
    w = _get_window(window, nperseg)
    starts = np.arange(0, x.shape[0] - nperseg + 1, hop)
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=0)[starts]  # (nf, [nch,] N)
    z = np.fft.rfft(frames * w, axis=-1) / w.sum()
    if x.ndim == 2:
        z = np.moveaxis(z, 1, 2)
    return z, starts, w


def _one_sided_factor(n_bins: int, nperseg: int) -> np.ndarray:
    """2 for bins that stand for a +/- frequency pair, 1 for DC and (even N) Nyquist."""
    f = np.full(n_bins, 2.0)
    f[0] = 1.0
    if nperseg % 2 == 0:
        f[-1] = 1.0
    return f


def _amplitude(z, nperseg: int, scaling: str):
    """Amplitude of a sinusoid on each bin from the normalised spectrum (see _frame_spectra)."""
    _check_scaling(scaling)
    fac = _one_sided_factor(z.shape[1], nperseg).reshape((1, -1) + (1,) * (z.ndim - 2))
    peak = fac * np.abs(z)
    if scaling == "peak":
        return peak
    # DC and Nyquist: their peak is their RMS; elsewhere RMS = peak / sqrt(2)
    rms_fac = np.where(fac == 2.0, 1.0 / math.sqrt(2.0), 1.0)
    return peak * rms_fac


def _block_length(samples_per_rev: int, revs_per_block: float) -> int:
    n = samples_per_rev * revs_per_block
    if abs(n - round(n)) > 1e-9 or round(n) < 2:
        raise ValueError(f"samples_per_rev * revs_per_block must be an integer >= 2, got {n}")
    return int(round(n))


def _hop(nperseg: int, overlap: float) -> int:
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"overlap must be in [0, 1), got {overlap}")
    return max(1, int(round(nperseg * (1.0 - overlap))))


def _hop_samples(samples_per_rev: int, hop_revs: float) -> int:
    if not hop_revs > 0:
        raise ValueError(f"hop_revs must be > 0, got {hop_revs}")
    return max(1, int(round(samples_per_rev * hop_revs)))


def order_spectra(angle_grid, x_res, samples_per_rev: int, revs_per_block: float, overlap: float = 0.5,
                  window="hann", scaling: str = "rms"):
    """Order spectra over blocks of whole revolutions of an angle-domain signal.

    Parameters
    ----------
    angle_grid : (m,) array, rad, uniform with step ``2 pi / samples_per_rev``.
    x_res : (m,) or (m, n_channels) array (:func:`harness.orders.angle_domain.resample_angle`).
    samples_per_rev : int, samples per revolution of ``x_res``.
    revs_per_block : revolutions per FFT block; order resolution = ``1 / revs_per_block``.
        ``samples_per_rev * revs_per_block`` must be an integer.
    overlap : fraction of a block shared with the next one, in [0, 1).
    window : any :func:`scipy.signal.get_window` spec (periodic form).
    scaling : ``"rms"`` (default) or ``"peak"``: the value read on the bin of a
        sinusoidal component of that order. Window correction: the DFT is divided by
        ``sum(window)`` (the coherent gain times the block length, 0.5 N for Hann) and
        doubled for the one-sided spectrum (not at order 0 nor at the Nyquist order),
        which is exact for an order on a bin. An order sits on a bin iff
        ``order * revs_per_block`` is an integer. For broadband content use the
        power sum of :func:`order_cut` (``half_width_bins``), which divides by the
        equivalent noise bandwidth instead.

    Returns
    -------
    orders : (n_orders,) array, ``k / revs_per_block`` up to ``samples_per_rev / 2``
        (only orders up to the resampling's ``max_order`` are alias-free).
    centre_angle : (n_blocks,) array, rad, shaft angle at the centre of each block
        (map it to time with ``np.interp(centre_angle, angle_grid, t_at_angle)``).
    amplitude : (n_blocks, n_orders[, n_channels]) array, unit of ``x_res``.
    """
    angle_grid = np.asarray(angle_grid, dtype=float)
    x_res = np.asarray(x_res, dtype=float)
    if x_res.shape[0] != angle_grid.size:
        raise ValueError(f"x_res {x_res.shape} does not match angle_grid {angle_grid.shape}")
    nperseg = _block_length(samples_per_rev, revs_per_block)
    z, starts, _ = _frame_spectra(x_res, nperseg, _hop(nperseg, overlap), window)
    orders = np.fft.rfftfreq(nperseg, d=1.0 / samples_per_rev)
    centre_angle = angle_grid[0] + (starts + 0.5 * nperseg) * (TWO_PI / samples_per_rev)
    return orders, centre_angle, _amplitude(z, nperseg, scaling)


# --------------------------------------------------------------------------- the order estimator
def order_amplitudes(x_res, samples_per_rev: int, orders, revs_per_block: float, hop_revs: float | None = None,
                     window="hann", scaling: str = "rms"):
    """Amplitude of given orders in blocks of an angle-domain signal (module docstring).

    This is the one order-amplitude estimator of the harness: the run-up's order cuts and
    the DOE's per-order metrics both call it.

    Parameters
    ----------
    x_res : (m,) or (m, n_channels) array sampled uniformly in shaft angle, any unit.
    samples_per_rev : int, samples per revolution ``S`` of ``x_res``.
    orders : float or (n_orders,) array, cycles per revolution, ``0 <= O < S / 2``; any
        value (on a bin or not).
    revs_per_block : revolutions per block (``S * revs_per_block`` must be an integer);
        the whole record for a constant-speed measurement.
    hop_revs : revolutions between block starts (default: one block, no overlap).
    window : :func:`scipy.signal.get_window` spec; ``"boxcar"`` for a record of whole
        periods of the excitation at constant speed (exact for every harmonic).
    scaling : ``"rms"`` (default) or ``"peak"``.

    Returns
    -------
    starts : (n_blocks,) int array, first sample of each block.
    amplitude : (n_blocks, n_orders[, n_channels]) array, unit of ``x_res`` (the order axis
        is dropped when ``orders`` is a scalar).
    """
    _check_scaling(scaling)
    x = np.asarray(x_res, dtype=float)
    scalar = np.ndim(orders) == 0
    o = np.atleast_1d(np.asarray(orders, dtype=float))
    if np.any(o < 0) or np.any(o >= samples_per_rev / 2.0):
        raise ValueError(f"orders must be in [0, samples_per_rev / 2 = {samples_per_rev / 2:g}), got {o}")
    nperseg = _block_length(samples_per_rev, revs_per_block)
    hop = nperseg if hop_revs is None else _hop_samples(samples_per_rev, hop_revs)
    if x.shape[0] < nperseg:
        raise ValueError(f"record of {x.shape[0]} samples is shorter than one block of {nperseg}")
    w = _get_window(window, nperseg)
    n = np.arange(nperseg)
    kernel = (w / w.sum())[:, None] * np.exp(-1j * TWO_PI / samples_per_rev * np.outer(n, o))  # (N, n_orders)
    # the real and imaginary parts side by side: one real matrix product per chunk (a complex
    # kernel would make numpy cast every frame to complex and loop over the blocks)
    kernel_ri = np.ascontiguousarray(np.concatenate([kernel.real, kernel.imag], axis=1))  # (N, 2 n_orders)
    starts = np.arange(0, x.shape[0] - nperseg + 1, hop)
    # a strided view, no copy: each chunk is copied for the product alone (indexing the view with
    # ``starts`` would copy every overlapping frame at once, nperseg / hop times the record)
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=0)[::hop]  # (nb, [nch,] N)
    z = np.empty(frames.shape[:-1] + (o.size,), dtype=complex)
    for i in range(0, starts.size, _CHUNK_BLOCKS):
        chunk = frames[i:i + _CHUNK_BLOCKS]
        ri = np.ascontiguousarray(chunk).reshape(-1, nperseg) @ kernel_ri
        z[i:i + _CHUNK_BLOCKS] = (ri[:, :o.size] + 1j * ri[:, o.size:]).reshape(chunk.shape[:-1] + (o.size,))
    if x.ndim == 2:
        z = np.moveaxis(z, 1, 2)  # (nb, n_orders, nch)
    fac = np.where(o > 0, 2.0, 1.0).reshape((1, -1) + (1,) * (z.ndim - 2))
    amp = fac * np.abs(z)
    if scaling == "rms":
        amp = amp * np.where(fac == 2.0, 1.0 / math.sqrt(2.0), 1.0)
    return starts, (amp[:, 0] if scalar else amp)


# --------------------------------------------------------------------------- run-up tracking
@dataclass(frozen=True)
class BlockSettings:
    """How order amplitudes are read from a run-up: stated in the report and in resonances.json."""

    samples_per_rev: int
    revs_per_block: float
    hop_revs: float
    window: str
    scaling: str
    max_order: float  # highest order kept alias-free by the resampling

    @property
    def order_resolution(self) -> float:
        return 1.0 / self.revs_per_block

    @property
    def overlap(self) -> float:
        return 1.0 - self.hop_revs / self.revs_per_block

    def as_dict(self) -> dict:
        return {**asdict(self), "order_resolution": self.order_resolution, "overlap": self.overlap}


@dataclass(frozen=True)
class OrderCut:
    """Order cuts of a run-up (:func:`track_orders`).

    ``rpm`` (n_blocks,) speed at the block centres; ``rpm_start`` / ``rpm_end`` the speed
    at the first and last sample of each block (their difference is the block's speed
    smear); ``record_rpm`` the speed at the start and the end of the analysed record (the
    cut covers only ``rpm[0] .. rpm[-1]`` of it); ``amplitude`` (n_blocks, n_orders[,
    n_channels]), RMS or peak per ``settings.scaling``, unit of the signal; ``time``
    (n_blocks,) s, when the shaft passes each block centre.
    """

    orders: np.ndarray
    rpm: np.ndarray
    rpm_start: np.ndarray
    rpm_end: np.ndarray
    record_rpm: tuple
    amplitude: np.ndarray
    settings: BlockSettings
    time: np.ndarray | None = None  # a drive cycle's speed is not monotonic: its cuts are read against time

    @property
    def speed_smear_rpm(self) -> np.ndarray:
        return self.rpm_end - self.rpm_start


def _resampled(t, x, speed, max_order, samples_per_rev, attenuation_db):
    """Shared first step of the run-up analyses: checks, angle, anti-aliased angular resampling."""
    t, x = _as_signal(t, x)
    speed = np.asarray(speed, dtype=float)
    if speed.shape != t.shape:
        raise ValueError(f"speed must have the shape of t {t.shape}, got {speed.shape}")
    if np.any(speed <= 0):
        raise ValueError("speed must be > 0 rad/s throughout: trim any standstill")
    if samples_per_rev is None:
        samples_per_rev = samples_per_rev_for(max_order, speed.min(), speed.max())
    angle = shaft_angle(t, speed)
    grid, x_res, t_at = resample_angle(t, x, angle, samples_per_rev, max_order, attenuation_db=attenuation_db)
    return t, speed, samples_per_rev, grid, x_res, t_at


def _rpm_at(index, grid, t_at, t, speed):
    """Shaft speed (rpm) where the angle grid passes (fractional) sample ``index``."""
    step = grid[1] - grid[0]
    return np.interp(np.interp(grid[0] + np.asarray(index, dtype=float) * step, grid, t_at), t, speed) * RPM_PER_RAD_S


def track_orders(t, x, speed, orders, samples_per_rev: int | None = None, revs_per_block: float = 8,
                 hop_revs: float = 1.0, window="hann", scaling: str = "rms", max_order: float | None = None,
                 attenuation_db: float = 100.0) -> OrderCut:
    """Order cuts of a run-up: the amplitude of each order, block by block, against speed.

    Parameters
    ----------
    t : (n,) array, s, uniform. x : (n,) or (n, n_channels) array (m/s2).
    speed : (n,) array, shaft speed, rad/s, > 0.
    orders : float or sequence of floats > 0 (on a bin or not, :func:`order_amplitudes`).
    samples_per_rev : default :func:`harness.orders.angle_domain.samples_per_rev_for` ``(max_order, ...)``.
    revs_per_block : revolutions per block (order resolution ``1 / revs_per_block``).
    hop_revs : revolutions between block starts (default 1).
    window, scaling : as :func:`order_amplitudes`.
    max_order : highest order kept alias-free; default ``1.1 * max(orders)``.
    attenuation_db : alias rejection of the anti-alias FIR, dB.
    """
    _check_scaling(scaling)
    o = np.atleast_1d(np.asarray(orders, dtype=float))
    if o.size == 0 or np.any(o <= 0):
        raise ValueError("orders must be > 0")
    if max_order is None:
        max_order = 1.1 * o.max()
    if o.max() > max_order:
        raise ValueError(f"order {o.max():g} is above max_order {max_order:g}")
    t, speed, s, grid, x_res, t_at = _resampled(t, x, speed, max_order, samples_per_rev, attenuation_db)
    nperseg = _block_length(s, revs_per_block)
    starts, amp = order_amplitudes(x_res, s, o, revs_per_block, hop_revs, window, scaling)
    settings = BlockSettings(int(s), float(revs_per_block), float(hop_revs), str(window), scaling, float(max_order))
    return OrderCut(o, _rpm_at(starts + 0.5 * nperseg, grid, t_at, t, speed), _rpm_at(starts, grid, t_at, t, speed),
                    _rpm_at(starts + nperseg - 1, grid, t_at, t, speed),
                    (float(speed[0] * RPM_PER_RAD_S), float(speed[-1] * RPM_PER_RAD_S)), amp, settings,
                    np.interp(grid[0] + (starts + 0.5 * nperseg) * (grid[1] - grid[0]), grid, t_at))


def blocks_at_resolution(rpm, step: float) -> np.ndarray:
    """Indices of the blocks nearest each multiple of ``step`` (rpm) within ``rpm``'s range, once each.

    ``rpm`` (n_blocks,) increasing block-centre speeds. A cut with blocks closer than ``step``
    keeps one block per step (the one nearest the grid speed, its own reading at its own
    speed, nothing interpolated); where blocks are farther apart every block is kept.
    """
    rpm = np.asarray(rpm, dtype=float)
    if rpm.size == 0:
        return np.zeros(0, dtype=int)
    if not step > 0:
        raise ValueError(f"step must be > 0 rpm, got {step}")
    grid = np.arange(math.ceil(rpm[0] / step), math.floor(rpm[-1] / step) + 1) * step
    i = np.clip(np.searchsorted(rpm, grid), 1, max(rpm.size - 1, 1))
    nearest = np.where(np.abs(rpm[i - 1] - grid) <= np.abs(rpm[np.minimum(i, rpm.size - 1)] - grid), i - 1,
                       np.minimum(i, rpm.size - 1))
    return np.unique(np.concatenate([[0], nearest, [rpm.size - 1]]))


def order_cut(t, x, speed, order, samples_per_rev: int | None = None, revs_per_block: float = 8,
              hop_revs: float = 1.0, window="hann", scaling: str = "rms", half_width_bins: int = 0,
              max_order: float | None = None, attenuation_db: float = 100.0):
    """Amplitude of one or several orders against shaft speed: ``(rpm, amplitude)``.

    As :func:`track_orders` (which also gives the block speeds and settings), plus:

    half_width_bins : 0 (default) reads each order exactly (:func:`order_amplitudes`).
        ``k > 0`` sums the power of the ``2k+1`` bins around the order and divides by the
        window's equivalent noise bandwidth ``N sum(w^2) / sum(w)^2`` bins: the band RMS,
        which keeps an order whose amplitude changes within a block (and broadband
        content) at its energy; the orders must then sit on bins (``order *
        revs_per_block`` integer). For Hann an on-bin order is entirely in +/-1 bin.

    Returns
    -------
    rpm : (n_blocks,) array, shaft speed at the block centres, rpm.
    amplitude : (n_blocks[, n_orders][, n_channels]) array: the order axis is present iff
        ``order`` is a sequence. RMS or peak per ``scaling``, unit of ``x``.
    """
    scalar = np.ndim(order) == 0
    if half_width_bins == 0:
        cut = track_orders(t, x, speed, np.atleast_1d(order), samples_per_rev, revs_per_block, hop_revs, window,
                           scaling, max_order, attenuation_db)
        return cut.rpm, (cut.amplitude[:, 0] if scalar else cut.amplitude)
    _check_scaling(scaling)
    orders_req = np.atleast_1d(np.asarray(order, dtype=float))
    if np.any(orders_req <= 0):
        raise ValueError("orders must be > 0")
    if max_order is None:
        max_order = 1.1 * orders_req.max()
    kbin = orders_req * revs_per_block
    if np.any(np.abs(kbin - np.round(kbin)) > 1e-6):
        raise ValueError(f"the power sum needs order * revs_per_block integers (orders on bins); got {kbin}")
    kbin = np.round(kbin).astype(int)
    t, speed, s, grid, x_res, t_at = _resampled(t, x, speed, max_order, samples_per_rev, attenuation_db)
    nperseg = _block_length(s, revs_per_block)
    z, starts, w = _frame_spectra(x_res, nperseg, _hop_samples(s, hop_revs), window)
    k = int(half_width_bins)
    if np.any(kbin - k < 1):
        raise ValueError("the summation band must not reach order 0")
    enbw = nperseg * np.sum(w**2) / np.sum(w) ** 2
    idx = kbin[:, None] + np.arange(-k, k + 1)[None, :]  # (n_orders, 2k+1)
    power = np.sum(np.abs(z[:, idx]) ** 2, axis=2)  # (n_blocks, n_orders[, nch])
    amp = 2.0 * np.sqrt(power / enbw)  # peak of the equivalent sinusoid
    if scaling == "rms":
        amp = amp / math.sqrt(2.0)
    rpm = _rpm_at(starts + 0.5 * nperseg, grid, t_at, t, speed)
    return rpm, (amp[:, 0] if scalar else amp)


def order_map(t, x, speed, max_order: float, samples_per_rev: int | None = None, revs_per_block: float = 8,
              hop_revs: float = 1.0, window="hann", scaling: str = "rms", attenuation_db: float = 100.0):
    """Order x rpm amplitude matrix of a run-up, for a colour map.

    Parameters as :func:`track_orders`; ``max_order`` is the highest order shown (and kept
    alias-free). The map reads the FFT bins of each block (``k / revs_per_block``).

    Returns
    -------
    orders : (n_orders,) array, ``0 .. max_order`` in steps of ``1 / revs_per_block``.
    rpm : (n_blocks,) array, rpm at the block centres.
    amplitude : (n_orders, n_blocks[, n_channels]) array: ORDER FIRST, then rpm (ready
        for ``pcolormesh(rpm, orders, amplitude)``); RMS or peak, unit of ``x``.
    """
    t, speed, s, grid, x_res, t_at = _resampled(t, x, speed, max_order, samples_per_rev, attenuation_db)
    nperseg = _block_length(s, revs_per_block)
    z, starts, _ = _frame_spectra(x_res, nperseg, _hop_samples(s, hop_revs), window)
    orders = np.fft.rfftfreq(nperseg, d=1.0 / s)
    keep = orders <= max_order + 1e-9
    amp = _amplitude(z[:, keep], nperseg, scaling)
    return orders[keep], _rpm_at(starts + 0.5 * nperseg, grid, t_at, t, speed), np.swapaxes(amp, 0, 1)
