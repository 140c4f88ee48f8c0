"""The excitation at a model's operating point: summary figures and the excitation plots.

Shared by ``reducer excitation`` (:mod:`harness.jobs.excitation`) and the run-up report
(:mod:`harness.runup.report`). Units: SI, except the keys that name theirs (``_mm``, ``_um``,
``_deg``, ``_rpm``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reducer_fmu.excitation import tables as excitation, friction, stiffness, waviness
from reducer_fmu.model.units import RPM

from harness.output import plots


def _friction_path(cond, points: int = 7) -> dict:
    """mu along the path at ``points`` positions, its range and the film parameter's (the summary's)."""
    mu, s = cond["mu"], cond["s"]
    idx = np.linspace(0, len(s) - 1, points).round().astype(int)
    sliding = cond["sr"] != 0.0  # at the pitch point mu is 0 by construction
    return {"friction_path_s_mm": [float(v) for v in s[idx] * 1e3],
            "friction_path_mu": [float(v) for v in mu[idx]],
            "friction_coefficient_min": float(mu[sliding].min()),
            "friction_coefficient_max": float(mu.max()),
            "film_parameter_min": float(cond["film_parameter"].min()),
            "film_parameter_max": float(cond["film_parameter"].max())}


def summarise(model, tables: dict | None = None, misalignment_um: float | None = None) -> tuple[dict, dict]:
    """Summary figures at the model's operating point, and the curves the plots need.

    ``tables`` (from :func:`excitation.build_tables`) adds its shape and build time; tables with a
    misalignment (``misalignment_um``, the reducer's static gear tilt) give the operating point that
    tilt, interpolated at its torque, as the tables have it; ``misalignment_um`` (um) gives it directly.
    """
    T, w1 = model.operating.torque, model.operating.speed
    slope = 0.0 if misalignment_um is None else 1e-6 * float(misalignment_um)
    if misalignment_um is None and tables is not None and "misalignment_um" in tables:
        slope = 1e-6 * float(np.interp(T, np.asarray(tables["torque"], dtype=float),
                                       np.asarray(tables["misalignment_um"], dtype=float)))
    ctx = excitation.mesh_context(model)
    op = excitation.operating_state(ctx, T, w1, lead_slope=slope)
    ideal_ctx = excitation.mesh_context(model, period=ctx.period, with_waviness=False)
    ideal = excitation.operating_state(ideal_ctx, T, w1)  # ideal: perfect flanks, aligned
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
        **_friction_path(cond),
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


def write_plots(model, out: Path, curves: dict, waviness_map: bool = True) -> list[Path]:
    """The excitation plots at the model's operating point; ``waviness_map=False``: without the flank's
    waviness map (it does not depend on the operating point)."""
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
    if not waviness_map:
        return files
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
