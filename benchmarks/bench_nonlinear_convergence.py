"""Convergence of the nonlinear mesh scheme on the default model through a torque reversal (issue 12).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_convergence.py``

The default model (models/ev_reducer.toml, TE channel only), ``mesh_model = "nonlinear"``, at
3000 rpm: +50 N.m held, then -50 N.m from t = 2 ms (a step at a communication-step boundary
of every run, so every run sees the same input), to 12 ms. The pinion leaves the drive flank,
crosses the backlash and hits the coast flank. Runs with communication steps 40, 20, 10 and
5 us; their sub-step follows from the step (at most one table increment per sub-step at the
tables' top speed, reducer_fmu.dynamics.forced_response.propagator), so it is printed too; a last run at
h = 5 us with 10 sub-steps (tau = 0.5 us) is the reference the others are compared with.

Printed per run: the impact time (first step end with the coast flank loaded after the
loss; resolution: one communication step), the contact-loss duration (counted on sub-steps),
the peak housing acceleration after the reversal (largest |a| over the 4 seats x 3 axes, sampled
at the step ends: its error mixes the scheme's with the sampling of a ringing signal) and the
errors of the three against the reference; and the scheme's own error: the largest acceleration
difference from the reference at common times (a 40 us grid after the reversal), relative to the
reference's peak. No assertions.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
import sys  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation  # noqa: E402
from reducer_fmu.model.schema import load_model  # noqa: E402
from reducer_fmu.dynamics.nonlinear_mesh import sub_step  # noqa: E402

MODEL = Path(__file__).resolve().parent.parent / "models" / "ev_reducer.toml"
RPM, T_HIGH, T_LOW = 3000.0, 50.0, -50.0
T_REVERSE, T_END = 2.0e-3, 12.0e-3
STEPS_US = (40.0, 20.0, 10.0, 5.0)
REF = (5.0, 10)  # h (us), sub-steps per step


def run(dm, h, m=None):
    """``(impact time s, loss duration s, peak |a| m/s2, impacts, sub-step s)`` of one run."""
    prop = dynamics.propagator(dm, h)
    if m is not None:
        prop = replace(prop, sub=sub_step(dm.omega, dm.zeta, dm.mesh_input, h, m))
    n = int(round(T_END / h))
    speed = RPM * 2.0 * math.pi / 60.0
    torque = np.where(np.arange(n) * h < T_REVERSE - 1e-12, T_HIGH, T_LOW)
    t, y, _ = dynamics.simulate(dm, np.full(n, speed), torque, h, state=None) if m is None else _simulate(dm, prop, speed, torque)
    names = dm.output_names
    contact = y[:, names.index("mesh_contact")]
    after = t > T_REVERSE + 1e-12
    lost = np.nonzero(after & (contact == 0.0))[0]
    hit = np.nonzero(after & (contact == -1.0) & (np.arange(len(t)) > (lost[0] if lost.size else 0)))[0]
    acc = np.abs(y[:, :dm.n_acc])
    return (t[hit[0]] if hit.size else math.nan, y[-1, names.index("contact_loss_time")],
            acc[after].max(), y[-1, names.index("impact_count")], h / prop.sub.m, t, y[:, :dm.n_acc])


def common_time_error(r, ref):
    """Largest acceleration error at the 40 us grid after the reversal, relative to the reference's peak."""
    grid = np.arange(int(round(T_REVERSE / 40e-6)), int(round(T_END / 40e-6)) + 1) * 40e-6
    i = np.searchsorted(r[5], grid - 1e-12)
    j = np.searchsorted(ref[5], grid - 1e-12)
    return float(np.max(np.abs(r[6][i] - ref[6][j])) / ref[2])


def _simulate(dm, prop, speed, torque):
    state = dynamics.initial_state(dm, speed, float(torque[0]))
    rows = [dynamics.outputs(dm, prop, state, speed, float(torque[0]))]
    times = [state[1]]
    for T in torque:
        state, yy = dynamics.step(dm, prop, state, speed, float(T))
        rows.append(yy)
        times.append(state[1])
    return np.array(times), np.array(rows), state


def main():
    model = load_model(MODEL)
    tables = excitation.build_tables(model)
    dm = dynamics.build_dynamic_model(model, tables, channels=("te",), mesh_model="nonlinear")
    print(f"default model, nonlinear mesh, TE channel; {RPM:g} rpm, {T_HIGH:+g} -> {T_LOW:+g} N.m at "
          f"{T_REVERSE * 1e3:g} ms; transverse backlash {dm.backlash_t * 1e6:.1f} um")
    ref = run(dm, REF[0] * 1e-6, REF[1])
    rows = [(h_us, run(dm, h_us * 1e-6)) for h_us in STEPS_US]
    print("| h (us) | sub-step (us) | impact time (ms) | error (us) | loss duration (ms) | error (us) | "
          "peak acc. (m/s2) | error (%) | acc. error on a 40 us grid (% of peak) | impacts |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for h_us, r in rows + [(REF[0], ref)]:
        tag = f"{h_us:g}" + (" (reference)" if r is ref else "")
        print(f"| {tag} | {r[4] * 1e6:.2f} | {r[0] * 1e3:.4f} | {(r[0] - ref[0]) * 1e6:+.1f} | {r[1] * 1e3:.4f} | "
              f"{(r[1] - ref[1]) * 1e6:+.2f} | {r[2]:.1f} | {100 * (r[2] / ref[2] - 1):+.2f} | "
              f"{100 * common_time_error(r, ref):.3f} | {r[3]:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
