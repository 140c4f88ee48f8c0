"""Each excitation channel's share of the run-up's seat response, and where the linear model holds.

The FMU's dynamics is linear in its excitation channels (transmission error ``te``,
``load_centre``, ``friction``: docs/excitation.md), so the run-up response is the sum of
the responses to each channel alone. :func:`analyse_channels` rebuilds the FMU's dynamic
model from the FMU itself (bundled model and tables, the model file's channel switches),
runs the run-up's inputs through :func:`reducer_fmu.channel_response.simulate_channels` (one pass,
one modal state per channel), and order-tracks the cumulative sums the way the run-up
tracks the FMU's outputs:

* ``te``: the transmission error alone (the study's excitation);
* ``te+load_centre``: plus the load-centre moments;
* ``te+load_centre+friction``: plus friction, i.e. every channel (this equals the FMU's
  output; the largest difference is reported).

The operating points outside the linear model's validity (tables' flags, C3: contact
loss or a loaded mean stiffness more than 10 % from the modal model's) are marked per
order-tracking block.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from . import orders
from .runup import sensor_band


def fmu_tables(fmu_path) -> dict:
    """The excitation tables bundled in an FMU (``resources/tables.npz``)."""
    with zipfile.ZipFile(fmu_path) as z:
        data = z.read("resources/tables.npz")
    with np.load(io.BytesIO(data), allow_pickle=False) as t:
        return {k: t[k] for k in t.files}


def cumulative_sets(channels) -> list[tuple]:
    """``[("te",), ("te", "load_centre"), ...]``: the channels on, added one at a time."""
    return [tuple(channels[:k + 1]) for k in range(len(channels))]


def label(channel_set) -> str:
    return "+".join(channel_set)


def analyse_channels(fmu_path, signal: np.ndarray, track, scaling: str, with_sensor: bool,
                     sample_rate: float) -> dict:
    """Order cuts of the cumulative channel sums for the run-up ``signal`` (fmpy input array).

    Returns a dict: ``rpm`` (n_blocks,), ``cuts`` {label: (n_blocks, n_orders, 12)} for
    :func:`cumulative_sets`, ``alone`` {channel: (n_blocks, n_orders, 12)}, ``channels``,
    ``flagged`` (n_blocks,) bool with ``flag_messages`` (validity), and ``total_every_16``
    (the sum of every channel, every 16th sample, to check against the FMU's result).
    """
    from reducer_fmu import channel_response, dynamics

    from .runup_job import model_from_fmu

    model, _ = model_from_fmu(fmu_path)
    dm = dynamics.build_dynamic_model(model, fmu_tables(fmu_path))
    speed, torque = signal["motor_speed"][:-1], signal["motor_torque"][:-1]
    acc = channel_response.simulate_channels(dm, speed, torque, 1.0 / sample_rate)  # rows as the FMU's result
    t = signal["time"]
    # the speed each result row was reached with (as fmpy records it: row k + 1 holds the input
    # of the step that ended there), so that the blocks are those of the FMU's order tracking
    held = np.concatenate((signal["motor_speed"][:1], speed))
    keep = held > 0

    def cut(x):
        x = x[keep]
        if with_sensor:
            x = sensor_band(x, sample_rate)
        return orders.order_cut(t[keep], x, held[keep], track, scaling=scaling)

    alone = {c: cut(acc[c]) for c in dm.channel_names}
    cuts = {label(s): cut(sum(acc[c] for c in s)) for s in cumulative_sets(dm.channel_names)}
    rpm = next(iter(cuts.values()))[0]
    T = float(np.mean(torque))
    msgs = [dynamics.validity_message(dm, T, r * 2 * np.pi / 60.0) for r in rpm]
    return {"channels": list(dm.channel_names), "rpm": rpm, "cuts": {k: v[1] for k, v in cuts.items()},
            "alone": {k: v[1] for k, v in alone.items()}, "flagged": np.array([m is not None for m in msgs]),
            "flag_messages": sorted({m for m in msgs if m})[:3], "total_every_16": sum(acc.values())[::16]}


def fmu_difference(ana: dict, fmu_result) -> float:
    """Largest difference of the channels' sum from the FMU's accelerations, relative to their maximum."""
    from .runup import CHANNELS

    fmu_acc = np.column_stack([fmu_result[c] for c in CHANNELS])[::16]
    n = min(len(fmu_acc), len(ana["total_every_16"]))
    return float(np.max(np.abs(fmu_acc[:n] - ana["total_every_16"][:n])) / np.max(np.abs(fmu_acc[:n])))


def share_rows(ana: dict, rows: list[dict], order_index: int = 0) -> list[dict]:
    """Per seat and direction, at the speed of the order's maximum (``rows`` of the resonance
    table): the amplitude of each cumulative set and of each channel alone (m/s2)."""
    from .runup import CHANNELS

    out = []
    rpm = ana["rpm"]
    for r in rows:
        c = CHANNELS.index(r["channel"])
        k = int(np.argmin(np.abs(rpm - r["rpm_at_max"])))
        out.append({"seat": r["seat"], "direction": r["direction"], "rpm": float(rpm[k]),
                    **{lab: float(v[k, order_index, c]) for lab, v in ana["cuts"].items()},
                    **{f"{ch} alone": float(v[k, order_index, c]) for ch, v in ana["alone"].items()},
                    "linear_model_valid": bool(not ana["flagged"][k])})
    return out


def at_speeds(ana: dict, rpms, order_index: int = 0) -> dict:
    """Amplitudes (m/s2) of every cumulative set at the blocks nearest to ``rpms``: {rpm: {label: (12,)}}."""
    out = {}
    for r in rpms:
        k = int(np.argmin(np.abs(ana["rpm"] - r)))
        out[float(ana["rpm"][k])] = {lab: v[k, order_index].tolist() for lab, v in ana["cuts"].items()}
    return out


def save(path, ana: dict, track) -> Path:
    """``channel_cuts.npz``: rpm, orders, per set ``cut:<label>`` and ``alone:<channel>`` (n_blocks, n_orders, 12)."""
    arrays = {"rpm": ana["rpm"], "orders": np.asarray(track, dtype=float), "flagged": ana["flagged"]}
    arrays |= {f"cut:{k}": v for k, v in ana["cuts"].items()}
    arrays |= {f"alone:{k}": v for k, v in ana["alone"].items()}
    np.savez_compressed(path, **arrays)
    return Path(path)


def plot_cumulative_cuts(path, ana: dict, order: float, order_index: int, channel_labels, scaling: str) -> Path:
    """Order cut of every seat and direction for each cumulative channel set (PNG), flagged speeds shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import _save

    fig, axes = plt.subplots(4, 3, figsize=(13, 11), sharex=True)
    rpm = ana["rpm"]
    for c, ax in enumerate(axes.ravel()):
        for lab, v in ana["cuts"].items():
            ax.plot(rpm, v[:, order_index, c], lw=1.1, label=lab.replace("+", " + "))
        if ana["flagged"].any():
            ax.fill_between(rpm, 0, 1, where=ana["flagged"], transform=ax.get_xaxis_transform(), color="0.85",
                            label="outside the linear model")
        ax.set_title(channel_labels[c], fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("pinion speed (rpm)")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{'RMS' if scaling == 'rms' else 'peak'} (m/s2)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Order {order:g} of the housing accelerations by excitation channel (cumulative)")
    return _save(fig, path)
