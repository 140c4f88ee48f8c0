"""Model files: load a reducer description from TOML, validate it, convert to SI.

A model file (``models/*.toml``) labels its units in the key names (``_mm``,
``_um``, ``_deg``, ``_rpm``, ``_nm``); everything returned by :func:`load_model`
is SI (m, rad, rad/s, N.m, Pa, Pa.s). Which keys exist, their unit, type and bounds:
:mod:`.keys`; the key-by-key conversion: :mod:`.conversion`; the cross-key checks:
:mod:`.consistency`.

Every defect of a model file raises one :class:`ModelError` whose message names
the file and the key path, e.g. ``models/x.toml: [pair].helix_angle_deg: must be
< 90, got 95``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reducer_fmu.model.consistency import check_consistency
from reducer_fmu.model.conversion import ModelError, build_table, type_name
from reducer_fmu.model.data_files import file_digest, referenced_files, resolve_files
from reducer_fmu.model.keys import SCHEMA

DEFAULT_MODEL = "models/ev_reducer.toml"  # the model every job defaults to, relative to the repository root


@dataclass(frozen=True)
class Model:
    """A validated reducer model in SI units.

    Attributes mirror the TOML tables (``pair``, ``material``, ``lubricant``,
    ``surface``, ``friction``, ``operating``, ``numerics``, ``tables`` and the optional
    structural-model tables ``structure``, ``shafts``, ``gear_blanks``, ``bearings``,
    ``housing``, ``mounts``, ``damping``, ``calibration``, ``driveline``, ``configuration``, ``differential``, None when absent,
    and ``sensors``, a tuple, empty when absent);
    ``source`` is the file it came from and ``raw`` the parsed TOML (file units).
    """

    meta: Any
    pair: Any
    material: Any
    lubricant: Any
    surface: Any
    friction: Any
    operating: Any
    numerics: Any
    tables: Any
    # structural model (method.md section 7); None when the file has no such table
    structure: Any = None
    shafts: Any = None
    gear_blanks: Any = None
    bearings: Any = None
    housing: Any = None
    mounts: Any = None
    damping: Any = None
    calibration: Any = None
    driveline: Any = None
    configuration: Any = None  # [configuration] kind (issue 20); None: the rigid-differential vehicle
    differential: Any = None  # [differential]: the vehicle's differential on its carrier bearings
    sensors: tuple = ()
    # dynamic model (DYNAMICS_TABLES); None when absent
    channels: Any = None
    mesh: Any = None
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def mesh_model(self) -> str:
        """The file's ``[mesh] model``, "linear" without the table: the mesh model an FMU built from
        this model starts with (its ``nonlinear_mesh`` parameter)."""
        return self.mesh.model if self.mesh is not None else "linear"

    @property
    def hash(self) -> str:
        """SHA-256 (16 hex digits) of the model content, independent of comments and order.

        Files the model reads (measured flanks) enter by their content, so editing such a
        file changes the hash as editing the model would.
        """
        files = referenced_files(self)
        if not files:
            return model_hash(self.raw)
        return model_hash({"model": self.raw, "files": {k: file_digest(p) for k, p in files.items()}})


def model_hash(raw: dict) -> str:
    """SHA-256 (16 hex digits) of a parsed model file (or any JSON-able dict), independent of key order."""
    blob = json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _coast_surface(data: dict, drive, src: str):
    """The coast flank's surface errors: ``[surface.coast]`` over the drive flank's ``[surface]``.

    ``[surface.coast]`` mirrors ``[surface]`` (``ra_um``, ``[surface.coast.pinion]``,
    ``[surface.coast.gear]`` with their ``waviness_*`` keys and
    ``[[surface.coast.<member>.components]]``); every key left out takes the drive flank's
    value (a components list given there replaces the drive's list). The result is
    validated like ``[surface]`` itself, so a wrong key names ``[surface.coast...]`` and
    the file. The waviness lives in the coast flank's own coordinates, the mirror images of
    the drive flank's (docs/excitation.md, "Coast flank"); a drive-flank measurement
    (``measured``) is inherited as such (its fit or map, mirrored); measured traces of the
    coast flank itself are not read yet, so ``[surface.coast.<member>.measured]`` is refused.
    Returns a ``Surface`` whose own ``coast`` is None, or None without ``[surface.coast]``: the
    coast flank then carries the drive flank's errors (:func:`coast_surface`), also after
    ``dataclasses.replace`` of the drive's.
    """
    surface = data.get("surface", {})
    coast = surface.get("coast")
    if coast is None:
        return None
    if not isinstance(coast, dict):
        raise ModelError(f"{src}: [surface.coast]: must be a table, got {type_name(coast)}")
    if "coast" in coast:
        raise ModelError(f"{src}: [surface.coast].coast: unknown key (a coast flank has no coast flank)")
    merged = {k: v for k, v in surface.items() if k != "coast"}
    for name, value in coast.items():
        if name in ("pinion", "gear") and isinstance(value, dict):
            if "measured" in value:
                raise ModelError(f"{src}: [surface.coast.{name}].measured: measured traces of the coast flank "
                                 f"are not supported yet (the coast flank inherits the drive flank's "
                                 f"[surface.{name}.measured] when this is left out)")
            own = {k: v for k, v in surface[name].items() if k != "measured"}
            merged[name] = {**own, **value}
        else:
            merged[name] = value
    out = build_table(dict(SCHEMA.subtables)["surface"], merged, "surface.coast", src)
    for name in ("pinion", "gear"):  # the drive's measurement, its file path already resolved
        out = dataclasses.replace(out, **{name: dataclasses.replace(getattr(out, name),
                                                                    measured=getattr(drive, name).measured)})
    return out


def coast_surface(surface):
    """The coast flank's surface errors of a model's ``surface``: ``surface.coast``, or the
    drive flank's own when the model has no ``[surface.coast]``."""
    return getattr(surface, "coast", None) or surface


def parse_model(data: dict, source: str = "<model>") -> Model:
    """Validate parsed TOML ``data`` (file units) and return the SI :class:`Model`.

    ``model.surface.coast`` holds the coast flank's surface errors when the file has a
    ``[surface.coast]`` (None otherwise: the drive flank's apply; :func:`coast_surface`).
    """
    values = resolve_files(build_table(SCHEMA, data, "", source), source)
    values["surface"] = dataclasses.replace(values["surface"],
                                            coast=_coast_surface(data, values["surface"], source))
    m = Model(**values, source=source, raw=data)
    check_consistency(m, source)
    return m


def load_model(path: str | Path) -> Model:
    """Read and validate a model file; raise :class:`ModelError` naming file and key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML: {exc}") from None
    return parse_model(data, str(path))


def with_overrides(m: Model, **file_values: Any) -> Model:
    """A copy of ``m`` with keys replaced, given as ``"table.sub.key"=value`` in file units.

    Goes through the same validation as a file, so an override that is out of
    bounds raises the same error a file would.
    """
    raw = json.loads(json.dumps(m.raw))
    for dotted, v in file_values.items():
        *tables, key = dotted.split(".")
        node = raw
        for t in tables:
            if isinstance(node, list):  # an array of tables, addressed by its 0-based index
                try:
                    node = node[int(t)]
                except (ValueError, IndexError):
                    raise ModelError(f"{m.source}: override {dotted!r}: no item {t!r} "
                                     f"(the array has {len(node)})") from None
            else:
                node = node.setdefault(t, {})
        node[key] = v
    return parse_model(raw, m.source + " (with overrides)")