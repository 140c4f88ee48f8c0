"""The data files a model file names besides itself (measured flank traces).

Which files (:func:`referenced_files`), their paths resolved against the model file's
folder at loading (:func:`resolve_files`), and their content digest for the model hash
(:func:`file_digest`).
"""
from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path


def referenced_files(m) -> dict:
    """``{key path: Path}`` of the data files a model reads besides itself (measured flanks).

    In the file the paths are relative to the model file's folder; loading resolves them.
    """
    out = {}
    surface = getattr(m, "surface", None)
    for member in ("pinion", "gear"):
        wav = getattr(surface, member, None)
        meas = getattr(wav, "measured", None)
        if meas is not None:
            out[f"surface.{member}.measured.file"] = Path(meas.file)
    return out


def resolve_files(values: dict, source: str) -> dict:
    """Measured-flank file names made absolute, relative to the model file's folder."""
    base = Path(source.split(" (with overrides)")[0]).parent if source else Path(".")
    surface = values["surface"]
    for member in ("pinion", "gear"):
        wav = getattr(surface, member)
        if wav.measured is not None:
            path = str((base / wav.measured.file).resolve())
            wav = dataclasses.replace(wav, measured=dataclasses.replace(wav.measured, file=path))
            surface = dataclasses.replace(surface, **{member: wav})
    values["surface"] = surface
    return values


def file_digest(path: Path) -> str:
    """SHA-256 (hex) of a file's content, ``"missing"`` when it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return "missing"
