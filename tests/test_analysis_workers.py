"""harness.runup.analysis.analyse with forked workers: the channel groups after the first are order-tracked
in the workers from the record in shared memory (harness.runup.simulation.shared_record), with the same
values as all of them tracked in this process."""
import numpy as np
import pytest

from harness.orders.model_orders import TrackedOrder
from harness.output.workers import Workers
from harness.runup.analysis import CHANNEL_GROUP, analyse
from harness.runup.simulation import shared_record

RATE = 20000.0


def _record(channels, n):
    rec = shared_record(n, ("motor_speed", *channels))
    t = np.arange(n) / RATE
    speed = 2.0 * np.pi * (1500.0 + 1500.0 * t / t[-1]) / 60.0  # 1500 -> 3000 rpm
    angle = np.cumsum(speed) / RATE
    rec["time"], rec["motor_speed"] = t, speed
    for c, name in enumerate(channels):  # each channel its own mix of orders 23 and 46
        rec[name] = (1.0 + c) * np.sin(23.0 * angle + c) + 0.3 * np.cos(46.0 * angle) * (c % 3)
    return rec


@pytest.mark.skipif(not Workers(2).parallel, reason="no fork on this platform")
def test_groups_tracked_in_workers_equal_tracked_here():
    channels = tuple(f"housing.seat{c // 3}.a{'xyz'[c % 3]}" for c in range(2 * CHANNEL_GROUP + 1))  # 3 groups
    rec = _record(channels, int(1.0 * RATE))
    tracked = [TrackedOrder(23.0, "mesh", "mesh"), TrackedOrder(46.0, "mesh 2", "mesh")]
    args = (tracked, "rms", RATE, False, channels[0])
    here = analyse(rec, *args, band_hz=2000.0, channels=channels, spectra=False)
    with Workers(2, shared={"record": rec}) as workers:
        there = analyse(rec, *args, band_hz=2000.0, channels=channels, spectra=False, workers=workers,
                        shared_record="record")
    assert there.cut.amplitude.shape == (here.cut.rpm.size, 2, len(channels))
    assert np.array_equal(there.cut.amplitude, here.cut.amplitude)
    assert np.array_equal(there.cut.rpm, here.cut.rpm)
    # each channel's own order-23 amplitude (1 + c, RMS 0.707 (1 + c)) from its own group
    mid = here.cut.amplitude[here.cut.rpm.size // 2, 0, :]
    assert mid == pytest.approx((1.0 + np.arange(len(channels))) / np.sqrt(2.0), rel=0.02)
