"""harness.orders.plots' order-cut figures reuse one grid of panels per process (harness.orders.plots._panel_grid):
each PNG is, byte for byte, the one a new grid gives, whatever was drawn on the grid before it (another
channel count on the same rows, other options: ramp ends, steady state, limited peaks, validity
shading, a note, a shared scale)."""
import types

import numpy as np

from harness.orders import plots


def _figures():
    """Three order-cut figures of 2 rows x 2 columns (4 panels, 3, 4) that differ in every option the function has."""
    rpm = np.linspace(600.0, 6000.0, 300)
    a = np.stack([1.0 + np.sin(rpm / (300.0 + 40 * c)) ** 2 for c in range(4)], axis=1)
    peaks = types.SimpleNamespace(channel=np.array([0, 0, 1, 3]), rpm=np.array([1500.0, 4200.0, 2000.0, 5000.0]),
                                  amplitude=np.array([1.9, 1.95, 1.5, 1.8]),
                                  frequency_hz=23.0 * np.array([1500.0, 4200.0, 2000.0, 5000.0]) / 60.0)
    labels = [f"seat{c // 2} {'XY'[c % 2]}" for c in range(4)]
    runup = dict(peaks=peaks, steady=(rpm, 0.9 * a), record_rpm=(500.0, 6100.0), maxima=(rpm[a.argmax(0)], a.max(0)),
                 outside=[(600.0, 900.0)], limited=[None, "leakage of order 23 (x)", None, None],
                 order_note="a note under the title", title="order 46 with everything", ncols=2)
    return [
        ((rpm, a, labels, 46.0), runup),
        ((rpm, 2.0 * a[:, :3], labels[:3], 23.0), dict(peaks=types.SimpleNamespace(
            channel=peaks.channel[:3], rpm=peaks.rpm[:3], amplitude=2.0 * peaks.amplitude[:3],
            frequency_hz=peaks.frequency_hz[:3]), ylim=(0.0, 5.0), scaling="peak", curve_label="steady state",
            ncols=2)),
        ((rpm, a[:, ::-1], labels, 69.0), dict(ncols=2)),
    ]


def test_each_figure_on_the_reused_grid_is_the_one_a_new_grid_gives(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "_GRIDS", {})
    figures = _figures()
    new = []
    for k, (args, kw) in enumerate(figures):
        plots._GRIDS.clear()
        new.append(plots.plot_order_cuts(tmp_path / f"new_{k}.png", *args, **kw).read_bytes())
    plots._GRIDS.clear()
    # on one grid: the plain figure after the one with every option (nothing of it left), then the one of
    # fewer panels (its x label one row up), then every option again
    for step, k in enumerate([0, 2, 1, 0]):
        args, kw = figures[k]
        png = plots.plot_order_cuts(tmp_path / f"reused_{step}.png", *args, **kw).read_bytes()
        assert png == new[k], f"figure {k} at step {step}"
    assert len(plots._GRIDS) == 1  # one grid drew them all


def test_a_figure_on_a_prepared_grid_is_the_one_a_new_grid_gives(tmp_path, monkeypatch):
    """prepare_order_cuts (a worker's, while the job solves) draws the empty grid: the first figure after
    it is the same PNG."""
    monkeypatch.setattr(plots, "_GRIDS", {})
    args, kw = _figures()[0]
    new = plots.plot_order_cuts(tmp_path / "new.png", *args, **kw).read_bytes()
    plots._GRIDS.clear()
    plots.prepare_order_cuts(4, ncols=2)
    assert len(plots._GRIDS) == 1
    assert plots.plot_order_cuts(tmp_path / "prepared.png", *args, **kw).read_bytes() == new
    assert len(plots._GRIDS) == 1  # the prepared grid drew it
