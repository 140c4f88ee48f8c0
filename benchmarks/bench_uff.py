"""UFF 58 writing: harness.nvh_files' chunked writer against one pyuff ``write_sets`` call.

    python benchmarks/bench_uff.py [N_SETS]

pyuff re-reads the whole file after every data set (``UFF.refresh``), so one call over n
sets costs O(n^2); the run-up's ``spectra.uff`` has ~7000 (one per 0.1 s segment and
channel, 1024 points). Both write the same N_SETS (default 1000) spectra of 1024 points;
the files are compared byte for byte; the ratio is of this run.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from harness import nvh_files as nf  # noqa: E402
from harness.runup import CHANNELS  # noqa: E402


def main(n: int = 1000) -> None:
    import pyuff

    rng = np.random.default_rng(0)
    f = np.arange(1024) * 10.0
    sets = [nf._uff_set(f, rng.uniform(0, 1, f.size), f"spectrum {k}", CHANNELS[k % 12], 1 + k % 4, 1 + k % 3,
                        {"model": "bench", "date": "2026-12-15"}, True, nf.FREQUENCY, "Hz") for k in range(n)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        nf._write(Path(tmp) / "chunked.uff", sets)
        t_chunked = time.perf_counter() - t0
        t0 = time.perf_counter()
        pyuff.UFF(str(Path(tmp) / "one_call.uff")).write_sets(sets, mode="add")
        t_one = time.perf_counter() - t0
        same = (Path(tmp) / "chunked.uff").read_bytes() == (Path(tmp) / "one_call.uff").read_bytes()
        size = (Path(tmp) / "chunked.uff").stat().st_size / 1e6
    print(f"{n} sets x 1024 points ({size:.1f} MB): chunked ({nf.WRITE_CHUNK} per pyuff call) {t_chunked:.2f} s, "
          f"one pyuff call {t_one:.2f} s, ratio {t_one / t_chunked:.1f}; same bytes: {same}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
