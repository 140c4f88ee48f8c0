"""Worker side of a DOE study: one FMU run at a constant operating point -> its metrics.

A study is a list of :class:`RunSpec`: one FMU run each, with its fixed parameters (SI),
a constant operating point and the sampling of :mod:`harness.doe.metrics`.

:func:`simulate_run` is the task a backend (:mod:`harness.doe.backends`) runs. It keeps
one FMU instance per (FMU content, thread) in a per-process cache and reuses it with
``fmi2Reset`` (pythonfmu builds a fresh slave object on reset): instantiation and the
FMU's process caches (tables, structure) are paid once per worker. The FMU file is
extracted once per process from the bytes :func:`provide_fmu` was given (a dask worker
plugin), else from ``FmuSource.path``. It drives the FMU with fmpy's low-level API (parameters and inputs set in initialisation mode, then
``doStep``/``getReal``): ``n_settle`` steps of ``settle_step_s`` with no output read,
then ``n_window`` steps of ``step_s`` recorded. It never raises for a failing run: an
fmi2Discard (bad parameter or input, see the FMU log), a non-finite output or any other
error gives a result with ``status = "failed"`` and the error text, taken from the FMU's
log.

A native FMU (``build_fmu.py --native``) holds the surface errors as build constants:
for each run whose constants differ from the last, the worker writes the extraction's
resource file for them (:func:`reducer_fmu.fmu.native_build.rewrite_resource`, whole-grid
tables, no recompiling; the structure's parts of the resource computed once per process and
structural model) and instantiates anew, since the C code reads it at
``fmi2Instantiate``. A run with the bundled model's constants (none of them among its
parameters) runs on the extracted file as it is.

For a pythonfmu FMU this module imports nothing of :mod:`reducer_fmu` (a pythonfmu slave
imports the FMU's own bundled copy of the package only if the host has not imported one already). A
spawned worker still imports the parent's main module, and ``harness.cli`` imports
:mod:`reducer_fmu.model.schema`: the FMU then runs the repository's copy; its log says which
copy and whether its digest matches the bundled one, and the study returns those
reports (study.json, and a warning from ``reducer doe`` on a mismatch).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .metrics import SamplingPlan, run_metrics

STATUS_OK = "ok"
STATUS_FAILED = "failed"


class RunFailed(RuntimeError):
    """One run failed (the message is recorded in runs.csv)."""


# ------------------------------------------------------------------ run specs
@dataclass(frozen=True)
class RunSpec:
    """One run, everything the worker needs (plain data, picklable).

    run_id : :func:`harness.doe.design.run_id` of the design point
    record : ((column, value), ...) written to runs.csv before the metrics (design inputs
        in the units of their names, operating point)
    parameters : ((FMU parameter, value), ...) set before initialisation (SI)
    motor_speed : rad/s; motor_torque : N.m (held constant)
    step_s, n_settle, n_window : the :class:`harness.doe.metrics.SamplingPlan`
    channels : FMU outputs whose metrics are computed
    settle_step_s : settling step (s; 0 = ``step_s``)
    samples_per_rev : window samples per pinion revolution (order metrics)
    orders : tracked orders (cycles per pinion revolution)
    """

    run_id: str
    record: tuple
    parameters: tuple
    motor_speed: float
    motor_torque: float
    step_s: float
    n_settle: int
    n_window: int
    channels: tuple
    settle_step_s: float = 0.0
    samples_per_rev: int = 0
    orders: tuple = ()

    def replace(self, **changes) -> "RunSpec":
        from dataclasses import replace

        return replace(self, **changes)


def build_specs(factors, points: list[dict], speed: float, torque: float, plan: SamplingPlan, channels,
                record_extra=(), orders=(), fixed_parameters=()) -> list[RunSpec]:
    """Run specs of the design ``points`` (:func:`harness.doe.design.design_points`).

    ``factors``: :class:`harness.doe.design.Factor` list; each factor value is converted
    to SI for its FMU parameter (``value * scale``). ``record_extra`` ((column, value),
    ...) is appended to every record (operating point); ``fixed_parameters`` ((FMU
    parameter, value), ...) are set in every run after the factors.
    """
    specs = []
    for pt in points:
        record = tuple((f.name, float(pt[f.name])) for f in factors) + tuple(record_extra)
        params = tuple((f.parameter, float(pt[f.name]) * f.scale) for f in factors) + tuple(fixed_parameters)
        specs.append(RunSpec(pt["run_id"], record, params, float(speed), float(torque), plan.step_s,
                             plan.n_settle, plan.n_window, tuple(channels), plan.settle_step_s,
                             plan.samples_per_rev, tuple(float(o) for o in orders)))
    return specs


# ------------------------------------------------------------------ FMU on the worker
@dataclass(frozen=True)
class FmuSource:
    """An FMU file and the SHA-256 of its bytes (the key of the workers' caches)."""

    path: str
    sha256: str

    @classmethod
    def of(cls, path) -> "FmuSource":
        import hashlib

        data = Path(path).read_bytes()
        return cls(str(Path(path).resolve()), hashlib.sha256(data).hexdigest())


_LOCK = threading.Lock()
_FILES: dict[str, tuple[str, str]] = {}  # sha256 -> (fmu file, extracted dir)
_PROVIDED: dict[str, bytes] = {}  # sha256 -> the FMU's bytes given by provide_fmu
_INSTANCES: dict[tuple[str, int], "_Instance"] = {}
_ABANDONED: list = []  # instances after fmi2Error/Fatal: never freed (pythonfmu would crash)
_TEMP_DIRS: list[str] = []
_RESOURCE_LOCK = threading.Lock()  # native FMUs: rewriting the resource file and instantiating


def _cleanup() -> None:
    while _TEMP_DIRS:
        shutil.rmtree(_TEMP_DIRS.pop(), ignore_errors=True)


def _scratch_root() -> str | None:
    """A dask worker's local directory (dask removes it with the worker), else None (tmp)."""
    if "distributed" not in sys.modules:
        return None
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError, AttributeError):
        return None


def provide_fmu(fmu: FmuSource, data: bytes) -> None:
    """Make the FMU's bytes available to this process's runs (a dask worker plugin calls it
    when the worker starts: :class:`harness.doe.backends.FmuPlugin`). Checked against
    ``fmu.sha256``."""
    import hashlib

    if hashlib.sha256(data).hexdigest() != fmu.sha256:
        raise RunFailed(f"the bytes given for {fmu.path} are not that FMU's (SHA-256 differs)")
    with _LOCK:
        _PROVIDED[fmu.sha256] = data


def forget_fmu(fmu: FmuSource) -> None:
    """Drop the bytes given by :func:`provide_fmu` (the extracted copy stays for the runs)."""
    with _LOCK:
        _PROVIDED.pop(fmu.sha256, None)


def _local_fmu(fmu: FmuSource, data: bytes | None) -> tuple[str, str]:
    """(file, extracted dir) of ``fmu`` in this process, extracted once: from ``data`` if
    given, else from the bytes of :func:`provide_fmu`, else from ``fmu.path`` (a shared or
    local file system)."""
    with _LOCK:
        if fmu.sha256 in _FILES:
            return _FILES[fmu.sha256]
        import atexit
        import hashlib
        import multiprocessing.util

        from fmpy import extract

        if not _TEMP_DIRS:
            # multiprocessing children leave by os._exit, which skips atexit
            atexit.register(_cleanup)
            multiprocessing.util.Finalize(None, _cleanup, exitpriority=10)
        tmp = tempfile.mkdtemp(prefix="reducer_doe_", dir=_scratch_root())
        _TEMP_DIRS.append(tmp)
        if data is None:
            data = _PROVIDED.get(fmu.sha256)
        if data is None:
            try:
                data = Path(fmu.path).read_bytes()
            except OSError as exc:
                raise RunFailed(f"this worker cannot read the FMU {fmu.path} ({exc.strerror}) and was not "
                                f"given its bytes") from None
        if hashlib.sha256(data).hexdigest() != fmu.sha256:
            raise RunFailed(f"the FMU {fmu.path} changed since the study started (SHA-256 differs)")
        path = os.path.join(tmp, os.path.basename(fmu.path) or "model.fmu")
        with open(path, "wb") as fh:
            fh.write(data)
        entry = (path, extract(path, unzipdir=os.path.join(tmp, "unzipped")))
        _FILES[fmu.sha256] = entry
        return entry


class _Instance:
    """One FMU instance through fmpy's low-level API, reused with fmi2Reset."""

    def __init__(self, fmu_file: str, unzip_dir: str, name: str):
        from fmpy import calloc, free, read_model_description
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        md = read_model_description(fmu_file)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb  # ctypes callbacks must outlive the instance
        self._args = dict(guid=md.guid, unzipDirectory=unzip_dir, instanceName=name,
                          modelIdentifier=md.coSimulation.modelIdentifier)
        self.unzip_dir = unzip_dir
        self.native = _native_build_info(unzip_dir) is not None
        # the build constants the native resource file holds now (the key of _native_constants): the
        # extraction's own file is the build's, of the bundled model, i.e. what the key () writes
        # (rewrite_resource of that model, bit for bit). None would rebuild its tables on the first run
        self.resource_key = ()
        self._base = None  # the native FMU's bundled model, read when first needed
        self._instantiate()

    def _instantiate(self):
        from fmpy.fmi2 import FMU2Slave

        self.slave = FMU2Slave(**self._args)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.fresh = True

    def _native_constants(self, spec: RunSpec) -> list:
        """Native FMU: write the resource file for the run's build constants (surface errors)
        and instantiate anew (the file is read at fmi2Instantiate); return the other parameters.

        Imports :mod:`reducer_fmu` (the preprocessor runs here, in the host): only for a
        native FMU, which has no Python of its own to conflict with.
        """
        from reducer_fmu.fmu import variables as iface

        base = self._native_base()
        params = {p.name: p for p in iface.parameters_for(base)}
        constants = [(n, v) for n, v in spec.parameters if n in params and params[n].native == "constant"]
        key = tuple(sorted(constants))
        if key != self.resource_key:
            from reducer_fmu.fmu.native_build import rewrite_resource
            from reducer_fmu.model.schema import with_overrides

            overrides = {}
            for n, v in constants:
                p = params[n]
                if p.key is None:
                    raise RunFailed(f"{n} is fixed in the native FMU and has no model-file key: rebuild the FMU")
                overrides[p.key] = iface.file_value(p, v)
            # the threads of a process share its extraction: no other instance may rewrite the
            # file between this write and this instantiation (which reads it)
            with _RESOURCE_LOCK:
                try:
                    rewrite_resource(self.unzip_dir, with_overrides(base, **overrides) if overrides else base)
                except Exception as exc:  # noqa: BLE001 - a bad parameter set fails this run only
                    raise RunFailed(f"native resource for {dict(constants)}: {exc}") from None
                self.slave.freeInstance()
                self._instantiate()
            self.resource_key = key
        return [(n, v) for n, v in spec.parameters if (n, v) not in constants]

    def _native_base(self):
        """The native FMU's bundled model (read once per worker)."""
        if self._base is None:
            from reducer_fmu.fmu.bundle import BUILD_INFO
            from reducer_fmu.model.schema import load_model

            info = json.loads((Path(self.unzip_dir) / "resources" / BUILD_INFO).read_text(encoding="utf-8"))
            self._base = load_model(Path(self.unzip_dir) / "resources" / info["model_file"])
        return self._base

    def _log(self, env, inst, status, category, message):
        self.messages.append((int(status), message.decode("utf-8", errors="replace")))

    def problems(self, min_status: int) -> str:
        return " | ".join(m for s, m in self.messages if s >= min_status)

    def package_report(self) -> str:
        return next((m for _, m in self.messages if "reducer_fmu from" in m), "")

    def _set_parameters(self, parameters) -> None:
        s = self.slave
        by_type: dict[str, list] = {}
        for n, v in parameters:
            by_type.setdefault(self.types[n], []).append((self.vr[n], v))
        for kind, items in by_type.items():
            refs = [r for r, _ in items]
            if kind == "Real":
                s.setReal(refs, [float(v) for _, v in items])
            elif kind == "Integer":
                s.setInteger(refs, [int(v) for _, v in items])
            elif kind == "Boolean":
                s.setBoolean(refs, [bool(v) for _, v in items])
            else:
                raise RunFailed(f"cannot set {kind} parameters {[n for n, _ in parameters]}")

    def run(self, spec: RunSpec) -> tuple[np.ndarray, float, float]:
        """Window samples (n_window, channels), initialisation time (s), stepping time (s)."""
        from fmpy.fmi1 import FMICallException

        missing = [n for n, _ in spec.parameters if n not in self.vr] + [c for c in spec.channels if c not in self.vr]
        if missing:
            raise RunFailed(f"the FMU has no variable(s) {missing}")
        t0 = time.perf_counter()
        parameters = self._native_constants(spec) if self.native else list(spec.parameters)
        s = self.slave
        if not self.fresh:
            s.reset()
        self.fresh = False
        self.messages.clear()
        h, n_settle = spec.step_s, spec.n_settle
        hs = spec.settle_step_s or h
        t = 0.0
        try:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            if parameters:
                self._set_parameters(parameters)
            s.setReal([self.vr["motor_speed"], self.vr["motor_torque"]], [spec.motor_speed, spec.motor_torque])
            s.exitInitializationMode()
            # a pythonfmu slave cannot return fmi2Error here: failed initialisation is logged
            init_error = self.problems(3)
            if init_error:
                raise RunFailed(f"initialisation: {init_error}")
            t1 = time.perf_counter()
            out_vr = [self.vr[c] for c in spec.channels]
            y = np.empty((spec.n_window, len(out_vr)))
            do_step, get_real = s.doStep, s.getReal
            for k in range(n_settle):
                t = k * hs
                do_step(t, hs)
            t_start = n_settle * hs
            for j in range(spec.n_window):
                t = t_start + j * h
                do_step(t, h)
                y[j] = get_real(out_vr)
            t2 = time.perf_counter()
        except FMICallException as exc:
            status = getattr(exc, "status", 3)
            where = f"{exc.function} at t = {t:.6g} s" if exc.function == "fmi2DoStep" else exc.function
            text = f"{where}: status {status}: {self.problems(1) or 'no message from the FMU'}"
            if status >= 3:
                raise _InstanceLost(text) from None
            raise RunFailed(text) from None
        return y, t1 - t0, t2 - t1


def _native_build_info(unzip_dir) -> dict | None:
    """build_info.json of an extracted native reducer FMU, or None (another kind of FMU)."""
    f = Path(unzip_dir) / "resources" / "build_info.json"
    try:
        info = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return info if info.get("kind") == "native" else None


class _InstanceLost(RunFailed):
    """The instance returned fmi2Error/Fatal and cannot be used again."""


def _instance(fmu: FmuSource, data: bytes | None) -> _Instance:
    key = (fmu.sha256, threading.get_ident())
    inst = _INSTANCES.get(key)
    if inst is None:
        file, unzip_dir = _local_fmu(fmu, data)
        inst = _Instance(file, unzip_dir, f"doe_{os.getpid()}_{threading.get_ident()}")
        _INSTANCES[key] = inst
    return inst


def _drop_instance(fmu: FmuSource) -> None:
    inst = _INSTANCES.pop((fmu.sha256, threading.get_ident()), None)
    if inst is not None:
        _ABANDONED.append(inst)


def simulate_run(fmu: FmuSource, spec: RunSpec, data: bytes | None = None) -> dict:
    """Run ``spec`` on this process's instance of ``fmu``; never raises for a failing run.

    ``data``: the FMU's bytes (else those of :func:`provide_fmu`, else ``fmu.path`` is read).
    Returns a dict: run_id, status ("ok"/"failed"), error, metrics (list in
    :func:`harness.doe.metrics.metric_columns` order; None if failed), wall_time_s,
    fmu_init_s, fmu_steps_s, worker (host:pid), package_report (which ``reducer_fmu``
    the FMU runs, from its log).
    """
    t0 = time.perf_counter()
    out = {"run_id": spec.run_id, "status": STATUS_FAILED, "error": "", "metrics": None,
           "fmu_init_s": math.nan, "fmu_steps_s": math.nan,
           "worker": f"{socket.gethostname()}:{os.getpid()}", "package_report": ""}
    inst = None
    try:
        inst = _instance(fmu, data)
        y, t_init, t_steps = inst.run(spec)
        out["fmu_init_s"], out["fmu_steps_s"] = t_init, t_steps
        bad = [c for c, ok in zip(spec.channels, np.all(np.isfinite(y), axis=0)) if not ok]
        if bad:
            raise RunFailed(f"non-finite output(s) {bad}")
        out.update(status=STATUS_OK, metrics=run_metrics(y, spec.samples_per_rev, spec.orders).tolist())
    except _InstanceLost as exc:
        _drop_instance(fmu)
        out["error"] = str(exc)
    except RunFailed as exc:
        out["error"] = str(exc)
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, the study goes on
        _drop_instance(fmu)  # its state is unknown
        out["error"] = f"{type(exc).__name__}: {exc}"
    if inst is not None:
        out["package_report"] = inst.package_report()
    out["wall_time_s"] = time.perf_counter() - t0
    return out
