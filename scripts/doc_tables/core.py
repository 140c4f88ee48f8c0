"""The blocks' machinery: settings, the cheap/slow wrappers, running the project's commands, formatting."""
from __future__ import annotations

import contextlib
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



ROOT = Path(__file__).resolve().parents[2]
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
