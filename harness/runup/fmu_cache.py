"""The FMU cache: one FMU of each kind built per model content and code, under build/fmu-cache."""
from __future__ import annotations

import sys
from pathlib import Path

from reducer_fmu.model.schema import load_model

from .ramp import OptionError

CACHE_DIR = Path("build") / "fmu-cache"
FMU_KINDS = ("python", "native")


def cached_fmu(model_path, cache_dir: Path = CACHE_DIR, quiet: bool = False, kind: str = "python") -> Path:
    """Build the FMU of ``kind`` (:data:`FMU_KINDS`) for ``model_path`` once per model content and code.

    Cache key: the kind, the model hash, the package layout (:data:`reducer_fmu.LAYOUT_VERSION`)
    and the digest of the ``reducer_fmu`` sources, so a code change rebuilds instead of serving a
    stale FMU.
    """
    from reducer_fmu import LAYOUT_VERSION
    from reducer_fmu.fmu.build import PACKAGE_DIR, build_fmu
    from reducer_fmu.fmu.bundle import package_digest
    from reducer_fmu.fmu.native_build import build_native_fmu

    if kind not in FMU_KINDS:
        raise OptionError(f"--fmu-kind must be one of {FMU_KINDS}, got {kind!r}")
    model = load_model(model_path)
    suffix = "" if kind == "python" else f"-{kind}"
    target = Path(cache_dir) / f"{model.hash}-L{LAYOUT_VERSION}-{package_digest(PACKAGE_DIR)}{suffix}"
    fmu = next(target.glob("*.fmu"), None) if target.exists() else None
    if fmu is not None:
        return fmu
    if not quiet:
        print(f"building the {kind} FMU for {model_path} (model hash {model.hash}) ...", file=sys.stderr)
    return Path((build_native_fmu if kind == "native" else build_fmu)(model_path, target))
