"""Key-by-key validation and SI conversion of a model file's tables into frozen dataclasses.

:func:`build_table` checks one TOML table against its :class:`~.keys.Table` (unknown and
missing keys, types, bounds), scales each value to SI and returns a frozen dataclass per
table. Every defect raises one :class:`ModelError` whose message names the file and the
key path, e.g. ``models/x.toml: [pair].helix_angle_deg: must be < 90, got 95``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from reducer_fmu.model.keys import REQUIRED, SCHEMA, Key, Table


class ModelError(ValueError):
    """A model file is malformed; the message names the file and the key."""


_CLASSES: dict[str, type] = {}


def _class_for(table: Table) -> type:
    if table.cls_name not in _CLASSES:
        fields = ([(k.attr, Any) for k in table.keys] + [(n, Any) for n, _ in table.subtables]
                  + [(n, Any) for n, _ in table.arrays] + [(n, Any, None) for n in table.deferred])
        _CLASSES[table.cls_name] = dataclasses.make_dataclass(
            table.cls_name, fields, frozen=True,
            namespace={"__doc__": f"SI values of a model-file table ({table.cls_name})."})
    return _CLASSES[table.cls_name]


def type_name(v: Any) -> str:
    """TOML's name of the type of ``v``, for the error messages."""
    return {bool: "boolean", int: "integer", float: "float", str: "string",
            list: "array", dict: "table"}.get(type(v), type(v).__name__)


def _check_bounds(key: Key, v: float, where: Callable[[str], ModelError]) -> None:
    if not math.isfinite(v):
        raise where(f"must be finite, got {v}")
    if key.gt is not None and not v > key.gt:
        raise where(f"must be > {key.gt:g}, got {v:g}")
    if key.ge is not None and not v >= key.ge:
        raise where(f"must be >= {key.ge:g}, got {v:g}")
    if key.lt is not None and not v < key.lt:
        raise where(f"must be < {key.lt:g}, got {v:g}")
    if key.le is not None and not v <= key.le:
        raise where(f"must be <= {key.le:g}, got {v:g}")


def _convert(key: Key, v: Any, where: Callable[[str], ModelError]) -> Any:
    if key.kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise where(f"must be an integer, got {type_name(v)} {v!r}")
        _check_bounds(key, v, where)
        return int(v)
    if key.kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise where(f"must be a number, got {type_name(v)} {v!r}")
        _check_bounds(key, float(v), where)
        return float(v) * key.scale
    if key.kind == "bool":
        if not isinstance(v, bool):
            raise where(f"must be true or false, got {type_name(v)} {v!r}")
        return v
    if key.kind in ("str", "choice"):
        if not isinstance(v, str):
            raise where(f"must be a string, got {type_name(v)} {v!r}")
        if key.kind == "choice" and v not in key.choices:
            raise where(f"must be one of {', '.join(key.choices)}; got {v!r}")
        return v
    if key.kind == "float_list":
        if not isinstance(v, list) or not v:
            raise where(f"must be a non-empty array of numbers, got {type_name(v)} {v!r}")
        if key.length is not None and len(v) != key.length:
            raise where(f"must have {key.length} values, got {len(v)}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise where(f"item {i} must be a number, got {type_name(x)} {x!r}")
            _check_bounds(key, float(x), lambda m, i=i: where(f"item {i} {m}"))
            out.append(float(x) * key.scale)
        return tuple(out)
    raise AssertionError(key.kind)


def build_table(table: Table, data: Any, path: str, src: str) -> Any:
    """The SI dataclass of TOML table ``data`` at key path ``path`` of file ``src``.

    For the top-level :data:`~.keys.SCHEMA` the dict of its values (the caller adds what
    :class:`~reducer_fmu.model.schema.Model` needs besides). Raises :class:`ModelError`.
    """
    label = f"[{path}]" if path else "top level"
    if not isinstance(data, dict):
        raise ModelError(f"{src}: {label}: must be a table, got {type_name(data)}")
    known = ({k.name for k in table.keys} | {n for n, _ in table.subtables} | {n for n, _ in table.arrays}
             | set(table.deferred))
    for name in data:
        if name not in known:
            hint = ", ".join(sorted(known))
            raise ModelError(f"{src}: {label}.{name}: unknown key (allowed here: {hint})")
    values: dict[str, Any] = {}
    for key in table.keys:
        where = (lambda m, key=key: ModelError(f"{src}: {label}.{key.name}: {m}"))
        if key.name not in data:
            if key.default is REQUIRED:
                raise ModelError(f"{src}: {label}.{key.name}: missing key")
            values[key.attr] = None if key.default is None else _convert(key, key.default, where)
            continue
        values[key.attr] = _convert(key, data[key.name], where)
    for name, sub in table.subtables:
        sub_path = f"{path}.{name}" if path else name
        if name not in data:
            if sub.array:
                values[name] = ()
                continue
            if sub.optional:
                values[name] = None
                continue
            raise ModelError(f"{src}: [{sub_path}]: missing table")
        if sub.array:
            items = data[name]
            if not isinstance(items, list):
                raise ModelError(f"{src}: [[{sub_path}]]: must be an array of tables, got {type_name(items)}")
            values[name] = tuple(build_table(sub, item, f"{sub_path}[{i}]", src) for i, item in enumerate(items))
            continue
        values[name] = build_table(sub, data[name], sub_path, src)
    for name, sub in table.arrays:
        sub_path = f"{path}.{name}" if path else name
        items = data.get(name, [])
        if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
            raise ModelError(f"{src}: [[{sub_path}]]: must be an array of tables, got {type_name(items)}")
        values[name] = tuple(build_table(sub, item, f"{sub_path}.{i}", src) for i, item in enumerate(items))
    for name in table.deferred:
        values[name] = None
    if table is SCHEMA:
        return values
    return _class_for(table)(**values)
