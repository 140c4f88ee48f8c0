"""Regenerate every number table of README.md and docs/*.md in place, or check that they are current.

Run from the repository root:

    python scripts/refresh_docs.py                   # rerun every block (slow ones: minutes each) and rewrite
    python scripts/refresh_docs.py --cheap           # rerun the cheap blocks only (seconds) and rewrite those
    python scripts/refresh_docs.py --check --cheap   # rewrite nothing; exit 1 if a cheap block would change
    python scripts/refresh_docs.py --check           # the same over every block (reruns the slow commands)
    python scripts/refresh_docs.py --reuse ...       # slow blocks: use the runs kept in build/docs-runs
    python scripts/refresh_docs.py --kept-only       # the same, and run nothing: blocks without a kept run stay
    python scripts/refresh_docs.py docs/excitation.md   # only these files

Each table sits between cog markers (cogapp) whose generator code calls a function of
``scripts/doc_tables/`` through ``cheap("name", ...)`` or ``slow("name", ...)``; the
generated text begins with the command that made it. With ``--cheap`` a slow block gives back
its previous text. ``--check`` names each block that differs (file, line, name, cost) with a
diff, and exits 1; a generator that fails exits 2. Slow blocks that report timings differ
from run to run by nature: check them after a refresh, not against one.
"""
from __future__ import annotations

import argparse
import difflib
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

# The cheap blocks run in this process: one BLAS thread makes them as fast on a shared
# machine and their last digits the same on any; slow commands get the caller's environment.
CALLER_ENV = dict(os.environ)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if str(ROOT) not in sys.path:
    sys.path.insert(1, str(ROOT))

import doc_tables  # noqa: E402

BEGIN, END_SPEC, END = "[[[cog", "]]]", "[[[end]]]"
NAME = re.compile(r"\b(cheap|slow)\(\s*[\"']([^\"']+)[\"']")


def default_files() -> list[Path]:
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


@dataclass
class Block:
    line: int  # 1-based line of the begin marker
    name: str
    cost: str
    output: str
    end: int = 0  # 1-based line of the end marker


def blocks(text: str) -> list[Block]:
    """The cog blocks of a file: where each begins, its name and cost, its generated text."""
    out, lines, i = [], text.splitlines(keepends=True), 0
    while i < len(lines):
        if BEGIN not in lines[i]:
            i += 1
            continue
        start, code = i, []
        while END_SPEC not in lines[i].split(BEGIN, 1)[-1]:
            code.append(lines[i])
            i += 1
        code.append(lines[i])
        i += 1
        body = []
        while i < len(lines) and END not in lines[i]:
            body.append(lines[i])
            i += 1
        m = NAME.search("".join(code))
        out.append(Block(start + 1, m.group(2) if m else "?", m.group(1) if m else "?", "".join(body), i + 1))
        i += 1
    return out


def process(path: Path, text: str) -> str:
    """The file with every block regenerated (cog in this process)."""
    try:
        from cogapp import Cog
    except ImportError:
        raise SystemExit("refresh_docs: needs cogapp (pip install cogapp, or pip install \".[test]\")")
    cog = Cog()
    cog.options.include_path = [str(HERE)]
    return cog.process_string(text, fname=str(path))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path, help="markdown files (default README.md and docs/*.md)")
    ap.add_argument("--check", action="store_true", help="rewrite nothing; exit 1 if a block would change")
    ap.add_argument("--cheap", action="store_true", help="evaluate the cheap blocks only (slow ones unchanged)")
    ap.add_argument("--reuse", action="store_true",
                    help="slow blocks: read the kept runs in build/docs-runs instead of running the commands again")
    ap.add_argument("--kept-only", action="store_true",
                    help="with --reuse: slow blocks without a kept run stay as they are (nothing is run)")
    ap.add_argument("-v", "--verbose", action="store_true", help="say which command runs")
    a = ap.parse_args(argv)
    doc_tables.SETTINGS.env = CALLER_ENV
    doc_tables.SETTINGS.cheap_only = a.cheap
    doc_tables.SETTINGS.reuse = a.reuse or a.kept_only
    doc_tables.SETTINGS.kept_only = a.kept_only
    doc_tables.SETTINGS.verbose = a.verbose
    files = [f.resolve() for f in a.files] or default_files()
    stale, failed = [], False
    for path in files:
        text = path.read_text()
        if BEGIN not in text:
            continue
        shown = os.path.relpath(path) if path.is_relative_to(Path.cwd()) else str(path)
        try:
            new = process(path, text)
        except Exception as exc:  # a generator failed: name the block
            lines = [int(n) for n in re.findall(r"<cog [^>]*:(\d+)>", str(exc))]
            lines += [int(n) for n in re.findall(r'File "' + re.escape(str(path)) + r'", line (\d+)', str(exc))]
            where = next((b for b in blocks(text) for n in lines if b.line <= n <= b.end), None)
            what = f"block '{where.name}' ({where.cost}, line {where.line})" if where else "a block"
            print(f"{shown}: {what} failed:\n{exc}", file=sys.stderr)
            failed = True
            continue
        old_b, new_b = blocks(text), blocks(new)
        changed = [(o, n) for o, n in zip(old_b, new_b) if o.output != n.output]
        for o, n in changed:
            stale.append((shown, o))
            verb = "differs" if a.check else "rewritten"
            print(f"{shown}:{o.line}: block '{o.name}' ({o.cost}) {verb}")
            if a.check:
                diff = difflib.unified_diff(o.output.splitlines(), n.output.splitlines(), "in the file",
                                            "regenerated", lineterm="", n=0)
                for k, ln in enumerate(diff):
                    if k >= 24:
                        print("    ...")
                        break
                    print("    " + ln)
        if changed and not a.check:
            path.write_text(new)
    if failed:
        return 2
    if a.check and stale:
        print(f"{len(stale)} block(s) out of date: run python scripts/refresh_docs.py"
              + (" --cheap" if a.cheap else ""), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
