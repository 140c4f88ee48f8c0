"""Study runner of the surface-error sensitivity analysis (method.md section 9, issue 6).

A study is a list of :class:`RunSpec`: one FMU run each, with its fixed parameters (SI),
a constant operating point and a :class:`SamplingPlan`. :func:`run_study` sends the runs
that ``runs.csv`` does not hold yet to a backend and appends each finished run to the
file as soon as it comes back, so a killed study loses at most the runs in flight and
the same call resumes it.

Steady state and metrics
------------------------
At constant speed and torque the reducer's response to the mesh excitation (eqs. 41-42)
is periodic with the excitation period ``P`` (pinion rad,
:func:`reducer_fmu.surface.excitation_period`: one pinion revolution when the pinion
carries waviness) once the free response has died out. A free mode decays as
``exp(-zeta w t)``; :func:`settling_time` waits ``n`` time constants ``1/(zeta w)`` of the
slowest-decaying mode the FMU integrates (``n = 5`` leaves ``e^-5 = 0.7 %`` of the start
transient). The metrics are then taken over a window of whole excitation periods, at
least ``min_mesh_cycles`` mesh cycles long, sampled at an integer number of samples per
mesh cycle (:func:`sampling_plan`), so the window holds an exact number of samples per
period and the RMS is that of the periodic signal:

* ``p2p = max(y) - min(y)`` over the window samples,
* ``rms = sqrt(mean((y - mean(y))^2))`` (AC RMS: the static part, e.g. the mean
  transmission error under load, is not vibration; for an acceleration in periodic
  steady state the mean is zero anyway).

Worker side
-----------
:func:`simulate_run` is the task. It keeps one FMU instance per (FMU content, thread) in
a per-process cache and reuses it with ``fmi2Reset`` (pythonfmu builds a fresh slave
object on reset): instantiation and the FMU's process caches are paid once per worker.
It drives the FMU with fmpy's low-level API (parameters and inputs set in initialisation
mode, then ``doStep``/``getReal``) and never raises for a failing run: an fmi2Discard
(bad parameter or input, see the FMU log), a non-finite output or any other error gives
a result with ``status = "failed"`` and the error text, taken from the FMU's log. This
module imports nothing of :mod:`reducer_fmu` (a pythonfmu slave imports the FMU's own
bundled copy of the package only if the host has not imported one already). A spawned
worker still imports the parent's main module, and ``harness.cli`` imports
:mod:`reducer_fmu.model`: the FMU then runs the repository's copy; its log says which
copy and whether its digest matches the bundled one, and :func:`run_study` returns
those reports (study.json, and a warning from ``reducer doe`` on a mismatch).

Backends
--------
:class:`DaskBackend` (a ``dask.distributed`` ``LocalCluster`` of worker processes with one
thread each, or an existing scheduler: the FMU file travels with the tasks, so workers
need the ``harness`` package but not a shared file system), :class:`ProcessBackend` (one
spawned worker process, runs one after another: the serial mode) and
:class:`InlineBackend` (in the calling process: tests and debugging only).

runs.csv
--------
A header line, then one line per finished run: ``run_id``, the record columns (design
inputs in the units in their names, operating point), the metric columns, ``status``,
``error``, ``wall_time_s`` (the whole task on the worker), ``fmu_init_s`` (reset,
parameters, initialisation: the FMU rebuilds its excitation tables there when a surface
parameter changed), ``fmu_steps_s`` (the ``doStep`` loop) and ``worker`` (host:pid).
Each line is written by one ``write`` on an ``O_APPEND`` descriptor and ``fsync``-ed; on
reading, a last line without its newline (a kill during the write) is dropped and the
file rewritten without it (temporary file + rename) before anything is appended.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import shutil
import socket
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping

import numpy as np

STATUS_OK = "ok"
STATUS_FAILED = "failed"
TIMING_COLUMNS = ("wall_time_s", "fmu_init_s", "fmu_steps_s", "worker")
_TEXT_COLUMNS = frozenset({"run_id", "status", "error", "worker"})

class StudyError(ValueError):
    """A study that cannot run or resume as asked; the message says why and what to do."""


class RunFailed(RuntimeError):
    """One run failed (the message is recorded in runs.csv)."""


# ------------------------------------------------------------------ steady state
def settling_time(natural_hz, zeta, n_time_constants: float = 5.0, cutoff_hz: float = math.inf) -> float:
    """Time (s) for the free response of every integrated mode to decay by ``exp(-n)``.

    ``max_i n / (zeta_i omega_i)``, ``omega_i = 2 pi f_i``, over the modes with
    ``0 < f_i <= cutoff_hz`` (the FMU treats the modes above its cut-off quasi-statically:
    they have no transient). Raises ValueError if such a mode has ``zeta <= 0`` (it would
    never settle) or if there is none.
    """
    f = np.atleast_1d(np.asarray(natural_hz, dtype=float))
    z = np.broadcast_to(np.asarray(zeta, dtype=float), f.shape)
    keep = (f > 0.0) & (f <= cutoff_hz)
    if not keep.any():
        raise ValueError(f"no mode with 0 < f <= {cutoff_hz:g} Hz")
    if np.any(z[keep] <= 0.0):
        raise ValueError("a mode below the cut-off has no damping: the response never settles")
    if not n_time_constants > 0:
        raise ValueError(f"n_time_constants must be > 0, got {n_time_constants}")
    return float(np.max(n_time_constants / (z[keep] * 2.0 * math.pi * f[keep])))


@dataclass(frozen=True)
class SamplingPlan:
    """Communication steps of one run: ``n_settle`` steps discarded, then ``n_window`` recorded.

    step_s : communication step = sample interval (s)
    n_settle, n_window : numbers of steps
    n_periods : excitation periods in the window
    mesh_cycles : mesh cycles in the window
    samples_per_mesh_cycle : integer
    """

    step_s: float
    n_settle: int
    n_window: int
    n_periods: int
    mesh_cycles: int
    samples_per_mesh_cycle: int

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.step_s

    @property
    def settle_s(self) -> float:
        return self.n_settle * self.step_s

    @property
    def window_s(self) -> float:
        return self.n_window * self.step_s


def sampling_plan(speed: float, mesh_angle: float, period: float, settling_s: float,
                  min_mesh_cycles: int = 46, min_sample_rate: float = 20_000.0) -> SamplingPlan:
    """Sampling of a constant-speed run: settle, then a window of whole excitation periods.

    Parameters
    ----------
    speed : pinion speed (rad/s), > 0.
    mesh_angle : pinion rotation per mesh cycle, ``2 pi / z1`` (rad).
    period : excitation period (pinion rad), a whole number of mesh cycles.
    settling_s : time to wait before the window (s), see :func:`settling_time`.
    min_mesh_cycles : the window holds at least this many mesh cycles (and whole periods).
    min_sample_rate : the sample rate is the lowest one >= this (Hz) with an integer
        number of samples per mesh cycle (at least 2).

    The window is ``n_periods`` periods with ``n_periods = ceil(min_mesh_cycles /
    cycles_per_period)``, sampled at ``m`` samples per mesh cycle; ``n_settle =
    ceil(settling_s / step)``.
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"speed must be finite and > 0 rad/s, got {speed}")
    if not (mesh_angle > 0 and period > 0):
        raise ValueError("mesh_angle and period must be > 0")
    cycles = period / mesh_angle
    cycles_per_period = round(cycles)
    if cycles_per_period < 1 or abs(cycles - cycles_per_period) > 1e-9 * cycles:
        raise ValueError(f"the excitation period ({period!r} rad) is not a whole number of mesh "
                         f"cycles ({mesh_angle!r} rad)")
    if int(min_mesh_cycles) != min_mesh_cycles or min_mesh_cycles < 1:
        raise ValueError(f"min_mesh_cycles must be an integer >= 1, got {min_mesh_cycles}")
    if not (min_sample_rate > 0 and settling_s >= 0):
        raise ValueError("min_sample_rate must be > 0 and settling_s >= 0")
    n_periods = math.ceil(int(min_mesh_cycles) / cycles_per_period)
    t_mesh = mesh_angle / speed
    m = max(2, math.ceil(min_sample_rate * t_mesh - 1e-9))
    h = t_mesh / m
    mesh_cycles = n_periods * cycles_per_period
    return SamplingPlan(step_s=h, n_settle=math.ceil(settling_s / h - 1e-9), n_window=mesh_cycles * m,
                        n_periods=n_periods, mesh_cycles=mesh_cycles, samples_per_mesh_cycle=m)


def signal_metrics(y) -> tuple[np.ndarray, np.ndarray]:
    """Peak-to-peak and AC RMS of each column of ``y`` (n,) or (n, k), units of ``y``.

    ``p2p = max - min``; ``rms = sqrt(mean((y - mean y)^2))``. Over a window of whole
    periods with uniform samples this is the RMS of the periodic signal about its mean.
    """
    y = np.asarray(y, dtype=float)
    if y.shape[0] < 2:
        raise ValueError("need at least 2 samples")
    return np.ptp(y, axis=0), np.std(y, axis=0)


# ------------------------------------------------------------------ factors
@dataclass(frozen=True)
class Factor:
    """A design factor: range in the unit of its name, FMU parameter = value x ``scale`` (SI)."""

    name: str
    low: float
    high: float
    parameter: str
    scale: float


def resolve_factors(specs: Iterable[str], fmu_parameters: Mapping[str, str] | None,
                    aliases: Mapping[str, tuple[str, float]],
                    base: Mapping[str, tuple[float, float]] | None = None) -> list[Factor]:
    """The study's factors from ``base`` and ``--factor NAME=LOW:HIGH`` options.

    Parameters
    ----------
    specs : ``--factor`` texts (:func:`harness.doe_design.parse_factor`).
    fmu_parameters : the FMU's parameters, name -> FMI type ("Real", "Integer", ...);
        None accepts the names of ``aliases`` only.
    aliases : factor name in display units -> (FMU parameter, SI per unit), e.g.
        ``{"ra_um": ("Ra", 1e-6)}`` (:data:`harness.doe_job.FACTOR_PARAMETERS`); any
        Real FMU parameter is also a factor under its own name, in SI.
    base : default factors (None: the study's three,
        :data:`harness.doe_design.DEFAULT_FACTORS`).

    A spec overrides the range of a factor of the same name; a raw FMU parameter name
    (SI) that sets the parameter of a default factor replaces that factor (``Ra=4e-7:1.6e-6``
    replaces ``ra_um``); any other known name adds a factor. Unknown names, Integer
    parameters (a Latin hypercube is continuous), a name given twice, and two factors
    that set one parameter raise :class:`StudyError`.
    """
    # imported here: doe_design pulls in scipy.stats (0.65 s), which the workers never need
    from .doe_design import DEFAULT_FACTORS, parse_factor

    base = DEFAULT_FACTORS if base is None else base
    params = dict(fmu_parameters) if fmu_parameters is not None else None

    def mapping(name: str) -> tuple[str, float]:
        if name in aliases:
            target = tuple(aliases[name])
        elif params is not None and name in params:
            if params[name] != "Real":
                raise StudyError(f"factor {name!r}: the FMU parameter is {params[name]}, not Real "
                                 f"(a Latin hypercube samples continuous values)")
            target = (name, 1.0)
        else:
            known = list(aliases) + sorted(n for n, t in (params or {}).items() if t == "Real")
            raise StudyError(f"factor {name!r} unknown; known factors: {', '.join(known)}")
        if params is not None and target[0] not in params:
            raise StudyError(f"factor {name!r} sets FMU parameter {target[0]!r}, which this FMU does not have")
        return target

    factors: dict[str, Factor] = {}
    for name, (low, high) in base.items():
        p, s = mapping(name)
        factors[name] = Factor(name, float(low), float(high), p, s)
    explicit: set[str] = set()
    for spec in specs or ():
        try:
            name, (low, high) = parse_factor(spec)
        except ValueError as exc:
            raise StudyError(str(exc)) from None
        if name in explicit:
            raise StudyError(f"factor {name!r} given twice")
        p, s = mapping(name)
        clash = [f for f in factors.values() if f.parameter == p and f.name != name]
        for other in clash:
            if other.name in explicit:
                raise StudyError(f"factors {other.name!r} and {name!r} both set FMU parameter {p!r}")
        new = Factor(name, low, high, p, s)
        if clash:  # replace the default factor in its place
            factors = {(name if k == clash[0].name else k): (new if k == clash[0].name else f)
                       for k, f in factors.items()}
        else:
            factors[name] = new
        explicit.add(name)
    return list(factors.values())


# ------------------------------------------------------------------ run specs
@dataclass(frozen=True)
class RunSpec:
    """One run, everything the worker needs (plain data, picklable).

    run_id : :func:`harness.doe_design.run_id` of the design point
    record : ((column, value), ...) written to runs.csv before the metrics (design inputs
        in the units of their names, operating point)
    parameters : ((FMU parameter, SI value), ...) set before initialisation
    motor_speed : rad/s; motor_torque : N.m (held constant)
    step_s, n_settle, n_window : the :class:`SamplingPlan`
    channels : FMU outputs whose metrics are computed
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


def build_specs(factors: list[Factor], points: list[dict], speed: float, torque: float,
                plan: SamplingPlan, channels, record_extra=()) -> list[RunSpec]:
    """Run specs of the design ``points`` (:func:`harness.doe_design.design_points`).

    Each factor value is converted to SI for its FMU parameter (``value * scale``);
    ``record_extra`` ((column, value), ...) is appended to every record (operating point).
    """
    specs = []
    for pt in points:
        record = tuple((f.name, float(pt[f.name])) for f in factors) + tuple(record_extra)
        params = tuple((f.parameter, float(pt[f.name]) * f.scale) for f in factors)
        specs.append(RunSpec(pt["run_id"], record, params, float(speed), float(torque), plan.step_s,
                             plan.n_settle, plan.n_window, tuple(channels)))
    return specs


def metric_columns(channels, units: Mapping[str, str]) -> list[str]:
    """runs.csv metric columns: ``<channel>.p2p_<unit>``, ``<channel>.rms_<unit>`` per channel, in order.

    ``units`` maps a channel to its SI unit as the FMU declares it (``m/s2`` is written
    ``m_s2``).
    """
    cols = []
    for ch in channels:
        u = units.get(ch, "") or ""
        slug = u.replace("/", "_").replace(".", "").replace(" ", "")
        suffix = f"_{slug}" if slug else ""
        cols += [f"{ch}.p2p{suffix}", f"{ch}.rms{suffix}"]
    return cols


# ------------------------------------------------------------------ worker side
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


def _local_fmu(fmu: FmuSource, data: bytes | None) -> tuple[str, str]:
    """(file, extracted dir) of ``fmu`` in this process: extracted once, from ``data`` if given."""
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
            data = Path(fmu.path).read_bytes()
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
        self.resource_key = None  # the build constants the native resource file holds now
        self._instantiate()

    def _instantiate(self):
        from fmpy.fmi2 import FMU2Slave

        self.slave = FMU2Slave(**self._args)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.fresh = True

    def _native_constants(self, spec: RunSpec) -> list:
        """Native FMU: write the resource file for the run's build constants (surface errors)
        and instantiate anew (the file is read at fmi2Instantiate); return the other parameters."""
        from reducer_fmu import fmu_interface as iface

        constants = [(n, v) for n, v in spec.parameters
                     if n in iface.PARAMETER_BY_NAME and iface.PARAMETER_BY_NAME[n].native == "constant"]
        key = tuple(sorted(constants))
        if key != self.resource_key:
            from reducer_fmu.fmu_bundle import BUILD_INFO
            from reducer_fmu.fmu_native_build import rewrite_resource
            from reducer_fmu.model import load_model, with_overrides

            info = json.loads((Path(self.unzip_dir) / "resources" / BUILD_INFO).read_text(encoding="utf-8"))
            base = load_model(Path(self.unzip_dir) / "resources" / info["model_file"])
            overrides = {}
            for n, v in constants:
                p = iface.PARAMETER_BY_NAME[n]
                if p.key is None:
                    raise RunFailed(f"{n} is fixed in the native FMU and has no model-file key: rebuild the FMU")
                overrides[p.key] = int(v) if p.integer else float(f"{float(v) / p.scale:.12g}")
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

    def _log(self, env, inst, status, category, message):
        self.messages.append((int(status), message.decode("utf-8", errors="replace")))

    def problems(self, min_status: int) -> str:
        return " | ".join(m for s, m in self.messages if s >= min_status)

    def package_report(self) -> str:
        return next((m for _, m in self.messages if "reducer_fmu from" in m), "")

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
        t = 0.0
        try:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            if parameters:
                s.setReal([self.vr[n] for n, _ in parameters], [float(v) for _, v in parameters])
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
                t = k * h
                do_step(t, h)
            for j in range(spec.n_window):
                t = (n_settle + j) * h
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

    ``data``: the FMU's bytes when the worker cannot read ``fmu.path`` (a remote cluster).
    Returns a dict: run_id, status ("ok"/"failed"), error, p2p and rms (lists in the
    order of ``spec.channels``, units of the channels; None if failed), wall_time_s,
    fmu_init_s, fmu_steps_s, worker (host:pid), package_report (which ``reducer_fmu``
    the FMU runs, from its log).
    """
    t0 = time.perf_counter()
    out = {"run_id": spec.run_id, "status": STATUS_FAILED, "error": "", "p2p": None, "rms": None,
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
        p2p, rms = signal_metrics(y)
        out.update(status=STATUS_OK, p2p=p2p.tolist(), rms=rms.tolist())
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


# ------------------------------------------------------------------ backends
class InlineBackend:
    """Runs in the calling process, one after another (tests and debugging only: a
    pythonfmu FMU would share this process's ``reducer_fmu``)."""

    description = "inline (this process)"

    def results(self, fn, fmu: FmuSource, specs) -> Iterator[tuple[RunSpec, object]]:
        for spec in specs:
            try:
                yield spec, fn(fmu, spec)
            except Exception as exc:  # noqa: BLE001
                yield spec, exc

    def close(self) -> None:
        pass


#: Environment of every worker process. One BLAS thread per process: the FMU's linear
#: algebra is small, and multi-threaded OpenBLAS made an initialisation 2.5x slower on
#: the 2-core machine (2.0 s against 0.8 s); dask sets the same three by default.
WORKER_ENVIRON = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _environ(values: Mapping[str, str | None]):
    """Set (None: unset) environment variables for processes started inside the block."""
    saved = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class ProcessBackend:
    """Serial mode: one spawned worker process runs the runs one after another.

    One run is in flight at a time; a worker that dies (the run is recorded as failed)
    is replaced by a new one for the next run. The worker gets :data:`WORKER_ENVIRON`,
    as dask workers do.
    """

    description = "serial (one worker process)"

    def __init__(self):
        self._pool = None

    def _executor(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            with _environ(WORKER_ENVIRON):
                self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
                self._pool.submit(os.getpid).result()  # start the process inside the environment
        return self._pool

    def results(self, fn, fmu: FmuSource, specs):
        from concurrent.futures.process import BrokenProcessPool

        for spec in specs:
            try:
                yield spec, self._executor().submit(fn, fmu, spec).result()
            except BrokenProcessPool as exc:
                self._pool = None
                yield spec, RuntimeError(f"the worker process died during the run ({exc})")
            except Exception as exc:  # noqa: BLE001
                yield spec, exc

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskBackend:
    """Runs on a ``dask.distributed`` cluster.

    ``scheduler``: address of an existing scheduler (``tcp://host:8786``); otherwise a
    ``LocalCluster`` of ``workers`` processes with one thread each is started here and
    closed by :meth:`close`. The FMU's bytes are scattered to every worker once.
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None):
        import logging

        from distributed import Client, LocalCluster

        if scheduler:
            self.cluster = None
            self.client = Client(scheduler)
            self.description = f"dask scheduler {scheduler}"
        else:
            import dask

            if workers < 1:
                raise StudyError(f"a local dask cluster needs >= 1 worker, got {workers}")
            # dask's default MALLOC_TRIM_THRESHOLD_=65536 makes glibc hand every large
            # temporary back to the OS: the FMU's table rebuild then took 1.3-1.6 s instead
            # of 0.8 s (page faults, sys time x5). Unset it; keep one BLAS thread per worker.
            # The workers' statistical profiler samples the task thread every 10 ms and
            # competes for the GIL with the FMU's Python code (initialisation 1.07 s instead
            # of 0.75 s): off.
            env = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                   **{f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_ENVIRON.items()},
                   "distributed.worker.profile.enabled": False}
            with dask.config.set(env):
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.description = f"dask LocalCluster, {workers} worker processes x 1 thread"

    def results(self, fn, fmu: FmuSource, specs):
        from distributed import as_completed

        specs = list(specs)
        if not specs:
            return
        data = self.client.scatter(Path(fmu.path).read_bytes(), broadcast=True)
        futures = {self.client.submit(fn, fmu, spec, data, key=f"doe-run-{spec.run_id}-{os.urandom(4).hex()}",
                                      pure=False): spec for spec in specs}
        try:
            for fut in as_completed(list(futures)):
                spec = futures.pop(fut)
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: recorded, the study goes on
                    res = exc
                fut.release()
                yield spec, res
        finally:
            if futures:
                self.client.cancel(list(futures))

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_backend(workers: int = 2, scheduler: str | None = None):
    """``scheduler`` -> :class:`DaskBackend` on it; ``workers`` >= 1 -> local dask cluster;
    ``workers == 0`` -> :class:`ProcessBackend` (serial)."""
    if scheduler:
        return DaskBackend(scheduler=scheduler)
    if workers == 0:
        return ProcessBackend()
    if workers < 0:
        raise StudyError(f"--workers must be >= 0, got {workers}")
    return DaskBackend(workers=workers)


# ------------------------------------------------------------------ runs.csv
def csv_columns(record_names, metric_names) -> list[str]:
    """Header of runs.csv: run_id, record, metrics, status, error, timings, worker."""
    return ["run_id", *record_names, *metric_names, "status", "error", *TIMING_COLUMNS]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(v) else repr(float(v))
    return str(v).replace("\r", " ").replace("\n", " | ")


def format_row(columns, row: Mapping) -> str:
    """One CSV line (with its newline) of ``row`` in the order of ``columns``; floats at full
    precision (repr), NaN/None as empty, newlines in text replaced."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def _parse(column: str, text: str):
    if column in _TEXT_COLUMNS:
        return text
    return float(text) if text != "" else math.nan


@dataclass(frozen=True)
class RunsFile:
    """Content of runs.csv: ``rows`` (dicts, floats parsed, NaN for empty), ``partial`` (a
    last line without newline was found) and ``bad_lines`` (lines that did not parse)."""

    rows: list
    partial: bool
    bad_lines: list


def read_runs(path, columns) -> RunsFile:
    """Read runs.csv; a missing file is empty. Raises StudyError if the header differs."""
    path = Path(path)
    if not path.exists():
        return RunsFile([], False, [])
    text = path.read_bytes().decode("utf-8", errors="replace")
    lines = text.split("\n")
    partial = lines[-1] != ""
    lines = lines[:-1]  # complete lines only (the last piece lacks its newline or is empty)
    if not lines:
        return RunsFile([], partial, [])
    header = next(csv.reader([lines[0]]))
    if header != list(columns):
        raise StudyError(f"{path}: its columns differ from this study's (another study's file?): "
                         f"remove it or use another --out")
    rows, bad = [], []
    for line in lines[1:]:
        try:
            cells = next(csv.reader([line]))
            if len(cells) != len(columns) or cells[columns.index("status")] not in (STATUS_OK, STATUS_FAILED):
                raise ValueError("wrong number of fields or status")
            rows.append({c: _parse(c, v) for c, v in zip(columns, cells)})
        except (ValueError, StopIteration, csv.Error):
            bad.append(line)
    return RunsFile(rows, partial, bad)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_runs(path, columns, rows) -> None:
    """Write runs.csv with ``rows`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(format_row(columns, {c: c for c in columns}))
        for r in rows:
            fh.write(format_row(columns, r))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def append_line(path, line: str) -> None:
    """Append one complete line with a single write, then fsync (a kill leaves at most a
    partial last line, which :func:`read_runs` detects)."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        data = line.encode("utf-8")
        written = os.write(fd, data)
        while written < len(data):  # a regular file takes it at once; be safe anyway
            written += os.write(fd, data[written:])
        os.fsync(fd)
    finally:
        os.close(fd)


def result_row(spec: RunSpec, result, metric_names) -> dict:
    """runs.csv row of a finished run: ``result`` is :func:`simulate_run`'s dict or the
    exception the backend raised for the task (e.g. a dead worker)."""
    row = {"run_id": spec.run_id, **dict(spec.record)}
    if isinstance(result, BaseException):
        row.update(status=STATUS_FAILED, error=f"{type(result).__name__}: {result}")
        return row
    row.update(status=result["status"], error=result.get("error", ""),
               **{k: result.get(k) for k in TIMING_COLUMNS})
    if result["status"] == STATUS_OK:
        values = np.column_stack([result["p2p"], result["rms"]]).ravel()
        if values.size != len(metric_names):
            raise ValueError(f"{values.size} metric values for {len(metric_names)} columns")
        row.update(zip(metric_names, values.tolist()))
    return row


# ------------------------------------------------------------------ study.json
def check_study_file(path, identity: dict) -> None:
    """Refuse to resume into a folder whose study.json describes another study.

    ``identity``: JSON-able settings that decide the runs' results (FMU, operating point,
    factors, design, sampling). Writes nothing; raises :class:`StudyError` naming the
    differing keys.
    """
    path = Path(path)
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8")).get("identity")
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: unreadable ({exc}); remove the folder or use another --out") from None
    new = json.loads(json.dumps(identity))
    if old != new:
        keys = sorted(k for k in set(old or {}) | set(new) if (old or {}).get(k) != new.get(k))
        raise StudyError(f"{path.parent} holds another study (different {', '.join(keys)}): "
                         f"use another --out, or remove the folder to start again")


def write_json(path, obj) -> Path:
    """Write JSON atomically (temporary file + rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "__dataclass_fields__"):
        return asdict(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ------------------------------------------------------------------ the study loop
@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    total : runs in the design; skipped : already in runs.csv before this call;
    ran : finished in this call; failed : of those, status "failed"; pending : left
    (``max_runs``); elapsed_s : wall time of this call's runs (backend start included);
    backend_start_s : time to start the backend; dropped_lines : partial or
    unparsable lines removed from runs.csv; package_reports : distinct reports of which
    ``reducer_fmu`` the FMU ran; backend : description.
    """

    total: int
    skipped: int
    ran: int
    failed: int
    pending: int
    elapsed_s: float
    backend_start_s: float
    dropped_lines: int
    package_reports: tuple
    backend: str


def run_study(specs: list[RunSpec], fmu: FmuSource, csv_path, columns, metric_names, backend,
              *, retry_failed: bool = False, max_runs: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              run_fn: Callable = simulate_run) -> StudyRun:
    """Run the specs that ``csv_path`` does not hold yet; append each as it finishes.

    Parameters
    ----------
    specs : the whole design (:func:`build_specs`); run ids must be unique.
    fmu : the FMU.
    csv_path : runs.csv; created with ``columns`` (:func:`csv_columns`) if missing.
    metric_names : :func:`metric_columns` of the specs' channels.
    backend : a backend, or a zero-argument callable making one (started only if a run
        is pending, closed at the end).
    retry_failed : False (default): a failed run counts as finished (a deterministic
        simulation fails again); True: failed rows are removed and the runs re-run.
    max_runs : run at most this many pending runs in this call (then stop; resume later).
    progress : ``progress(done, total)`` after each run (:class:`harness.progress.Progress`).
    run_fn : the task, ``run_fn(fmu, spec) -> dict`` (default :func:`simulate_run`).
    """
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise StudyError("the design has duplicate run ids (repeated design points)")
    csv_path = Path(csv_path)
    existing = read_runs(csv_path, columns)
    known = set(ids)
    strangers = [r["run_id"] for r in existing.rows if r["run_id"] not in known]
    if strangers:
        raise StudyError(f"{csv_path} holds runs that are not in this design ({strangers[:3]}...): "
                         f"another study's file? use another --out")
    kept, seen = [], set()
    for r in existing.rows:
        if r["run_id"] in seen or (retry_failed and r["status"] == STATUS_FAILED):
            continue
        seen.add(r["run_id"])
        kept.append(r)
    dropped = len(existing.bad_lines) + int(existing.partial)
    if not csv_path.exists() or dropped or len(kept) != len(existing.rows):
        write_runs(csv_path, columns, kept)
    pending = [s for s in specs if s.run_id not in seen]
    if max_runs is not None:
        pending = pending[:max(0, int(max_runs))]
    total, done = len(specs), len(seen)
    if progress:
        progress(done, total)
    ran = failed = 0
    reports: set[str] = set()
    t0 = time.perf_counter()
    t_start = 0.0
    description = getattr(backend, "description", "")
    if pending:
        owned = isinstance(backend, type) or not hasattr(backend, "results")  # a factory
        be = backend() if owned else backend
        t_start = time.perf_counter() - t0
        description = be.description
        try:
            for spec, res in be.results(run_fn, fmu, pending):
                row = result_row(spec, res, metric_names)
                append_line(csv_path, format_row(columns, row))
                ran += 1
                failed += row["status"] == STATUS_FAILED
                if isinstance(res, dict) and res.get("package_report"):
                    reports.add(res["package_report"])
                if progress:
                    progress(done + ran, total)
        finally:
            if owned:
                be.close()
    return StudyRun(total=total, skipped=len(seen), ran=ran, failed=failed,
                    pending=total - len(seen) - ran, elapsed_s=time.perf_counter() - t0,
                    backend_start_s=t_start, dropped_lines=dropped, package_reports=tuple(sorted(reports)),
                    backend=description)
