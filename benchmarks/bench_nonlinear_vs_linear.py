"""How far the nonlinear mesh (the real per-slice law) is from the linear model, order 23 (issue 12).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_vs_linear.py``

The default model (2.5 um pinion waviness, every channel on), its full excitation tables, at
50, 100 and 200 N.m and 3000 and 6000 rpm, each model from its quasi-static start, settled and
analysed over whole excitation periods exactly as ``examples/mesh_model_comparison.py`` does
(its ``run``: order-23 RMS acceleration per output, harness.doe.metrics). Printed: the order-23
RMS combined over the outputs (root of the summed squares) of the linear and the nonlinear model,
their relative difference and that of the worst output carrying at least a tenth of the largest
amplitude; then the same for the constant-stiffness law of tests/test_nonlinear_linear_limit.py
(the real law's separations, every row's stiffness scaled to sum to k_t, its own STE table),
which takes out the one physical term the linear model leaves out (the stiffness's variation with
the angle): what remains there is the scheme's own difference. No assertions.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import importlib.util  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.doe.metrics import sampling_plan  # noqa: E402
from harness.runup.settings import DEFAULT_SAMPLE_RATE  # noqa: E402
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation, transmission_error  # noqa: E402
from reducer_fmu.model.schema import load_model  # noqa: E402

TORQUES = (50.0, 100.0, 200.0)
RPMS = (3000.0, 6000.0)


def _example():
    spec = importlib.util.spec_from_file_location("mesh_model_comparison", ROOT / "examples" / "mesh_model_comparison.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def constant_stiffness(tables: dict, k_t: float, rb1: float) -> dict:
    """The constant-stiffness law and its STE table (tests/test_nonlinear_linear_limit.py)."""
    eps, k = tables["law_eps"], tables["law_k"]
    ks = k * (k_t / k.sum(axis=1, keepdims=True))
    ste = np.empty((len(tables["angle"]), len(tables["torque"]), len(tables["speed"])))
    for i, T in enumerate(tables["torque"]):
        ste[:, i, :] = transmission_error.solve_approach(ks, eps, T / rb1)[:, None]
    return {**tables, "ste": ste, "law_eps": eps, "law_k": ks, "coast_law_eps": eps, "coast_law_k": ks}


def main() -> int:
    ex = _example()
    model = load_model(ROOT / "models" / "ev_reducer.toml")
    real = excitation.build_tables(model)
    base = dynamics.build_dynamic_model(model, real, mesh_model="linear")
    k = real["law_k"].sum(axis=1) / base.k_t
    print(f"real law: total stiffness {100 * (k.min() - 1):+.1f} % .. {100 * (k.max() - 1):+.1f} % of k_t over the angle")
    laws = {"real law": real, "constant-stiffness law": constant_stiffness(real, base.k_t, base.rb1)}
    mesh_angle, period = 2 * math.pi / model.pair.z1, float(real["period"])
    for label, tables in laws.items():
        lin = dynamics.build_dynamic_model(model, tables, mesh_model="linear")
        nl = dynamics.build_dynamic_model(model, tables, mesh_model="nonlinear")
        print(f"\n{label}: order 23, RMS m/s2 combined over the {lin.n_acc} acceleration outputs")
        print("| rpm | T (N.m) | linear | nonlinear | linear / nonlinear - 1 | worst output | contact loss |")
        print("|---|---|---|---|---|---|---|")
        for rpm in RPMS:
            speed = rpm * 2 * math.pi / 60
            plan = sampling_plan(speed, mesh_angle, period, ex.SETTLE_S, 46, DEFAULT_SAMPLE_RATE)
            for T in TORQUES:
                a_l, _ = ex.run(lin, speed, T, plan)
                a_n, loss = ex.run(nl, speed, T, plan)
                c_l, c_n = float(np.sqrt(np.sum(a_l**2))), float(np.sqrt(np.sum(a_n**2)))
                big = a_n >= 0.1 * a_n.max()
                worst = float(np.max(np.abs(a_l[big] / a_n[big] - 1.0)))
                print(f"| {rpm:g} | {T:g} | {c_l:.5g} | {c_n:.5g} | {c_l / c_n - 1:+.2e} | {worst:.2e} | "
                      f"{100 * loss:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
