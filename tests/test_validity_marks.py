"""One validity source shown everywhere (harness/output/validity.py): the flagged stretches of a
run, the shading every plot of the run draws (found by its artist's gid), the report's banner
and the terminal's last line."""
from __future__ import annotations

import numpy as np
import pytest

from harness.output import validity as v

from conftest import DEFAULT_MODEL


def _no_excitation_figures(*args, **kwargs):
    """The job's excitation-figure piece, none drawn (module level: the job's workers get it pickled)."""
    return []


def test_flagged_spans_are_the_contiguous_flagged_stretches():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    assert v.flagged_spans(x, [0, 1, 1, 0, 0, 1]) == [(0.5, 2.5), (4.5, 5.0)]
    assert v.flagged_spans(x, [1] * 6) == [(0.0, 5.0)]
    assert v.flagged_spans(x, [0] * 6) == []


def _shaded(fig) -> int:
    return sum(1 for ax in fig.axes for p in ax.patches if p.get_gid() == v.GID)


@pytest.fixture
def saved(monkeypatch):
    """Every figure a plot function saves: {file name: number of validity-shading artists}. The figure
    is counted, closed and left an empty PNG, not drawn: the claim is the artists it holds."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    import harness.orders.plots as order_plots
    import harness.output.plots as out_plots

    seen = {}

    def spy(fig, path, *a, **kw):
        seen[str(path).rsplit("/", 1)[-1]] = _shaded(fig)
        plt.close(fig)
        Path(path).write_bytes(b"")
        return Path(path)

    monkeypatch.setattr(out_plots, "_save", spy)
    monkeypatch.setattr(order_plots, "_save", spy)
    return seen


def test_every_order_plot_shades_the_given_spans(tmp_path, saved):
    from harness.orders import plots
    from harness.orders.model_orders import TrackedOrder
    from harness.runup.channel_shares import plot_cumulative_cuts

    rpm = np.linspace(1000.0, 3000.0, 60)
    outside = [(1000.0, 1400.0), (2500.0, 3000.0)]
    cut = np.abs(np.sin(rpm / 300.0))[:, None] * np.ones((1, 3))
    plots.plot_order_cuts(tmp_path / "cut.png", rpm, cut, ["a X", "a Y", "a Z"], 23, outside=outside)
    orders = np.arange(0.0, 30.0, 0.125)
    plots.plot_order_map(tmp_path / "map.png", orders, rpm, np.ones((orders.size, rpm.size)), outside=outside)
    f = np.linspace(0.0, 1500.0, 151)
    plots.plot_campbell(tmp_path / "campbell.png", f, rpm, np.ones((f.size, rpm.size)), [500.0, 900.0],
                        outside=outside)
    chan = {"rpm": rpm, "cuts": {"te": np.ones((rpm.size, 1, 3))}, "flagged": np.zeros(rpm.size, bool),
            "method": "steady"}
    plot_cumulative_cuts(tmp_path / "channels.png", chan, 23, 0, ["a X", "a Y", "a Z"], "rms", outside)
    assert saved == {"cut.png": 3 * 2, "map.png": 2, "campbell.png": 2, "channels.png": 3 * 2}
    # nothing outside: no shading
    plots.plot_campbell(tmp_path / "inside.png", f, rpm, np.ones((f.size, rpm.size)), [500.0])
    assert saved["inside.png"] == 0


def test_banner_and_terminal_line_say_where_and_why():
    val = {"axis_unit": "rpm", "spans": [(1500.0, 2100.0)], "n_points": 10, "n_flagged": 4,
           "messages": ["operating point 10 N.m, 1500 rpm is outside (contact loss at 55 % of the mesh positions)"]}
    b, t = v.banner(val), v.terminal_line(val)
    assert b.startswith("OUTSIDE THE LINEAR MODEL'S VALIDITY: 4 of 10") and "1500 - 2100 rpm" in b and "55 %" in b
    assert t.startswith("WARNING: 4 of 10 operating points") and "1500 - 2100 rpm" in t
    assert v.banner({**val, "spans": []}) is None and v.terminal_line(None) is None


@pytest.mark.slow
def test_a_flagged_runup_shades_every_plot_and_says_so(tmp_path, saved, capsys, monkeypatch):
    """10 N.m: the default tables' contact-loss column, flagged at every speed. Every PNG of the run
    (order cuts, map, Campbell, channel cuts) has the shading; the report opens with the banner;
    the terminal's last line is the warning. The excitation figures (the contact analysis at the
    run's torque and two speeds: ~1.6 CPU-s, plotted over the roll angle, not the run's speed) are
    not computed."""
    from harness.cli import main
    from harness.runup import report

    monkeypatch.setattr(report, "excitation_figures", _no_excitation_figures)

    out = tmp_path / "runup"
    assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--torque", "10", "--rpm-from", "2400",
                 "--rpm-to", "2600", "--duration", "0.25", "--no-uff", "--quiet", "--plots", "all",
                 "--workers", "1"]) == 0  # every PNG, drawn here where the spy sees it
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].strip().startswith("WARNING:") and "outside the linear model's validity" in lines[-1]
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) >= 13 and "campbell.png" in pngs and "order_map.png" in pngs
    assert {n: saved[n] > 0 for n in pngs} == {n: True for n in pngs}
    html = (out / "report.html").read_text()
    assert html.index("class='banner'") < html.index("What this run shows")
    assert "OUTSIDE THE LINEAR MODEL&#x27;S VALIDITY" in html and "<pre>" not in html
