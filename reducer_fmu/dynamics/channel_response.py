"""Each excitation channel's own response: one channel alone, or all of them in one pass.

The dynamic model (:mod:`reducer_fmu.dynamics.forced_response`) is linear in its excitation columns
(docs/excitation.md), so its response is the sum of the responses to each channel
alone. :func:`only_channel` gives the model driven by one channel (same modes, tables
and propagation); :func:`simulate_channels` propagates one modal state per channel in a
single pass with the model's own step matrix, for the channel shares of a run.
Units as :mod:`reducer_fmu.dynamics.forced_response` (SI; accelerations m/s2).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .forced_response import initial_state, outputs, propagator
from .input_checks import check_inputs
from .modal_model import STATE_SIZE_FIXED, DynamicModel
from .table_lookup import _columns_of


def only_channel(dm: DynamicModel, channel: str) -> DynamicModel:
    """A copy of ``dm`` driven by one of its channels alone (same modes, tables and propagation)."""
    if channel not in dm.channel_names:
        raise ValueError(f"channel {channel!r} is not on in this model (on: {', '.join(dm.channel_names)})")
    keep = [c for c in range(dm.n_x) if dm.x_channel[c] == channel]
    return dataclasses.replace(
        dm, channel_names=(channel,), te_gain=1.0 if channel == "te" else 0.0,
        x_names=tuple(dm.x_names[c] for c in keep), x_channel=tuple(dm.x_channel[c] for c in keep),
        x_units=tuple(dm.x_units[c] for c in keep),
        x_gamma=dm.x_gamma[keep] if keep else None,
        x_t=np.ascontiguousarray(dm.x_t[:, [0] + [1 + c for c in keep]]) if keep else None,
        x_mean=dm.x_mean[keep] if keep else None, x_r_mesh=dm.x_r_mesh[keep] if keep else None,
        x_r_out=dm.x_r_out[keep] if keep else None)


def simulate_channels(dm: DynamicModel, speed, torque, h: float) -> dict:
    """Seat accelerations of each channel that is on, each channel alone: ``{channel: (n+1, 12)}``.

    One pass: a modal state per channel, all propagated with the matrix of :func:`simulate`
    (each channel's state sees only its own columns). The model
    is linear in the channels, so the responses add up to that of ``dm`` (to rounding) and
    give each channel's share of the seat response. Rows as :func:`simulate`.
    """
    # the decomposition is the linear model's (a nonlinear-mesh dm carries it too): its step
    dm = dataclasses.replace(dm, mesh_model="linear")
    speed = np.asarray(speed, dtype=float)
    torque = np.broadcast_to(np.asarray(torque, dtype=float), speed.shape)
    prop = propagator(dm, h)
    n, m1, n_ch = dm.n_modes, prop.m + 1, len(dm.channel_names)
    # rows of the input vector that belong to each channel: TE's m + 1, then each column's
    owner = ["te"] + list(dm.x_channel)
    X = np.zeros((2 * n, n_ch))
    acc = np.empty((len(speed) + 1, n_ch, 12))
    for j, c in enumerate(dm.channel_names):
        alone = only_channel(dm, c)
        x0 = initial_state(alone, float(speed[0]), float(torque[0]))
        X[:, j] = x0[STATE_SIZE_FIXED:]
        acc[0, j] = outputs(alone, propagator(alone, h), x0, float(speed[0]), float(torque[0]))[:12]
    slot = {c: j for j, c in enumerate(dm.channel_names)}
    own = [slot.get(name) for name in owner]  # each table column's channel state (None: that channel is off)
    # H's state block is the per-mode 2x2 transition (forced_response.propagator: 4 n of its (2 n)^2
    # entries) and the inputs do not depend on the state: the inputs' part of the new states and of
    # the seat rows are products over a block of steps, and only the per-mode transition runs step by
    # step. The one-matrix step's map at a fifth of its cost (the dense product read all of H every
    # step); the sums run in another order (results to rounding, ~1e-15 of the largest)
    H, n2 = prop.H, 2 * n
    t11, t12 = np.diagonal(H[:n, :n])[:, None].copy(), np.diagonal(H[:n, n:n2])[:, None].copy()
    t21, t22 = np.diagonal(H[n:n2, :n])[:, None].copy(), np.diagonal(H[n:n2, n:n2])[:, None].copy()
    H_in, H_ax, H_au = H[:n2, n2:], H[n2:n2 + 12, :n2], H[n2:n2 + 12, n2:]
    table = dm.x_t if dm.n_x else dm.dste_t[:, None, :]  # (columns, STE + further, angle), as _all_windows reads
    # each step's sub-step angles from the pinion angle at its start (a running sum, as step by step)
    inc = (speed * prop.h / prop.m)[:, None] * dm.sub_steps[:m1]
    phi = np.concatenate(([0.0], np.cumsum(inc[:-1, -1])))
    block = 2048
    for k0 in range(0, len(speed), block):
        k1 = min(len(speed), k0 + block)
        for s_, T_ in zip(speed[k0:k1].tolist(), torque[k0:k1].tolist()):
            check_inputs(dm, s_, T_)
        rows, w = _columns_of(dm, torque[k0:k1], speed[k0:k1])  # (K, 4) each
        angles = phi[k0:k1, None] + inc[k0:k1]
        a0 = np.fmod(angles[:, 0], dm.period) / dm.d_angle
        i0 = a0.astype(np.intp)
        rel = (angles - angles[:, :1]) / dm.d_angle + (a0 - i0)[:, None]
        j = rel.astype(np.intp)
        at = i0[:, None] + j  # (K, m1): the table position below each sub-step angle
        lo = np.einsum("kc,kcmx->kmx", w, table[rows[:, :, None], :, at[:, None, :]])
        hi = np.einsum("kc,kcmx->kmx", w, table[rows[:, :, None], :, at[:, None, :] + 1])
        u = lo + (rel - j)[:, :, None] * (hi - lo)  # (K, m1, 1 + n_x)
        U = np.zeros((k1 - k0, m1 * len(owner), n_ch))
        for c, j_ in enumerate(own):
            if j_ is not None:
                U[:, c * m1:(c + 1) * m1, j_] = u[:, :, c]
        G = H_in @ U  # (K, 2 n, n_ch): the inputs' part of each new state
        states = np.empty((k1 - k0, n2, n_ch))
        for i in range(k1 - k0):
            states[i] = X
            eta, vel = X[:n], X[n:]
            X = G[i]
            X[:n] += t11 * eta + t12 * vel
            X[n:] += t21 * eta + t22 * vel
        acc[k0 + 1:k1 + 1] = (H_ax @ states + H_au @ U).transpose(0, 2, 1)
    return {c: acc[:, j] for j, c in enumerate(dm.channel_names)}
