"""What model updating identifies: groups of model-file keys that share a value, within bounds.

A :class:`Parameter` names dotted model-file keys (file units, ``"table.sub.key"`` or
``"table.key[i]"`` for item i of an array) that take one value, e.g. kxx = kyy of both
input bearings, and its physical bounds. :func:`apply_parameters` gives the model with
the values set (re-validated), :func:`parameter_values` the current ones. The bearing
stiffnesses both forms identify are :data:`BEARING_PARAMETERS`; each form's full set is
its calibration's (:mod:`.calibration`, :mod:`.reducer_calibration`).
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass

import numpy as np

from reducer_fmu.model.schema import Model, parse_model


@dataclass(frozen=True)
class Parameter:
    """One identified quantity: a group of model-file keys that share its value.

    ``keys`` are dotted paths in file units, ``"table.sub.key"`` or ``"table.key[i]"``
    for item i of an array; ``lower``/``upper`` are the bounds in the same units.
    """

    name: str
    keys: tuple[str, ...]
    lower: float
    upper: float
    unit: str = ""

    def __post_init__(self):
        if not 0.0 < self.lower < self.upper:
            raise ValueError(f"parameter {self.name}: need 0 < lower < upper, got {self.lower}, {self.upper}")


def _bearing_keys(shaft: str, keys: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"bearings.{shaft}_{side}.{k}" for side in ("left", "right") for k in keys)


# Physically plausible bounds (file units). Ball-bearing radial stiffness 1e7-5e9 N/m,
# tilting 1e3-1e7 N m/rad; axial up to the radial range.
BEARING_PARAMETERS = (  # both forms
    Parameter("input bearing radial", _bearing_keys("input", ("kxx_n_per_m", "kyy_n_per_m")), 1e7, 5e9, "N/m"),
    Parameter("output bearing radial", _bearing_keys("output", ("kxx_n_per_m", "kyy_n_per_m")), 1e7, 5e9, "N/m"),
    Parameter("input bearing axial", _bearing_keys("input", ("kzz_n_per_m",)), 1e6, 5e9, "N/m"),
    Parameter("output bearing axial", _bearing_keys("output", ("kzz_n_per_m",)), 1e6, 5e9, "N/m"),
    Parameter("input bearing tilting", _bearing_keys("input", ("k_thx_nm_per_rad", "k_thy_nm_per_rad")),
              1e3, 1e7, "N m/rad"),
    Parameter("output bearing tilting", _bearing_keys("output", ("k_thx_nm_per_rad", "k_thy_nm_per_rad")),
              1e3, 1e7, "N m/rad"),
)


# ------------------------------------------------------------------ raw-model access
_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


def _split_key(dotted: str):
    m = _INDEX.match(dotted)
    path, index = (m.group(1), int(m.group(2))) if m else (dotted, None)
    *tables, key = path.split(".")
    return tables, key, index


def get_raw(raw: dict, dotted: str) -> float:
    """Value (file units) of ``dotted`` (``"a.b.key"`` or ``"a.key[i]"``) in parsed TOML ``raw``."""
    tables, key, index = _split_key(dotted)
    node = raw
    for t in tables:
        node = node[t]
    v = node[key]
    return float(v[index] if index is not None else v)


def set_raw(raw: dict, dotted: str, value: float) -> None:
    """Set ``dotted`` in ``raw`` in place (file units)."""
    tables, key, index = _split_key(dotted)
    node = raw
    for t in tables:
        node = node[t]
    if index is None:
        node[key] = float(value)
    else:
        node[key] = list(node[key])
        node[key][index] = float(value)


def _copy_raw(raw: dict) -> dict:
    return json.loads(json.dumps(raw))


def apply_parameters(model: Model, params, values) -> Model:
    """The model with each parameter's keys set to its value (file units), re-validated."""
    raw = _copy_raw(model.raw)
    for p, v in zip(params, values):
        for k in p.keys:
            set_raw(raw, k, v)
    return parse_model(raw, model.source)


def parameter_values(model: Model, params) -> np.ndarray:
    """Current value of each parameter: the geometric mean over its keys (file units)."""
    out = []
    for p in params:
        vals = np.array([get_raw(model.raw, k) for k in p.keys])
        out.append(float(np.exp(np.mean(np.log(np.maximum(vals, 1e-300))))))
    return np.array(out)
