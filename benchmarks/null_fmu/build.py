"""Build the null reducer FMU (see null_reducer_slave.py): ``python benchmarks/null_fmu/build.py [OUT_DIR]``."""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "null_reducer_slave.py"


def build_null_fmu(out_dir) -> Path:
    """Build ``NullReducerSlave.fmu`` into ``out_dir`` (created if missing); return its path.

    The build imports ``reducer_fmu.fmu.description`` (for the model description only);
    the FMU itself needs nothing but numpy and pythonfmu's bundled runtime.
    """
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return Path(FmuBuilder.build_FMU(SCRIPT, dest=out_dir))


if __name__ == "__main__":
    print(build_null_fmu(sys.argv[1] if len(sys.argv) > 1 else "dist"))
