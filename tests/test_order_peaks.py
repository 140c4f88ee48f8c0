"""One peak estimator for the table, resonances.json and the plots (harness/orders/peaks.py)."""
import json
import math

import numpy as np
import pytest

from harness.orders import peaks as op


@pytest.mark.parametrize("x0", [-0.5, -0.31, 0.0, 0.17, 0.49])
def test_vertex_of_an_exact_sampled_parabola(x0):
    a, c = -2.7, 5.3
    ym, y0, yp = (a * (x - x0) ** 2 + c for x in (-1.0, 0.0, 1.0))
    delta, value = op.parabolic_vertex(ym, y0, yp)
    assert delta == pytest.approx(x0, abs=1e-12)
    assert value == pytest.approx(c, rel=1e-13)


def test_refined_peak_of_a_sampled_parabola_is_its_vertex_in_rpm():
    # a cut that is an exact parabola around its maximum: the refined peak is the vertex exactly
    rpm = 2000.0 + 25.0 * np.arange(41)  # 25 rpm per block
    r0, top = 2493.7, 0.8
    y = np.maximum(top - 2e-5 * (rpm - r0) ** 2, 0.0)
    p = op.resonance_peaks(rpm, y, 23)
    assert p.rpm.size == 1
    assert p.rpm[0] == pytest.approx(r0, abs=1e-9)
    assert p.amplitude[0] == pytest.approx(top, rel=1e-12)
    r_max, v_max = op.cut_maximum(rpm, y)
    assert (r_max, v_max) == (p.rpm[0], p.amplitude[0])  # one estimator
    # the block maximum under-reads it
    assert y.max() < top * (1 - 1e-4)


def test_channel_maximum_is_the_largest_refined_peak_and_never_below_any_peak():
    rng = np.random.default_rng(7)
    rpm = np.linspace(600, 6000, 400)
    a = np.column_stack([np.abs(np.convolve(rng.standard_normal(400), np.ones(9) / 9, "same")) for _ in range(6)])
    p = op.resonance_peaks(rpm, a, 23, rel_height=0.0, rel_prominence=0.0)
    r_max, v_max = op.cut_maximum(rpm, a)
    for c in range(a.shape[1]):
        peaks = p.of_channel(c)
        assert all(v <= v_max[c] for _, v in peaks)
        best = max(peaks, key=lambda q: q[1])
        if best[1] >= max(a[0, c], a[-1, c]):
            assert (best[0], best[1]) == (r_max[c], v_max[c])
        assert v_max[c] >= a[:, c].max()


def test_maximum_at_the_end_of_the_cut_is_the_end_block():
    rpm = np.linspace(1000, 2000, 11)
    y = np.linspace(0.1, 1.0, 11)
    assert op.cut_maximum(rpm, y) == (2000.0, 1.0)


def _synthetic_runup(fs=51200.0, duration=1.5, rpm0=2000.0, rpm1=3200.0):
    """A structured array like fmpy's: 12 channels carrying order 23 with two resonances."""
    from harness.runup.ramp import CHANNELS

    t = np.arange(int(duration * fs) + 1) / fs
    w0, w1 = rpm0 * math.pi / 30, rpm1 * math.pi / 30
    speed = w0 + (w1 - w0) * t / duration
    theta = w0 * t + 0.5 * (w1 - w0) / duration * t**2
    f23 = 23 * speed / (2 * math.pi)

    def sdof(fn, z):
        r = f23 / fn
        return 1.0 / np.sqrt((1 - r**2) ** 2 + (2 * z * r) ** 2)

    res = np.zeros(t.size, dtype=[("time", float), ("motor_speed", float)] + [(c, float) for c in CHANNELS])
    res["time"], res["motor_speed"] = t, speed
    for i, c in enumerate(CHANNELS):
        amp = 0.05 * (1 + 0.1 * i) * sdof(1000.0, 0.03) + 0.03 * (1 + 0.05 * i) * sdof(1150.0, 0.02)
        res[c] = amp * np.cos(23 * theta + 0.1 * i)
    return res


def test_table_json_and_plot_peaks_agree_exactly(tmp_path, monkeypatch, no_figures):
    from harness.runup import job as runup_job, report as runup_report
    from harness.orders.model_orders import TrackedOrder
    from harness.runup.ramp import format_resonance_table

    res = _synthetic_runup()
    tracked = [TrackedOrder(23.0, "mesh", "mesh")]
    ana = runup_job.analyse(res, tracked, "rms", 51200.0, False)
    nat = np.array([1000.0, 1150.0])
    sections = runup_job.order_sections(ana, nat, ["a", "b"])
    rows = json.loads(json.dumps(sections))[0]["channels"]  # what resonances.json holds
    assert sum(len(r["peaks"]) for r in rows) >= 12
    # table: printed from the JSON rows
    text = format_resonance_table(rows, 23, "rms").splitlines()[2:]
    for line, r in zip(text, rows):
        assert f"{r['rpm_at_max']:.0f}" in line and f"{r['max_amplitude_m_per_s2']:.4g}" in line
    # the JSON maximum is the largest peak, by the same estimator
    for c, r in enumerate(rows):
        best = max(r["peaks"], key=lambda p: p["amplitude_m_per_s2"])
        assert (r["rpm_at_max"], r["max_amplitude_m_per_s2"]) == (best["rpm"], best["amplitude_m_per_s2"])
        assert r["max_amplitude_m_per_s2"] == ana.maxima[0][1][c]
    # plot: capture every peak label of the order-cut figure (its text and the peak its leader points at)
    import harness.orders.plots as order_plots

    seen = []
    real = order_plots._label_peaks

    def spy(ax, rpm, amp, freq):
        before = len(ax.texts)
        real(ax, rpm, amp, freq)
        for t, r, v in zip(ax.texts[before:], rpm, amp):
            seen.append((ax.get_title(), t.get_text(), (float(r), float(v))))

    monkeypatch.setattr(order_plots, "_label_peaks", spy)
    summary = {"scaling": "rms", "sensor_band_hz": None,
               "modes": [{"mode": 1, "frequency_hz": 1000.0, "integrated": True}]}
    runup_report.write_plots(tmp_path, ana, summary)
    for r in rows:
        mine = [s for s in seen if s[0] == f"{r['seat']} {r['direction']}"]
        assert len(mine) == len(r["peaks"]) >= 1  # every peak labelled (<= 3 per channel here)
        for (_, label, xy), p in zip(mine, sorted(r["peaks"], key=lambda q: q["rpm"])):
            assert xy == (p["rpm"], p["amplitude_m_per_s2"])
            assert label.splitlines() == [f"{p['rpm']:.0f} rpm", f"{p['excitation_hz']:.0f} Hz",
                                          f"{p['amplitude_m_per_s2']:.3g}"]



def test_steady_state_pairing_is_by_mode_not_by_nearest_rpm():
    """Modes at 1000 and 1040 Hz (2 % damping: half-power half-widths 20 and 21 Hz); the steady
    state peaks at 1000 Hz and, pulled by its neighbour, at 1025 Hz. A run-up peak at 1015 Hz is
    the 1000 Hz mode's (nearest natural frequency, inside its band) although the 1025 Hz
    steady-state peak is nearer in rpm; a ripple at 990 Hz on the same mode is not compared
    (one run-up peak per steady-state peak, the largest)."""
    from harness.orders.peaks import ResonancePeaks
    from harness.runup.ramp import resonance_table

    rpm = lambda hz: 60.0 * np.asarray(hz, dtype=float) / 23.0  # noqa: E731
    nat, zeta = [1000.0, 1040.0], [0.02, 0.02]
    pairs = op.same_mode_pairs(23, rpm([990.0, 1015.0]), [0.3, 1.0], rpm([1000.0, 1025.0]), nat, zeta)
    assert pairs.tolist() == [-1, 0]

    def peaks(hz, amp):
        r = rpm(hz)
        return ResonancePeaks(23.0, np.zeros(r.size, int), np.arange(r.size), r, np.asarray(amp, float),
                              np.asarray(amp, float), 23 * r / 60)

    run, steady = peaks([990.0, 1015.0], [0.3, 1.0]), peaks([1000.0, 1025.0], [0.98, 0.5])
    (row,) = resonance_table(23, [rpm(1015.0)], [1.0], run, nat, ["A", "B"], ("housing.s.ax",),
                             steady_peaks=steady, damping=zeta)
    ripple, peak = row["peaks"]
    assert ripple["steady_state"] is None
    assert peak["mode"] == 1 and peak["steady_state"]["rpm"] == pytest.approx(rpm(1000.0))
    assert peak["steady_state"]["ratio"] == pytest.approx(1.0 / 0.98)
    # the nearest-rpm rule (no damping given) pairs it with the other mode's peak
    (old,) = resonance_table(23, [rpm(1015.0)], [1.0], run, nat, ["A", "B"], ("housing.s.ax",), steady_peaks=steady)
    assert old["peaks"][1]["steady_state"]["rpm"] == pytest.approx(rpm(1025.0))


def test_an_order_at_the_floor_gives_no_resonance_peaks(tmp_path, monkeypatch, no_figures):
    """Orders 1 and 22 of a run-up that carries order 23 alone: their cuts are the tracker's floor
    and order 23's leakage; every peak there has a reading limit, none is drawn as a resonance
    (no red triangle), and the plot says so; order 23 keeps its resonances."""
    import matplotlib.lines
    import matplotlib.pyplot

    import harness.orders.plots as order_plots
    from harness.runup import job as runup_job, report as runup_report
    from harness.orders.model_orders import TrackedOrder

    res = _synthetic_runup()
    tracked = [TrackedOrder(1.0, "one", "sideband"), TrackedOrder(23.0, "mesh", "mesh")]
    ana = runup_job.analyse(res, tracked, "rms", 51200.0, False)
    sections = runup_job.order_sections(ana, np.array([1000.0, 1150.0]), ["a", "b"])
    floor = sections[0]
    assert sum(len(r["peaks"]) for r in floor["channels"]) >= 12  # find_peaks finds the ripple ...
    assert all(p["reading_limit"] for r in floor["channels"] for p in r["peaks"])  # ... all of it limited
    assert runup_report.order_note(floor) and not runup_report.order_note(sections[1])
    triangles = {}

    def spy(fig, path, *a, **kw):  # the figure's artists, as saved; not drawn (the claim is what it holds)
        triangles[path.name] = sum(len(ln.get_xdata()) for ax in fig.axes for ln in ax.get_lines()
                                   if isinstance(ln, matplotlib.lines.Line2D) and ln.get_marker() == "v")
        matplotlib.pyplot.close(fig)
        return path

    monkeypatch.setattr(order_plots, "_save", spy)
    summary = {"scaling": "rms", "sensor_band_hz": None, "orders": sections,
               "modes": [{"mode": 1, "frequency_hz": 1000.0, "integrated": True}]}
    runup_report.write_plots(tmp_path, ana, summary)
    assert triangles["order_cut_1.png"] == 0 and triangles["order_cut_23.png"] >= 12
