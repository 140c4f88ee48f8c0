"""harness.orders.plots' peak labels on an order-cut figure: each leader, placed in points from the axes'
final position (no annotation arrows), starts just below its label and ends 2 pt short of its peak."""
import types

import numpy as np

from harness.orders import plots


def test_leaders_join_each_label_to_its_peak(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path, **kw: figures.append(fig) or path)
    rpm = np.linspace(600.0, 6000.0, 400)
    a = np.stack([1.0 + np.sin(rpm / (300.0 + 40 * c)) ** 2 for c in range(6)], axis=1)
    peak_rpm = np.array([1500.0, 1560.0, 4200.0])  # two close peaks: their labels are spread apart
    peaks = types.SimpleNamespace(channel=np.array([0, 0, 0]), rpm=peak_rpm, amplitude=np.array([1.9, 1.7, 1.95]),
                                  frequency_hz=23.0 * peak_rpm / 60.0)
    plots.plot_order_cuts(tmp_path / "x.png", rpm, a, [f"c{c}" for c in range(6)], 23.0, peaks=peaks)
    fig = figures[0]
    fig.canvas.draw()
    ax = fig.axes[0]
    to_pt = 72.0 / fig.dpi
    texts = sorted((t for t in ax.texts if "rpm" in t.get_text()), key=lambda t: t.get_position()[0])
    leader = next(ln for ln in ax.lines if ln.get_linewidth() == 0.5)
    xy = ax.transData.transform(np.column_stack(leader.get_data()))
    segments = [xy[i:i + 2] for i in range(0, len(xy), 3)]
    assert len(texts) == len(segments) == 3
    for text, seg, r, v in zip(texts, segments, peak_rpm, peaks.amplitude):
        box = text.get_window_extent()
        start, end = seg
        assert box.x0 <= start[0] <= box.x1  # under its own label
        assert -3.0 <= (box.y0 - start[1]) * to_pt <= 3.0  # starts just below the label
        peak = ax.transData.transform((r, v))
        assert abs(np.hypot(*(peak - end)) * to_pt - 2.0) < 0.05  # ends 2 pt short of the peak
    plt.close(fig)
