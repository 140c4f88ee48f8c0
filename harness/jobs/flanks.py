"""Fit the waviness components of measured flank traces and report the fit quality.

``reducer flanks TRACES.csv [MODEL] --member pinion --drive-flank left --out DIR`` reads
profile and lead traces in the layout of :mod:`reducer_fmu.excitation.measured_flanks`
(docs/excitation.md), unwraps every tooth onto the whole-gear coordinate (eqs. 4-7),
fits the sinusoidal components by least squares and writes ``flank_fit.json`` (components
with standard errors, R^2, residual, teeth measured and missing), ``flank_fit.png``
(closed profile curve with the fit, lead traces, periodogram) and
``flank_components.toml`` (the components as ``[[surface.<member>.components]]`` entries
to paste into a model file). To use the measurement itself in a model, point
``[surface.<member>.measured]`` at the CSV.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from reducer_fmu.model.schema import DEFAULT_MODEL


def add_arguments(p) -> None:
    p.add_argument("traces", help="measured-flank CSV (tooth, flank, trace, position_mm, deviation_um[, at_mm])")
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL,
                   help=f"model file for the geometry (default {DEFAULT_MODEL})")
    p.add_argument("--member", choices=("pinion", "gear"), default="pinion", help="which member was measured")
    p.add_argument("--drive-flank", choices=("left", "right"), default="left",
                   help="which of the file's flanks is the drive flank (default left)")
    p.add_argument("--max-components", type=int, default=6, help="most sinusoidal components to fit (default 6)")
    p.add_argument("--out", default="results/flanks", help="output directory (default results/flanks)")


def plot_fit(path, tr, fit) -> Path:
    """Closed profile curve (all teeth, detrended per trace) with the fit, one lead trace, the periodogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reducer_fmu.excitation import waviness_fit as mf

    from harness.output.plots import _save

    y, model = mf.fitted_values(tr, fit)
    fig, axes = plt.subplots(3, 1, figsize=(10, 9))
    prof, lead = tr.kind == 0, tr.kind == 1
    o = np.argsort(tr.u[prof])
    axes[0].plot(tr.u[prof][o] * 1e3, y[prof][o] * 1e6, ".", ms=1.5, label="measured (detrended per trace)")
    axes[0].plot(tr.u[prof][o] * 1e3, model[prof][o] * 1e6, lw=0.8, label="fitted components")
    axes[0].set_xlabel("whole-gear profile coordinate u = tooth pbt + roll length (mm)")
    axes[0].set_ylabel("waviness (um, material missing +)")
    axes[0].set_title(f"{Path(tr.path).name}: {len(fit.components)} components, R2 {fit.r2:.4f}, residual RMS "
                      f"{fit.rms_residual * 1e6:.3f} um; missing teeth {list(fit.teeth_missing) or 'none'}")
    axes[0].legend(fontsize=8)
    first = tr.trace[lead][0] if lead.any() else None
    if first is not None:
        sel = lead & (tr.trace == first)
        axes[1].plot(tr.z[sel] * 1e3, y[sel] * 1e6, ".", ms=2, label="measured")
        axes[1].plot(tr.z[sel] * 1e3, model[sel] * 1e6, lw=1.0, label="fit")
        axes[1].set_title(f"lead trace of tooth {int(tr.tooth[sel][0]) + 1}")
        axes[1].set_xlabel("face position (mm)")
        axes[1].set_ylabel("waviness (um)")
        axes[1].legend(fontsize=8)
    q = np.arange(fit.periodogram.size)
    axes[2].semilogy(q[1:], np.maximum(fit.periodogram[1:], 1e-300) / max(fit.periodogram.max(), 1e-300))
    for c in fit.components:
        axes[2].axvline(c.waves_per_rev, color="r", lw=0.6, ls="--")
    axes[2].set_ylim(1e-8, 2)
    axes[2].set_xlabel("waves per revolution q (red: fitted components)")
    axes[2].set_ylabel("least-squares reduction (rel.)")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def components_toml(fit, member: str) -> str:
    """The fitted components as model-file entries (file units)."""
    lines = [f"# fitted to {fit.path} (R2 {fit.r2:.4f}, residual RMS {fit.rms_residual * 1e6:.3f} um)"]
    for c in fit.components:
        lines += [f"[[surface.{member}.components]]", f"pp_um = {c.pp * 1e6:.6g}",
                  f"waves_per_rev = {c.waves_per_rev}", f"angle_deg = {math.degrees(c.theta):.6g}",
                  f"phase_deg = {math.degrees(c.phase):.6g}", ""]
    return "\n".join(lines)


def run(args) -> int:
    import sys

    from reducer_fmu.excitation import flank_traces, measured_flanks as mf
    from reducer_fmu.excitation.geometry import pair_geometry
    from reducer_fmu.model.schema import load_model

    model = load_model(args.model)
    member = 1 if args.member == "pinion" else 2
    geo = flank_traces.member_geometry(pair_geometry(model.pair), member)
    try:
        tr = flank_traces.read_traces(args.traces, geo, args.drive_flank)
        fit = mf.fit_waviness(tr, max_components=args.max_components)
    except flank_traces.FlankFileError as exc:
        print(f"reducer flanks: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = fit.to_dict()
    (out / "flank_fit.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "flank_components.toml").write_text(components_toml(fit, args.member))
    png = plot_fit(out / "flank_fit.png", tr, fit)
    print(f"Measured {args.member} flanks {args.traces}: {result['n_points']} points on {result['n_traces']} traces, "
          f"teeth missing {result['teeth_missing'] or 'none'}")
    print(f"  {'PP (um)':>16} {'q':>5} {'angle (deg)':>16} {'phase (deg)':>16}  kind")
    for c in result["components"]:
        print(f"  {c['pp_um']:8.4f} +/- {c['pp_stderr_um']:.4f} {c['waves_per_rev']:5d} {c['angle_deg']:8.3f} +/- "
              f"{c['angle_stderr_deg']:.3f} {c['phase_deg']:8.2f} +/- {c['phase_stderr_deg']:.2f}  {c['kind']}")
    print(f"  R2 {result['r2']:.5f}, residual RMS {result['rms_residual_um']:.4f} um "
          f"(noise estimate {result['noise_estimate_um']:.4f} um)")
    for p in (out / "flank_fit.json", out / "flank_components.toml", png):
        print(f"  wrote {p}")
    return 0
