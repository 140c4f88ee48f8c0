"""Excitation preprocessor benchmark: table build time with every channel against the TE channel alone,
and exact vs stepping load sharing.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_excitation.py [MODEL]``
Prints, measured in this one run on one core: the time to build the full default table
set with both flanks (drive and coast, every channel, validity flags, contact laws), with
the drive flank alone, and with the drive flank's TE channel alone (the tables of the first
version), their ratios, the measured-flank fit of
the example traces, and the ratio (study's +/- step iteration time) / (exact solve time)
on the loaded mesh of the default operating point, at step sizes whose accuracy the exact
solve beats.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from reducer_fmu.excitation import tables as excitation  # noqa: E402
from reducer_fmu.model.schema import load_model, with_overrides  # noqa: E402
from reducer_fmu.excitation.transmission_error import solve_load_sharing, solve_load_sharing_stepping  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)


def main(path="models/ev_reducer.toml"):
    model = load_model(path)
    # interleaved, so that both see the same machine load
    t_te, t_all, t_drive = [], [], []
    for _ in range(3):
        t, te = best_of(lambda: excitation.build_tables(model, channels=False, coast=False), 1)
        t_te.append(t)
        t, _ = best_of(lambda: excitation.build_tables(model, coast=False), 1)
        t_drive.append(t)
        t, tables = best_of(lambda: excitation.build_tables(model), 1)
        t_all.append(t)
    n_angle, n_t, n_s = tables["km"].shape
    print(f"full table set {n_angle} angles x {n_t} torques x {n_s} speeds ({n_t * n_s} operating points), "
          f"best of 3:")
    print(f"  both flanks, every channel, contact laws (the default): {min(t_all):.3f} s")
    print(f"  drive flank alone, every channel (TE, load centre, friction, validity): {min(t_drive):.3f} s")
    print(f"  drive flank, TE channel alone:                                    {min(t_te):.3f} s")
    print(f"  ratio every channel / TE alone (drive flank): {min(t_drive) / min(t_te):.2f}; "
          f"both flanks / drive flank: {min(t_all) / min(t_drive):.2f}")

    # the channels' cost in the FMU's step: dynamics.step in a loop, 20 kHz, 4400 rpm
    from reducer_fmu.dynamics import forced_response as dynamics
    from reducer_fmu.model.units import RPM

    per_step = {}
    for label, ch in (("every channel", None), ("TE channel alone", ("te",))):
        dm = dynamics.build_dynamic_model(model, tables, channels=ch)
        prop = dynamics.propagator(dm, 5e-5)
        state = dynamics.initial_state(dm, 4400 * RPM, 50.0)

        def loop(state=state, dm=dm, prop=prop):
            for _ in range(4000):
                state, _ = dynamics.step(dm, prop, state, 4400 * RPM, 50.0)

        per_step[label] = best_of(loop, 3)[0] / 4000
    print("dynamics.step per 50 us communication step (4400 rpm, "
          f"{prop.m} sub-steps): every channel {per_step['every channel'] * 1e6:.1f} us, TE alone "
          f"{per_step['TE channel alone'] * 1e6:.1f} us (ratio {per_step['every channel'] / per_step['TE channel alone']:.2f})")

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))
    import measured_flanks as example  # examples/measured_flanks.py

    with tempfile.TemporaryDirectory() as tmp:
        t_fit, _ = best_of(lambda: example.main(Path(tmp)), 1)
    print(f"measured-flank example (synthetic traces, fit, two STE evaluations): {t_fit:.2f} s")

    cases = [("default surface errors, operating torque", model, model.operating.torque),
             ("waviness 10 um PP at 25 N.m (contacts open)",
              with_overrides(model, **{"surface.pinion.waviness_pp_um": 10.0}), 25.0)]
    for label, m, T in cases:
        ctx = excitation.mesh_context(m)
        w = m.operating.speed
        k = excitation.slice_stiffness(ctx, excitation.friction_along_path(ctx, T, w))
        load = T / ctx.g.rb1
        t_exact, (x_exact, loads) = best_of(lambda: solve_load_sharing(k, ctx.eps, load), 5)
        opened = (ctx.in_contact & (loads == 0)).sum() / ctx.in_contact.sum()
        print(f"{label}: exact solve, {n_angle} positions x {k.shape[1]} contacts "
              f"({opened * 100:.1f} % of contacts open): {t_exact * 1e3:.2f} ms")
        for step in (1e-8, 1e-9):
            t_step, (x_step, n_it) = best_of(lambda: solve_load_sharing_stepping(k, ctx.eps, load, step), 1)
            err = np.max(np.abs(x_step - x_exact))
            print(f"  step iteration, step {step * 1e9:g} nm: {t_step:.3f} s, {n_it} iterations, "
                  f"max |x_step - x_exact| = {err * 1e9:.3f} nm; ratio step/exact = {t_step / t_exact:.0f}x")


if __name__ == "__main__":
    main(*sys.argv[1:])
