"""Each excitation channel's own response: one channel alone, or all of them in one pass.

The dynamic model (:mod:`reducer_fmu.dynamics.forced_response`) is linear in its excitation columns
(docs/excitation.md), so its response is the sum of the responses to each channel
alone. :func:`only_channel` gives the model driven by one channel (same modes, tables
and propagation); :func:`simulate_channels` propagates one modal state per channel in a
single pass with the model's own one-matrix step, for the channel shares of a run.
Units as :mod:`reducer_fmu.dynamics.forced_response` (SI; accelerations m/s2).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .forced_response import initial_state, outputs, propagator
from .input_checks import check_inputs
from .modal_model import STATE_SIZE_FIXED, DynamicModel
from .table_lookup import _all_windows, _columns, _table_at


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

    One pass: a modal state per channel, all propagated by one product per step with the
    matrix of :func:`simulate` (each channel's state sees only its own columns). The model
    is linear in the channels, so the responses add up to that of ``dm`` (to rounding) and
    give each channel's share of the seat response. Rows as :func:`simulate`.
    """
    # the decomposition is the linear model's (a nonlinear-mesh dm carries it too): its one-matrix step
    dm = dataclasses.replace(dm, mesh_model="linear")
    speed = np.asarray(speed, dtype=float)
    torque = np.broadcast_to(np.asarray(torque, dtype=float), speed.shape)
    prop = propagator(dm, h)
    n, m1, n_ch = dm.n_modes, prop.m + 1, len(dm.channel_names)
    # rows of the input vector that belong to each channel: TE's m + 1, then each column's
    owner = ["te"] + list(dm.x_channel)
    Z = np.zeros((2 * n + m1 * (1 + dm.n_x), n_ch))
    X = np.zeros((2 * n, n_ch))
    acc = np.empty((len(speed) + 1, n_ch, 12))
    for j, c in enumerate(dm.channel_names):
        alone = only_channel(dm, c)
        x0 = initial_state(alone, float(speed[0]), float(torque[0]))
        X[:, j] = x0[STATE_SIZE_FIXED:]
        acc[0, j] = outputs(alone, propagator(alone, h), x0, float(speed[0]), float(torque[0]))[:12]
    phi = 0.0
    slot = {c: j for j, c in enumerate(dm.channel_names)}
    # H's state block is the per-mode 2x2 transition (forced_response.propagator: 4 n of its (2 n)^2
    # entries): applied per mode, with the input columns and the 12 seat rows as products, it is the
    # one-matrix step's map at a sixth of its cost (the dense product read all of H every step); the
    # sums run in another order (results to rounding, ~1e-16 of the largest)
    H, n2 = prop.H, 2 * n
    t11, t12 = np.diagonal(H[:n, :n])[:, None].copy(), np.diagonal(H[:n, n:n2])[:, None].copy()
    t21, t22 = np.diagonal(H[n:n2, :n])[:, None].copy(), np.diagonal(H[n:n2, n:n2])[:, None].copy()
    H_in, H_acc = np.ascontiguousarray(H[:n2, n2:]), np.ascontiguousarray(H[n2:n2 + 12])
    U = Z[n2:]
    for k, (s_, T_) in enumerate(zip(speed, torque)):
        check_inputs(dm, float(s_), float(T_))
        rows, w = _columns(dm, float(T_), float(s_))
        angles = phi + (float(s_) * prop.h / prop.m) * dm.sub_steps[:m1]
        cols = list(_all_windows(dm, angles, rows, w)) if dm.n_x else [_table_at(dm, dm.dste_t, angles, rows, w)]
        Z[:n2] = X
        for c, (name, u) in enumerate(zip(owner, cols)):
            if name in slot:
                Z[n2 + c * m1:n2 + (c + 1) * m1, slot[name]] = u
        acc[k + 1] = (H_acc @ Z).T
        eta, vel = X[:n], X[n:]
        X = H_in @ U
        X[:n] += t11 * eta + t12 * vel
        X[n:] += t21 * eta + t22 * vel
        phi = float(angles[-1])
    return {c: acc[:, j] for j, c in enumerate(dm.channel_names)}
