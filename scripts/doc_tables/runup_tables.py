"""Tables from run-ups and the smoke commands: the main job's cost and files, the maxima, mount sensitivity, test count, channel contributions."""
from __future__ import annotations

import json
import math
import re


from .core import MODEL, ROOT, STUDY_MODEL, g3, made_by, mb, minsec, model_copy, python, reducer, Run, run, table

def runup_run(model: str = MODEL, key: str = "runup") -> Run:
    return run(key, reducer("runup", model, "--out", "{dir}/out", "--quiet"))


def _resonances(r: Run) -> dict:
    return json.loads((r.dir / "out" / "resonances.json").read_text())


def _runup_cmd(model=MODEL, out="results/runup") -> str:
    return f"reducer runup {model} --out {out}"


def _out_files(r: Run) -> dict[str, int]:
    """Every file a run wrote under its ``out`` folder, by path relative to it, and its size (bytes)."""
    out = r.dir / "out"
    return {p.relative_to(out).as_posix(): p.stat().st_size for p in sorted(out.rglob("*")) if p.is_file()}


def runup_job_table() -> str:
    """README: what the main job costs, from its own files and /usr/bin/time."""
    r = runup_run()
    res, tv = _resonances(r), r.time
    files = _out_files(r)
    total = sum(files.values())
    big = sorted(files.items(), key=lambda kv: -kv[1])[:4]
    rows = [("ramp", f"{res['rpm_from']:g} -> {res['rpm_to']:g} rpm at {res['torque_Nm']:g} N.m in "
                     f"{res['duration_s']:.1f} s, {res['sample_rate_hz'] / 1e3:g} kHz, "
                     f"{len(res['orders_tracked'])} orders x {len(res['channels'])} channels"),
            ("FMU build", f"{res['fmu_build_seconds']:.0f} s (cached by model hash after the first)"),
            ("FMU simulation", f"{res['simulation_seconds']:.0f} s"),
            ("analysis", f"{res['analysis_seconds']:.0f} s")]
    m = re.search(r"total ([\d.]+) s", r.stdout)
    if m:
        rest = float(m.group(1)) - res["fmu_build_seconds"] - res["simulation_seconds"] - res["analysis_seconds"]
        rows.append(("plots, UFF/npz files, report", f"{rest:.0f} s (the job's own total: {float(m.group(1)):.0f} s)"))
    if tv:
        rows += [("wall, whole command", minsec(tv["wall_s"])),
                 ("CPU (user + system)", f"{tv['user_s'] + tv['sys_s']:.0f} s"),
                 ("peak memory", f"{tv['max_rss_kb'] * 1024 / 1e9:.1f} GB (maximum resident set)")]
    rows.append(("files written", f"{mb(total)} in {len(files)} files: "
                 + ", ".join(f"`{n}` {mb(s)}" for n, s in big)))
    return made_by(f"/usr/bin/time -v {_runup_cmd()}", r) + table(("main job, default model", "figure"), rows)


def runup_files_table() -> str:
    """docs/usage.md: the size of every file the default run-up writes."""
    r = runup_run()
    files = sorted(_out_files(r).items(), key=lambda kv: (-kv[1], kv[0]))
    groups = {"`order_cut_<O>.png`": r"order_cut_[\d.]+\.png", "`excitation/<rpm>rpm/*.png`": r"excitation/.*\.png"}
    grouped = {g: [(n, s) for n, s in files if re.fullmatch(pat, n)] for g, pat in groups.items()}
    rows = [(f"`{n}`", mb(s)) for n, s in files if not any((n, s) in v for v in grouped.values())]
    for g, v in grouped.items():
        if v:
            lo, hi = min(s for _, s in v), max(s for _, s in v)
            rows.append((f"{g} ({len(v)} files)", f"{mb(lo)} - {mb(hi)} each, {mb(sum(s for _, s in v))}"))
    rows.append(("**total**", f"**{mb(sum(s for _, s in files))}**"))
    return made_by(_runup_cmd(), r) + table(("file", "size"), rows)


def _maxima(res: dict) -> dict:
    """(location, direction) -> the order-23 maximum and the mode of its largest peak."""
    out = {}
    for c in res["channels"]:
        loc = c["seat"]
        peaks = c.get("peaks") or []
        top = max(peaks, key=lambda p: p["amplitude_m_per_s2"]) if peaks else None
        out[(loc, c["direction"])] = (c["max_amplitude_m_per_s2"], c["rpm_at_max"], top)
    return out


def runup_maxima_table() -> str:
    """docs/structure.md: largest order-23 amplitude per location and direction, default and study form."""
    r, rs = runup_run(), runup_run(STUDY_MODEL, "runup_study")
    res, st = _resonances(r), _resonances(rs)
    cur, old = _maxima(res), _maxima(st)
    locs = list(dict.fromkeys(loc for loc, _ in cur))
    modes = {}

    def cell(v):
        amp, rpm, top = v
        if top is not None and abs(top["rpm"] - rpm) < 30:
            modes[top["mode"]] = (top["natural_frequency_hz"], top["mode_description"])
            return f"{amp:.2f} ({rpm:.0f} rpm, mode {top['mode']})"
        return f"{amp:.2f} ({rpm:.0f} rpm, ramp end)" if rpm > res["rpm_to"] - 100 else f"{amp:.2f} ({rpm:.0f} rpm)"

    rows = []
    for loc in locs:
        before = " / ".join(f"{old[(loc, d)][0]:.2f}" for d in "XYZ") if (loc, "X") in old else "-"
        rows.append((loc, *(cell(cur[(loc, d)]) for d in "XYZ"), before))
    legend = "; ".join(f"{k}: {f:.0f} Hz, {d}" for k, (f, d) in sorted(modes.items()))
    return (made_by(_runup_cmd(out="DIR"), r, note="; `resonances.json`, `channels`: `max_amplitude_m_per_s2`, "
                    "`rpm_at_max` and the peak at the maximum")
            + f"Ramp {res['duration_s']:.1f} s. Last column: the study form, `{_runup_cmd(STUDY_MODEL, 'DIR')}` "
              f"(run {rs.when}; ramp {st['duration_s']:.2f} s).\n\n"
            + table(("location", "X", "Y", "Z", "study form (X / Y / Z)"), rows)
            + f"\nModes (the peak at the maximum): {legend}.\n")


MOUNT_LINE = "translational_stiffness_n_per_m = [5.0e8, 5.0e8, 5.0e8]"


def mounts_table() -> str:
    """docs/structure.md: the default run-up with the mounts halved and doubled."""
    runs = {"default mounts 5e8 N/m": runup_run()}
    for label, key, k in (("half 2.5e8", "runup_mounts_half", "2.5e8"), ("double 1e9", "runup_mounts_double", "1.0e9")):
        m = model_copy(key, {MOUNT_LINE: f"translational_stiffness_n_per_m = [{k}, {k}, {k}]"})
        runs[label] = runup_run(str(m.relative_to(ROOT)) if m.is_relative_to(ROOT) else str(m), key)
    res = {k: _resonances(r) for k, r in runs.items()}
    mx = {k: _maxima(v) for k, v in res.items()}
    first = next(iter(mx.values()))
    locs = list(dict.fromkeys(loc for loc, _ in first))
    rows = [(loc, *(" / ".join(f"{mx[k][(loc, d)][0]:.2f}" for d in "XYZ") for k in mx)) for loc in locs]
    seats = ("input_left", "input_right", "output_left", "output_right")
    big, ref = [], None
    for k in mx:
        (loc, d), (amp, rpm, top) = max(((key, v) for key, v in mx[k].items() if key[0] in seats),
                                        key=lambda kv: kv[1][0])
        where = f", {top['natural_frequency_hz']:.0f} Hz" if top is not None and abs(top["rpm"] - rpm) < 30 else ""
        ref = amp if ref is None else ref
        change = f" ({100 * (amp / ref - 1):+.0f} %)" if amp != ref else ""
        big.append(f"{amp:.2f}{change} {loc} {d}, {rpm:.0f} rpm{where}")
    rows.append(("largest seat peak", *big))
    ramps = " / ".join(f"{v['duration_s']:.1f}" for v in res.values())
    return (made_by(_runup_cmd(out="DIR"), runs["default mounts 5e8 N/m"],
                    note=", on the model and on copies with `[mounts] translational_stiffness_n_per_m` halved and "
                         "doubled")
            + f"Largest order-23 amplitude (m/s2 RMS) per location, X / Y / Z; default duration rule each time "
              f"({ramps} s ramps).\n\n"
            + table(("location", *mx), rows))


def quick_commands_table() -> str:
    """README: the smoke runs, timed."""
    rows = []
    for key, argv in (("excitation", reducer("excitation", MODEL, "--out", "{dir}/out", "--quiet")),
                      ("orders", reducer("orders", MODEL, "--out", "{dir}/out", "--quiet"))):
        r = run(key, argv)
        files = [p for p in (r.dir / "out").iterdir() if p.is_file()]
        cmd = r.info["command"].replace("DIR/out", f"results/{key}").replace(" --quiet", "")  # as a user types it
        rows.append((f"`{cmd}`", minsec(r.time.get("wall_s", math.nan)) if r.time else "-",
                     f"{len(files)} files, {mb(sum(p.stat().st_size for p in files))}"))
    return made_by("/usr/bin/time -v COMMAND", r) + table(("command", "wall", "writes"), rows)


def test_count_table() -> str:
    """README: how many tests the suite collects."""
    r = run("pytest_collect", python("-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"))
    m = re.search(r"(\d+) tests? collected", r.stdout)
    n = int(m.group(1)) if m else sum(1 for ln in r.stdout.splitlines() if "::" in ln)
    slow_ = run("pytest_collect_not_slow", python("-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                                                   "-m", "not slow"))
    m2 = re.search(r"(\d+)/(\d+) tests? collected", slow_.stdout)
    without = f", {m2.group(1)} without the slow ones (`-m \"not slow\"`)" if m2 else ""
    return (f"`python -m pytest --collect-only -q` collects {n} tests{without} (run {r.when}).\n")


# ================================================================== slow: excitation channels
def _channel_run() -> Run:
    return run("channel_contributions", python("examples/channel_contributions.py", "--out",
                                                "{dir}/channel_contributions.json"))


def _channel_data() -> tuple[Run, dict]:
    r = _channel_run()
    return r, json.loads((r.dir / "channel_contributions.json").read_text())


def channel_seats_table() -> str:
    """docs/excitation.md section 8: order-23 seat accelerations per excitation channel."""
    r, d = _channel_data()
    speeds = list(d["by_speed"])
    header = ["seat"]
    for s in speeds:
        labels = list(d["by_speed"][s])
        header += [f"{float(s):g} rpm: TE" if k == 0 else "+ " + lab.split("+")[-1].replace("_", " ")
                   for k, lab in enumerate(labels)]
    rows = []
    for i, seat in enumerate(d["seats"]):
        row = [seat]
        for s in speeds:
            for lab, v in d["by_speed"][s].items():
                row.append(f"{g3(v['order_rms'][i])} [{g3(v['overall_rms'][i])}]")
        rows.append(row)
    return (made_by("python examples/channel_contributions.py", r,
                    note=f"; RMS of order {d['order']} (m/s2), overall RMS in brackets, at {d['torque_Nm']:g} N.m")
            + table(header, rows))


def channel_ra_table() -> str:
    """docs/excitation.md section 8: the Ra effect at the output-side seat with friction on and off."""
    r, d = _channel_data()
    j = d["seats"].index("output_right X")
    speeds = [f"{float(s):g}" for s in d["by_speed"]]
    ras = list(dict.fromkeys(k.split(",")[0] for k in d["ra_effect"]))
    header = [""] + [f"{s} rpm, friction {w}" if w == "on" else "friction off" for s in speeds for w in ("on", "off")]
    rows, overall = [], []
    for ra in ras:
        row = [f"{ra}"]
        for s in speeds:
            v = d["ra_effect"][f"{ra}, {s} rpm"]
            for w in ("friction_on", "friction_off"):
                row.append(" / ".join(g3(v[w]["order_rms"][j + k]) for k in range(3)))
        rows.append(row)
        v = d["ra_effect"][f"{ra}, {speeds[0]} rpm"]
        overall.append((g3(v["friction_on"]["overall_rms"][j]), g3(v["friction_off"]["overall_rms"][j])))
    return (made_by("python examples/channel_contributions.py", r,
                    note=f"; `output_right` seat, order {d['order']} RMS X / Y / Z (m/s2)")
            + table(header, rows)
            + f"\nOverall RMS X at {speeds[0]} rpm, Ra " + " / ".join(ra.split()[1] for ra in ras) + " um: "
            + " / ".join(a for a, _ in overall) + " m/s2 with friction, " + " / ".join(b for _, b in overall)
            + " without.\n")


# ================================================================== slow: the nonlinear mesh
