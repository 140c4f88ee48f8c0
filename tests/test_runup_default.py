"""The default main job as a user runs it (``reducer runup MODEL --out DIR``): its order-23 peaks
against the steady state (the accuracy the default duration promises) and the file sizes
docs/usage.md states."""
import json
import re
from pathlib import Path

import pytest

from conftest import DEFAULT_MODEL

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def default_run(tmp_path_factory, repo_fmu_cache):
    """The job in the repository, whose FMU cache holds the session's FMU (conftest.repo_fmu_cache):
    the command's own entry point (harness.cli.main) in this process, which has imported what the
    job imports (a new interpreter would spend ~1.7 CPU-s importing them again)."""
    from harness.cli import main

    out = tmp_path_factory.mktemp("runup_default") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        assert main(["runup", str(DEFAULT_MODEL), "--out", str(out), "--quiet"]) == 0
    files = {f.relative_to(out).as_posix(): f.stat().st_size for f in out.rglob("*") if f.is_file()}
    return json.loads((out / "resonances.json").read_text()), files


@pytest.mark.slow
def test_every_order_23_peak_of_the_default_run_up_is_within_2_percent_of_the_steady_state(default_run):
    """The adaptive ramp (harness.runup.sweep) sweeps every resonance at the rate its reading allows; the
    promise is the mesh order's peaks at their steady-state height within 2 % (docs/method.md section 8)."""
    s, _ = default_run
    assert s["ramp"] == "adaptive" and s["rpm_from"] == 600 and s["rpm_to"] == 6000
    sec = next(x for x in s["orders"] if x["order"] == 23)
    ratios = [p["steady_state"]["ratio"] for r in sec["channels"] for p in r["peaks"]
              if p.get("steady_state") and p["steady_state"]["ratio"] is not None and not p["reading_limit"]]
    assert len(ratios) >= 30  # every channel's resonances, not a few
    assert max(abs(r - 1.0) for r in ratios) <= 0.02, sorted(ratios)[:5]


def _stated_sizes(text: str) -> dict:
    """``file -> bytes`` of the single-file rows and the total of docs/usage.md's runup-files block."""
    block = text.split('t.slow("runup-files"', 1)[1].split("[[[end]]]", 1)[0]
    sizes = {}
    for name, value in re.findall(r"^\| \**`?([^`|*]+?)`?\** \| \**([\d.]+) MB\** \|$", block, flags=re.M):
        sizes[name.strip()] = float(value) * 1e6
    return sizes


@pytest.mark.slow
def test_docs_usage_states_the_default_runs_file_sizes_within_20_percent(default_run):
    """The file table of docs/usage.md (refresh_docs.py) against the files of this run: each file of a
    megabyte or more and the total within 20 %. (Issue 24's budget: <= 50 MB; benchmarks/README.md.)"""
    _, files = default_run
    total = sum(files.values())
    assert "spectra.uff" not in files  # opt-in (--spectra)
    stated = _stated_sizes((ROOT / "docs" / "usage.md").read_text())
    assert stated["total"] == pytest.approx(total, rel=0.2)
    big = {n: b for n, b in stated.items() if n != "total" and b >= 1e6}
    assert {"runup.npz", "order_cuts.uff"} <= set(big)  # report.html links its PNGs: ~0.2 MB
    for name, b in big.items():
        assert files[name] == pytest.approx(b, rel=0.2), name
