"""What a pythonfmu slave instance sets up at initialisation: its model, excitation tables, modal model.

At ``exit_initialization_mode`` the changed parameters become file-unit overrides of the
bundled model (:func:`parameter_overrides`); the excitation tables are the bundled ones
when the overridden model's excitation inputs hash like the bundled model's, else
recomputed on the whole grid or, with ``operating_point_tables``, only at the columns the
inputs at that moment interpolate from (:func:`excitation_tables`); the structure and
the modal model come from the process caches of :mod:`reducer_fmu.fmu.bundle`
(:func:`dynamic_model`).
"""
from __future__ import annotations

import math
import time

import numpy as np

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.fmu import bundle as fmu_bundle
from reducer_fmu.fmu import variables as iface

UNCHANGED_RTOL = 1e-12
OPERATING_POINT_TABLES = iface.OPERATING_POINT_TABLES


def parameter_overrides(slave, parameters, defaults: dict) -> tuple[dict, list]:
    """``(overrides, changed)`` of the parameters' values on ``slave`` against their ``defaults``.

    ``overrides``: ``{"table.key": value in file units}`` of the bundled model for the
    changed parameters (within :data:`UNCHANGED_RTOL` relative of the default is
    unchanged, so a start value that went through XML does not count); ``changed``:
    ``"name=value"`` of each. Raises ValueError for a value that is not finite.
    """
    overrides, changed = {}, []
    for p in parameters:
        value = getattr(slave, p.name)
        if p.integer or p.boolean:
            value = type(defaults[p.name])(value)
        elif not math.isfinite(value):
            raise ValueError(f"parameter {p.name} is not finite ({value})")
        if p.key is None:
            continue
        default = defaults[p.name]
        same = value == default if p.integer else abs(value - default) <= UNCHANGED_RTOL * abs(default)
        if not same:
            overrides[p.key] = iface.file_value(p, value)
            changed.append(f"{p.name}={iface.plain(value) if not p.integer else value}")
    return overrides, changed


def excitation_tables(m, base, resources, changed: list, operating_point: bool, torque0: float,
                      speed0: float, log):
    """``(tables, tables key, bracket)`` of model ``m`` for an FMU whose bundled model is ``base``.

    The bundled tables when ``m``'s excitation inputs hash like ``base``'s, else tables
    recomputed (process cache) on the whole grid or, with ``operating_point``, at the
    inputs ``torque0`` (N.m), ``speed0`` (rad/s); ``bracket`` is then (torque lo, hi, speed
    lo, hi) of the columns computed, else None. Says which through ``log(message)``.
    """
    bundled = fmu_bundle.bundled_tables(resources)
    reuse = (fmu_bundle.excitation_key(m) == fmu_bundle.excitation_key(base)
             and str(bundled["model_hash"]) == base.hash)
    if reuse and "misalignment_um" in bundled and fmu_bundle.static_key(m) != fmu_bundle.static_key(base):
        # the tables carry the structure's static gear tilt: a structural change (mounts, housing E,
        # bearings) that moves it changes them too; damping, which the static solve does not read
        # (static_key), keeps them without the solves (~1.5 CPU-s per flank)
        from reducer_fmu.structure.loaded_tables import mesh_misalignment_um

        st = _cached_structure(m)
        for key, flank in (("misalignment_um", "drive"), ("coast_misalignment_um", "coast")):
            if reuse and key in bundled:
                now = mesh_misalignment_um(m, bundled["torque"], st, flank=flank)
                reuse = now is not None and bool(np.allclose(now, np.asarray(bundled[key]), rtol=1e-12, atol=0.0))
    bracket = None
    if reuse:
        tables, tables_key = bundled, "bundled"
        log(f"excitation tables: bundled (model {base.hash})"
            + (f"; changed parameters {', '.join(changed)} do not enter the excitation" if changed else ""))
    else:
        # imported here: the preprocessor's imports cost ~0.7 s, needed only to recompute
        from reducer_fmu.structure import loaded_tables as excitation  # at the model's own misalignment

        t0 = time.perf_counter()
        if operating_point:
            if not (math.isfinite(speed0) and math.isfinite(torque0)):
                raise ValueError(f"{OPERATING_POINT_TABLES}: the inputs at initialisation are not finite")
            tables_key = f"{fmu_bundle.excitation_key(m)}@{torque0!r},{speed0!r}"
            tables, hit = fmu_bundle.TABLES.get_or(tables_key, lambda: excitation.build_tables_at(
                m, torque0, speed0, structure=_cached_structure(m), **_misalignments(m, base, bundled)))
            c = tables["computed"]
            tq, sp = np.asarray(tables["torque"])[c.any(axis=1)], np.asarray(tables["speed"])[c.any(axis=0)]
            bracket = (float(tq.min()), float(tq.max()), float(sp.min()), float(sp.max()))
            scope = (f"at the operating point {iface.plain(torque0)} N.m, {iface.plain(speed0)} rad/s "
                     f"({int(c.sum())} column(s))")
        else:
            tables_key = fmu_bundle.excitation_key(m)
            tables, hit = fmu_bundle.TABLES.get_or(tables_key, lambda: excitation.build_tables(
                m, structure=_cached_structure(m), **_misalignments(m, base, bundled)))
            scope = "on the whole grid"
        log(f"excitation tables: {'recomputed earlier in this process' if hit else 'recomputed'} {scope} "
            f"for {', '.join(changed) or 'the model'} (model {m.hash}, bundled tables are for "
            f"{bundled['model_hash']}) in {time.perf_counter() - t0:.2f} s")
    return tables, tables_key, bracket


def _misalignments(m, base, bundled) -> dict:
    """Both flanks' mesh misalignment (um per table torque) of ``m``'s structure, as the keyword
    arguments of the table builds: the ``bundled`` tables' when the structure's static solve is the
    bundled model's ``base``'s (:func:`reducer_fmu.fmu.bundle.static_key`: e.g. only the damping
    changed; ``bundled`` None: no such tables), else its static solve, once per static model and
    flank in the process.

    They depend on the structure and the torques only, not on the surface errors (a DOE run's
    factors), and each static solve (nonlinear bearings at every table torque) cost ~5 - 30 s per run before.
    """
    from reducer_fmu.structure.loaded_tables import mesh_misalignment_um

    key = fmu_bundle.static_key(m)  # the static solve does not read the damping
    same = (bundled is not None and key == fmu_bundle.static_key(base)
            and np.array_equal(np.asarray(bundled["torque"]), np.asarray(m.tables.torque, dtype=float)))
    out = {}
    for name, flank in (("misalignment_um", "drive"), ("coast_misalignment_um", "coast")):
        if same and name in bundled:
            out[name] = np.asarray(bundled[name], dtype=float)
        else:
            out[name], _ = fmu_bundle.MISALIGNMENTS.get_or(
                (key, tuple(m.tables.torque), flank),
                lambda flank=flank: mesh_misalignment_um(m, None, _cached_structure(m), flank=flank))
    return out


def _structure(m):
    from threadpoolctl import threadpool_limits

    from reducer_fmu.structure.assembly import build_structure

    with threadpool_limits(limits=1, user_api="blas"):  # as dynamics.build_dynamic_model: bit-stable
        return build_structure(m)


def _cached_structure(m):
    """The structure of ``m``, assembled once per structural model in the process."""
    return fmu_bundle.STRUCTURES.get_or(fmu_bundle.structure_key(m), lambda: _structure(m))[0]


def model_key(m, tables_key: str, cutoff: float, gain: float, channels: tuple, mesh_model: str) -> tuple:
    """The key of a DynamicModel in the process cache (:data:`reducer_fmu.fmu.bundle.MODELS`)."""
    return m.hash, tables_key, repr(cutoff), repr(gain), tuple(channels), mesh_model


def default_model_args(base) -> tuple:
    """``(cut-off, gain, channels, mesh model)`` of the slave's parameters at their start values."""
    defaults = {p.name: iface.parameter_default(p, base) for p in iface.parameters_for(base)}
    channels = tuple(c for c in dynamics.mesh_forces.CHANNELS if defaults[f"channel_{c}"])
    return (float(defaults["cutoff_frequency"]), float(defaults["excitation_gain"]), channels,
            "nonlinear" if defaults["nonlinear_mesh"] else "linear")


def structure_and_modes(m) -> tuple:
    """``(structure, modes)`` of ``m`` as :func:`dynamic_model` computes them."""
    from reducer_fmu.dynamics.modal_model import structure_modes

    structure = _structure(m)
    return structure, structure_modes(structure)


def build_model(m, tables, cutoff: float, gain: float, channels: tuple, mesh_model: str, structure, modes):
    """The DynamicModel as the slave builds it (the FMU build bundles the default parameters' one)."""
    return dynamics.build_dynamic_model(m, tables, cutoff, gain, structure, channels=channels,
                                        mesh_model=mesh_model, modes=modes)


def dynamic_model(m, tables, tables_key: str, cutoff: float, gain: float, channels: tuple, mesh_model: str,
                  resources=None, log=None):
    """The DynamicModel of ``m`` on ``tables`` (cut-off in Hz, excitation gain, channels, mesh model).

    The one the FMU extracted around ``resources`` bundles when it is for these arguments (the
    default parameters: :func:`reducer_fmu.fmu.bundle.bundled_modal_model`; ``log(message)`` says
    whether); else built here. Its structure and its modes are computed once per structural model
    in the process (surface errors do not enter them), the modal model once per model, tables,
    cut-off, gain, channels and mesh model (:mod:`reducer_fmu.fmu.bundle`'s caches).
    """
    from reducer_fmu.dynamics.modal_model import structure_modes

    key = model_key(m, tables_key, cutoff, gain, channels, mesh_model)
    if key not in fmu_bundle.MODELS and resources is not None:
        dm, why = (fmu_bundle.bundled_modal_model(resources, key) if tables_key == "bundled"
                   else (None, "the tables were recomputed"))
        if log is not None:
            log("modal model: bundled" if dm is not None else f"modal model: built in this process ({why})")
        if dm is not None:
            return fmu_bundle.MODELS.get_or(key, lambda: dm)[0]

    def make():
        structure = _cached_structure(m)
        # the modes, once per structural model: a DOE run's surface errors do not enter them (~1.7 s per run before)
        modes, _ = fmu_bundle.MODES.get_or(fmu_bundle.structure_key(m), lambda: structure_modes(structure))
        return build_model(m, tables, cutoff, gain, channels, mesh_model, structure, modes)

    return fmu_bundle.MODELS.get_or(key, make)[0]
