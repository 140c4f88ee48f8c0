"""FMU state of the pythonfmu slave: capture, check and (de)serialise, never pickle.

Complete: the dynamics state ``[phi, t, eta, eta']``, the last outputs, the input values,
the status counters (``status``, ``refused_steps``) and a configuration key (module,
model hash, cut-off, gain) that a restoring instance must match. Serialised with
``numpy.savez`` plus a schema string and read with ``allow_pickle=False``; anything
else becomes a "refused" state that says why, so a bad blob never raises in a callback.
"""
from __future__ import annotations

from io import BytesIO

import numpy as np

STATE_SCHEMA = "EVReducer FMU state v2"
STATE_KEYS = ("schema", "config", "x", "y", "inputs", "counters")
_VECTORS = ("x", "y", "inputs", "counters")


def refused(reason: str) -> dict:
    return {"schema": STATE_SCHEMA, "refused": reason}


def check_state(state, config, x_shape, y_shape) -> str | None:
    """Why ``state`` cannot be restored into an instance of ``config`` (None: it can)."""
    if not isinstance(state, dict) or state.get("schema") != STATE_SCHEMA:
        return "not an EVReducer state"
    if "refused" in state:
        return str(state["refused"])
    if set(state) != set(STATE_KEYS):
        return f"fields {sorted(state)}, expected {sorted(STATE_KEYS)}"
    if config is None:
        return "this instance is not initialised (set the same parameters and initialise it first)"
    if state["config"] != config:
        return (f"the state is for configuration {state['config']!r}, this instance is "
                f"{config!r} (module|model hash|cut-off|gain|channels)")
    for k, shape in {"x": x_shape, "y": y_shape, "inputs": (2,), "counters": (2,)}.items():
        a = state[k]
        if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != shape:
            return f"state field {k!r}: expected float64 {shape}"
    if not np.all(np.isfinite(state["x"])):
        return "the dynamics state is not finite"
    return None


def to_bytes(state) -> bytes:
    buf = BytesIO()
    if "refused" in state:
        np.savez(buf, schema=np.str_(state["schema"]), refused=np.str_(state["refused"]))
    else:
        np.savez(buf, schema=np.str_(state["schema"]), config=np.str_(state["config"]),
                 **{k: state[k] for k in _VECTORS})
    return buf.getvalue()


def from_bytes(data: bytes, model_identifier: str = "EVReducer") -> dict:
    """The state in ``data``, or a "refused" state saying why not (never raises)."""
    try:
        with np.load(BytesIO(bytes(data)), allow_pickle=False) as z:
            fields = set(z.files)
            if fields == {"schema", "refused"}:
                keys = ("schema", "refused")
            elif fields == set(STATE_KEYS):
                keys = STATE_KEYS
            else:
                raise ValueError(f"fields {sorted(fields)}")
            state = {k: z[k] for k in keys}
        for k in ("schema", "config", "refused"):
            if k in state:
                if state[k].dtype.kind != "U" or state[k].shape != ():
                    raise ValueError(f"field {k!r} is not a string")
                state[k] = str(state[k])
        if state["schema"] != STATE_SCHEMA:
            raise ValueError(f"schema {state['schema']!r}")
        for k in _VECTORS:
            if k in state and (state[k].dtype != np.float64 or state[k].ndim != 1):
                raise ValueError(f"field {k!r} is not a float64 vector")
    except Exception as exc:  # noqa: BLE001 - garbage in any form is refused the same way
        return refused(f"not a serialised {model_identifier} state ({type(exc).__name__}: {exc})")
    return state
