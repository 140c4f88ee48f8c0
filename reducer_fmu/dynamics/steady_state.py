"""Steady-state order response of the modal model: no time simulation (docs/method.md section 10).

At a constant pinion speed ``W`` (rad/s) and torque the model the FMU integrates is linear
and time-invariant (:mod:`reducer_fmu.dynamics.forced_response`, linearised eq. 42), and every excitation
channel ``c`` is a table ``u_c(phi)`` periodic in the pinion angle ``phi`` with the
excitation period ``P`` (:func:`reducer_fmu.excitation.waviness.excitation_period`). Written as a
Fourier series in pinion orders ``O`` (cycles per pinion revolution, eq. 43),

    u_c(phi) = sum_O U_c(O) exp(i O phi),   O = k 2 pi / P, k integer,

the response is the sum of the steady-state responses to each term. With ``phi = W t``
term ``O`` has the circular frequency ``w_e = O W``, and the modal coordinate ``j`` (eq. 41,
modal force ``gamma_cj u_c``) answers with ``eta_j = sum_c gamma_cj U_c(O) / (w_j^2 - w_e^2 +
2 i zeta_j w_j w_e)``. An acceleration output with modal row ``r`` reads

    A_r(O, W) = -w_e^2 sum_j r_j eta_j                                    (eq. S1)

(the FMU's output ``r (gamma u - 2 zeta w eta' - w^2 eta)`` is exactly ``r eta''``, so eq. S1
holds for it term by term). ``A_r`` is the two-sided complex coefficient: the real signal
carries order ``O`` with peak amplitude ``2 |A_r|`` and RMS ``sqrt(2) |A_r|``.

The Fourier coefficients are those of the excitation exactly as the FMU reads it
(eq. S2): periodic-linear interpolation of the ``n`` table samples ``u_j`` at ``phi_j = j P/n``
has the coefficient

    U(O) = (1/n) sum_j u_j exp(-i O phi_j) * sinc^2(O dphi / 2),  dphi = P / n,

(``sinc x = sin x / x``, the transform of the hat function), and the FMU takes the
excitation linear in time between sub-step angles ``ds = W h / m`` apart (exact
first-order hold, ``m`` sub-steps per communication step ``h``), which multiplies the
order's coefficient by ``sinc^2(O ds / 2)`` (eq. S3). Both factors are 1 - (O dphi)^2 / 12 to
first order: 0.987 and 0.996 for order 93 of the default model at 6000 rpm. Torque and
speed enter through the bilinear blend of the four table columns around the operating
point, as in the FMU (coefficients blend linearly).

Arrays in, arrays out: :func:`fourier_coefficients` and :func:`order_response` are plain
functions of arrays (SI, conventions above); :func:`steady_state_orders` applies them to a
:class:`reducer_fmu.dynamics.forced_response.DynamicModel`. The channel and output lists are read by
:func:`excitation_channels` and :func:`acceleration_outputs`, the one place that knows
how the dynamic model stores them (CONTRACTS.md C1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import forced_response as dynamics
from .input_checks import check_inputs
from .table_lookup import _columns_of

TWO_PI = 2.0 * math.pi
#: orders whose ``O P / (2 pi)`` is this close to an integer count as harmonics of the period
HARMONIC_TOL = 1e-6


@dataclass(frozen=True)
class Channel:
    """One excitation channel: modal force per unit of the table (n_modes,) and its table.

    ``table`` is (n_angle, n_columns): one excitation period of samples along the angle,
    one column per (torque, speed) grid point in the dynamic model's column order.
    """

    name: str
    force: np.ndarray
    table: np.ndarray


def excitation_channels(dm) -> list[Channel]:
    """The excitation columns of a dynamic model (CONTRACTS.md C1): the STE fluctuation "te" and
    the load-centre and friction columns that are on (:attr:`reducer_fmu.dynamics.forced_response.DynamicModel.channel_columns`).

    Each column's modal force includes the model's ``excitation_gain`` and its switch.
    """
    cols = getattr(dm, "channel_columns", None)
    if cols is not None:
        return [Channel(c.name, np.asarray(c.gamma, dtype=float) * (dm.excitation_gain * c.switch),
                        np.ascontiguousarray(np.asarray(c.table, dtype=float).T)) for c in cols]
    return [Channel("te", dm.excitation_gain * np.asarray(dm.gamma, dtype=float), _period_of(dm, dm.dste_t))]


def acceleration_outputs(dm, names=None) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and modal rows (n_out, n_modes) of the acceleration outputs of a dynamic model.

    All of them by default, in the model's order (the 4 bearing seats x, y, z, then its
    sensors, CONTRACTS.md C1), or those named in ``names``, in that order.
    """
    all_names = tuple(getattr(dm, "acc_names", dynamics.OUTPUT_NAMES[:dm.phi_out.shape[0]]))
    if names is None:
        return all_names, np.asarray(dm.phi_out, dtype=float)
    missing = [n for n in names if n not in all_names]
    if missing:
        raise ValueError(f"no acceleration output(s) {missing} in the model (it has {', '.join(all_names)})")
    idx = [all_names.index(n) for n in names]
    return tuple(names), np.asarray(dm.phi_out, dtype=float)[idx]


def _period_of(dm, table_t) -> np.ndarray:
    """One period (n_angle, n_columns) of a transposed, padded table of the dynamic model."""
    n_angle = int(round(dm.period / dm.d_angle))
    return np.ascontiguousarray(np.asarray(table_t, dtype=float)[:, :n_angle].T)


def _sinc2(x):
    return np.sinc(np.asarray(x, dtype=float) / math.pi) ** 2


def fourier_coefficients(table, period: float, orders, hold: bool = True) -> np.ndarray:
    """Two-sided Fourier coefficients of a periodic table at pinion orders (eq. S2).

    Parameters
    ----------
    table : (n_angle,) or (n_angle, n_columns) array: samples at ``phi_j = j period / n_angle``.
    period : float, rad of pinion rotation after which the table repeats.
    orders : (n_orders,) array, cycles per pinion revolution. An order that is not a
        harmonic of the period (``O period / 2 pi`` not an integer) has no content: 0.
    hold : True (default) for the coefficient of the periodic-linear interpolant the FMU
        reads (factor ``sinc^2(O dphi / 2)``); False for the plain DFT of the samples.

    Returns
    -------
    (n_orders[, n_columns]) complex array, unit of ``table``: ``u(phi) = sum U(O) e^{i O phi}``
    over positive and negative orders, so a real table holds order ``O`` with peak amplitude
    ``2 |U(O)|``.
    """
    u = np.asarray(table, dtype=float)
    orders = np.atleast_1d(np.asarray(orders, dtype=float))
    n = u.shape[0]
    phi = np.arange(n) * (period / n)
    k = orders * period / TWO_PI
    harmonic = np.abs(k - np.round(k)) < HARMONIC_TOL
    kernel = np.exp(-1j * np.outer(np.round(k) * TWO_PI / period, phi)) / n  # (n_orders, n_angle)
    c = kernel @ u
    c = c * harmonic.reshape((-1,) + (1,) * (c.ndim - 1))
    if hold:
        c = c * _sinc2(orders * (period / n) / 2.0).reshape((-1,) + (1,) * (c.ndim - 1))
    return c


def order_response(omega, zeta, rows, forces, coefficients, w_e) -> np.ndarray:
    """Complex steady-state acceleration of each output at each excitation frequency (eq. S1).

    Parameters
    ----------
    omega, zeta : (n_modes,) modal circular frequencies (rad/s) and damping ratios.
    rows : (n_out, n_modes) modal output rows (acceleration per unit modal acceleration).
    forces : (n_channels, n_modes) modal force per unit of each channel's excitation.
    coefficients : (n_channels, ...) complex, each channel's Fourier coefficient at the
        operating points ``...`` (e.g. (n_speeds, n_orders)).
    w_e : (...) excitation circular frequency ``O W`` of each point, rad/s.

    Returns
    -------
    (..., n_out) complex array: two-sided coefficient ``A_r`` (unit of ``rows`` x modal
    acceleration, m/s2 for the housing outputs).
    """
    omega = np.asarray(omega, dtype=float)
    zeta = np.asarray(zeta, dtype=float)
    rows = np.asarray(rows, dtype=float)
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    coefficients = np.asarray(coefficients, dtype=complex)
    w_e = np.asarray(w_e, dtype=float)
    if coefficients.shape[0] != forces.shape[0] or coefficients.shape[1:] != w_e.shape:
        raise ValueError(f"coefficients {coefficients.shape} must be (n_channels={forces.shape[0]}, *{w_e.shape})")
    modal_force = np.tensordot(coefficients, forces, axes=(0, 0))  # (..., n_modes)
    we = w_e[..., None]
    eta = modal_force / (omega**2 - we**2 + 2j * zeta * omega * we)
    return (-(w_e**2))[..., None] * (eta @ rows.T)


@dataclass(frozen=True)
class SteadyState:
    """Steady-state amplitude of every tracked order at every speed (:func:`steady_state_orders`).

    ``amplitude`` (n_speeds, n_orders, n_out): RMS or peak per ``scaling`` (m/s2),
    ``complex_amplitude`` the two-sided complex coefficients, ``rpm`` the pinion speeds,
    ``orders`` in pinion orders, ``outputs`` the output names, ``torque`` N.m.
    """

    rpm: np.ndarray
    orders: np.ndarray
    outputs: tuple
    amplitude: np.ndarray
    complex_amplitude: np.ndarray
    scaling: str
    torque: float
    hold_step_s: float | None


def steady_state_orders(dm, orders, speeds, torque: float, scaling: str = "rms",
                        step_size: float | None = None, outputs=None) -> SteadyState:
    """Steady-state order response of a dynamic model at a list of constant speeds.

    Parameters
    ----------
    dm : :class:`reducer_fmu.dynamics.forced_response.DynamicModel`.
    orders : (n_orders,) pinion orders (cycles/rev).
    speeds : (n_speeds,) pinion speeds, rad/s, inside the tables (> 0).
    torque : input torque, N.m, inside the tables.
    scaling : "rms" (default) or "peak" amplitude of the real signal.
    step_size : the FMU communication step (s) of the time simulation to compare with: its
        first-order-hold factor ``sinc^2(O ds / 2)`` is applied (eq. S3); None leaves it out
        (the response to the table as interpolated in angle, the limit of small steps).
        Not included (the time simulation's sampled outputs carry them, folded onto the
        order): the images of that hold around multiples of the sub-step rate and table
        content above the Nyquist frequency (``tests/test_steady_state.py``).
    outputs : acceleration output names (default all: seats, then sensors).
    """
    if scaling not in ("rms", "peak"):
        raise ValueError(f"scaling must be 'rms' or 'peak', got {scaling!r}")
    orders = np.atleast_1d(np.asarray(orders, dtype=float))
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if np.any(speeds <= 0):
        raise ValueError("speeds must be > 0 rad/s")
    if not torque > 0.0:
        raise ValueError(f"steady-state orders are those of the drive flank's linear model (torque > 0), got "
                         f"{torque:g} N.m: the coast flank and the nonlinear mesh run in time only")
    for s in speeds[[0, -1]]:
        check_inputs(dm, float(s), float(torque))
    chans = excitation_channels(dm)
    names, rows = acceleration_outputs(dm, outputs)
    # blend weights of the 4 table columns around each operating point, as the FMU
    n_cols = chans[0].table.shape[1]
    weights = np.zeros((speeds.size, n_cols))
    cols, w = _columns_of(dm, np.full(speeds.size, float(torque)), speeds)  # (n_speeds, 4), as _columns at each
    np.add.at(weights, (np.repeat(np.arange(speeds.size), cols.shape[1]), cols.ravel()), w.ravel())
    coef = np.stack([weights @ fourier_coefficients(c.table, dm.period, orders).T for c in chans])  # (ch, sp, ord)
    if step_size is not None:
        m = dynamics.propagator(dm, float(step_size)).m
        ds = speeds * step_size / m
        coef = coef * _sinc2(np.outer(ds, orders) / 2.0)[None]
    w_e = np.outer(speeds, orders)
    a = order_response(dm.omega, dm.zeta, rows, np.stack([c.force for c in chans]), coef, w_e)
    amp = np.abs(a) * (math.sqrt(2.0) if scaling == "rms" else 2.0)
    return SteadyState(speeds * 60.0 / TWO_PI, orders, names, amp, a, scaling, float(torque),
                       None if step_size is None else float(step_size))
