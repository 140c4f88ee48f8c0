"""Run-up analysis (issue 11): cost of the steady-state reference and of the order tracking, and
how close the run-up's order-23 peaks come to the steady state at several sweep rates.

    OMP_NUM_THREADS=1 python benchmarks/bench_runup_analysis.py [--sweeps]

Speed (ratios measured in this run; the FMU's physics in-process, no FMI):
* one second of run-up simulated at the run-up's rate (50 kHz), 600 -> 6000 rpm at the default sweep rate;
* the steady state of the 10 tracked orders at 5401 speeds (`reducer orders`' core);
* the order tracking of that second (10 orders x 12 channels, 2-revolution blocks every half
  revolution), the order map and the Campbell diagram;
* the UFF (order cuts, spectra) and MDF4 writers for that second.

``--sweeps`` adds the accuracy table: the default 600 -> 6000 rpm run-up simulated at ramp
durations of 4.05, 9.36 and 16 s and read with 2- and 8-revolution blocks; for each, the
order-23 peaks (all 12 channels) against the steady-state peaks: worst and median ratio
(minutes of simulation).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_of  # noqa: E402

from harness.orders import model_orders, peaks as order_peaks, spectra as order_spectra
from harness.output import nvh_files
from harness.runup import ramp as runup, job as runup_job  # noqa: E402
from harness.runup.settings import DEFAULT_SAMPLE_RATE as FS  # noqa: E402
from harness.orders.campbell_diagram import campbell  # noqa: E402
from reducer_fmu.dynamics import forced_response as dynamics, steady_state
from reducer_fmu.excitation import tables as excitation  # noqa: E402
from reducer_fmu.model.schema import load_model  # noqa: E402
from reducer_fmu.model.units import RPM  # noqa: E402


def main(sweeps: bool) -> None:
    model = load_model(Path(__file__).resolve().parent.parent / "models" / "ev_reducer.toml")
    t0 = time.perf_counter()
    tables = excitation.build_tables(model)
    dm = dynamics.build_dynamic_model(model, tables)
    print(f"tables + modal model: {time.perf_counter() - t0:.2f} s")
    tracked = model_orders.tracked_orders(model)
    orders = np.array([t.order for t in tracked])
    nat, _, zeta = runup_job.modal_table(model)
    full = runup.default_duration(nat, zeta, 23, 600, 6000, revs_per_block=runup_job.CUT_REVS)
    # one second of the default ramp around its middle speed
    sig = runup.input_signal(3000.0, 3000.0 + 5400.0 / full, 1.0, 50.0, FS)
    t_sim, res = best_of(lambda: runup.simulate_in_process(dm, sig), 1)
    grid = np.arange(600.0, 6000.5, 1.0) * RPM
    t_ss, _ = best_of(lambda: steady_state.steady_state_orders(dm, orders, grid, 50.0, step_size=1 / FS), 3)
    acc = np.column_stack([res[c] for c in runup.CHANNELS])
    t_cut, cut = best_of(lambda: order_spectra.track_orders(res["time"], acc, res["motor_speed"], orders,
                                                            revs_per_block=2, hop_revs=0.5,
                                                            max_order=1.1 * orders.max()), 3)
    t_map, _ = best_of(lambda: order_spectra.order_map(res["time"], acc[:, 10], res["motor_speed"],
                                                       1.1 * orders.max(), revs_per_block=8), 3)
    t_camp, spec = best_of(lambda: campbell(res["time"], acc, res["motor_speed"], nperseg=5120, overlap=0.0,
                                            max_frequency_hz=10230.0), 3)
    with tempfile.TemporaryDirectory() as d:
        t_uff, _ = best_of(lambda: nvh_files.write_order_cuts_uff(
            Path(d) / "c.uff", cut.rpm, cut.amplitude, orders, [t.label for t in tracked], runup.CHANNELS,
            {"model": "bench"}), 1)
        t_spec, _ = best_of(lambda: nvh_files.write_spectra_uff(Path(d) / "s.uff", spec[0], spec[1], spec[2],
                                                                runup.CHANNELS, {"model": "bench"}), 1)
        chans = {c: (res[c], "m/s^2", c) for c in runup.CHANNELS}
        t_mdf, _ = best_of(lambda: nvh_files.write_mdf(Path(d) / "r.mf4", res["time"], chans), 1)
    print(f"1 s of run-up simulated in-process ({FS:.0f} steps): {t_sim:.2f} s")
    print(f"steady state, {orders.size} orders x {grid.size} speeds: {t_ss * 1e3:.0f} ms "
          f"({t_sim * full / t_ss:.0f}x faster than simulating the {full:.2f} s default run-up in-process)")
    print(f"order tracking of 1 s ({orders.size} orders x 12 channels, {cut.rpm.size} blocks): {t_cut:.2f} s "
          f"({t_cut / t_sim:.2f} x the simulation)")
    print(f"order map: {t_map:.2f} s, spectra of 12 channels: {t_camp:.2f} s")
    print(f"UFF order cuts: {t_uff:.2f} s, UFF spectra: {t_spec:.2f} s, MDF4: {t_mdf:.2f} s (per simulated second)")
    if not sweeps:
        return
    ref = steady_state.steady_state_orders(dm, [23.0], grid, 50.0, step_size=1 / FS)
    ref_pk = order_peaks.resonance_peaks(ref.rpm, ref.amplitude[:, 0, :], 23)
    print("\nramp (s)  blocks (rev)  order-23 peaks  worst ratio  median ratio   (run-up / steady state)")
    for duration in (4.05, round(full, 2), 16.0):
        res = runup.simulate_in_process(dm, runup.input_signal(600.0, 6000.0, duration, 50.0, FS))
        acc = np.column_stack([res[c] for c in runup.CHANNELS])
        for revs in (2.0, 8.0):
            c = order_spectra.track_orders(res["time"], acc, res["motor_speed"], [23.0], revs_per_block=revs,
                                           hop_revs=0.5, max_order=25.3)
            pk = order_peaks.resonance_peaks(c.rpm, c.amplitude[:, 0, :], 23)
            ratios = []
            for ch in range(12):
                cand = ref_pk.of_channel(ch)
                for r, a in pk.of_channel(ch):
                    rr, aa = min(cand, key=lambda p: abs(p[0] - r))
                    if abs(rr - r) < 0.05 * r:
                        ratios.append(a / aa)
            ratios = np.array(ratios)
            worst = ratios[np.argmax(np.abs(ratios - 1))]
            print(f"{duration:8.2f}  {revs:12g}  {ratios.size:14d}  {worst:11.3f}  {np.median(ratios):12.3f}")


if __name__ == "__main__":
    main("--sweeps" in sys.argv[1:])
