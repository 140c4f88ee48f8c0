"""Tables of the studies: the DOE at the study's points, with and without friction, the calibration; every slow command by key."""
from __future__ import annotations

import json
import re


from .core import MODEL, g3, made_by, model_copy, reducer, Run, run, table

def doe_run(rpm: float, key: str, *extra, model: str = MODEL) -> Run:
    return run(key, reducer("doe", model, "--rpm", f"{rpm:g}", "--torque", "50", *extra, "--out", "{dir}/out",
                            "--quiet"))


def _contrib(r: Run) -> dict:
    return json.loads((r.dir / "out" / "contributions.json").read_text())


def _study(r: Run) -> dict:
    return json.loads((r.dir / "out" / "study.json").read_text())


SURROGATES = {"gp": "GP", "gp_log": "GP on log y", "quadratic": "quadratic", "quadratic_log": "quadratic on log y"}


def _short(metric: str) -> str:
    """``housing.output_right.ax.o23_rms_m_s2`` -> ``X o23``; ``...rms_m_s2`` -> ``X rms``."""
    parts = metric.split(".")
    axis = parts[-2][-1].upper() if parts[0] == "housing" else parts[0]
    stat = parts[-1].split("_")[0]
    return f"{axis} {stat}"


def _stat_key(stat: str) -> float:
    """Sort key of a metric's statistic: p2p, rms, then the orders by number."""
    if stat in ("p2p", "rms"):
        return -2.0 if stat == "p2p" else -1.0
    try:
        return float(stat[1:])
    except ValueError:
        return 1e9


def _metric_row(name: str, m: dict, factors) -> tuple:
    """One contributions.json metric: surrogate and Q2, 100 S1 [95 %] per factor, interactions, CV."""
    ok = bool(m.get("validated"))
    q2 = m.get("Q2")
    head = f"{SURROGATES.get(m.get('surrogate'), m.get('surrogate', '-'))}, {q2:.3f}" if q2 is not None else "-"
    if not ok:
        head += " (not validated)"
    cells = []
    for f in factors:
        v, iv = (m.get("contributions_pct") or {}).get(f), (m.get("contributions_pct_interval") or {}).get(f)
        cells.append(f"{v:.1f} [{iv[0]:.1f}, {iv[1]:.1f}]" if ok and v is not None else "-")
    inter = m.get("interactions_pct")
    cv = (m.get("spread") or {}).get("cv_pct")
    return (_short(name), head, *cells, f"{inter:.1f}" if ok and inter is not None else "-",
            f"{cv:.1f} %" if cv is not None else "-")


def _factor_header(c: dict) -> list[str]:
    names = {"ra_um": "Ra", "waviness_pp_um": "waviness PP", "waviness_angle_deg": "waviness angle"}
    return [names.get(f, f) for f in c["inputs"]]


def doe_contributions_table(rpm: float) -> str:
    """docs/doe.md section 7: contributions at one of the study's points (default budget)."""
    r = doe_study_runs()[rpm]
    c = _contrib(r)
    factors = list(c["inputs"])
    chosen = []
    for m, v in c["metrics"].items():
        if not m.startswith("housing.") or "negligible" in v or "error" in v:
            continue
        axis, stat = _short(m).split()
        if axis == "X" or stat == "o23":
            chosen.append(m)
    chosen.sort(key=lambda m: (_short(m).split()[0] != "X", _stat_key(_short(m).split()[1])))
    rows = [_metric_row(m, c["metrics"][m], factors) for m in chosen]
    a = c.get("adaptive") or {}
    stop = (f"stopped: {a.get('stopped')} after {a.get('n_runs')} runs" if a else "")
    return (made_by(f"reducer doe {MODEL} --rpm {rpm:g} --torque 50 --workers 2 --out DIR", r,
                    note=f"; housing `{c['headline_channel'].split('.')[-1]}`, {c['n_runs_ok']} runs ok, {stop}")
            + "Contribution = 100 S1 of the named surrogate [95 % interval]; int. = interactions; cv over the design. "
              "X every order above the negligible level, Y and Z order 23.\n\n"
            + table(("metric", "surrogate, Q2", *_factor_header(c), "int.", "cv over the design"), rows))


def doe_batches_table() -> str:
    """docs/doe.md section 7: the batch size at which each headline metric first validated (and stayed)."""
    runs = doe_study_runs()
    first = {}
    for rpm, r in runs.items():
        c = _contrib(r)
        batches = (c.get("adaptive") or {}).get("batches", [])
        for m in c["headline_metrics"]:
            if "negligible" in c["metrics"].get(m, {}):
                first.setdefault(_short(m).split()[1], {}).setdefault(rpm, {})[_short(m).split()[0]] = "negligible"
                continue
            ok = [b["n"] for b in batches if (b["best"].get(m) or {}).get("Q2", 0) >= 0.9]
            n = next((b["n"] for k, b in enumerate(batches) if all(bb["n"] in ok for bb in batches[k:])), None)
            first.setdefault(_short(m).split()[1], {}).setdefault(rpm, {})[_short(m).split()[0]] = (
                str(n) if n else "not reached")
    rows = []
    for stat in sorted(first, key=_stat_key):
        cells = []
        for rpm in runs:
            v = first[stat].get(rpm, {})
            vals = [v.get(ax, "-") for ax in "XYZ"]
            cells.append(vals[0] if len(set(vals)) == 1 else " / ".join(vals))
        rows.append((stat, *cells))
    r0 = next(iter(runs.values()))
    return (made_by(f"reducer doe {MODEL} --rpm R --torque 50 --workers 2 --out DIR", r0,
                    note="; R = " + ", ".join(f"{k:g}" for k in runs))
            + "Batch size at which a surrogate first reached Q2 >= 0.9 and kept it (X / Y / Z where they differ):\n\n"
            + table(("headline metric", *(f"{k:g} rpm" for k in runs)), rows))


def doe_friction_table() -> str:
    """docs/doe.md section 8: Ra's share of order 23 and the overall RMS with friction on and off."""
    runs = doe_friction_runs()
    c = {k: _contrib(r) for k, r in runs.items()}
    rows = []
    for stat, label in (("o23_rms_m_s2", "order 23, X / Y / Z"), ("rms_m_s2", "overall RMS, X / Y / Z")):
        cells = []
        for k in ("on", "off"):
            ms = [c[k]["metrics"][f"housing.output_right.a{ax}.{stat}"] for ax in "xyz"]
            share = " / ".join(f"{m['contributions_pct']['ra_um']:.1f}" if m.get("validated") else "not validated"
                               for m in ms)
            cv = " / ".join(g3(m["spread"]["cv_pct"], 2) for m in ms)
            cells.append(f"{share} %, {cv} %")
        rows.append((label, *cells))
    r = runs["on"]
    return (made_by(f"reducer doe {MODEL} --samples 32 --max-samples 32 --workers 0 --no-charts", r,
                    note=", and the same on a copy with `[channels] friction = false`")
            + table(("output_right, 4400 rpm, 50 N.m, 32 runs", "friction on: Ra share, spread (CV)",
                     "friction off"), rows))


def calibrate_table() -> str:
    """docs/structure.md: the calibration against the study's Table 5 (one round)."""
    r = calibrate_run()
    out = r.stdout
    params, modes = [], []
    for ln in out.splitlines():
        m = re.match(r"^  (\S.*?)\s{2,}(\S+)\s+(\S+)\s+\[\s*(\S+?)\s*,\s*(\S+?)\s*\]\s+\[(\S+), (\S+)\]\s*([^(]*?)"
                     r"(\s+\(AT BOUND\))?\s*$", ln)
        if m:
            params.append(m.groups())
            continue
        m = re.match(r"^\s*(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([+-][\d.]+)\s+([\d.]+)", ln)
        if m:
            modes.append(m.groups())
    sv = next((ln for ln in out.splitlines() if ln.startswith("Jacobian singular values")), "")
    tail = next((ln for ln in out.splitlines() if ln.startswith("max |error|")), "")
    rows = [(name, f"{start} {unit}".strip(), best + (" (at bound)" if flag else ""), f"{lo} - {hi}",
             f"{blo} - {bhi}") for name, start, best, lo, hi, blo, bhi, unit, flag in params]
    err = [f"{float(e):+.1f}" for *_, e, _ in modes]
    first = (f" At the start values mode 1 is at {float(modes[0][2]):.1f} Hz against {float(modes[0][1]):.1f} Hz."
             if modes else "")
    text = (made_by(f"reducer calibrate {MODEL} --out FILE --rounds 1", r)
            + table(("parameter", "start", "best fit", "95 % interval", "bounds"), rows)
            + f"\nErrors, model vs study (%): modes 1-8 {', '.join(err[:8])}; modes 9-{len(err)} "
              f"{', '.join(err[8:])}. {sv.replace('Jacobian singular values (d residual / d log10 parameter): ', 'Jacobian singular values (per log10 of each parameter): ')}. "
              f"{tail[0].upper() + tail[1:] if tail else ''}.{first}\n")
    return text


FRICTION_LINE = "friction = true "


def doe_friction_runs() -> dict[str, Run]:
    """The 32-run DOE at 4400 rpm on the model and on a copy with the friction channel off."""
    off = model_copy("friction_off", {FRICTION_LINE: "friction = false"})
    small = ("--samples", "32", "--max-samples", "32", "--workers", "0", "--no-charts")
    return {"on": doe_run(4400, "doe_friction_on", *small),
            "off": doe_run(4400, "doe_friction_off", *small, model=str(off))}


def doe_study_runs() -> dict[float, Run]:
    """The study's two operating points with the default budget (32 -> 128 runs, 2 workers)."""
    return {rpm: doe_run(rpm, f"doe_{rpm:g}", "--workers", "2") for rpm in (4400.0, 8000.0)}


def calibrate_run() -> Run:
    return run("calibrate", reducer("calibrate", MODEL, "--out", "{dir}/calibrated.toml", "--rounds", "1"), ok=(0, 1))
