"""Measured flanks end to end on synthetic traces with known components (docs/excitation.md).

Run: ``python examples/measured_flanks.py [--out results/measured_flanks]``

1. Samples one profile and one lead trace per pinion tooth from a known waviness spectrum
   (a ghost component q = 70, a tooth-periodic one q = 46 = 2 z1, a long ghost wave q = 13), adds
   white noise of 5 % of the signal RMS and a random offset and slope per trace (pitch and
   slope deviations), leaves 3 teeth unmeasured, and writes the CSV a measuring machine
   would (``pinion_traces.csv``, layout of reducer_fmu.excitation.measured_flanks).
2. Fits the components (``reducer flanks``' fit) and prints recovered against true.
3. Writes a model that reads the traces (``[surface.pinion.measured]``) and compares the
   loaded STE at the operating point for the true spectrum, the fitted components and
   the measured map.
"""
from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np

from reducer_fmu.excitation import tables as excitation, measured_flanks as mf, waviness
from reducer_fmu.excitation import flank_traces
from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.model.schema import load_model, with_overrides

ROOT = Path(__file__).resolve().parent.parent
TRUE = (NS(pp=2.5e-6, waves_per_rev=70, theta=math.radians(20.0), phase=0.7),
        NS(pp=1.0e-6, waves_per_rev=46, theta=math.radians(-10.0), phase=-1.2),
        NS(pp=1.5e-6, waves_per_rev=13, theta=math.radians(30.0), phase=2.0))
MISSING = (4, 11, 12)


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    model = load_model(ROOT / "models" / "ev_reducer.toml")
    g = pair_geometry(model.pair)
    geo = flank_traces.member_geometry(g, 1)
    pts = flank_traces.trace_points(geo, [t for t in range(1, g.z1 + 1) if t not in MISSING])
    u = (pts["tooth"] - 1) * g.pbt + pts["rho"]
    eps = sum(waviness.waviness(u, pts["z"], c, g.pbt, g.z1, 1) for c in TRUE)
    rng = np.random.default_rng(2026)
    dev = -eps + 0.05 * np.sqrt(np.mean(eps**2)) * rng.normal(size=eps.size)
    _, trace = np.unique(pts["tooth"] * 2 + (pts["trace"] == "lead"), return_inverse=True)
    dev += rng.normal(size=trace.max() + 1)[trace] * 2e-6 + rng.normal(size=trace.max() + 1)[trace] * 1e-4 * (
        pts["position"] - pts["position"].mean())
    csv = flank_traces.write_traces(out / "pinion_traces.csv", pts, dev, header="synthetic traces, examples/measured_flanks.py")
    tr = flank_traces.read_traces(csv, geo, "left")
    fit = mf.fit_waviness(tr)
    print(f"fit of {csv} ({fit.n_points} points, teeth missing {list(fit.teeth_missing)}): "
          f"R2 {fit.r2:.5f}, residual RMS {fit.rms_residual * 1e6:.4f} um")
    rows = []
    for c in TRUE:
        f = next(x for x in fit.components if x.waves_per_rev == c.waves_per_rev)
        rows.append({"waves_per_rev": c.waves_per_rev, "pp_true_um": c.pp * 1e6, "pp_fit_um": f.pp * 1e6,
                     "pp_error_percent": 100 * (f.pp / c.pp - 1), "angle_true_deg": math.degrees(c.theta),
                     "angle_fit_deg": math.degrees(f.theta), "angle_error_deg": math.degrees(f.theta - c.theta),
                     "phase_error_deg": math.degrees(math.remainder(f.phase - c.phase, 2 * math.pi)),
                     "pp_stderr_um": f.pp_stderr * 1e6, "angle_stderr_deg": math.degrees(f.theta_stderr)})
        r = rows[-1]
        print(f"  q {c.waves_per_rev:3d}: PP {r['pp_fit_um']:.4f} um (true {r['pp_true_um']:g}, {r['pp_error_percent']:+.2f} %),"
              f" angle {r['angle_fit_deg']:.3f} deg (true {r['angle_true_deg']:g}, {r['angle_error_deg']:+.3f}),"
              f" phase error {r['phase_error_deg']:+.2f} deg")
    # the measurement in a model: the pinion's analytic waviness off, the traces on
    text = (ROOT / "models" / "ev_reducer.toml").read_text()
    text = re.sub(r"^waviness_pp_um = 2\.5", "waviness_pp_um = 0.0", text, count=1, flags=re.M)
    ste = {}
    for use in ("fit", "map"):
        p = out / f"ev_reducer_measured_{use}.toml"
        p.write_text(text.replace("[surface.gear]", f'[surface.pinion.measured]\nfile = "{csv.name}"\nuse = "{use}"\n'
                                                    'drive_flank = "left"\nmax_components = 6\n\n[surface.gear]', 1))
        m = load_model(p)
        ste[use] = excitation.operating_state(excitation.mesh_context(m), m.operating.torque, m.operating.speed)["ste"]
    truth = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0, "surface.pinion.components": [
        {"pp_um": c.pp * 1e6, "waves_per_rev": c.waves_per_rev, "angle_deg": math.degrees(c.theta),
         "phase_deg": math.degrees(c.phase)} for c in TRUE]})
    ste["true"] = excitation.operating_state(excitation.mesh_context(truth), model.operating.torque,
                                             model.operating.speed)["ste"]
    fl = {k: v - v.mean() for k, v in ste.items()}
    figures = {"components": rows, "r2": fit.r2, "rms_residual_um": fit.rms_residual * 1e6,
               "ste_peak_to_peak_um": {k: float(np.ptp(v) * 1e6) for k, v in ste.items()},
               "ste_max_difference_from_true_um": {k: float(np.max(np.abs(fl[k] - fl["true"])) * 1e6)
                                                   for k in ("fit", "map")}}
    print(f"  loaded STE p-p at the operating point: true {figures['ste_peak_to_peak_um']['true']:.4f} um, "
          f"fitted components {figures['ste_peak_to_peak_um']['fit']:.4f}, measured map "
          f"{figures['ste_peak_to_peak_um']['map']:.4f}; largest difference from the true "
          f"{figures['ste_max_difference_from_true_um']['fit']:.4f} / {figures['ste_max_difference_from_true_um']['map']:.4f} um")
    (out / "measured_flanks.json").write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/measured_flanks"))
    main(ap.parse_args().out)
