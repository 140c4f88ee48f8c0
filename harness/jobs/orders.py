"""Steady-state order response of a model: every tracked order at every speed, no time simulation.

``reducer orders [MODEL | --fmu PATH] --out DIR [--rpm-from 600 --rpm-to 6000 --rpm-step 1
--torque 50 --orders ... --max-order ... --scaling rms|peak]`` builds the excitation tables
(or reads the FMU's) and the modal model, and evaluates
:func:`reducer_fmu.dynamics.steady_state.steady_state_orders`: the frequency response at order x
speed times that order's Fourier coefficient of the tables (docs/method.md section 10).
This is the reference a run-up converges to when it is swept slowly, and the quick way to
see where each order peaks. Writes ``steady_state.json`` (per order and channel: the
maximum and every peak by the run-up's peak estimator), ``steady_state.npz`` (the curves)
and ``steady_state_<order>.png`` (by default only the mesh orders' and the ``KEY_EXTRA`` other orders
with the largest response; ``--plots all`` every order's), and prints the mesh order's table.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from reducer_fmu.model.units import RPM

from harness.orders import model_orders
from harness.runup.ramp import OptionError, format_resonance_table, resonance_table
from harness.runup.fmu_model import fmu_dynamic_model, model_and_fmu
from harness.runup.result_files import savez
from harness.runup.options import _parse_orders, add_model_options

KEY_EXTRA = model_orders.KEY_EXTRA
key_orders = model_orders.key_orders  # the PNGs of --plots key (the run-up's too)


def add_arguments(p) -> None:
    add_model_options(p, "results/orders")
    p.add_argument("--rpm-from", type=float, default=600.0, help="lowest pinion speed, rpm (default 600)")
    p.add_argument("--rpm-to", type=float, default=6000.0, help="highest pinion speed, rpm (default 6000)")
    p.add_argument("--rpm-step", type=float, default=1.0, help="speed step, rpm (default 1)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--orders", default="", help="orders besides the model's (comma separated)")
    p.add_argument("--max-order", type=float, default=None, help="highest derived order (as reducer runup)")
    p.add_argument("--scaling", choices=("rms", "peak"), default="rms", help="RMS (default) or peak amplitude")
    p.add_argument("--plots", choices=("key", "all"), default="key",
                   help="PNGs to write: 'key' (default) the mesh orders and the %d other orders with the largest "
                        "response, the ones an engineer opens first (a PNG of 18 panels costs about 1 CPU-s, "
                        "more than the solve); 'all' one per tracked order. The data files hold every order either way"
                        % KEY_EXTRA)
    p.add_argument("--workers", type=int, default=None,
                   help="processes drawing the PNGs (default: one per core, at most 2; 1: in this process)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")


def steady_state_study(model, dm, tracked, rpm_from: float, rpm_to: float, rpm_step: float, torque: float,
                       scaling: str = "rms") -> dict:
    """Steady state of every tracked order on a speed grid and its resonance rows (as resonances.json)."""
    from reducer_fmu.dynamics.steady_state import steady_state_orders
    from harness.orders import peaks as order_peaks

    grid = np.arange(rpm_from, rpm_to + 0.5 * rpm_step, rpm_step)
    st = steady_state_orders(dm, [t.order for t in tracked], grid * RPM, torque, scaling=scaling)
    n_int = dm.omega.size
    nat, desc = dm.natural_frequencies_hz[:n_int], dm.mode_descriptions[:n_int]
    sections = []
    for k, tr in enumerate(tracked):
        a = st.amplitude[:, k, :]
        peaks = order_peaks.resonance_peaks(st.rpm, a, tr.order)
        r_max, v_max = order_peaks.cut_maximum(st.rpm, a)
        sections.append({"order": tr.order, "label": tr.label, "kind": tr.kind,
                         "channels": resonance_table(tr.order, r_max, v_max, peaks, nat, desc, st.outputs)})
    return {"steady": st, "orders": sections, "natural_frequencies_hz": [float(f) for f in nat],
            "damping_ratios": [float(z) for z in dm.zeta]}


def run(args) -> int:
    t0 = time.perf_counter()
    # scipy: imported once the options parsed, not at start-up, and before the workers' fork (they inherit
    # it imported: the peaks they are given are harness.orders.peaks objects); matplotlib: by the workers
    # (harness.orders.plots), while this process builds the modal model and solves
    from harness.orders import peaks as order_peaks  # noqa: F401

    try:
        extra = _parse_orders(args.orders)
        if not (0 < args.rpm_from < args.rpm_to):
            raise OptionError(f"need 0 < --rpm-from < --rpm-to, got {args.rpm_from:g}, {args.rpm_to:g}")
        if not args.rpm_step > 0:
            raise OptionError(f"--rpm-step must be > 0, got {args.rpm_step:g}")
        model, fmu = model_and_fmu(args.model, args.fmu)
        tracked = model_orders.tracked_orders(model, args.max_order, extra)
        if not tracked:
            raise OptionError("no order to track")
        lo, hi = model.tables.torque[0], model.tables.torque[-1]
        if not lo <= args.torque <= hi:
            raise OptionError(f"--torque {args.torque:g} N.m is outside the model's excitation tables ({lo:g} - {hi:g})")
        if args.rpm_to * RPM > model.tables.speed[-1] * (1 + 1e-9):
            raise OptionError(f"--rpm-to {args.rpm_to:g} is above the tables' top speed "
                              f"{model.tables.speed[-1] / RPM:g} rpm")
    except OptionError as exc:
        print(f"reducer orders: error: {exc}", file=sys.stderr)
        return 2
    from reducer_fmu.dynamics import forced_response as dynamics
    from harness.output.workers import Workers
    from harness.runup.report import order_plot as draw  # harness.orders.plots.<name>, imported where it draws

    # the PNGs (about 1 CPU-s each) in forked processes, in parallel; each imports matplotlib and makes its
    # grid of panels while this process builds the modal model and solves (0.5-1 s off the PNGs' start)
    with Workers(args.workers) as workers:
        if workers.parallel:
            for _ in range(workers.workers):
                workers.submit(draw, "prepare_order_cuts", len(dynamics.acc_output_names(model)))
        if fmu is not None:
            dm, _ = fmu_dynamic_model(fmu, model)
        else:
            from harness.runup.fmu_cache import cached_tables

            dm = dynamics.build_dynamic_model(model, cached_tables(model, quiet=args.quiet))
        return _solve_and_write(args, model, dm, tracked, workers, draw, t0)


def _solve_and_write(args, model, dm, tracked, workers, draw, t0: float) -> int:
    """The steady state, its PNGs (drawn by ``workers``) and data files, and the terminal table."""
    from harness.orders import peaks as order_peaks

    res = steady_state_study(model, dm, tracked, args.rpm_from, args.rpm_to, args.rpm_step, args.torque, args.scaling)
    st = res["steady"]
    plotted = list(range(len(tracked))) if args.plots == "all" else key_orders(tracked, st.amplitude)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    labels = [f"{c.split('.')[1]} {c.split('.')[2][-1].upper()}" for c in st.outputs]
    files = []
    for k in plotted:
        tr = tracked[k]
        a = st.amplitude[:, k, :]
        path = out / f"steady_state_{tr.order:g}.png"
        workers.submit(draw, "plot_order_cuts", path, st.rpm, a, labels, tr.order, scaling=args.scaling,
                       peaks=order_peaks.resonance_peaks(st.rpm, a, tr.order),
                       maxima=order_peaks.cut_maximum(st.rpm, a), curve_label="steady state",
                       title=f"Steady-state order {tr.order:g} ({tr.label}) at {args.torque:g} N.m, "
                             f"{args.scaling.upper()}")
        files.append(path)
    # the data files here while the workers draw; not deflated (harness.runup.result_files.savez): on the
    # default model 23.33 MB against zlib level 1's 22.62 MB and 0.75 CPU-s (the curves' float digits do
    # not deflate)
    savez(out / "steady_state.npz", stored=True, rpm=st.rpm, orders=st.orders, amplitude=st.amplitude,
          complex_amplitude=st.complex_amplitude, outputs=np.array(st.outputs),
          labels=np.array([t.label for t in tracked]),
          units=np.str_(json.dumps({"rpm": "rpm", "amplitude": f"m/s2 {args.scaling}"})))
    summary = {"model": model.source, "model_hash": model.hash, "torque_Nm": args.torque,
               "scaling": args.scaling, "rpm_from": args.rpm_from, "rpm_to": args.rpm_to,
               "rpm_step": args.rpm_step,
               "method": "reducer_fmu.dynamics.steady_state: modal frequency response x Fourier coefficient of "
                         "the tables",
               "peak_estimator": order_peaks.PEAK_ESTIMATOR, "orders": res["orders"],
               "natural_frequencies_hz": res["natural_frequencies_hz"], "damping_ratios": res["damping_ratios"],
               "plots": args.plots, "plotted_orders": [tracked[k].order for k in plotted]}
    (out / "steady_state.json").write_text(json.dumps(summary, indent=2) + "\n")
    workers.wait()
    mesh = next((s for s in res["orders"] if s["order"] == model.pair.z1), res["orders"][0])
    print(format_resonance_table(mesh["channels"], mesh["order"], args.scaling, f"{mesh['label']}, steady state"))
    for p in [out / "steady_state.npz", out / "steady_state.json", *files]:
        print(f"  wrote {p}")
    print(f"  {len(tracked)} orders x {st.rpm.size} speeds in {time.perf_counter() - t0:.1f} s")
    return 0

