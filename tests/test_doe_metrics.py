"""DOE study runner: the metrics of a run (p2p, RMS, order amplitudes), the settling time and
the steady-state sampling plan.

References are closed forms computed here (time constants, revolution and mesh periods, RMS
of sampled sines, order amplitudes of synthetic signals) and the run-up's order estimator.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from harness.doe import metrics as metrics
from harness.runup.settings import DEFAULT_SAMPLE_RATE
from reducer_fmu.model.units import RPM

from doe_helpers import MESH_ANGLE, Z1


# ------------------------------------------------------------------ metrics
def test_metrics_of_known_sines():
    a, offset, n_per, periods = 3.7, 1.25, 80, 5  # 80 samples per period: samples hit the crests
    k = np.arange(n_per * periods)
    y = offset + a * np.sin(2 * math.pi * k / n_per)
    p2p, rms = metrics.signal_metrics(y)
    assert p2p == pytest.approx(2 * a, rel=1e-12)
    assert rms == pytest.approx(a / math.sqrt(2), rel=1e-12)  # AC RMS: the offset is not counted
    # two harmonics over whole periods: RMS^2 = (a1^2 + a2^2) / 2 (orthogonality), columns independent
    a1, a2 = 2.0, 0.5
    y2 = a1 * np.sin(2 * math.pi * k / n_per) + a2 * np.cos(2 * math.pi * 3 * k / n_per + 0.3)
    p2p, rms = metrics.signal_metrics(np.column_stack([y, y2]))
    assert rms[0] == pytest.approx(a / math.sqrt(2), rel=1e-12)
    assert rms[1] == pytest.approx(math.sqrt((a1**2 + a2**2) / 2), rel=1e-12)
    assert p2p[1] == pytest.approx(np.max(y2) - np.min(y2), rel=0)


# ------------------------------------------------------------------ steady state
def test_settling_time_is_n_time_constants_of_the_slowest_integrated_mode():
    f = np.array([713.0, 2000.0, 30000.0])
    zeta = np.array([0.02, 0.02, 1e-5])
    tau = 1.0 / (zeta * 2 * math.pi * f)
    assert metrics.settling_time(f, zeta, 5.0, cutoff_hz=20000.0) == pytest.approx(5 * tau[0], rel=1e-14)
    # above the cut-off the FMU has no transient; without a cut-off the 30 kHz mode rules
    assert metrics.settling_time(f, zeta, 5.0) == pytest.approx(5 * tau[2], rel=1e-14)
    # the slowest decay, not the lowest frequency
    zeta2 = np.array([0.02, 0.001, 0.02])
    assert metrics.settling_time(f, zeta2, 3.0, 20000.0) == pytest.approx(3 / (0.001 * 2 * math.pi * 2000), rel=1e-14)
    with pytest.raises(ValueError, match="no damping"):
        metrics.settling_time(f, np.array([0.02, 0.0, 0.02]), 5.0, 20000.0)


@pytest.mark.parametrize("rpm, period_cycles, n_periods, m",
                         [(4400.0, 23, 2, 12), (8000.0, 23, 2, 7), (4400.0, 1, 46, 12)])
def test_sampling_plan_covers_whole_periods(rpm, period_cycles, n_periods, m):
    speed = rpm * RPM
    period = period_cycles * MESH_ANGLE  # 23 mesh cycles = one pinion revolution
    plan = metrics.sampling_plan(speed, MESH_ANGLE, period, settling_s=0.0558, min_mesh_cycles=46,
                                 min_sample_rate=20000.0)
    t_rev = 60.0 / rpm
    f_mesh = Z1 * rpm / 60.0
    assert plan.n_periods == n_periods and plan.mesh_cycles == n_periods * period_cycles >= 46
    assert plan.samples_per_mesh_cycle == m == math.ceil(20000.0 / f_mesh)
    assert plan.sample_rate_hz >= 20000.0
    assert plan.sample_rate_hz == pytest.approx(m * f_mesh, rel=1e-12)
    assert plan.n_window == n_periods * period_cycles * m
    assert plan.window_s == pytest.approx(n_periods * period_cycles / Z1 * t_rev, rel=1e-12)
    # settling in steps of one mesh cycle (no output needed there)
    assert plan.settle_step_s == pytest.approx(m * plan.step_s, rel=1e-12) == pytest.approx(1 / f_mesh, rel=1e-12)
    assert 0.0558 <= plan.settle_s < 0.0558 + plan.settle_step_s
    assert plan.samples_per_rev == Z1 * m and plan.window_revolutions == n_periods * period_cycles / Z1
    with pytest.raises(ValueError, match="whole number of mesh"):
        metrics.sampling_plan(speed, MESH_ANGLE, 1.5 * MESH_ANGLE, 0.01, 46, DEFAULT_SAMPLE_RATE)


# ------------------------------------------------------------------ order metrics
def test_order_amplitudes_of_a_synthetic_signal():
    """Sines at orders 23, 46, 70 and 1 (and a DC offset) over 2 revolutions sampled
    synchronously: each reads its RMS exactly; an order that is not on a bin of the
    window is refused; the run-up's windowed order spectrum (harness.orders) agrees."""
    from harness.orders import order_spectra

    spr, revs = 23 * 12, 2
    theta = 2 * math.pi * np.arange(spr * revs) / spr
    amps = {23: 3.0, 46: 0.7, 70: 1.3, 1: 0.2}
    y = 5.0 + sum(a * np.sin(o * theta + 0.3 * o) for o, a in amps.items())
    y2 = np.column_stack([y, 2 * y])
    got = metrics.order_amplitudes(y2, spr, [23, 46, 70, 1, 47])
    for i, (o, a) in enumerate(amps.items()):
        assert got[i, 0] == pytest.approx(a / math.sqrt(2), rel=1e-12) and got[i, 1] == pytest.approx(2 * got[i, 0])
    assert got[4, 0] < 1e-12  # nothing at order 47
    peak = metrics.order_amplitudes(y, spr, [23], scaling="peak")
    assert peak[0] == pytest.approx(3.0, rel=1e-12)
    with pytest.raises(ValueError, match="not on a DFT bin"):
        metrics.order_amplitudes(y, spr, [23.25])
    with pytest.raises(ValueError, match="Nyquist"):
        metrics.order_amplitudes(y, spr, [spr / 2])
    # the run-up's estimator: Hann-windowed spectra of whole revolutions, RMS scaling
    orders_axis, _, spec = order_spectra(theta, y, spr, revs_per_block=2, overlap=0.0)
    for o, a in amps.items():
        k = int(np.argmin(np.abs(orders_axis - o)))
        assert spec[0, k] == pytest.approx(a / math.sqrt(2), rel=1e-9)
    # every metric of a run in column order: p2p, rms, then the orders, channel by channel
    row = metrics.run_metrics(y2, spr, [23, 70])
    assert row.tolist() == pytest.approx([np.ptp(y), np.std(y), got[0, 0], got[2, 0],
                                          2 * np.ptp(y), 2 * np.std(y), got[0, 1], got[2, 1]], rel=1e-12)
    assert metrics.metric_columns(["dte"], {"dte": "m"}, [23, 12.5]) == [
        "dte.p2p_m", "dte.rms_m", "dte.o23_rms_m", "dte.o12p5_rms_m"]
