"""Plots of the order analysis of a run-up (PNG, matplotlib Agg).

Each function takes the arrays of :mod:`harness.orders.spectra` / :mod:`harness.orders.campbell_diagram`
(rpm on the speed axis, the signal's unit on the amplitude axis, m/s2 for accelerations),
labels and a file path, and returns the path. Colour maps are in dB re 1 (unit of the
signal, i.e. dB re 1 m/s2): by default the top of the scale is the data maximum rounded
up to 5 dB and the range 60 dB; ``db_range=(lo, hi)`` fixes it, so that maps of
different runs compare. Orders are drawn as rays ``f = O n / 60`` (eq. 43) and labelled
with the names of :mod:`harness.orders.model_orders`. Labels that would overlap are spread
apart (:func:`spread`) and joined to what they name by a thin leader line.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.output.plots import _save  # noqa: E402  (one PNG writer for every harness plot)

MESH_ORDERS = (23, 46, 69)  # pinion mesh order of the reference reducer and its harmonics
KIND_COLOURS = {"mesh": "#7fdbff", "waviness": "#ff6e54", "sideband": "#ffa600", "hunting": "#58d0ff",
                "user": "#c0c0c0"}
KIND_LINES = {"mesh": "C0", "waviness": "C3", "sideband": "C1", "hunting": "C2", "user": "C7"}


def _amp_label(scaling: str, unit: str) -> str:
    return f"{'RMS' if scaling == 'rms' else 'peak'} amplitude ({unit})"


def spread(positions, min_gap: float, lo: float = -math.inf, hi: float = math.inf) -> np.ndarray:
    """Label positions moved apart to at least ``min_gap``, as little as possible, order kept.

    ``positions`` (n,) any order; returns the adjusted positions in the same order, each
    inside ``[lo, hi]`` when the labels fit there. Pool-adjacent-violators on the shifted
    sequence ``p_i - i gap``: the least-squares monotone fit, then shifted back.
    """
    p = np.asarray(positions, dtype=float)
    if p.size == 0:
        return p.copy()
    order = np.argsort(p, kind="stable")
    q = p[order] - min_gap * np.arange(p.size)
    blocks = []  # [sum, count]
    for v in q:
        blocks.append([v, 1])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] > blocks[-1][0] / blocks[-1][1]:
            s, n = blocks.pop()
            blocks[-1][0] += s
            blocks[-1][1] += n
    fit = np.concatenate([np.full(n, s / n) for s, n in blocks])
    out = fit + min_gap * np.arange(p.size)
    span = min_gap * (p.size - 1)
    if span <= hi - lo:  # fits: slide the whole set inside the limits
        out = out + max(0.0, lo - out.min()) - max(0.0, out.max() - hi)
    res = np.empty_like(out)
    res[order] = out
    return res


def _level(amplitude, db: bool, dynamic_range_db: float, unit: str, scaling: str, db_range=None):
    """Colour values, colour limits and colour-bar label."""
    a = np.asarray(amplitude, dtype=float)
    kind = "RMS" if scaling == "rms" else "peak"
    if not db:
        return a, (0.0, float(np.nanmax(a)) if a.size else 1.0), f"{kind} amplitude ({unit})"
    if db_range is not None:
        lo, hi = (float(v) for v in db_range)
        if not hi > lo:
            raise ValueError(f"db_range must be (low, high) with high > low, got {db_range}")
        how = "fixed scale"
    else:
        top = float(np.nanmax(a)) if a.size else 1.0
        hi = 5.0 * math.ceil(20.0 * math.log10(top) / 5.0) if top > 0 else 0.0
        lo = hi - dynamic_range_db
        how = "auto scale"
    lev = 20.0 * np.log10(np.maximum(a, 10.0 ** (lo / 20.0)))
    return lev, (lo, hi), f"{kind} level (dB re 1 {unit}, {how})"


def _gap_shading(ax, rpm, record_rpm):
    """Grey the start and end of the ramp that no full block covers (no cut value there)."""
    if record_rpm is None:
        return
    lo, hi = record_rpm
    for a, b in ((lo, rpm[0]), (rpm[-1], hi)):
        if b - a > 0:
            ax.axvspan(a, b, color="0.88", zorder=0, lw=0)
    ax.set_xlim(lo, hi)


def plot_order_cuts(path, rpm, amplitude, channel_labels, order: float, scaling: str = "rms",
                    unit: str = "m/s2", ncols: int = 3, peaks=None, title: str | None = None, steady=None,
                    record_rpm=None, ylim=None, maxima=None, max_labels: int = 3, curve_label: str = "run-up"):
    """Order cuts of several channels in a grid of subplots (rpm on x, amplitude on y).

    Parameters
    ----------
    amplitude : (n_blocks, n_channels) (e.g. 12 = 4 bearing seats x X/Y/Z, drawn row =
        seat, column = direction with ``ncols=3`` and labels in that order).
    peaks : optional :class:`harness.orders.peaks.ResonancePeaks` of the same cut: every
        peak is marked, the ``max_labels`` largest of each channel are labelled with their
        rpm and amplitude (the same numbers as the table and resonances.json).
    steady : optional ``(rpm, amplitude (n, n_channels))``, the steady-state reference,
        drawn as a dashed line under the cut.
    record_rpm : ``(rpm_start, rpm_end)`` of the ramp: the ends no full block covers are
        greyed.
    ylim : ``(low, high)`` shared by every panel (default: each panel its own scale).
    maxima : optional ``(rpm_at_max, max_amplitude)`` (n_channels,) marked with a filled
        diamond (the table's maximum).
    """
    a = np.asarray(amplitude, dtype=float)
    a = a[:, None] if a.ndim == 1 else a
    n = a.shape[1]
    if len(channel_labels) != n:
        raise ValueError(f"{n} channels but {len(channel_labels)} labels")
    nrows = int(math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 2.7 * nrows), sharex=True, squeeze=False)
    for c, ax in enumerate(axes.flat):
        if c >= n:
            ax.set_visible(False)
            continue
        ax.set_title(channel_labels[c], fontsize=9)
        _gap_shading(ax, rpm, record_rpm)
        if record_rpm is None:
            ax.set_xlim(rpm[0], rpm[-1])  # final limits before the labels are spread in them
        if steady is not None:
            ax.plot(steady[0], np.asarray(steady[1])[:, c], color="0.72", lw=3.0, solid_capstyle="butt",
                    label="steady state" if c == 0 else None, zorder=1)
        ax.plot(rpm, a[:, c], lw=1.1, color="C0", label=curve_label if c == 0 else None, zorder=2)
        top = float(np.nanmax(a[:, c])) if a.size else 1.0
        if steady is not None:
            top = max(top, float(np.nanmax(np.asarray(steady[1])[:, c])))
        if ylim is not None:
            ax.set_ylim(*ylim)
        else:
            ax.set_ylim(0.0, 1.5 * top if top > 0 else 1.0)
        if maxima is not None:
            ax.plot(maxima[0][c], maxima[1][c], "D", color="C3", ms=4, zorder=4)
        if peaks is not None:
            sel = np.flatnonzero(peaks.channel == c)
            ax.plot(peaks.rpm[sel], peaks.amplitude[sel], "v", color="C3", ms=4, zorder=3)
            keep = sel[np.argsort(peaks.amplitude[sel])[::-1][:max_labels]]
            keep = keep[np.argsort(peaks.rpm[keep])]
            _label_peaks(ax, peaks.rpm[keep], peaks.amplitude[keep], peaks.frequency_hz[keep])
        ax.grid(alpha=0.3)
        if c % ncols == 0:
            ax.set_ylabel(_amp_label(scaling, unit), fontsize=8)
        if c >= n - ncols:
            ax.set_xlabel("pinion speed (rpm)", fontsize=8)
        ax.tick_params(labelsize=7)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if record_rpm is not None:
        handles.append(plt.Rectangle((0, 0), 1, 1, color="0.88"))
        labels.append("no full block (ramp ends)")
    if handles:
        fig.legend(handles, labels, loc="upper right", fontsize=8, ncol=len(labels), frameon=False)
    fig.suptitle(title or f"Order {order:g} cut ({'RMS' if scaling == 'rms' else 'peak'})", x=0.02, ha="left")
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.07, top=0.9, hspace=0.38, wspace=0.2)
    return _save(fig, path, tight=False, dpi=110)


def _label_peaks(ax, rpm, amp, freq):
    """Peak labels in a band above the curves, spread so they do not overlap, with leaders."""
    if len(rpm) == 0:
        return
    x0, x1 = ax.get_xlim()
    width = 0.16 * (x1 - x0)  # a little more than a label "5065 rpm" at 6.5 pt on a 4.4 in panel
    x_lab = spread(rpm, width, x0 + 0.5 * width, x1 - 0.5 * width)
    y0, y1 = ax.get_ylim()
    for xl, r, v, f in zip(x_lab, rpm, amp, freq):
        ax.annotate(f"{r:.0f} rpm\n{f:.0f} Hz\n{v:.3g}", xy=(r, v), xytext=(xl, y0 + 0.98 * (y1 - y0)),
                    textcoords="data", fontsize=6.5, ha="center", va="top",
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.4", shrinkA=0, shrinkB=2), zorder=5)


def plot_order_map(path, orders, rpm, amplitude, scaling: str = "rms", unit: str = "m/s2", db: bool = True,
                   dynamic_range_db: float = 60.0, channel_label: str = "", tracked=None, db_range=None,
                   record_rpm=None, mark_orders=MESH_ORDERS, display_order_step: float = 0.5):
    """Order x rpm colour map (``amplitude`` is ``(n_orders, n_blocks)``, :func:`harness.orders.spectra.order_map`).

    For display the order bins are pooled into rows of ``display_order_step`` orders, each
    the maximum of its bins, so a line one bin wide stays visible on a 0-100 order axis.

    ``tracked``: the :class:`harness.orders.model_orders.TrackedOrder` list; each is marked on the
    right-hand edge with its order and label (colour by kind). Without it the orders
    ``mark_orders`` are marked. ``db_range=(lo, hi)`` fixes the colour scale (dB re 1 unit).
    """
    orders = np.asarray(orders, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    step = orders[1] - orders[0] if orders.size > 1 else 1.0
    pool = max(1, int(round(display_order_step / step)))
    if pool > 1:  # a thin line must survive the display: each row is the maximum of its bins
        n = (a.shape[0] // pool) * pool
        a = a[:n].reshape(n // pool, pool, *a.shape[1:]).max(axis=1)
        orders = orders[:n].reshape(-1, pool).mean(axis=1)
    lev, (lo, hi), clabel = _level(a, db, dynamic_range_db, unit, scaling, db_range)
    fig, ax = plt.subplots(figsize=(11, 7.5))
    m = ax.pcolormesh(rpm, orders, lev, shading="nearest", cmap="viridis", vmin=lo, vmax=hi, rasterized=True)
    if tracked is None:
        from .model_orders import TrackedOrder

        tracked = [TrackedOrder(float(o), f"order {o:g}", "mesh") for o in mark_orders]
    shown = [t for t in tracked if t.order <= orders[-1]]
    ax.set_xlim(rpm[0], rpm[-1]) if record_rpm is None else ax.set_xlim(*record_rpm)
    ax.set_ylim(orders[0], orders[-1])
    y_lab = spread([t.order for t in shown], 0.032 * (orders[-1] - orders[0]), orders[0], orders[-1])
    for t, yl in zip(shown, y_lab):
        ax.annotate(f"{t.order:g}  {t.label}", xy=(1.0, t.order), xycoords=("axes fraction", "data"),
                    xytext=(1.015, yl), textcoords=("axes fraction", "data"), fontsize=8, va="center",
                    color=KIND_LINES.get(t.kind, "k"), annotation_clip=False,
                    arrowprops=dict(arrowstyle="-", lw=0.6, color="0.5", shrinkA=0, shrinkB=0))
    ax.set_yticks([t.order for t in shown if t.kind == "mesh"] + [0])
    ax.set_facecolor("0.85")  # no full block at the ramp ends
    fig.colorbar(m, ax=ax, label=clabel, pad=0.22, fraction=0.04)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("pinion order (cycles/rev)")
    ax.set_title(f"Order map, {channel_label}".strip(", ") + "; tracked orders named on the right")
    return _save(fig, path)


def plot_campbell(path, frequency_hz, rpm, amplitude, natural_freqs_hz=(), natural_labels=None,
                  orders=MESH_ORDERS, scaling: str = "rms", unit: str = "m/s2", db: bool = True,
                  dynamic_range_db: float = 60.0, channel_label: str = "", max_frequency_hz: float | None = None,
                  tracked=None, db_range=None):
    """Campbell diagram: frequency x rpm colour map with natural frequencies and order rays.

    ``amplitude`` is ``(n_freq, n_segments)`` (:func:`harness.orders.campbell_diagram.campbell`), cropped
    to ``max_frequency_hz`` (the analysis band). The natural frequencies (Hz) are drawn as
    horizontal lines labelled on the right with ``natural_labels`` (mode numbers), the
    orders (``tracked`` TrackedOrders, or plain ``orders``) as rays ``f = O n / 60``
    (eq. 43) labelled where they leave the plot; their crossings are the speeds where an
    order can excite a mode.
    """
    f = np.asarray(frequency_hz, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if max_frequency_hz is not None:
        keep = f <= max_frequency_hz
        f, a = f[keep], a[keep]
    lev, (lo, hi), clabel = _level(a, db, dynamic_range_db, unit, scaling, db_range)
    fig, ax = plt.subplots(figsize=(11, 7.5))
    m = ax.pcolormesh(rpm, f, lev, shading="nearest", cmap="magma", vmin=lo, vmax=hi, rasterized=True)
    r = np.array([np.min(rpm), np.max(rpm)])
    f_top = f[-1]
    if tracked is None:
        from .model_orders import TrackedOrder

        tracked = [TrackedOrder(float(o), f"O{o:g}", "mesh") for o in orders]
    top_labels, right_labels = [], []
    for t in tracked:
        o = t.order
        ax.plot(r, o * r / 60.0, color=KIND_COLOURS.get(t.kind, "c"), lw=0.6, ls=(0, (4, 4)), alpha=0.45)
        r_end = 60.0 * f_top / o
        (top_labels if r_end < r[1] else right_labels).append((t, r_end))
    # rays leaving through the top: labels above the axes, spread in rpm
    xs = spread([re for _, re in top_labels], 0.045 * (r[1] - r[0]), r[0], r[1])
    for (t, re), xl in zip(top_labels, xs):
        ax.annotate(f"{t.order:g}", xy=(re, f_top), xytext=(xl, f_top * 1.025), fontsize=9, ha="center",
                    va="bottom", color=KIND_LINES.get(t.kind, "k"), annotation_clip=False,
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5", shrinkA=0, shrinkB=0))
    labels = natural_labels if natural_labels is not None else [""] * len(natural_freqs_hz)
    gap = 0.026 * (f_top - f[0])
    shown = [(fn, lab) for fn, lab in zip(natural_freqs_hz, labels) if fn <= f_top]
    for fn, _ in shown:
        ax.axhline(fn, color="w", lw=0.5, alpha=0.6)
    # modes: numbered inside the left edge, where the rays are still low
    y_lab = spread([fn for fn, _ in shown], gap, f[0] + 0.5 * gap, f_top - 0.5 * gap)
    for (fn, lab), yl in zip(shown, y_lab):
        if lab:
            ax.annotate(lab, xy=(0.0, fn), xycoords=("axes fraction", "data"), xytext=(0.012, yl),
                        textcoords=("axes fraction", "data"), fontsize=7, va="center", color="w",
                        arrowprops=dict(arrowstyle="-", lw=0.4, color="0.8", shrinkA=0, shrinkB=0))
    # orders whose ray leaves through the right edge: named there
    ys = [t.order * r[1] / 60.0 for t, _ in right_labels]
    y_lab = spread(ys, gap, f[0], f_top)
    for (t, _), y, yl in zip(right_labels, ys, y_lab):
        ax.annotate(f"{t.order:g} {t.label}", xy=(1.0, y), xycoords=("axes fraction", "data"), xytext=(1.012, yl),
                    textcoords=("axes fraction", "data"), fontsize=8, va="center",
                    color=KIND_LINES.get(t.kind, "k"), annotation_clip=False,
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5", shrinkA=0, shrinkB=0))
    fig.colorbar(m, ax=ax, label=clabel, pad=0.2, fraction=0.04)
    ax.set_xlim(r)
    ax.set_ylim(f[0], f_top)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"Campbell diagram, {channel_label}".strip(", ")
                 + "\nwhite lines: natural frequencies of the integrated modes (numbered on the left); dashed: "
                   "tracked orders (named on the right)",
                 fontsize=10, pad=22)
    return _save(fig, path)
