"""Modal integrator benchmark: cost per step of Newmark and exact FOH vs scipy.signal.lsim.

Run: ``OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_integrators.py [N_STEPS]``
Prints, measured in this one run on one core: the cost per step (us) of
:func:`newmark_step` and :func:`exact_step` (FOH, and ZOH for reference) for the
default-size modal set (80 modes, 100 Hz - 20 kHz log-spaced, zeta = 0.02,
h = 1/(20 x 20 kHz)), called one step at a time from Python as the FMU does;
and the cost per step of ``scipy.signal.lsim`` on the same modal system as one
state-space system (2 x 80 states, 80 modal-force inputs, linear input
interpolation) over the same steps, as ratios. No assertions.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402
import scipy.signal as sig  # noqa: E402

from reducer_fmu.dynamics.integrators import (  # noqa: E402
    exact_coefficients, exact_step, modal_acceleration, newmark_coefficients, newmark_step)
from timing import best_of  # noqa: E402  (benchmarks/timing.py)

N_MODES = 80
F_MIN_HZ, F_MAX_HZ = 100.0, 20e3
ZETA = 0.02
STEPS_PER_PERIOD = 20  # of the highest mode




def modal_state_space(w, zeta):
    """Block-diagonal (2n x 2n) state space, states [eta_1, eta_1', eta_2, ...]."""
    blocks = [np.array([[0.0, 1.0], [-wi * wi, -2.0 * zi * wi]]) for wi, zi in zip(w, zeta)]
    n = w.size
    A = sla.block_diag(*blocks)
    i = np.arange(n)
    B = np.zeros((2 * n, n))
    B[2 * i + 1, i] = 1.0  # modal force i drives eta_i''
    C = np.zeros((n, 2 * n))
    C[i, 2 * i] = 1.0  # outputs: the modal displacements
    return A, B, C, np.zeros((n, n))


def main(n_steps=20000):
    w = 2 * np.pi * np.geomspace(F_MIN_HZ, F_MAX_HZ, N_MODES)
    zeta = np.full(N_MODES, ZETA)
    h = 1.0 / (STEPS_PER_PERIOD * F_MAX_HZ)
    t = np.arange(n_steps + 1) * h
    rng = np.random.default_rng(0)
    f = rng.standard_normal((n_steps + 1, N_MODES)) * w**2 * 1e-6  # modal forces

    t_nm_coef, nc = best_of(lambda: newmark_coefficients(w, zeta, h), 20)
    t_ex_coef, ec = best_of(lambda: exact_coefficients(w, zeta, h, "foh"), 20)
    zc = exact_coefficients(w, zeta, h, "zoh")

    def loop_newmark():
        x = np.zeros((3, N_MODES))
        x[2] = modal_acceleration(w, zeta, x, f[0])
        out = np.empty((n_steps + 1, N_MODES))
        out[0] = x[0]
        for k in range(n_steps):
            x = newmark_step(nc, x, f[k + 1])
            out[k + 1] = x[0]
        return out

    def loop_exact(c):
        def run():
            x = np.zeros((2, N_MODES))
            out = np.empty((n_steps + 1, N_MODES))
            out[0] = x[0]
            for k in range(n_steps):
                x = exact_step(c, x, f[k], f[k + 1])
                out[k + 1] = x[0]
            return out
        return run

    def loop_empty():  # the Python loop and output bookkeeping alone
        x = np.zeros((2, N_MODES))
        out = np.empty((n_steps + 1, N_MODES))
        for k in range(n_steps):
            out[k + 1] = x[0]
        return out

    system = modal_state_space(w, zeta)
    t_nm, y_nm = best_of(loop_newmark, 3)
    t_foh, y_foh = best_of(loop_exact(ec), 3)
    t_zoh, _ = best_of(loop_exact(zc), 3)
    t_empty, _ = best_of(loop_empty, 3)
    t_lsim, (_, y_lsim, _) = best_of(lambda: sig.lsim(system, f, t, interp=True), 2)

    # Isolated step cost (no loop bookkeeping), 80 modes.
    x3, x2, fk = np.zeros((3, N_MODES)), np.zeros((2, N_MODES)), f[1]
    reps = 20000
    t_nm1, _ = best_of(lambda: [newmark_step(nc, x3, fk) for _ in range(reps)], 5)
    t_ex1, _ = best_of(lambda: [exact_step(ec, x2, fk, fk) for _ in range(reps)], 5)

    us = 1e6 / n_steps
    print(f"modal set: {N_MODES} modes, {F_MIN_HZ:g} Hz - {F_MAX_HZ:g} Hz, zeta {ZETA}, "
          f"h = {h * 1e6:.2f} us ({STEPS_PER_PERIOD} steps per period of the top mode), "
          f"{n_steps} steps")
    print(f"coefficients (once): newmark {t_nm_coef * 1e6:.0f} us, "
          f"exact FOH {t_ex_coef * 1e6:.0f} us")
    print(f"isolated step:  newmark {t_nm1 * 1e6 / reps:6.2f} us   "
          f"exact FOH {t_ex1 * 1e6 / reps:6.2f} us")
    print(f"in a loop (incl. {t_empty * us:.2f} us/step loop + output bookkeeping):")
    print(f"  newmark            {t_nm * us:7.2f} us/step")
    print(f"  exact FOH          {t_foh * us:7.2f} us/step")
    print(f"  exact ZOH          {t_zoh * us:7.2f} us/step")
    print(f"  scipy.signal.lsim  {t_lsim * us:7.2f} us/step "
          f"(2x{N_MODES} states, whole run in one call)")
    print(f"ratio lsim / newmark   = {t_lsim / t_nm:.2f}")
    print(f"ratio lsim / exact FOH = {t_lsim / t_foh:.2f}")
    # Same system, same interpolation: the exact FOH trajectory should be lsim's.
    err = np.abs(y_foh - y_lsim).max() / np.abs(y_lsim).max()
    err_nm = np.abs(y_nm - y_lsim).max() / np.abs(y_lsim).max()
    print(f"max |exact FOH - lsim| / max |lsim| = {err:.1e} (same hold: agreement check)")
    print(f"max |newmark - lsim| / max |lsim| = {err_nm:.1e} (white-noise force up to Nyquist, "
          "where Newmark warps most: not an accuracy figure)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
