"""The run-up's plots, UFF files and report.html, from one :class:`harness.runup.analysis.RunupAnalysis`.

Every number in the report comes from the same computation as resonances.json and the
plot annotations (:mod:`harness.orders.peaks`). The report opens with what the run found
(largest amplitude per tracked order, steady-state comparison), then the mode table,
one resonance table and order-cut plot per tracked order, the order map and Campbell
diagram, the excitation at the run's own torque and speeds, the processing settings,
the model's ``ASSUMPTION:`` list and, when the excitation tables carry them, the
validity flags of the linear model (docs/excitation.md section 7). When part of the run is
outside that validity, the report opens with a banner (:mod:`harness.output.validity`).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

STEADY_TOLERANCE = 0.05  # the run-up's peaks are to be within 5 % of the steady state
MAX_TABLE_PEAKS = 6  # per channel in the report's tables (all of them are in resonances.json)


def channel_label(name: str) -> str:
    """``housing.output_right.ay`` -> ``output_right Y``."""
    _, seat, ax = name.split(".")
    return f"{seat} {ax[-1].upper()}"


def mode_rows(dm, z1: int, rpm_from: float, rpm_to: float) -> list[dict]:
    """The mode table: every mode of the structure up to twice the cut-off, integrated or not.

    ``integrated``: the FMU integrates it (natural frequency at or below its cut-off);
    ``damping_ratio`` of the integrated ones; ``mesh_order_rpm``: the speed at which the
    mesh order ``z1`` meets it (eq. 43) when that lies inside the run.
    """
    rows = []
    n_int = dm.omega.size
    for i, (f, d) in enumerate(zip(dm.natural_frequencies_hz, dm.mode_descriptions)):
        if f > 2.0 * dm.cutoff_hz:
            break
        r = 60.0 * f / z1
        rows.append({"mode": i + 1, "frequency_hz": float(f), "description": str(d), "integrated": i < n_int,
                     "damping_ratio": float(dm.zeta[i]) if i < n_int else None,
                     "mesh_order_rpm": float(r) if rpm_from <= r <= rpm_to else None})
    return rows


def validity_flags(tables: dict, torque: float, rpm_from: float, rpm_to: float):
    """Validity of the linear model at the run's operating points (docs/excitation.md section 7), or None.

    Reads the flags through :func:`reducer_fmu.excitation.tables.validity` when the excitation
    tables provide them; older tables do not, and the report says so.
    """
    from reducer_fmu.excitation import tables as excitation

    v = excitation.validity(tables, flank="coast" if torque < 0.0 else "drive")  # the flank in contact, at |T|
    torque = abs(torque)
    if v is None:
        return None
    # the table columns the run reads: the torque bracket around the run's torque, every speed
    # column from the one below rpm_from to the one above rpm_to
    rpm = v.speed * 60.0 / (2.0 * np.pi)
    ti = [i for i in range(len(v.torque)) if (i + 1 < len(v.torque) and v.torque[i] <= torque < v.torque[i + 1])
          or (i > 0 and v.torque[i - 1] < torque <= v.torque[i]) or v.torque[i] == torque]
    sj = [j for j in range(len(rpm)) if (j + 1 == len(rpm) or rpm[j + 1] > rpm_from)
          and (j == 0 or rpm[j - 1] < rpm_to)]
    outside = [{"torque_Nm": float(v.torque[i]), "speed_rpm": float(rpm[j]), "reasons": v.reasons(i, j)}
               for i in ti for j in sj if not v.valid[i, j]]
    return {"definition": "a table column is outside the linear model with any contact loss or a loaded mean mesh "
                          f"stiffness more than {100 * v.limit:.0f} % from the modal model's ({v.km_modal:.4g} N/m); "
                          "listed: the columns this run's torque and speeds are interpolated from",
            "outside": outside}


def assumptions(text: str) -> list[dict]:
    """The ``ASSUMPTION:`` comments of a model file: ``[{"key", "value", "reason"}, ...]`` in file order."""
    out, table = [], ""
    for line in text.splitlines():
        s = line.strip()
        m = re.match(r"^\[([^\]]+)\]", s)
        if m:
            table = m.group(1)
            continue
        code, _, comment = s.partition("#")
        if "ASSUMPTION:" not in comment or "=" not in code:  # a value's comment, not prose about them
            continue
        reason = comment.split("ASSUMPTION:", 1)[1].strip()
        key, _, value = code.partition("=")
        out.append({"key": f"[{table}].{key.strip()}", "value": value.strip(), "reason": reason})
    return out


def _peak_text(p: dict) -> str:
    s = f"{p['rpm']:.0f} rpm: {p['amplitude_m_per_s2']:.3g}"
    ss = p.get("steady_state")
    if ss:
        s += f" (steady {ss['amplitude_m_per_s2']:.3g}, {100 * (ss['ratio'] - 1):+.1f} %)"
    s += f" [excited at {p['excitation_hz']:.0f} Hz; mode {p['mode']} at {p['natural_frequency_hz']:.0f} Hz]"
    if p.get("reading_limit"):
        s += f" - {p['reading_limit']}"
    return s


def steady_state_line(sections: list[dict], z1: int) -> str:
    """One sentence on the mesh order's run-up peaks against the steady state."""
    sec = next((s for s in sections if s["order"] == z1), sections[0])
    cmp_ = sec.get("steady_state_comparison")
    if not cmp_ or not cmp_["n_peaks_matched"]:
        return f"Order {sec['order']:g}: no run-up peak matched to a steady-state peak."
    worst = cmp_["worst_ratio"]
    verdict = "all within 5 %" if cmp_["within_5_percent"] else "NOT all within 5 %"
    return (f"Order {sec['order']:g}: {cmp_['n_peaks_matched']} run-up peaks against the steady state, {verdict} "
            f"(largest difference {100 * (worst - 1):+.1f} %).")


# --------------------------------------------------------------------------- plots
def plotted_orders(ana, plots: str = "all") -> list[int]:
    """Indices of the tracked orders whose order-cut PNG is drawn: every one (``plots="all"``) or the
    key ones (``"key"``, :func:`harness.orders.model_orders.key_orders`: the mesh orders and the two others
    of largest steady-state response, of the cut's without a steady state)."""
    if plots == "all":
        return list(range(len(ana.tracked)))
    from harness.orders.model_orders import key_orders

    return key_orders(ana.tracked, ana.cut.amplitude if ana.steady is None else ana.steady.amplitude)


def order_plot(name: str, *args, **kwargs):
    """``harness.orders.plots.<name>(*args, **kwargs)``, imported where it draws (a worker): the job's own
    process needs no matplotlib."""
    from harness.orders import plots as order_plots

    return getattr(order_plots, name)(*args, **kwargs)


def write_plots(out: Path, ana, summary: dict, db_range=None, shared_y: bool = False, plots: str = "all",
                workers=None) -> list[tuple[Path, str]]:
    """Order cuts (a PNG per order of :func:`plotted_orders`), order map, Campbell: ``[(path, caption), ...]``.

    ``workers``: a :class:`harness.output.workers.Workers` drawing them (the files exist once its
    pieces are done); default: drawn here before returning."""
    from harness.output.workers import Workers

    pool = workers or Workers(1)
    draw = pool.submit
    labels = [channel_label(c) for c in ana.channels]
    scaling = summary["scaling"].upper()
    filt = "sensor band 2-15000 Hz" if summary["sensor_band_hz"] else "unfiltered"
    cs = ana.cut.settings
    outside = (summary.get("outside_validity") or {}).get("spans", [])
    sections = {s["order"]: s for s in summary.get("orders", [])}
    figures = []
    for k in plotted_orders(ana, plots):
        tr = ana.tracked[k]
        a = ana.cut.amplitude[:, k, :]
        steady = None
        if ana.steady is not None:
            steady = (ana.steady.rpm, ana.steady.amplitude[:, k, :])
        ylim = None
        if shared_y:
            top = max(float(a.max()), float(steady[1].max()) if steady is not None else 0.0)
            ylim = (0.0, 1.5 * top)
        sec = sections.get(tr.order)
        limited = peak_limits(sec, ana.peaks[k]) if sec else None
        note = order_note(sec) if sec else None
        path = out / f"order_cut_{tr.order:g}.png"
        draw(order_plot, "plot_order_cuts", path, ana.cut.rpm, a, labels, tr.order, scaling=summary["scaling"],
             peaks=ana.peaks[k], steady=steady, record_rpm=ana.cut.record_rpm, ylim=ylim, maxima=ana.maxima[k],
             title=f"Order {tr.order:g} ({tr.label}) of the housing accelerations, {scaling}, {filt}",
             outside=outside, limited=limited, order_note=note)
        figures.append((path, (
            f"Order {tr.order:g} ({tr.label}): {scaling} amplitude of the order at the 4 bearing seats and the "
            f"model's sensors (rows) in X, Y, Z (columns) against pinion speed; blue the run-up, the dashed "
            f"black line the steady state at each constant speed (reducer orders); red triangles the largest "
            f"resonance peaks of each channel, each labelled with speed, excitation frequency (order x speed / 60) "
            f"and amplitude (all peaks are in the table below); grey crosses peaks that are not the order's own "
            f"response (analysis floor, leakage from a stronger neighbouring order, or far above the steady state: "
            f"not resonances); diamond the channel maximum; grey bands the ramp ends no full "
            f"{cs.revs_per_block:g}-revolution block covers"
            + ("; red hatching the speeds outside the linear model's validity." if outside else "."))))
    o_axis, m_rpm, omap = ana.map
    map_label = channel_label(ana.map_channel)
    path = out / "order_map.png"
    draw(order_plot, "plot_order_map", path, o_axis, m_rpm, omap, scaling=summary["scaling"],
         channel_label=f"housing {map_label}", tracked=ana.tracked, db_range=db_range,
         record_rpm=ana.cut.record_rpm, outside=outside)
    figures.append((path, (
        f"Order map of housing {map_label}: {scaling} level of every order against pinion speed (8-revolution "
        f"blocks, 0.125-order bins shown as rows of 0.5 order holding their largest bin); the tracked orders are "
        f"named on the right (blue: mesh, red: waviness, orange: sidebands). A line that stays at one order is "
        f"excited by the gears; a curve across orders is a fixed frequency (a resonance)"
        + ("; red hatching the speeds outside the linear model's validity." if outside else "."))))
    f, c_rpm, camp = ana.campbell
    modes = [m for m in summary["modes"] if m["integrated"] and m["frequency_hz"] <= ana.band_hz]
    path = out / "campbell.png"
    draw(order_plot, "plot_campbell", path, f, c_rpm, camp, natural_freqs_hz=[m["frequency_hz"] for m in modes],
         mode_numbers=[m["mode"] for m in modes], tracked=ana.tracked,
         scaling=summary["scaling"], channel_label=f"housing {map_label}", max_frequency_hz=ana.band_hz,
         db_range=db_range, outside=outside)
    figures.append((path, (
        f"Campbell diagram of housing {map_label}: {scaling} spectrum (10 Hz resolution) against pinion speed, "
        f"0 - {ana.band_hz:.0f} Hz (the analysis band: 10 % above the highest tracked order at the top speed). "
        f"Horizontal lines: the {len(modes)} modes the FMU integrates in this band, numbered in the right margin "
        f"as in the mode table beside it (close modes share a label, e.g. 30-32); dashed rays: the tracked "
        f"orders, named at their right-hand end. Where a ray crosses a line, that order excites that mode"
        + ("; red hatching the speeds outside the linear model's validity." if outside else "."))))
    if workers is None:
        pool.wait()
    return figures


def peak_limits(sec: dict, peaks) -> list:
    """The reading limit of each entry of ``peaks`` (:class:`harness.orders.peaks.ResonancePeaks`, sorted by
    channel then rpm) from the order's section rows (resonances.json: one row per channel, its peaks in rpm
    order), or None where the peak is the order's own."""
    by_channel = [[p.get("reading_limit") for p in r["peaks"]] for r in sec["channels"]]
    out = []
    for c in peaks.channel:
        out.append(by_channel[int(c)].pop(0) if by_channel[int(c)] else None)
    return out


def order_note(sec: dict) -> str | None:
    """A line on an order's plot when none of its peaks is its own response (what the order is instead)."""
    peaks = [p for r in sec["channels"] for p in r["peaks"]]
    if not peaks or any(not p.get("reading_limit") for p in peaks):
        return None
    why = sorted({_limit_kind(p["reading_limit"]) for p in peaks})
    return f"No resonance of this order's own: every peak is {' or '.join(why)} (grey crosses)"


def _limit_kind(reason: str) -> str:
    """The kind of a reading limit (harness.runup.analysis.reading_limit) in a few words."""
    if reason.startswith("leakage"):
        return reason.split(" (")[0]
    if reason.startswith("analysis floor"):
        return "at the analysis floor"
    return "far above the order's steady state (leakage or content locked to no order)"


def write_uff(out: Path, ana, model, nvh_files, rpm_step: float | None = None) -> list[Path]:
    """order_cuts.uff (cuts and steady-state references; with ``rpm_step``, the blocks nearest each
    step of that speed grid, :func:`harness.orders.spectra.blocks_at_resolution`) and spectra.uff
    (the run's spectra, when the analysis made them)."""
    from harness.orders.spectra import blocks_at_resolution

    meta = {"model": f"reducer-fmu {model.meta.name} {model.hash}",
            "convention": f"{ana.cut.settings.scaling.upper()} amplitude, m/s^2"}
    keep = slice(None) if rpm_step is None else blocks_at_resolution(ana.cut.rpm, rpm_step)
    rpm = ana.cut.rpm[keep]
    steady_rpm = steady_amp = None
    if ana.steady is not None:  # the reference on the cut's speeds, for overlays in other tools
        steady_rpm = rpm
        steady_amp = np.stack([np.stack([np.interp(rpm, ana.steady.rpm, ana.steady.amplitude[:, k, c])
                                         for c in range(len(ana.channels))], axis=1)
                               for k in range(len(ana.tracked))], axis=1)
    p1 = nvh_files.write_order_cuts_uff(out / "order_cuts.uff", rpm, ana.cut.amplitude[keep],
                                        [t.order for t in ana.tracked], [t.label for t in ana.tracked],
                                        ana.channels, meta, steady_rpm, steady_amp)
    if ana.spectra is None:
        return [p1]
    f, s_rpm, s_amp = ana.spectra
    p2 = nvh_files.write_spectra_uff(out / "spectra.uff", f, s_rpm, s_amp, ana.channels, meta)
    return [p1, p2]


# -------------------------------------------------------------------------- report
def excitation_figures(out: Path, model, torque: float, rpms, misalignment_um=None) -> list[tuple[Path, str]]:
    """The excitation plots at the run's torque and at its first and last speed (at the FMU tables'
    misalignment, ``misalignment_um`` at that torque, when they have one)."""
    from reducer_fmu.model.schema import with_overrides

    from harness.output import excitation_summary

    exc_dir = out / "excitation"
    exc_dir.mkdir(exist_ok=True)
    figures = []
    surface = None  # the waviness map: the surface does not depend on the operating point
    for rpm in rpms:
        # the excitation summary is the drive flank's: a coast run (torque < 0) shows it at |T|, and says so
        m = with_overrides(model, **{"operating.input_torque_nm": abs(torque), "operating.input_speed_rpm": rpm})
        sub = exc_dir / f"{rpm:g}rpm"
        sub.mkdir(exist_ok=True)
        _, curves = excitation_summary.summarise(m, misalignment_um=misalignment_um)
        for p in excitation_summary.write_plots(m, sub, curves, waviness_map=surface is None):
            surface = p if p.stem == "waviness_map" else surface
            figures.append((p, _EXCITATION_CAPTIONS.get(p.stem, p.stem).format(T=abs(torque), rpm=rpm)
                            + (" Drive flank at |T|: the run is on the coast flank." if torque < 0 else "")))
        if surface is not None and surface.parent != sub:  # each speed's folder has it, drawn once (same bytes)
            (sub / surface.name).write_bytes(surface.read_bytes())
    return figures


_EXCITATION_CAPTIONS = {
    "mesh_stiffness": "Mesh stiffness km over three mesh cycles at {T:g} N.m and {rpm:g} rpm, with and without "
                      "friction (eq. 20): the parametric excitation of the mesh order.",
    "ste": "Loaded static transmission error at {T:g} N.m and {rpm:g} rpm over the excitation period, ideal "
           "surfaces against the model's surface errors (eqs. 22-25): the FMU's excitation table at this point.",
    "contact_conditions": "Friction coefficient, slide-to-roll ratio and film parameter along the path of "
                          "contact at {T:g} N.m and {rpm:g} rpm (eqs. 2-3).",
    "waviness_map": "Waviness of one developed pinion flank at equal scale in both directions, with the "
                    "instantaneous contact lines (eqs. 4-7); crests parallel to the contact lines excite most.",
    "excitation_channels": "Excitation channels beyond the transmission error at {T:g} N.m and {rpm:g} rpm over "
                           "three mesh cycles: the load centroid across the face and along the path of contact "
                           "(the load-centre moments) and the net friction force on the pinion (docs/excitation.md).",
}


def _inside(spans, rpm: float) -> bool:
    return not any(lo <= rpm <= hi for lo, hi in spans)


def _summary_rows(summary: dict) -> list[dict]:
    rows = []
    spans = (summary.get("outside_validity") or {}).get("spans", [])
    for sec in summary["orders"]:
        best = max(sec["channels"], key=lambda r: r["max_amplitude_m_per_s2"])
        cmp_ = sec.get("steady_state_comparison") or {}
        worst = cmp_.get("worst_ratio")
        text = "-" if worst is None else f"{100 * (worst - 1):+.1f} %"
        if cmp_.get("n_peaks_limited"):
            text += f" ({cmp_['n_peaks_limited']} peaks flagged: not the order's own response)"
        where = f"{best['seat']} {best['direction']}"
        if best.get("max_reading_limit"):
            where += f" ({best['max_reading_limit']})"
        rows.append({"order": sec["order"], "label": sec["label"], "max": best["max_amplitude_m_per_s2"],
                     "where": where, "rpm": best["rpm_at_max"], "ss": text,
                     "valid": "yes" if _inside(spans, best["rpm_at_max"]) else "NO: outside the linear model"})
    return rows


def _order_table(sec: dict):
    rows = []
    for r in sec["channels"]:
        own = [p for p in r["peaks"] if not p.get("reading_limit")]
        limited = [p for p in r["peaks"] if p.get("reading_limit")]
        shown = sorted(sorted(own, key=lambda p: -p["amplitude_m_per_s2"])[:MAX_TABLE_PEAKS], key=lambda p: p["rpm"])
        if not shown:  # nothing of the order's own: show the largest limited ones, flagged
            shown = sorted(sorted(limited, key=lambda p: -p["amplitude_m_per_s2"])[:2], key=lambda p: p["rpm"])
        text = [_peak_text(p) for p in shown] or ["-"]
        if len(shown) < len(r["peaks"]):
            text.append(f"+ {len(r['peaks']) - len(shown)} more peaks in resonances.json"
                        + (f" ({len(limited)} flagged: not the order's own response)" if limited else ""))
        rows.append({"seat": r["seat"], "dir": r["direction"], "rpm": r["rpm_at_max"],
                     "amp": r["max_amplitude_m_per_s2"], "peaks": text})
    cols = [("seat", "location (seat or sensor)", ""), ("dir", "direction", ""),
            ("rpm", "speed at maximum (rpm)", ".0f"), ("amp", "maximum (m/s2)", ".4g"),
            ("peaks", "peaks - speed: amplitude (steady state, difference) [excitation frequency; nearest mode "
                      "and its natural frequency]", "")]
    return rows, cols


def _ordered_sections(summary: dict, z1: int) -> list[dict]:
    """The mesh order first, then the others by their largest amplitude."""
    secs = summary["orders"]
    mesh = [s for s in secs if s["order"] == z1]
    rest = sorted((s for s in secs if s["order"] != z1),
                  key=lambda s: -max(r["max_amplitude_m_per_s2"] for r in s["channels"]))
    return mesh + rest


def excitation_rpms(summary: dict) -> list[float]:
    """The speeds of the report's excitation figures: the ramp's first and last."""
    return [max(summary["rpm_from"], 1.0), summary["rpm_to"]]


def write_report(out: Path, model, summary: dict, figures: list[tuple[Path, str]], fmu=None,
                 excitation=None) -> Path:
    """report.html (see the module docstring); ``excitation``: the :func:`excitation_figures` already
    drawn (default: drawn here)."""
    from harness.output.report import write_report as write_html
    from .fmu_model import model_from_fmu

    p = model.pair
    sc = summary["scaling"].upper()
    proc = summary["processing"]
    oc = proc["order_cut"]
    fig_by_name = {f.name: (f, c) for f, c in figures}
    from harness.output import validity as run_validity

    text = Path(model.source).read_text() if Path(model.source).exists() else (
        model_from_fmu(fmu)[1] if fmu is not None else "")
    sections = []
    warning = run_validity.banner(summary.get("outside_validity"))
    if warning:
        sections.append({"heading": "Outside the linear model's validity", "text": warning, "banner": True})
    sections += [{
        "heading": "What this run shows",
        "text": [
            f"Run-up {summary['rpm_from']:g} -> {summary['rpm_to']:g} rpm (pinion) in {summary['duration_s']:.2f} s at "
            f"{summary['torque_Nm']:g} N.m, sampled at {summary['sample_rate_hz']:g} Hz"
            + (f" ({summary['duration_rule']})" if summary.get("duration_rule") else "") + ".",
            f"Amplitudes are {sc} in m/s2. Largest amplitude of each tracked order over the "
            f"{len(summary['channels'])} housing channels (bearing seats and sensors), "
            f"and the largest difference of a run-up peak from the steady-state peak of the same order "
            f"(reducer orders: the linear model at constant speed, no sweep); the run-up should read within "
            f"{100 * STEADY_TOLERANCE:g} %.",
            "Frequencies: a peak's excitation frequency is order x speed / 60 (eq. 43; the plot labels give it); "
            "the tables give it beside the natural frequency of the nearest mode, which it is within the mode's "
            "half-power band of when the peak is that mode's resonance.",
        ],
        "table": (_summary_rows(summary), [("order", "order", "g"), ("label", "what excites it", ""),
                                           ("max", f"largest {sc} (m/s2)", ".4g"), ("where", "channel", ""),
                                           ("rpm", "at (rpm)", ".0f"), ("ss", "run-up vs steady peaks", ""),
                                           ("valid", "linear model valid there", "")]),
    }]
    if summary.get("excitation_channels"):  # issue 10: each channel's share of the mesh order
        from .channel_shares import section as channel_section

        sections.append(channel_section(summary, summary["order"],
                                        fig_by_name.get(f"channel_cuts_{summary['order']:g}.png")))
    for sec in _ordered_sections(summary, p.z1):
        fig = fig_by_name.get(f"order_cut_{sec['order']:g}.png")
        cmp_ = sec.get("steady_state_comparison")
        note = [f"{sc} amplitude of order {sec['order']:g} ({sec['kind']}): maximum per channel and every peak "
                f"above 20 % of it, with the steady-state peak of the same mode (its frequency within the mode's "
                f"half-power band; one run-up peak per steady-state peak, the largest) and the difference."]
        if order_note(sec):
            note.append(order_note(sec) + ": this order's cut is not a resonance response.")
        if fig is None:
            note.append("Its order-cut PNG is drawn with --plots all (by default: the mesh orders and the two other "
                        "orders of largest response); order_cuts.uff holds its cut.")
        if cmp_ and cmp_["n_peaks_matched"] and not cmp_["within_5_percent"]:
            note.append(f"Deficit: at this sweep rate the run-up reads up to {100 * (cmp_['worst_ratio'] - 1):+.1f} % "
                        f"off the steady state (per peak in the table).")
        if cmp_ and cmp_.get("n_peaks_limited"):
            note.append(f"{cmp_['n_peaks_limited']} peaks are not this order's own amplitude: leakage from a much "
                        f"stronger order one order away while it crosses a resonance (the 2-revolution blocks "
                        f"separate such orders only while they change slowly), a reading below 1e-3 of the "
                        f"strongest order at that speed and channel, or one more than 3x the order's steady state "
                        f"(the run-up's accelerations also carry content locked to no order, about 1e-4 to 1e-3 "
                        f"m/s2 in the default run-up). They are flagged and left out of the "
                        f"comparison; the steady state gives the order's own level.")
        sections.append({"heading": f"Order {sec['order']:g}: {sec['label']}", "text": note,
                         "table": _order_table(sec), "images": [fig] if fig else []})
    integrated = [m for m in summary["modes"] if m["integrated"]]
    band = summary["processing"]["campbell"]["band_hz"][1]
    sections.append({"heading": "Order map and Campbell diagram",
                     "images": [fig_by_name[n] for n in ("order_map.png", "campbell.png") if n in fig_by_name],
                     "beside": ([m for m in integrated if m["frequency_hz"] <= band],
                                [("mode", "mode", ""), ("frequency_hz", "frequency (Hz)", ".0f"),
                                 ("description", "description", "")])})
    n_out = len(summary["modes"]) - len(integrated)
    sections.append({
        "heading": "Modes of the structure",
        "text": f"Natural frequencies of the reducer model with the mean mesh stiffness (eq. 39): the {len(integrated)} "
                f"modes the FMU integrates (up to {integrated[-1]['frequency_hz']:.0f} Hz, below its cut-off); "
                f"{n_out} more up to twice the cut-off respond quasi-statically and are not listed. The last "
                f"column gives the speed at which the mesh order meets the mode inside this run.",
        "table": ([{**m, "damping_ratio": f"{100 * m['damping_ratio']:.2f} %",
                    "mesh_order_rpm": "-" if m["mesh_order_rpm"] is None else f"{m['mesh_order_rpm']:.0f}"}
                   for m in integrated],
                  [("mode", "mode", ""), ("frequency_hz", "frequency (Hz)", ".1f"), ("description", "description", ""),
                   ("damping_ratio", "damping ratio", ""), ("mesh_order_rpm", f"order {p.z1} crosses at (rpm)", "")]),
    })
    rpms = excitation_rpms(summary)
    if excitation is None:
        excitation = excitation_figures(out, model, summary["torque_Nm"], rpms, summary.get("mesh_misalignment_um"))
    sections.append({"heading": f"Excitation at the run's torque ({summary['torque_Nm']:g} N.m) and speeds",
                     "text": f"The excitation tables the FMU reads, at the first and last speed of the ramp "
                             f"({rpms[0]:g} and {rpms[1]:g} rpm).",
                     "images": excitation})
    sections.append({"heading": "Processing", "text": [
        f"Order cuts: computed order tracking (anti-alias FIR, resampling to {oc['samples_per_rev']} samples per "
        f"revolution), Hann blocks of {oc['revs_per_block']:g} revolutions (order resolution "
        f"{oc['order_resolution']:g}), a block every {oc['hop_revs']:g} revolution (overlap "
        f"{100 * oc['overlap']:.0f} %); each order read at its exact frequency. Speed smear (speed change over one "
        f"block): {oc['speed_smear_rpm']['min']:.0f} - {oc['speed_smear_rpm']['max']:.0f} rpm. The cut covers "
        f"{oc['covered_rpm'][0]:.0f} - {oc['covered_rpm'][1]:.0f} rpm of the {oc['record_rpm'][0]:.0f} - "
        f"{oc['record_rpm'][1]:.0f} rpm ramp (half a block at each end has no full block).",
        f"Peaks: {proc['peak_estimator']}; {proc['peak_selection']}. The tables, resonances.json and the plot "
        f"labels all come from this one estimator.",
        f"Order map: {MAP_TEXT}; Campbell: {proc['campbell']['resolution_hz']:g} Hz resolution, Hann, 50 % overlap, "
        f"0 - {proc['campbell']['band_hz'][1]:.0f} Hz.",
        f"Steady state: {summary['steady_state']['method']}, every {summary['steady_state']['rpm_step']:g} rpm.",
    ]})
    val = summary.get("validity")
    sections.append({"heading": "Validity of the linear model",
                     "text": "The excitation tables of this FMU carry no validity flags (contact loss, loaded "
                             "mesh stiffness against the modal model's); nothing is marked." if val is None else
                             ([f"Table columns this run reads where the linear model is not valid (docs/excitation.md "
                               f"section 7): {val['definition']}."] if val["outside"] else
                              "Every table column this run reads is inside the linear model's validity (no contact "
                              "loss, loaded mean mesh stiffness within 10 % of the modal model's)."),
                     "table": ([{**o, "reasons": "; ".join(o["reasons"])} for o in val["outside"]],
                               [("torque_Nm", "torque (N.m)", "g"), ("speed_rpm", "speed (rpm)", ".0f"),
                                ("reasons", "why", "")]) if val and val["outside"] else None})
    rows = assumptions(text)
    sections.append({"heading": f"Model assumptions ({len(rows)} values the study does not give)",
                     "text": f"Every value marked ASSUMPTION: in {model.source}, with its reason.",
                     "table": (rows, [("key", "key", ""), ("value", "value", ""), ("reason", "reason", "")])})
    sections.append({"heading": "Files", "table": (
        [{"file": k, "size": v / 1e6} for k, v in summary.get("files", {}).items()],
        [("file", "file", ""), ("size", "size (MB)", ".2f")])})
    # the PNGs lie beside it: linked, not embedded a second time (the folder is what an engineer keeps)
    return write_html(out / "report.html", f"reducer-fmu run-up: {model.meta.name}, {p.z1}/{p.z2} teeth", sections,
                      embed=False)


MAP_TEXT = "Hann blocks of 8 revolutions (order resolution 0.125), one every revolution"
