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
from matplotlib.patches import Rectangle  # noqa: E402

from harness.output.plots import _save  # noqa: E402  (one PNG writer for every harness plot)
from harness.output import validity as validity_marks  # noqa: E402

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
        if b - a > 0:  # axvspan's rectangle, without its data-limit bookkeeping (the caller sets the limits)
            ax.add_artist(Rectangle((a, 0.0), b - a, 1.0, transform=ax.get_xaxis_transform(which="grid"),
                                    color="0.88", zorder=0, lw=0))


def plot_order_cuts(path, rpm, amplitude, channel_labels, order: float, scaling: str = "rms",
                    unit: str = "m/s2", ncols: int = 3, peaks=None, title: str | None = None, steady=None,
                    record_rpm=None, ylim=None, maxima=None, max_labels: int = 3, curve_label: str = "run-up",
                    outside=(), limited=None, order_note: str | None = None):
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
    outside : ``[(rpm_lo, rpm_hi), ...]`` outside the linear model's validity
        (:mod:`harness.output.validity`), shaded in every panel.
    limited : optional (n_peaks,) reasons (str or None), one per entry of ``peaks``: a peak
        with a reason is not the order's own response (``reading_limit``: floor, leakage) and is
        drawn as a small grey cross, not as a resonance; the panel says why.
    order_note : a line under the title (e.g. "every peak is leakage of order 23").
    """
    a = np.asarray(amplitude, dtype=float)
    a = a[:, None] if a.ndim == 1 else a
    n = a.shape[1]
    if len(channel_labels) != n:
        raise ValueError(f"{n} channels but {len(channel_labels)} labels")
    nrows = int(math.ceil(n / ncols))
    fig, axes = _panel_grid(nrows, ncols)
    # the panels share x: one call sets every panel's final limits (before the labels are spread in them);
    # a call per panel set all of them each time
    axes.flat[0].set_xlim(*(record_rpm if record_rpm is not None else (rpm[0], rpm[-1])))
    for c, ax in enumerate(axes.flat):
        if c >= n:
            ax.set_visible(False)
            continue
        # y given: matplotlib skips placing the title clear of the tick labels (a third of the
        # PNG's time on 18 panels); nothing sits above these panels, so the place is the same
        ax.set_title(channel_labels[c], fontsize=9, y=1.0)
        _gap_shading(ax, rpm, record_rpm)
        validity_marks.shade(ax, outside)
        ax.plot(rpm, a[:, c], lw=1.1, color="C0", label=curve_label if c == 0 else None, zorder=2)
        if steady is not None:  # dashed, above the run-up: visible where the two agree
            ax.plot(steady[0], np.asarray(steady[1])[:, c], color="0.15", lw=1.0, ls=(0, (3, 2)),
                    label="steady state" if c == 0 else None, zorder=2.5)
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
            why = [None] * len(peaks.rpm) if limited is None else list(limited)
            own = np.array([i for i in sel if not why[i]], dtype=int)
            lim = np.array([i for i in sel if why[i]], dtype=int)
            if lim.size:  # not the order's own response: no resonance marker, no label
                ax.plot(peaks.rpm[lim], peaks.amplitude[lim], "x", color="0.2", ms=5, mew=1.0, zorder=3,
                        label=None)
                if not own.size:
                    ax.text(0.02, 0.97, _limit_word(why[lim[0]]), transform=ax.transAxes, fontsize=6.5,
                            va="top", ha="left", color="0.3", zorder=6,
                            bbox=dict(boxstyle="round,pad=0.2", fc="w", ec="0.7", lw=0.5))
            # every resonance marker is labelled: the table's peaks (largest first) up to max_labels,
            # and only those are marked
            keep = own[np.argsort(peaks.amplitude[own])[::-1][:max_labels]] if own.size else own
            keep = keep[np.argsort(peaks.rpm[keep])]
            ax.plot(peaks.rpm[keep], peaks.amplitude[keep], "v", color="C3", ms=4, zorder=3)
            _label_peaks(ax, peaks.rpm[keep], peaks.amplitude[keep], peaks.frequency_hz[keep])
        if c % ncols == 0:
            ax.set_ylabel(_amp_label(scaling, unit), fontsize=8)
        if c >= n - ncols:
            ax.set_xlabel("pinion speed (rpm)", fontsize=8)
    for ax in axes.flat:
        # an axis label is placed clear of its tick labels at each draw, measuring them again (a tenth of
        # the PNG's time on 18 panels); an empty one draws nothing where it is: left unplaced (the same pixels)
        ax.xaxis._autolabelpos = bool(ax.xaxis.label.get_text())
        ax.yaxis._autolabelpos = bool(ax.yaxis.label.get_text())
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if record_rpm is not None:
        handles.append(plt.Rectangle((0, 0), 1, 1, color="0.88"))
        labels.append("no full block (ramp ends)")
    if peaks is not None:
        handles.append(plt.Line2D([], [], ls="", marker="v", color="C3", ms=4))
        labels.append("resonance peak (labelled)")
        if limited is not None and any(limited):
            handles.append(plt.Line2D([], [], ls="", marker="x", color="0.2", ms=5))
            labels.append("peak that is not the order's own (floor or leakage)")
    if outside:
        handles.append(validity_marks.legend_handle())
        labels.append(validity_marks.LABEL)
    if handles:
        fig.legend(handles, labels, loc="upper right", fontsize=8, ncol=min(len(labels), 3), frameon=False)
    fig.suptitle(title or f"Order {order:g} cut ({'RMS' if scaling == 'rms' else 'peak'})", x=0.02, ha="left")
    if order_note:
        fig.text(0.02, 0.945, order_note, fontsize=9, color="C3", ha="left", va="top")
    return _save(fig, path, tight=False, dpi=110, keep=True)


_GRIDS: dict = {}  # (nrows, ncols) -> (figure, axes): this process' order-cut grid, drawn again for the next order


def _panel_grid(nrows: int, ncols: int):
    """The empty ``nrows`` x ``ncols`` grid of order-cut panels, made once per process and emptied for each
    figure: its axes, axis and tick objects are reused (their creation is three tenths of a PNG's CPU time
    on 18 panels), and every artist of the previous figure is removed, so the PNG is the one a new grid
    gives (tests/test_order_cut_grid.py compares the bytes)."""
    grid = _GRIDS.get((nrows, ncols))
    if grid is None:
        fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 2.7 * nrows), sharex=True, squeeze=False)
        plt.close(fig)  # out of pyplot's figure list: kept here, not there
        # the final layout first: the peak labels' leaders are placed in points (_label_peaks)
        fig.subplots_adjust(left=0.06, right=0.98, bottom=0.07, top=0.9, hspace=0.38, wspace=0.2)
        for ax in axes.flat:  # every figure's grid lines and tick label size (nothing on the grid changes them)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        _GRIDS[(nrows, ncols)] = grid = (fig, axes)
        return grid
    fig, axes = grid
    for ax in axes.flat:
        for artist in [*ax.lines, *ax.patches, *ax.texts, *ax.collections]:
            artist.remove()
        ax.set_xlabel("")  # as a new panel's: the previous figure may have had another channel count
        ax.set_ylabel("")
        ax.set_visible(True)
    for artist in [*fig.legends, *fig.texts]:  # the suptitle too: suptitle() makes a new one
        artist.remove()
    return grid


def prepare_order_cuts(n_channels: int, ncols: int = 3) -> None:
    """Make this process' grid of order-cut panels for ``n_channels`` before its first figure, and draw it
    once (that makes its tick objects): a job's worker does it while the job solves, so that its first PNG
    does not pay for them. The PNGs are the same (tests/test_order_cut_grid.py)."""
    fig, _ = _panel_grid(int(math.ceil(n_channels / ncols)), ncols)
    fig.canvas.draw()


def _limit_word(reason: str) -> str:
    """A panel's short note for a reading limit of :func:`harness.runup.analysis.reading_limit`."""
    if reason.startswith("leakage"):
        return reason.split(" (")[0] + ": no resonance of its own"
    if reason.startswith("analysis floor"):
        return "at the analysis floor: no resonance"
    return "far above its steady state: not its own response"


LABEL_PT = 6.5  # peak labels' font size
LEADER_GAP_PT = (3 * 1.2 * LABEL_PT + 1.0, 2.0)  # a leader starts below the 3-line label and ends short of the peak


def _label_peaks(ax, rpm, amp, freq):
    """Peak labels in a band above the curves, spread so they do not overlap, with leaders.

    The labels are plain texts and the leaders one line per panel, placed in points from the axes'
    final position (the figure's layout is set before): an annotation's arrow costs a patch and a
    path clip per label, a third of an 18-panel PNG's time."""
    if len(rpm) == 0:
        return
    x0, x1 = ax.get_xlim()
    width = 0.16 * (x1 - x0)  # a little more than a label "5065 rpm" at 6.5 pt on a 4.4 in panel
    x_lab = spread(rpm, width, x0 + 0.5 * width, x1 - 0.5 * width)
    y0, y1 = ax.get_ylim()
    pos = ax.get_position()
    w_in, h_in = ax.figure.get_size_inches()
    per_pt = np.array([(x1 - x0) / (pos.width * w_in * 72.0), (y1 - y0) / (pos.height * h_in * 72.0)])
    top = y0 + 0.98 * (y1 - y0)
    xs, ys = [], []
    for xl, r, v, f in zip(x_lab, rpm, amp, freq):
        ax.text(xl, top, f"{r:.0f} rpm\n{f:.0f} Hz\n{v:.3g}", fontsize=LABEL_PT, ha="center", va="top", zorder=5)
        start = np.array([xl, top - LEADER_GAP_PT[0] * per_pt[1]])
        d_pt = (np.array([r, v]) - start) / per_pt
        length = float(np.hypot(*d_pt))
        if length <= LEADER_GAP_PT[1]:
            continue  # the peak touches its label: no leader
        end = start + d_pt * (1.0 - LEADER_GAP_PT[1] / length) * per_pt
        xs += [start[0], end[0], np.nan]
        ys += [start[1], end[1], np.nan]
    if xs:
        ax.plot(xs, ys, lw=0.5, color="0.4", zorder=5)


def plot_order_map(path, orders, rpm, amplitude, scaling: str = "rms", unit: str = "m/s2", db: bool = True,
                   dynamic_range_db: float = 60.0, channel_label: str = "", tracked=None, db_range=None,
                   record_rpm=None, mark_orders=MESH_ORDERS, display_order_step: float = 0.5, outside=()):
    """Order x rpm colour map (``amplitude`` is ``(n_orders, n_blocks)``, :func:`harness.orders.spectra.order_map`).

    For display the order bins are pooled into rows of ``display_order_step`` orders, each
    the maximum of its bins, so a line one bin wide stays visible on a 0-100 order axis.

    ``tracked``: the :class:`harness.orders.model_orders.TrackedOrder` list; each is marked on the
    right-hand edge with its order and label (colour by kind). Without it the orders
    ``mark_orders`` are marked. ``db_range=(lo, hi)`` fixes the colour scale (dB re 1 unit).
    ``outside``: rpm spans outside the linear model's validity, hatched over the map.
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
    validity_marks.shade(ax, outside, zorder=3)
    if outside:
        ax.legend(handles=[validity_marks.legend_handle()], loc="upper left", fontsize=8, framealpha=0.85)
    fig.colorbar(m, ax=ax, label=clabel, pad=0.22, fraction=0.04)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("pinion order (cycles/rev)")
    ax.set_title(f"Order map, {channel_label}".strip(", ") + "; tracked orders named on the right")
    return _save(fig, path)


def group_labels(positions, min_gap: float) -> list[list[int]]:
    """Indices of ``positions`` (increasing) grouped so that consecutive groups' centres are at least
    ``min_gap`` apart: a label per group sits at its centre, none moved away from its members."""
    p = np.asarray(positions, dtype=float)
    groups = [[i] for i in range(p.size)]
    merged = True
    while merged and len(groups) > 1:
        merged = False
        centres = [float(np.mean(p[g])) for g in groups]
        gaps = np.diff(centres)
        k = int(np.argmin(gaps))
        if gaps[k] < min_gap:
            groups[k:k + 2] = [groups[k] + groups[k + 1]]
            merged = True
    return groups


def _mode_text(numbers) -> str:
    """``[7]`` -> "7", ``[7, 8]`` -> "7,8", ``[30, 31, 32]`` -> "30-32"."""
    n = sorted(numbers)
    if len(n) > 2 and n[-1] - n[0] == len(n) - 1:
        return f"{n[0]}-{n[-1]}"
    return ",".join(str(v) for v in n)


def plot_campbell(path, frequency_hz, rpm, amplitude, natural_freqs_hz=(), natural_labels=None,
                  orders=MESH_ORDERS, scaling: str = "rms", unit: str = "m/s2", db: bool = True,
                  dynamic_range_db: float = 60.0, channel_label: str = "", max_frequency_hz: float | None = None,
                  tracked=None, db_range=None, outside=(), mode_numbers=None):
    """Campbell diagram: frequency x rpm colour map with natural frequencies and order rays.

    ``amplitude`` is ``(n_freq, n_segments)`` (:func:`harness.orders.campbell_diagram.campbell`), cropped
    to ``max_frequency_hz`` (the analysis band). The natural frequencies (Hz) are drawn as
    horizontal lines, numbered (``mode_numbers``, as in the report's mode table) in the right
    margin at the line's end: modes closer than a label's height share one label ("30-32"),
    so no number is moved away from its line and no leader is needed. The orders (``tracked``
    TrackedOrders, or plain ``orders``) are rays ``f = O n / 60`` (eq. 43), named inside the
    plot at their right-hand end (spread apart where they are close; colour by kind). Their
    crossings with the lines are the speeds where an order can excite a mode. ``outside``:
    rpm spans outside the linear model's validity, hatched. ``natural_labels`` is accepted
    for callers that pass text; only the numbers are drawn.
    """
    f = np.asarray(frequency_hz, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if max_frequency_hz is not None:
        keep = f <= max_frequency_hz
        f, a = f[keep], a[keep]
    lev, (lo, hi), clabel = _level(a, db, dynamic_range_db, unit, scaling, db_range)
    fig, ax = plt.subplots(figsize=(11, 7.5))
    fig.subplots_adjust(left=0.08, right=0.80, bottom=0.08, top=0.87)
    m = ax.pcolormesh(rpm, f, lev, shading="nearest", cmap="magma", vmin=lo, vmax=hi, rasterized=True)
    r = np.array([np.min(rpm), np.max(rpm)])
    f_top = f[-1]
    ax.set_xlim(r)
    ax.set_ylim(f[0], f_top)
    if tracked is None:
        from .model_orders import TrackedOrder

        tracked = [TrackedOrder(float(o), f"O{o:g}", "mesh") for o in orders]
    numbers = list(mode_numbers) if mode_numbers is not None else list(range(1, len(natural_freqs_hz) + 1))
    shown = [(fn, k) for fn, k in zip(natural_freqs_hz, numbers) if f[0] <= fn <= f_top]
    for fn, _ in shown:
        ax.axhline(fn, color="w", lw=0.5, alpha=0.6, zorder=2)
    validity_marks.shade(ax, outside, zorder=3)
    # mode numbers: right margin, at the line's end (one label per group of close lines)
    height = ax.get_window_extent().height  # px
    px_per_hz = height / (f_top - f[0])
    gap_hz = 9.0 * fig.dpi / 72.0 / px_per_hz  # 7 pt text + 2 pt air
    for g in group_labels([fn for fn, _ in shown], gap_hz):
        y = float(np.mean([shown[i][0] for i in g]))
        ax.annotate(_mode_text([shown[i][1] for i in g]), xy=(1.0, y), xycoords=("axes fraction", "data"),
                    xytext=(3, 0), textcoords="offset points", fontsize=7, va="center", ha="left", color="0.15",
                    annotation_clip=False, gid="mode-label")
    # orders: rays, named inside the plot at their right-hand end
    ends = []
    for t in tracked:
        ax.plot(r, t.order * r / 60.0, color=KIND_COLOURS.get(t.kind, "c"), lw=0.7, ls=(0, (4, 4)), alpha=0.6,
                zorder=2.5)
        r_end = min(r[1], 60.0 * f_top / t.order)
        ends.append((t, r_end, t.order * r_end / 60.0))
    y_lab = spread([e[2] for e in ends], 11.0 * fig.dpi / 72.0 / px_per_hz, f[0] + 0.02 * (f_top - f[0]),
                   f_top - 0.02 * (f_top - f[0]))
    x_text = r[1] - 0.01 * (r[1] - r[0])
    for (t, re, fe), yl in zip(ends, y_lab):
        ax.annotate(f"{t.order:g} {t.label}", xy=(re, fe), xytext=(x_text, yl), fontsize=7.5, ha="right",
                    va="center", color=KIND_COLOURS.get(t.kind, "c"), zorder=5, gid="order-label",
                    bbox=dict(boxstyle="round,pad=0.15", fc=(0, 0, 0, 0.55), ec="none"),
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.75", shrinkA=0, shrinkB=0))
    if outside:
        ax.legend(handles=[validity_marks.legend_handle()], loc="upper left", fontsize=8, framealpha=0.85)
    cax = fig.add_axes([0.89, 0.08, 0.02, 0.80])
    fig.colorbar(m, cax=cax, label=clabel)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"Campbell diagram, {channel_label}".strip(", ")
                 + "\nwhite lines: integrated modes (numbered on the right, as in the mode table); "
                   "dashed: tracked orders", fontsize=10, pad=14)
    return _save(fig, path, tight=False)
