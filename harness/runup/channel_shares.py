"""Each excitation channel's share of the run-up's seat response, and where the linear model holds.

The FMU's dynamics is linear in its excitation channels (transmission error ``te``,
``load_centre``, ``friction``: docs/excitation.md), so the seat response is the sum of the
responses to each channel alone. For the channels added one at a time,

* ``te``: the transmission error alone (the study's excitation);
* ``te+load_centre``: plus the load-centre moments;
* ``te+load_centre+friction``: plus friction, i.e. every channel (the FMU's output),

and for each channel alone, the tracked orders' amplitudes are computed one of two ways:

* ``steady`` (default, :func:`steady_channels`): the steady-state order response of each
  channel (:mod:`reducer_fmu.dynamics.steady_state`, the run-up's own reference, from the FMU's own
  dynamic model), summed as complex coefficients over the channels of a set. Seconds; the
  every-channel set is the run-up's steady-state reference itself, which the run-up reads
  within 5 % at the default sweep rate.
* ``time`` (:func:`analyse_channels`): the run-up's inputs through
  :func:`reducer_fmu.dynamics.channel_response.simulate_channels` (one pass, one modal state per
  channel) in a forked worker beside the FMU run, order-tracked like the FMU's output:
  the run-up's own channel shares, transients included; the every-channel set equals the
  FMU's output (the largest difference is reported). A second core for the length of the run.

The operating points outside the linear model's validity (tables' flags, C3: contact
loss or a loaded mean stiffness more than 10 % from the modal model's) are marked per speed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .ramp import sensor_band


def cumulative_sets(channels) -> list[tuple]:
    """``[("te",), ("te", "load_centre"), ...]``: the channels on, added one at a time."""
    return [tuple(channels[:k + 1]) for k in range(len(channels))]


def label(channel_set) -> str:
    return "+".join(channel_set)


def analyse_channels(fmu_path, signal: np.ndarray, orders, scaling: str, with_sensor: bool,
                     sample_rate: float, cut_settings: dict, dm=None) -> dict:
    """Order cuts of the cumulative channel sums for the run-up ``signal`` (fmpy input array).

    ``orders``: the tracked orders; ``cut_settings``: the run-up's ``revs_per_block``,
    ``hop_revs`` and ``max_order`` of :func:`harness.orders.spectra.track_orders`, so the
    blocks are the FMU result's. Returns a dict: ``rpm`` (n_blocks,), ``cuts`` {label:
    (n_blocks, n_orders, 12)} for :func:`cumulative_sets`, ``alone`` {channel: same},
    ``channels``, ``flagged`` (n_blocks,) bool with ``flag_messages`` (validity), and
    ``total_every_16`` (the sum of every channel, every 16th sample, to check against the
    FMU's result). ``dm``: the FMU's dynamic model when the caller has it
    (:func:`harness.runup.fmu_model.fmu_dynamic_model` of ``fmu_path``), else built here.
    """
    from reducer_fmu.dynamics import channel_response, forced_response as dynamics

    from harness.orders.spectra import track_orders
    from .fmu_model import fmu_dynamic_model, model_from_fmu

    if dm is None:  # the FMU's tables and parameter defaults
        dm, _ = fmu_dynamic_model(fmu_path, model_from_fmu(fmu_path)[0])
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
        return track_orders(t[keep], x, held[keep], orders, scaling=scaling, **cut_settings)

    alone = {c: cut(acc[c]) for c in dm.channel_names}
    cuts = {label(s): cut(sum(acc[c] for c in s)) for s in cumulative_sets(dm.channel_names)}
    rpm = next(iter(cuts.values())).rpm
    T = float(np.mean(torque))
    msgs = [dynamics.validity_message(dm, T, r * 2 * np.pi / 60.0) for r in rpm]
    return {"method": "time", "channels": list(dm.channel_names), "rpm": rpm,
            "cuts": {k: v.amplitude for k, v in cuts.items()},
            "alone": {k: v.amplitude for k, v in alone.items()}, "flagged": np.array([m is not None for m in msgs]),
            "flag_messages": sorted({m for m in msgs if m})[:3], "total_every_16": sum(acc.values())[::16]}


def steady_channels(dm, orders, rpm, torque: float, scaling: str, step_size: float, outputs=None) -> dict:
    """The ``steady`` shares (module docstring): same dict as :func:`analyse_channels` over ``rpm``.

    ``rpm`` the speed grid (the run-up's steady-state grid), ``step_size`` the FMU's
    communication step (its first-order-hold factor, as the run-up's reference); ``outputs``
    the locations' channels (default the 12 seat channels; the run-up passes the seats and
    the model's sensors).
    """
    from reducer_fmu.dynamics import channel_response, forced_response as dynamics
    from reducer_fmu.dynamics.steady_state import steady_state_orders

    speeds = np.asarray(rpm, dtype=float) * 2 * np.pi / 60.0
    from .ramp import CHANNELS

    outputs = tuple(outputs or CHANNELS)
    coef = {c: steady_state_orders(channel_response.only_channel(dm, c), orders, speeds, torque, scaling=scaling,
                                   step_size=step_size, outputs=outputs).complex_amplitude
            for c in dm.channel_names}
    factor = np.sqrt(2.0) if scaling == "rms" else 2.0  # two-sided coefficient -> RMS or peak
    cuts = {label(s): factor * np.abs(sum(coef[c] for c in s)) for s in cumulative_sets(dm.channel_names)}
    msgs = [dynamics.validity_message(dm, torque, w) for w in speeds]
    return {"method": "steady", "channels": list(dm.channel_names), "outputs": list(outputs),
            "rpm": np.asarray(rpm, dtype=float),
            "cuts": cuts, "alone": {c: factor * np.abs(v) for c, v in coef.items()},
            "flagged": np.array([m is not None for m in msgs]), "flag_messages": sorted({m for m in msgs if m})[:3]}


def fmu_difference(ana: dict, fmu_result) -> float:
    """Largest difference of the channels' sum from the FMU's accelerations, relative to their maximum."""
    from .ramp import CHANNELS

    fmu_acc = np.column_stack([fmu_result[c] for c in CHANNELS])[::16]
    n = min(len(fmu_acc), len(ana["total_every_16"]))
    return float(np.max(np.abs(fmu_acc[:n] - ana["total_every_16"][:n])) / np.max(np.abs(fmu_acc[:n])))


def share_rows(ana: dict, rows: list[dict], order_index: int) -> list[dict]:
    """Per seat and direction, at the order's maximum (``rows`` of the resonance table): the amplitude
    of each cumulative set and of each channel alone (m/s2).

    ``time``: read like the maximum itself (:func:`harness.orders.peaks.cut_maximum`), on the
    parabola through the three blocks around it at the vertex of the every-channel cut, so
    the every-channel value is the table's maximum and the others are read at the same
    speed. ``steady``: at the grid speed nearest to the maximum's.
    """
    from harness.orders.peaks import parabolic_vertex
    from .ramp import CHANNELS

    out = []
    rpm = ana["rpm"]
    total = ana["cuts"][label(ana["channels"])]
    names = list(ana.get("outputs", CHANNELS))
    for r in rows:
        c = names.index(r["channel"])
        k = int(np.argmin(np.abs(rpm - r["rpm_at_max"])))
        if ana["method"] == "time" and 0 < k < rpm.size - 1:
            # the maximum's own block: the nearest block centre may be its neighbour's when the
            # vertex lies between them (the blocks' rpm spacing varies along the ramp)
            k += int(np.argmax(total[k - 1:k + 2, order_index, c])) - 1
        inner = ana["method"] == "time" and 0 < k < rpm.size - 1
        delta = parabolic_vertex(*total[k - 1:k + 2, order_index, c])[0] if inner else 0.0

        def read(v):
            if not inner:
                return float(v[k, order_index, c])
            ym, y0, yp = v[k - 1:k + 2, order_index, c]
            return float(y0 + 0.5 * delta * (yp - ym) + 0.5 * delta**2 * (yp - 2.0 * y0 + ym))

        out.append({"seat": r["seat"], "direction": r["direction"], "rpm": float(r["rpm_at_max"]),
                    **{lab: read(v) for lab, v in ana["cuts"].items()},
                    **{f"{ch} alone": read(v) for ch, v in ana["alone"].items()},
                    "linear_model_valid": bool(not ana["flagged"][k])})
    return out


def summary(ana: dict, rows: list[dict], order_index: int, fmu_result=None, steady_total=None) -> dict:
    """The ``excitation_channels`` entry of resonances.json (the mesh order's rows).

    ``time``: the every-channel set against ``fmu_result``'s accelerations; ``steady``:
    against ``steady_total`` (the run-up's steady-state amplitudes, (n_rpm, n_orders, 12)).
    """
    every = ana["cuts"][label(ana["channels"])]
    if ana["method"] == "time":
        check = {"sum_vs_fmu_max_relative_difference": fmu_difference(ana, fmu_result)}
        how = ("the run-up's inputs through the FMU's dynamic model, one modal state per channel, order-tracked "
               "like the FMU's output")
    else:
        check = {"sum_vs_steady_state_max_relative_difference":
                 float(np.max(np.abs(every - steady_total)) / np.max(np.abs(steady_total)))
                 if steady_total is not None else None}
        how = ("the steady-state order response of each channel (reducer_fmu.dynamics.steady_state), summed as complex "
               "coefficients; the run-up reads within 5 % of it at the default sweep rate")
    return {
        "definition": "order amplitude of the response to the excitation channels added one at a time "
                      "(te: transmission error alone; +load_centre; +friction = every channel, the FMU's "
                      f"output), and of each channel alone, from the FMU's dynamic model: {how}",
        "method": ana["method"], "channels_on": ana["channels"], **check,
        "at_maximum": share_rows(ana, rows, order_index),
        "outside_linear_model_rpm": [float(r) for r in ana["rpm"][ana["flagged"]]],
        "validity_messages": ana["flag_messages"]}


def at_speeds(ana: dict, rpms, order_index: int = 0) -> dict:
    """Amplitudes (m/s2) of every cumulative set at the blocks nearest to ``rpms``: {rpm: {label: (12,)}}."""
    out = {}
    for r in rpms:
        k = int(np.argmin(np.abs(ana["rpm"] - r)))
        out[float(ana["rpm"][k])] = {lab: v[k, order_index].tolist() for lab, v in ana["cuts"].items()}
    return out


def save(path, ana: dict, orders, rpm_step: float | None = None) -> Path:
    """``channel_cuts.npz``: rpm, orders, per set ``cut:<label>`` and ``alone:<channel>`` (n_rpm, n_orders, 12,
    float32, m/s2): n_rpm the steady-state grid or the order-tracking blocks (``method``); with
    ``rpm_step``, the speeds nearest each step of that grid
    (:func:`harness.orders.spectra.blocks_at_resolution`), as order_cuts.uff."""
    from harness.orders.spectra import blocks_at_resolution

    keep = slice(None) if rpm_step is None else blocks_at_resolution(ana["rpm"], rpm_step)
    arrays = {"rpm": ana["rpm"][keep], "orders": np.asarray(orders, dtype=float), "flagged": ana["flagged"][keep],
              "method": np.str_(ana["method"])}
    # float32: 7 digits are plenty for amplitudes, and the steady-state grid (1 rpm) makes
    # float64 sets ~30 MB that do not compress
    arrays |= {f"cut:{k}": np.asarray(v, dtype=np.float32)[keep] for k, v in ana["cuts"].items()}
    arrays |= {f"alone:{k}": np.asarray(v, dtype=np.float32)[keep] for k, v in ana["alone"].items()}
    np.savez_compressed(path, **arrays)
    return Path(path)


def section(summary_: dict, order: float, figure=None) -> dict:
    """The report section: each channel's share at every seat's maximum, and the validity marks."""
    ch = summary_["excitation_channels"]
    rows = ch["at_maximum"]
    keys = [k for k in rows[0] if "+" in k or k == "te"] if rows else []
    cols = [("seat", "location (seat or sensor)", ""), ("direction", "direction", ""), ("rpm", "speed (rpm)", ".0f")]
    cols += [(k, k.replace("+", " + ") + " (m/s2)", ".4g") for k in keys]
    cols += [("linear_model_valid", "linear model valid", "")]
    flagged = ch["outside_linear_model_rpm"]
    if ch["method"] == "time":
        check = f"Sum of the channels against the FMU's output: {ch['sum_vs_fmu_max_relative_difference']:.1e}"
    else:
        check = (f"Every channel against the run-up's steady-state reference: "
                 f"{ch['sum_vs_steady_state_max_relative_difference']:.1e}")
    note = (f"{ch['definition']}. Channels on: {', '.join(ch['channels_on'])}. {check} (largest relative "
            f"difference). ")
    run = summary_.get("outside_validity")
    if run and run["spans"]:  # the run's one validity source (harness.output.validity), as every plot shades it
        spans = ", ".join(f"{lo:.0f} - {hi:.0f} rpm" for lo, hi in run["spans"])
        note += f"Outside the linear model's validity at {spans} (hatched): {run['messages'][0]}."
    elif flagged:
        note += (f"Outside the linear model's validity at {len(flagged)} speeds "
                 f"({min(flagged):.0f} - {max(flagged):.0f} rpm): {ch['validity_messages'][0]}.")
    else:
        note += "Every speed of the run-up is inside the linear model's validity (tables' flags)."
    return {"heading": f"Excitation channels (order {order:g})", "text": note, "table": (rows, cols),
            "images": [figure] if figure else []}


def plot_cumulative_cuts(path, ana: dict, order: float, order_index: int, channel_labels, scaling: str,
                         outside=None) -> Path:
    """Order cut of every seat and direction for each cumulative channel set (PNG), flagged speeds shaded:
    ``outside`` the run's spans (:mod:`harness.output.validity`), else this analysis' own flags."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.output import validity as validity_marks
    from harness.output.plots import _save

    n = next(iter(ana["cuts"].values())).shape[-1]
    nrows = -(-n // 3)
    fig, axes = plt.subplots(nrows, 3, figsize=(13, 2.75 * nrows), sharex=True, squeeze=False)
    rpm = ana["rpm"]
    spans = outside if outside is not None else validity_marks.flagged_spans(rpm, ana["flagged"])
    for c, ax in enumerate(axes.ravel()):
        if c >= n:
            ax.set_visible(False)
            continue
        for lab, v in ana["cuts"].items():
            ax.plot(rpm, v[:, order_index, c], lw=1.1, label=lab.replace("+", " + "))
        arts = validity_marks.shade(ax, spans)
        if arts:
            arts[0].set_label(validity_marks.LABEL)
        # y given: matplotlib skips placing the title clear of the tick labels (as the order cuts' panels,
        # harness.orders.plots): ticks are at the bottom, so the place is the same
        ax.set_title(channel_labels[c], fontsize=9, y=1.0)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("pinion speed (rpm)")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{'RMS' if scaling == 'rms' else 'peak'} (m/s2)")
    axes[0, 0].legend(fontsize=8)
    how = "steady state" if ana["method"] == "steady" else "run-up"
    fig.suptitle(f"Order {order:g} of the housing accelerations by excitation channel (cumulative, {how})")
    return _save(fig, path)
