"""`reducer --help` and option errors load none of the heavy libraries (a property, not a timing).

The cases run ``harness.cli.main`` one after the other in one fresh interpreter, which reports
which of :data:`HEAVY` were loaded after each (help or a usage error): those take
seconds to import, so a parse that loads none of them answers in well under a second.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.cli import _commands

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("scipy", "matplotlib", "fmpy", "dask", "distributed", "gmsh", "sklearn", "SALib", "skfem", "pyuff",
         "asammdf", "pythonfmu")

# One interpreter parses every case in turn (a fresh one per case cost 0.1-0.3 CPU-s each, ~4 CPU-s
# in all). sys.modules only grows, so the heavy libraries loaded after a case are those its parse
# loaded in a fresh interpreter plus those of the cases before it: a case can only fail for an
# earlier one (its message then names that one), never pass for having been parsed later.
_PROBE = """
import contextlib, io, json, sys
from harness.cli import main
heavy, out = set(json.loads(sys.argv[2])), []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    out.append({"code": code, "err": err.getvalue(), "loaded": sorted({m.split('.')[0] for m in sys.modules} & heavy)})
print(json.dumps(out))
"""


def _parse_all(cases):
    """``{name: (result, stderr)}`` of ``harness.cli.main(argv)`` for each ``(name, argv)`` of ``cases``, in order,
    in one fresh interpreter; ``result["loaded"]`` is every :data:`HEAVY` library loaded by then."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    r = subprocess.run([sys.executable, "-c", _PROBE, json.dumps([argv for _, argv in cases]), json.dumps(HEAVY)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    results = json.loads(r.stdout.strip().splitlines()[-1])
    first = {}  # each heavy library: the first case after which it was loaded
    for (name, _), res in zip(cases, results):
        for lib in res["loaded"]:
            first.setdefault(lib, name)
        res["first_loaded_by"] = {lib: first[lib] for lib in res["loaded"]}
    return {name: ({"code": res["code"], "loaded": res["loaded"]}, res["err"], res["first_loaded_by"])
            for (name, _), res in zip(cases, results)}


@pytest.fixture(scope="module")
def parsed(tmp_path_factory):
    cases = [("top --help", ["--help"])]
    for command in sorted(_commands()):
        cases += [(f"{command} --help", [command, "--help"]), (f"{command} bad", [command, "--no-such-option"])]
    # last: a job-level check runs past argparse, into the job's module
    cases.append(("doe samples", ["doe", "--samples", "4", "--out", str(tmp_path_factory.mktemp("doe") / "doe")]))
    return _parse_all(cases)


def test_top_level_help_imports_no_job(parsed):
    res, _, _ = parsed["top --help"]
    assert res == {"code": 0, "loaded": []}


@pytest.mark.parametrize("command", sorted(_commands()))
def test_each_command_parses_its_options_without_heavy_libraries(command, parsed):
    res, _, by = parsed[f"{command} --help"]
    assert res == {"code": 0, "loaded": []}, f"reducer {command} --help: {res['loaded']} loaded (first after: {by})"
    res, err, by = parsed[f"{command} bad"]
    # argparse names the unknown option, or a required one missing, first
    assert res["code"] == 2 and "usage: reducer" in err and "error:" in err, err
    assert res["loaded"] == [], f"an option error of reducer {command}: {res['loaded']} loaded (first after: {by})"


def test_too_few_doe_samples_are_refused_before_the_heavy_libraries(parsed):
    """A job-level option check (not argparse's) of the DOE comes back as light."""
    res, err, by = parsed["doe samples"]
    assert res["code"] == 2 and "--samples 4 is too few" in err, err
    assert res["loaded"] == [], f"{res['loaded']} loaded (first after: {by})"
