"""The figures in the docs stay true: scripts/refresh_docs.py regenerates them, its check mode catches a stale one.

Every number table of README.md and docs/*.md sits between cog markers whose generator
calls scripts/doc_tables/; ``--check --cheap`` reruns the cheap blocks (seconds) and
compares. Slow blocks (run-ups, DOEs, sweeps: minutes) are left to
``python scripts/refresh_docs.py`` itself.
"""
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "refresh_docs.py"


def _refresh(*args, cwd=ROOT):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_cheap_blocks_of_the_repository_are_current():
    """Every cheap block of README.md and docs/*.md equals what its generator prints today."""
    r = _refresh("--check", "--cheap")
    assert r.returncode == 0, f"stale or failing doc blocks (run python scripts/refresh_docs.py --cheap):\n{r.stdout}\n{r.stderr}"


def _refresh_here(monkeypatch, capsys, *args, cwd):
    """``refresh_docs.main(args)`` in this process, from ``cwd``: ``(exit code, stdout)``.

    The script's modules are this worker's already (a subprocess would import them again,
    ~0.8 CPU-s each time); its ``sys.path`` edits are undone afterwards. The command itself, as
    a user runs it, is :func:`test_cheap_blocks_of_the_repository_are_current`'s."""
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = importlib.util.spec_from_file_location("_refresh_docs_under_test", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, script)  # its dataclasses look their module up
    spec.loader.exec_module(script)
    rc = script.main([str(a) for a in args])
    return rc, capsys.readouterr().out


def test_check_names_the_file_and_block_of_a_changed_number(tmp_path, monkeypatch, capsys):
    """One number of a cheap table changed in a copy of a doc: check mode exits 1, names file and block, writes nothing."""
    doc = (ROOT / "docs" / "usage.md").read_text()
    row = "| 70 | waviness pinion q=70 | waviness |"
    assert row in doc, "the tracked-orders table of docs/usage.md no longer has the row this test edits"
    copy = tmp_path / "usage.md"
    edited = doc.replace(row, "| 71 | waviness pinion q=70 | waviness |", 1)
    copy.write_text(edited)
    rc, out = _refresh_here(monkeypatch, capsys, "--check", "--cheap", copy, cwd=tmp_path)
    assert rc == 1, out
    assert "usage.md" in out and "block 'tracked-orders' (cheap) differs" in out, out
    assert "-| 71 |" in out and "+| 70 |" in out, out  # the diff shows the number
    assert copy.read_text() == edited  # check mode rewrites nothing
    # and without --check the same call puts the generated number back
    rc, out = _refresh_here(monkeypatch, capsys, "--cheap", copy, cwd=tmp_path)
    assert rc == 0, out
    assert copy.read_text() == doc


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= 160, f"README.md has {n} lines; keep it to ~150 and move reference material to docs/usage.md"


def test_readme_test_command_is_the_one_ci_runs():
    """The README's test command runs on two xdist workers, and .ci/run runs exactly that command."""
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    command = "python -m pytest -n 2 -q"
    assert f"\n{command}\n```" in readme, "the README's quick start no longer ends with the test command"
    assert ci[-1] == command, f".ci/run ends with {ci[-1]!r}, not the README's {command!r}"
    extras = (ROOT / "pyproject.toml").read_text()
    assert '"pytest-xdist' in extras, "-n 2 needs pytest-xdist in the test extras"


def _cited_tests(text: str) -> list[tuple[str, str | None]]:
    """``(path, test name or None)`` of every ``tests/test_*.py[::name]`` a text cites; a name ending in
    ``*`` (a family of tests) is kept with its star."""
    import re

    return [(m.group(1), m.group(2)) for m in re.finditer(r"(tests/test_\w+\.py)(?:::(\w+\*?))?", text)]


def test_every_test_the_docs_cite_exists():
    """A doc that names a test file (and test) sends the reader to it: files renamed or split leave the
    reference behind (docs/fmu.md cited tests/test_native_fmu.py five times after its split)."""
    import re

    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for path, name in _cited_tests(doc.read_text()):
            target = ROOT / path
            if not target.is_file():
                missing.append(f"{doc.name}: {path}")
            elif name is not None:
                end = "" if name.endswith("*") else r"\b"
                pattern = r"^\s*(?:async\s+)?def " + re.escape(name.rstrip("*")) + end
                if not re.search(pattern, target.read_text(), flags=re.M):
                    missing.append(f"{doc.name}: {path}::{name}")
    assert not missing, "\n".join(missing)


def test_cited_tests_parser():
    text = "see `tests/test_a.py::test_b` and `tests/test_c.py::test_d_*`, or tests/test_e.py."
    assert _cited_tests(text) == [("tests/test_a.py", "test_b"), ("tests/test_c.py", "test_d_*"),
                                  ("tests/test_e.py", None)]
