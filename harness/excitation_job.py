"""Build the mesh-excitation tables of a model and write the excitation report.

``reducer excitation MODEL --out DIR`` writes ``DIR/excitation.npz`` (the tables the
FMU interpolates), ``DIR/excitation.json`` (summary figures at the model's operating
point, with the inputs that produced them) and PNG plots.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from reducer_fmu import excitation, friction, stiffness, waviness
from reducer_fmu.model import RPM, load_model, with_overrides

from . import plots
from .cli import DEFAULT_MODEL
from .progress import Progress



def add_arguments(p) -> None:
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL, help=f"model file (default {DEFAULT_MODEL})")
    p.add_argument("--out", default="results/excitation", help="output directory (default results/excitation)")
    p.add_argument("--ra-um", type=float, help="override the roughness Ra of both flanks, um")
    p.add_argument("--waviness-pp-um", type=float, help="override the pinion waviness peak-to-valley, um")
    p.add_argument("--waviness-angle-deg", type=float, help="override the pinion waviness angle, deg")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def apply_surface_overrides(model, ra_um=None, waviness_pp_um=None, waviness_angle_deg=None):
    """The model with the command-line surface errors (file units) put in, validated as a file is."""
    over = {}
    if ra_um is not None:
        over["surface.ra_um"] = ra_um
    if waviness_pp_um is not None:
        over["surface.pinion.waviness_pp_um"] = waviness_pp_um
    if waviness_angle_deg is not None:
        over["surface.pinion.waviness_angle_deg"] = waviness_angle_deg
    return with_overrides(model, **over) if over else model


def summarise(model, tables: dict | None = None) -> tuple[dict, dict]:
    """Summary figures at the model's operating point, and the curves the plots need.

    ``tables`` (from :func:`excitation.build_tables`) adds its shape and build time.
    """
    T, w1 = model.operating.torque, model.operating.speed
    ctx = excitation.mesh_context(model)
    op = excitation.operating_state(ctx, T, w1)
    ideal_ctx = excitation.mesh_context(model, period=ctx.period, with_waviness=False)
    ideal = excitation.operating_state(ideal_ctx, T, w1)
    km_dry = excitation.slice_stiffness(ctx, None).sum(axis=1)
    g = ctx.g
    cond = friction.contact_conditions(g, model.material, model.lubricant, model.surface.ra,
                                       model.friction, ctx.s_path, w1, ctx.load_per_length(T))
    iso = stiffness.iso6336_c_gamma_alpha(g, model.pair)
    iso = float(iso[0] if isinstance(iso, tuple) else iso)
    summary = {
        "contact_ratio_transverse": g.eps_alpha,
        "contact_ratio_overlap": g.eps_beta,
        "contact_ratio_total": g.eps_gamma,
        "base_helix_angle_deg": math.degrees(g.beta_b),
        "transverse_pressure_angle_deg": math.degrees(g.alpha_t),
        "centre_distance_mm": g.a * 1e3,
        "mean_mesh_stiffness_N_per_m": float(op["km"].mean()),
        "mesh_stiffness_min_N_per_m": float(op["km"].min()),
        "mesh_stiffness_max_N_per_m": float(op["km"].max()),
        "mean_mesh_stiffness_no_friction_N_per_m": float(km_dry.mean()),
        "mean_loaded_mesh_stiffness_N_per_m": float(op["km_loaded"].mean()),
        "iso6336_c_gamma_alpha_N_per_m": iso,
        "ste_mean_um": float(op["ste"].mean() * 1e6),
        "ste_peak_to_peak_um": float(np.ptp(op["ste"]) * 1e6),
        "ste_ideal_mean_um": float(ideal["ste"].mean() * 1e6),
        "ste_ideal_peak_to_peak_um": float(np.ptp(ideal["ste"]) * 1e6),
        "mesh_power_loss_W": float(op["power_loss"].mean()),
        "mesh_efficiency": op["efficiency"],
        "friction_coefficient_mean": float(cond["mu"].mean()),
        "excitation_period_deg": math.degrees(ctx.period),
        **_channel_summary(ctx, op, T),
        "waviness_components": {member: [{"pp_um": c.pp * 1e6, "waves_per_rev": c.waves_per_rev,
                                          "angle_deg": math.degrees(c.theta), "phase_deg": math.degrees(c.phase),
                                          "kind": "tooth-periodic" if c.waves_per_rev % zt == 0 else "ghost"}
                                         for c in waviness.components(g, model.surface, k)]
                                for k, member, zt in ((1, "pinion", g.z1), (2, "gear", g.z2))},
        "stiffness_direction": "transverse line of action (force T/rb1, TE along it)",
        "inputs": {
            "model": model.source, "model_hash": model.hash,
            "input_torque_Nm": T, "input_speed_rpm": w1 / RPM,
            "surface": model.raw["surface"], "friction_model": model.friction.model,
            "slices": model.numerics.slices,
            "positions_per_mesh_cycle": model.numerics.positions_per_mesh_cycle,
        },
    }
    if tables is not None:
        summary["table_build_seconds"] = float(tables["build_seconds"])
        summary["table_shape_angle_torque_speed"] = list(tables["km"].shape)
        v = excitation.validity(tables)
        summary["validity"] = {
            "definition": "a (torque, speed) column is outside the linear model with any contact loss or a loaded "
                          f"mean mesh stiffness more than {100 * v.limit:.0f} % from the modal model's "
                          f"({v.km_modal:.4g} N/m)",
            "outside": [{"torque_Nm": float(v.torque[i]), "speed_rpm": float(v.speed[j] / RPM),
                         "reasons": v.reasons(i, j)} for i, j in zip(*np.nonzero(~v.valid))]}
        vc = excitation.validity(tables, flank="coast")
        if vc is not None:  # the coast flank (negative torque), same columns at the torque magnitude
            summary["validity"]["coast_outside"] = [
                {"torque_Nm": -float(vc.torque[i]), "speed_rpm": float(vc.speed[j] / RPM), "reasons": vc.reasons(i, j)}
                for i, j in zip(*np.nonzero(~vc.valid))]
    curves = {"ctx": ctx, "op": op, "ideal": ideal, "km_dry": km_dry, "cond": cond}
    return summary, curves


def _channel_summary(ctx, op, torque) -> dict:
    """Load-centre and friction figures at the operating point (mesh-order amplitudes over the table period)."""
    g = ctx.g
    fn = torque / (g.rb1 * math.cos(g.beta_b))
    n_cycles = round(ctx.period / g.mesh_angle)  # the mesh order sits on this bin of the period's spectrum

    def mesh_order(x):
        return float(2 * abs(np.fft.rfft(x)[n_cycles]) / len(x))

    return {"load_centroid_face_peak_to_peak_mm": float(np.ptp(op["lc_face"]) / fn * 1e3),
            "load_centroid_path_peak_to_peak_mm": float(np.ptp(op["lc_path"]) / fn * 1e3),
            "tilting_moment_mesh_order_Nm": mesh_order(math.cos(g.beta_b) * op["lc_face"]),
            "load_centre_moment_mesh_order_Nm": mesh_order(math.sin(g.beta_b) * op["lc_path"]
                                                           - math.cos(g.beta_b) * op["lc_face"]),
            "friction_force_mean_N": float(op["friction_force"].mean()),
            "friction_force_mesh_order_N": mesh_order(op["friction_force"]),
            "transmission_error_force_mesh_order_N": mesh_order(op["ste"]) * float(op["km"].mean())
            / math.cos(g.beta_b)}


def write_plots(model, out: Path, curves: dict) -> list[Path]:
    ctx, op, ideal, cond = curves["ctx"], curves["op"], curves["ideal"], curves["cond"]
    g = ctx.g
    label = f"{model.operating.torque:g} N.m, {model.operating.speed / RPM:g} rpm"
    files = [
        plots.plot_mesh_stiffness(out / "mesh_stiffness.png", ctx.phi, op["km"], curves["km_dry"],
                                  g.mesh_angle, label),
        plots.plot_ste(out / "ste.png", ctx.phi, op["ste"], ideal["ste"], label),
        plots.plot_contact_conditions(out / "contact_conditions.png", cond["s"], cond["mu"], cond["sr"],
                                      cond["film_parameter"], label),
    ]
    fn = model.operating.torque / (g.rb1 * math.cos(g.beta_b))
    files.append(plots.plot_channels(out / "excitation_channels.png", ctx.phi, op["lc_face"] / fn,
                                     op["lc_path"] / fn, op["friction_force"], g.mesh_angle, label))
    rho, z, eps = waviness.flank_map(g, model.surface, member=1, tooth=0, n_profile=120, n_axial=80)
    # contact lines of pinion tooth 0 at successive instants (geometry.py conventions)
    rho0 = g.rb1 * math.tan(g.alpha_wt) + g.s_start
    lines = []
    for c in np.arange(0.0, g.path_length + g.helix_shift, g.pbt / 3.0):
        rl = rho0 + c - z * math.tan(g.beta_b)
        keep = (rl >= rho.min()) & (rl <= rho.max())
        if keep.any():
            lines.append((rl[keep], z[keep]))
    comps = waviness.components(g, model.surface, 1)
    text = "; ".join(f"PP {c.pp * 1e6:.3g} um, {math.degrees(c.theta):.3g} deg, q {c.waves_per_rev}" for c in comps[:3])
    text += f" (+{len(comps) - 3} more)" if len(comps) > 3 else ""
    files.append(plots.plot_waviness_map(
        out / "waviness_map.png", rho, z, eps, lines,
        f"Pinion flank waviness: {text or 'none'}"
        f"\nblack: contact lines (at beta_b = {math.degrees(g.beta_b):.2f} deg)"))
    return files


def run(args) -> int:
    model = apply_surface_overrides(load_model(args.model), args.ra_um, args.waviness_pp_um,
                                    args.waviness_angle_deg)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tables = excitation.build_tables(model, progress=Progress("excitation tables", "operating points",
                                                             enabled=not args.quiet))
    npz = excitation.save_tables(out / "excitation.npz", tables)
    summary, curves = summarise(model, tables)
    summary["tables_file"] = str(npz)
    (out / "excitation.json").write_text(json.dumps(summary, indent=2) + "\n")
    files = write_plots(model, out, curves)
    print(f"Excitation of {model.source} at {summary['inputs']['input_torque_Nm']:g} N.m, "
          f"{summary['inputs']['input_speed_rpm']:g} rpm")
    print(f"  contact ratios: transverse {summary['contact_ratio_transverse']:.3f}, overlap "
          f"{summary['contact_ratio_overlap']:.3f}; base helix angle {summary['base_helix_angle_deg']:.3f} deg")
    print(f"  mesh stiffness: mean {summary['mean_mesh_stiffness_N_per_m']:.4g} N/m "
          f"(min {summary['mesh_stiffness_min_N_per_m']:.4g}, max {summary['mesh_stiffness_max_N_per_m']:.4g}); "
          f"without friction {summary['mean_mesh_stiffness_no_friction_N_per_m']:.4g}; "
          f"ISO 6336-1 c_gamma_alpha {summary['iso6336_c_gamma_alpha_N_per_m']:.4g}")
    print(f"  loaded STE: mean {summary['ste_mean_um']:.3f} um, peak-to-peak "
          f"{summary['ste_peak_to_peak_um']:.3f} um (ideal surfaces {summary['ste_ideal_peak_to_peak_um']:.3f} um)")
    print(f"  mesh efficiency {summary['mesh_efficiency'] * 100:.2f} % "
          f"({summary['mesh_power_loss_W']:.1f} W sliding loss)")
    print(f"  load centroid: {summary['load_centroid_face_peak_to_peak_mm']:.3f} mm p-p across the face, "
          f"{summary['load_centroid_path_peak_to_peak_mm']:.3f} mm along the path; mesh-order moment "
          f"{summary['load_centre_moment_mesh_order_Nm']:.3f} N.m; friction force mesh order "
          f"{summary['friction_force_mesh_order_N']:.2f} N "
          f"(TE force {summary['transmission_error_force_mesh_order_N']:.1f} N)")
    for o in summary["validity"]["outside"] + summary["validity"].get("coast_outside", []):
        print(f"  outside the linear model at {o['torque_Nm']:g} N.m, {o['speed_rpm']:.0f} rpm"
              f"{' (coast flank)' if o['torque_Nm'] < 0 else ''}: {'; '.join(o['reasons'])}")
    print(f"  tables {tuple(tables['km'].shape)} (angle x torque x speed) built in "
          f"{summary['table_build_seconds']:.2f} s")
    for f in [npz, out / "excitation.json", *files]:
        print(f"  wrote {f}")
    return 0
