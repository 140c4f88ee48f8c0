"""The number tables of README.md and docs/*.md, each made by the project's own code or command.

Every table in the docs sits between cog markers whose generator calls one function of this
module through :func:`cheap` or :func:`slow`::

    <!-- [[[cog import doc_tables as t; t.cheap("validity", t.validity_table) ]]] -->
    ...the table, as the function printed it...
    <!-- [[[end]]] -->

``cheap`` blocks take seconds (they run the project's code in this process: a command's
function with the command's arguments, or a test's helper); ``slow`` blocks run the real
command in a subprocess (a run-up, a DOE, a sweep: minutes; a benchmark that needs its own
thread settings), timed with ``/usr/bin/time -v`` when it exists, its files kept under
``build/docs-runs/<key>/``. Timings, dates and load averages appear only in slow blocks.
``python scripts/refresh_docs.py`` reruns them all and rewrites the blocks;
``--cheap`` evaluates only the cheap ones (a slow block then gives back its previous text
unchanged), ``--reuse`` takes a slow command's files from an earlier run in
``build/docs-runs`` instead of running it again, ``--check`` rewrites nothing and reports the
blocks that would change. Each function returns the markdown it stands for, the command
that made it written beside the table.
"""
from __future__ import annotations

import contextlib
import csv
import datetime
import io
import json
import math
import os
import re
import runpy
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODEL = "models/ev_reducer.toml"
STUDY_MODEL = "models/ev_reducer_study.toml"


@dataclass
class Settings:
    """How this process evaluates the blocks (set by scripts/refresh_docs.py)."""

    cheap_only: bool = False  # slow blocks give back their previous text
    reuse: bool = False  # slow commands: take the files of an earlier run when there are some
    kept_only: bool = False  # slow blocks: only those whose runs are kept; the others unchanged
    runs: Path = ROOT / "build" / "docs-runs"
    verbose: bool = False
    env: dict | None = None  # the environment slow commands run in (default: this process's)


SETTINGS = Settings()


# ------------------------------------------------------------------ the block wrappers
def _emit(text: str) -> None:
    import cog  # the module cog puts in sys.modules while it evaluates a block

    cog.out(text if text.endswith("\n") else text + "\n")


def cheap(name: str, fn, *args, **kwargs) -> None:
    """A block that takes seconds: always evaluated. ``name`` names it in reports."""
    import time

    t0 = time.process_time()
    _emit(fn(*args, **kwargs))
    _say(f"{name}: {time.process_time() - t0:.1f} s CPU")


def slow(name: str, fn, *args, **kwargs) -> None:
    """A block that runs a command for minutes: evaluated unless ``--cheap`` (then unchanged)."""
    import cog

    if SETTINGS.cheap_only:
        cog.out(cog.previous)
        return
    try:
        text = fn(*args, **kwargs)
    except NotKept as exc:
        _say(f"{name}: left as it is ({exc})")
        cog.out(cog.previous)
        return
    _emit(text)


class NotKept(Exception):
    """A slow command has no kept run and ``kept_only`` forbids running it."""


def _say(msg: str) -> None:
    if SETTINGS.verbose:
        print(f"refresh_docs: {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ running the project's code
@contextlib.contextmanager
def _in_root():
    old = os.getcwd()
    os.chdir(ROOT)
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    try:
        yield
    finally:
        os.chdir(old)


def cli(*argv: str) -> str:
    """``reducer ARGV`` in this process (harness.cli.main); its standard output."""
    from harness.cli import main

    buf = io.StringIO()
    with _in_root(), contextlib.redirect_stdout(buf):
        rc = main(list(argv))
    if rc:
        raise RuntimeError(f"reducer {' '.join(argv)} exited {rc}")
    return buf.getvalue()


def script(path: str) -> dict:
    """The globals of a project script (examples/, benchmarks/, tests/) loaded as a module, to call its functions."""
    with _in_root():
        return runpy.run_path(str(ROOT / path), run_name=f"doc_tables:{path}")


def quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` with its standard output swallowed (examples print as they go)."""
    with _in_root(), contextlib.redirect_stdout(io.StringIO()):
        return fn(*args, **kwargs)


@dataclass
class Run:
    """A finished command: its folder (``dir``), what it printed, its timing and when it ran."""

    dir: Path

    @property
    def info(self) -> dict:
        return json.loads((self.dir / "run.json").read_text())

    @property
    def stdout(self) -> str:
        return (self.dir / "stdout.txt").read_text()

    @property
    def stderr(self) -> str:
        return (self.dir / "stderr.txt").read_text()

    @property
    def time(self) -> dict:
        """``/usr/bin/time -v`` figures: ``wall_s``, ``user_s``, ``sys_s``, ``max_rss_kb`` (empty without it)."""
        p = self.dir / "time.txt"
        return _parse_time_v(p.read_text()) if p.exists() else {}

    @property
    def when(self) -> str:
        """Date and machine of the run, for the line under a table."""
        i = self.info
        load = f", load average {i['load_average']:.1f} at the start" if i.get("load_average") is not None else ""
        return f"{i['date'][:10]}, {i.get('cpus', '?')} cores{load}"


def _parse_time_v(text: str) -> dict:
    out = {}
    for key, pat in (("user_s", r"User time \(seconds\): ([\d.]+)"), ("sys_s", r"System time \(seconds\): ([\d.]+)"),
                     ("max_rss_kb", r"Maximum resident set size \(kbytes\): (\d+)")):
        m = re.search(pat, text)
        if m:
            out[key] = float(m.group(1))
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", text)
    if m:
        parts = [float(x) for x in m.group(1).split(":")]
        out["wall_s"] = sum(p * 60 ** k for k, p in enumerate(reversed(parts)))
    return out


def shown(argv) -> str:
    """The command as a user types it (``reducer`` for ``python -m harness.cli``, paths under the run folder as DIR)."""
    words = [str(a) for a in argv]
    if words[:3] == [sys.executable, "-m", "harness.cli"] or words[:3] == ["python", "-m", "harness.cli"]:
        words = ["reducer"] + words[3:]
    elif words and words[0] == sys.executable:
        words[0] = "python"
    return " ".join(words)


def run(key: str, argv, env: dict | None = None, ok=(0,)) -> Run:
    """Run a command once per refresh (``{dir}`` in ARGV is its folder), or reuse it with ``--reuse``.

    The command runs from the repository root with the repository first on ``PYTHONPATH``,
    under ``/usr/bin/time -v`` when that exists; standard output and error, the timing and a
    ``run.json`` (command, date, cores, load average, exit status) stay in
    ``build/docs-runs/<key>/``. ``ok``: the exit statuses that are a result (``reducer
    calibrate`` exits 1 when the fit fails, and its report is then the figure).
    """
    d = SETTINGS.runs / key
    done = d / "run.json"
    if done.exists() and (SETTINGS.reuse or key in _DONE) and json.loads(done.read_text()).get("returncode") in ok:
        _say(f"{key}: reusing {d}")
        return Run(d)
    if SETTINGS.kept_only:
        raise NotKept(f"no kept run {d}")
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    display = shown([str(a).replace("{dir}", "DIR") for a in argv]).replace(str(SETTINGS.runs / "models") + "/", "")
    argv = [str(a).replace("{dir}", str(d)) for a in argv]
    full = list(argv)
    if Path("/usr/bin/time").exists():
        full = ["/usr/bin/time", "-v", "-o", str(d / "time.txt")] + full
    e = dict(SETTINGS.env if SETTINGS.env is not None else os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in e.get("PYTHONPATH", "").split(os.pathsep) if p])
    e.update(env or {})
    info = {"command": display, "argv": argv, "env": env or {},
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "cpus": os.cpu_count(), "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}
    _say(f"{key}: {info['command']}")
    with open(d / "stdout.txt", "w") as out, open(d / "stderr.txt", "w") as err:
        rc = subprocess.call(full, cwd=ROOT, env=e, stdout=out, stderr=err)
    info["returncode"] = rc
    done.write_text(json.dumps(info, indent=1) + "\n")
    if rc not in ok:
        tail = "\n".join((d / "stderr.txt").read_text().splitlines()[-15:])
        raise RuntimeError(f"{info['command']} exited {rc} (files in {d}):\n{tail}")
    _DONE.add(key)
    return Run(d)


_DONE: set[str] = set()  # keys run by this process: a second block reads the same run


def reducer(*argv) -> list[str]:
    return [sys.executable, "-m", "harness.cli", *map(str, argv)]


def python(*argv) -> list[str]:
    return [sys.executable, *map(str, argv)]


def model_copy(key: str, replace: dict[str, str], source: str = MODEL) -> Path:
    """A copy of a model file with lines replaced (each old line must be there), beside its data files."""
    src = ROOT / source
    d = SETTINGS.runs / "models"
    d.mkdir(parents=True, exist_ok=True)
    text = src.read_text()
    for old, new in replace.items():
        if old not in text:
            raise ValueError(f"{source}: no line {old!r} to replace")
        text = text.replace(old, new, 1)
    for f in src.parent.iterdir():  # the superelement, measured traces, ...: relative to the model file
        link = d / f.name
        if f.suffix != ".toml" and not link.exists():
            link.symlink_to(f.resolve())
    out = d / f"{key}.toml"
    out.write_text(text)
    return out


# ------------------------------------------------------------------ formatting
def table(header, rows) -> str:
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def g3(x: float, n: int = 3) -> str:
    """``n`` significant digits, no exponent for ordinary magnitudes (0.0490, 14.5, 139)."""
    if x is None or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    e = math.floor(math.log10(abs(x)))
    if e >= n - 1:
        return f"{x:.0f}"
    return f"{x:.{n - 1 - e}f}"


def sci(x: float, n: int = 2) -> str:
    """``1.7e-4`` style: ``n`` significant digits, no padded exponent."""
    m, e = f"{x:.{n - 1}e}".split("e")
    return f"{m}e{int(e)}"


def mb(n_bytes: float) -> str:
    return f"{n_bytes / 1e6:.1f} MB" if n_bytes < 1e9 else f"{n_bytes / 1e9:.2f} GB"


def minsec(s: float) -> str:
    return f"{int(s // 60)} min {s % 60:02.0f} s" if s >= 60 else f"{s:.0f} s"


def made_by(cmd: str, run: Run | None = None, note: str = "") -> str:
    """The line above a table: the command that made it (and when a slow one ran)."""
    when = f" (run {run.when})" if run is not None else ""
    return f"Command: `{cmd}`{when}{note}.\n\n"


# ================================================================== cheap tables
def tracked_orders_table() -> str:
    """The orders the default model tracks by default (README, docs/usage.md)."""
    from harness.orders.model_orders import default_max_order, tracked_orders, waviness_components
    from reducer_fmu.model import load_model

    with _in_root():
        m = load_model(MODEL)
    orders = tracked_orders(m)
    pw = [q for q, _ in waviness_components(m.surface.pinion)]
    gw = [q for q, _ in waviness_components(m.surface.gear)]
    top = default_max_order(m.pair.z1, m.pair.z2, pw, gw)
    rows = [(f"{o.order:g}", o.label, o.kind) for o in sorted(orders, key=lambda o: o.order)]
    return (made_by(f"harness.orders.tracked_orders(load_model(\"{MODEL}\"))",
                    note=f"; top order {top:g} = the larger of 3 mesh orders ({3 * m.pair.z1}) and the "
                         "largest waviness order plus one mesh order; `reducer runup` prints the same list")
            + table(("order", "label", "kind"), rows))


def modes_table() -> str:
    """docs/structure.md: the default model's modes (``reducer modes``)."""
    text = cli("modes", MODEL, "-n", "400")
    lines = text.splitlines()
    head = lines[0]
    dof = int(re.search(r"(\d+) DOF", head).group(1))
    modes, housing, in_housing = [], [], False
    for ln in lines[2:]:
        if ln.startswith("housing superelement"):
            in_housing = True
            continue
        m = re.match(r"\s*(\d+)\s+([\d.]+)\s+(.*)$", ln)
        if m:
            (housing if in_housing else modes).append((int(m.group(1)), float(m.group(2)), m.group(3).strip()))
    n_cut = sum(f <= 20000.0 for _, f, _ in modes)
    rows = []
    for k in range(10):
        a, b = modes[k], modes[k + 10]
        rows.append((a[0], f"{a[1]:.1f}", a[2], b[0], f"{b[1]:.1f}", b[2]))
    rest = modes[20:40]
    n_wall = sum("housing wall" in d for _, _, d in rest)
    return (made_by(f"reducer modes {MODEL} -n 40")
            + f"{dof} DOF; {n_cut} modes up to the FMU's 20 kHz cut-off.\n\n"
            + table(("mode", "Hz", "description", "mode", "Hz", "description"), rows)
            + f"\nModes 21-40: {rest[0][1] / 1e3:.1f} - {rest[-1][1] / 1e3:.1f} kHz, {n_wall} of the 20 "
              f"\"housing wall\". The housing alone on its mounts: "
            + ", ".join(f"{f:.0f} Hz ({d})" for _, f, d in housing[:7]) + ".\n")


def plate_table() -> str:
    """docs/structure.md: the clamped plate of tests/test_solid_fe.py (locking check)."""
    t = script("tests/test_solid_fe.py")
    E, nu, rho, a, th = 2.06e11, 0.3, 7850.0, 0.1, 0.003
    D = E * th**3 / (12 * (1 - nu**2))
    f_k = t["LEISSA_CLAMPED_SQUARE"] / (2 * math.pi * a**2) * math.sqrt(D / (rho * th))
    rows = []
    for label, n, order in (("quadratic, 4.2 t", 8, 2), ("quadratic, 2.1 t", 16, 2), ("linear, 2.1 t", 16, 1)):
        f = t["_plate_fundamental"](n, 1, order)
        err = f / f_k - 1
        rows.append((label, f"{f:.1f} Hz", f"{100 * err:+.1f} %" + (" (locked)" if err > 0.5 else "")))
    return (made_by("python -m pytest -s tests/test_solid_fe.py -k lock",
                    note=f"; Kirchhoff {f_k:.1f} Hz")
            + table(("element, in-plane size", "fundamental", "error vs Kirchhoff"), rows))


def gear_pair_table(case: str) -> str:
    """docs/nonlinear.md section 3: errors of the scheme against DOP853 with events, per sub-step."""
    import numpy as np

    t = script("tests/test_gear_pair_backlash.py")
    table_, _ = t["convergence"](case, t[f"{case}_case"]())
    keys = ("theta", "omega", "x", "f_drive", "f_coast")
    errs = np.array([[row[1][k] for k in keys] for row in table_])
    taus = np.array([row[0] for row in table_])
    slope = np.polyfit(np.log(taus), np.log(errs), 1)[0]
    rows = [(f"{tau * 1e6:g}", *(sci(e) for e in errs[i])) for i, tau in enumerate(taus)]
    rows.append(("least-squares order", *(f"{s:.2f}" for s in slope)))
    return (made_by(f"python -m pytest -s tests/test_gear_pair_backlash.py -k {case}")
            + table(("tau (us)", "theta", "theta'", "x", "F_drive", "F_coast"), rows))


def measured_flanks_table() -> str:
    """docs/excitation.md section 8: the measured-flank fit of examples/measured_flanks.py."""
    from reducer_fmu.model import load_model

    out = SETTINGS.runs / "measured_flanks"
    ex = script("examples/measured_flanks.py")
    fig = quiet(ex["main"], out)
    with _in_root():
        z1 = load_model(MODEL).pair.z1
    rows = []
    for c in fig["components"]:
        q = c["waves_per_rev"]
        rows.append((f"q {q}",
                     f"{c['pp_true_um']:g} -> {c['pp_fit_um']:.4f} +/- {c['pp_stderr_um']:.4f} "
                     f"({c['pp_error_percent']:+.2f} %)",
                     f"{c['angle_true_deg']:g} -> {c['angle_fit_deg']:.3f} +/- {c['angle_stderr_deg']:.3f}",
                     f"{c['phase_error_deg']:+.2f}", "tooth-periodic" if q % z1 == 0 else "ghost"))
    ste = fig["ste_peak_to_peak_um"]
    return (made_by("python examples/measured_flanks.py --out DIR")
            + table(("component", "PP (um), true -> fitted", "angle (deg)", "phase error (deg)", "kind"), rows)
            + f"\nR^2 {fig['r2']:.5f}, residual RMS {fig['rms_residual_um']:.4f} um. Loaded STE p-p at the "
              f"operating point: true spectrum {ste['true']:.4f} um, fitted components {ste['fit']:.4f} um, "
              f"measured map {ste['map']:.4f} um.\n")


def validity_table(amplitudes=(2.5, 5.0, 7.5, 10.0)) -> str:
    """docs/excitation.md section 8: flagged torque rows of the tables per pinion waviness amplitude."""
    import numpy as np

    ex = script("examples/validity_map.py")
    res = quiet(ex["main"], str(ROOT / MODEL), list(amplitudes))
    rows, km = [], None
    for pp, v in res.items():
        km = v.km_modal
        bad = [i for i in range(len(v.torque)) if not np.all(v.valid[i])]
        same = all(np.all(v.valid[i] == v.valid[i][0]) for i in range(len(v.torque)))

        def rng(x, fmt):
            lo, hi = float(np.min(x)), float(np.max(x))
            return fmt(lo) if fmt(lo) == fmt(hi) else f"{fmt(lo)} .. {fmt(hi)}"

        what = "; ".join(f"{rng(100 * v.contact_loss_fraction[i], lambda x: f'{x:.0f}')} %, "
                         f"{rng(100 * v.stiffness_deviation[i], lambda x: f'{x:+.0f}')} %" for i in bad)
        label = f"{pp:g} um" + (" (default)" if pp == 2.5 else "")
        rows.append((label, ", ".join(f"{v.torque[i]:g} N.m" for i in bad) or "none", what or "-"))
    return (made_by("python examples/validity_map.py --waviness-pp " + " ".join(f"{a:g}" for a in amplitudes),
                    note=f"; the modal model's km {sci(km, 4)} N/m; " + (
                        "every speed column alike" if same else "speed columns differ: ranges shown"))
            + table(("pinion waviness PP", "flagged torque columns", "contact loss, loaded mean km vs the modal"),
                    rows))


# ================================================================== slow: the main job and other run-ups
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
        cmd = r.info["command"].replace(str(r.dir / "out"), f"results/{key}").replace(" --quiet", "")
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
def _md_tables(text: str) -> list[str]:
    """The markdown tables a command printed, in order."""
    out, cur = [], []
    for ln in text.splitlines():
        if ln.startswith("|"):
            cur.append(ln)
        elif cur:
            out.append("\n".join(cur) + "\n")
            cur = []
    if cur:
        out.append("\n".join(cur) + "\n")
    return out


def nonlinear_convergence_table() -> str:
    r = run("nonlinear_convergence", python("benchmarks/bench_nonlinear_convergence.py"), {"OMP_NUM_THREADS": "1"})
    return made_by("OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_convergence.py", r) + _md_tables(r.stdout)[0]


def nonlinear_vs_linear_table() -> str:
    r = run("nonlinear_vs_linear", python("benchmarks/bench_nonlinear_vs_linear.py"), {"OMP_NUM_THREADS": "1"})
    head = next((ln for ln in r.stdout.splitlines() if ln.startswith("real law: total stiffness")), "")
    tabs = _md_tables(r.stdout)
    note = ""
    if len(tabs) > 1:
        rows = [ln.split("|")[5:7] for ln in tabs[1].splitlines()[2:]]
        worst = max(abs(float(a)) for a, _ in rows)
        note = (f"\nWith the constant-stiffness law (the second table the command prints) the same runs agree to "
                f"{sci(worst, 1)} (combined) and {sci(max(float(b) for _, b in rows), 1)} (worst output).\n")
    return (made_by("OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_vs_linear.py", r,
                    note=f"; the real law, {head.replace('real law: ', '')}" if head else "")
            + tabs[0] + note)


def mesh_model_table(rpms=(4400.0, 5800.0), waviness=(2.5, 10.0)) -> str:
    """docs/nonlinear.md section 7: linear against nonlinear mesh, order 23, over the torque."""
    cols, rows, last = None, [], None
    for rpm in rpms:
        r = run(f"mesh_model_{rpm:g}", python("examples/mesh_model_comparison.py", "--rpm", f"{rpm:g}",
                                               "--waviness-um", *[f"{w:g}" for w in waviness],
                                               "--out", "{dir}/table.csv"), {"OMP_NUM_THREADS": "1"})
        last = r
        with open(r.dir / "table.csv") as fh:
            data = list(csv.DictReader(fh))
        for w in waviness:
            sel = [d for d in data if float(d["waviness_pp_um"]) == w and d["linear_o23_rms_m_s2"] not in ("", "nan")]
            low = [d for d in sel if float(d["torque_nm"]) <= 50.0]
            high = [d for d in sel if float(d["torque_nm"]) > 50.0]
            cols = cols or [f"{float(d['torque_nm']):g} N.m" for d in low] + (
                [f"{float(high[0]['torque_nm']):g}-{float(high[-1]['torque_nm']):g} N.m"] if high else [])
            cells = []
            for d in low:
                diff, worst, loss = (float(d[k]) for k in ("relative_difference", "worst_output_relative_difference",
                                                           "contact_loss_fraction"))
                cell = f"{100 * diff:+.1f} % ({100 * worst:.1f} %)"
                if loss > 0:
                    cell += f", loss {100 * loss:.1f} %"
                cells.append(cell)
            if high:
                big = max(abs(float(d["relative_difference"])) for d in high)
                worst = max(float(d["worst_output_relative_difference"]) for d in high)
                cells.append(f"<= {100 * big:.1f} % ({100 * worst:.1f} %)")
            rows.append((f"{rpm:g}", f"{w:g} um", *cells))
    cmd = "OMP_NUM_THREADS=1 python examples/mesh_model_comparison.py --rpm R --waviness-um " + " ".join(
        f"{w:g}" for w in waviness)
    return (made_by(cmd, last, note=f", R = {', '.join(f'{r:g}' for r in rpms)}")
            + "Combined linear / nonlinear - 1 of the order-23 RMS, worst output in brackets, contact loss where "
              "there is any.\n\n"
            + table(("rpm", "pinion waviness", *cols), rows))


def cycle_mesh_table() -> str:
    """docs/nonlinear.md section 8: the shipped drive cycle through both meshes."""
    r = run("cycle_mesh_models", python("examples/cycle_mesh_models.py", "--json", "{dir}/cycle.json"),
            {"OMP_NUM_THREADS": "1"})
    d = json.loads((r.dir / "cycle.json").read_text())
    locs = list(d["events"][0]["peak_nonlinear_m_s2"])
    rows = []
    for k, ev in enumerate(d["events"]):
        label = f"{ev['kind']} {ev['time_s']:.3f} s" + (", nonlinear / linear (m/s2)" if k == 0 else "")
        rows.append((label, *(f"{g3(ev['peak_nonlinear_m_s2'][n])} / {g3(ev['peak_linear_m_s2'][n])}" for n in locs)))
    short = [n.replace("housing.", "") for n in locs]
    return (made_by("OMP_NUM_THREADS=1 python examples/cycle_mesh_models.py", r)
            + f"Contact lost (neither flank loaded) {100 * d['contact_loss_fraction']:.2f} % of the "
              f"{d['duration_s']:.2f} s; {d['impact_count']} impacts.\n\n"
            + table(("event", *short), rows))


# ================================================================== slow: DOE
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


#: every slow command by key: ``SLOW_RUNS[key]()`` runs it (or finds it kept) ahead of a refresh,
#: e.g. one at a time in the background, so that ``refresh_docs.py --kept-only`` then only reads
SLOW_RUNS = {
    "runup": runup_run,
    "runup_study": lambda: runup_run(STUDY_MODEL, "runup_study"),
    "channel_contributions": _channel_run,
    "doe_friction": doe_friction_runs,
    "nonlinear": lambda: (nonlinear_convergence_table(), nonlinear_vs_linear_table()),
    "cycle_mesh_models": cycle_mesh_table,
    "mesh_model": mesh_model_table,
    "quick": quick_commands_table,
    "tests": test_count_table,
    "mounts": mounts_table,
    "doe_study": doe_study_runs,
    "calibrate": calibrate_run,
}
