"""FMI 2.0 co-simulation slave of the reducer (pythonfmu 0.7.0): the product FMU.

:mod:`reducer_fmu.fmu_build` copies this file into the FMU as a top-level module with a
build-unique name (``evreducer_<model hash>_<code digest>``; pythonfmu imports slaves as
top-level modules, so two FMUs with one script name would run one module). The FMU's
``resources/`` holds that script, a clean copy of the ``reducer_fmu`` package, the model
file, its excitation tables (``tables.npz``) and ``build_info.json``. The physics is
:mod:`reducer_fmu.dynamics` (method.md eqs. 38-42); this module only maps FMI onto it.

Interface (SI on the wire; rpm, um, deg are display units only)
---------------------------------------------------------------
Inputs, held over a communication step: ``motor_speed`` (rad/s, pinion), ``motor_torque``
(N.m, input torque). Outputs (:data:`OUTPUTS`): the 12 housing accelerations at the
bearing seats (m/s2, :data:`reducer_fmu.dynamics.OUTPUT_NAMES`), ``dte`` (m),
``mesh_force`` (N), ``output_speed`` (rad/s), ``output_torque`` (N.m), ``mesh_power_loss``
(W), ``ste`` (m) and ``pinion_angle`` (rad, accumulated since the start, not wrapped).
Parameters (:func:`parameters_for` the bundled model: :data:`PARAMETERS` and the
model-derived ones; variability fixed: set them before ``fmi2ExitInitializationMode``;
the start values are the model file's): ``Ra``, ``waviness_pp``, ``waviness_angle``,
``waviness_waves_per_rev`` (the first component of the pinion's waviness spectrum),
``mesh_damping_ratio``, ``modal_damping_ratio_1``/``_2`` (the two Rayleigh target
ratios of ``[damping]``), ``cutoff_frequency`` (Hz), ``excitation_gain`` (1 physical, 0
none); the excitation channel switches ``channel_te``, ``channel_load_centre``,
``channel_friction`` (Boolean); and every waviness component of the model: ``waviness_phase``,
``waviness_<k>_{pp,angle,waves_per_rev,phase}`` for the pinion's components k = 2, 3, ...,
and ``gear_waviness_...`` likewise for the gear (k = 1 without the number); Boolean
``operating_point_tables`` (default false): build the excitation tables (every channel and
the validity flags) only at the (torque, speed) columns that the inputs at initialisation
interpolate from (:func:`reducer_fmu.excitation.build_tables_at`: ~10x faster
initialisation, outputs identical at that point); a later input outside those columns is
discarded with a message. For constant-speed studies (``reducer doe`` sets it).

Initialisation
--------------
At ``exit_initialization_mode`` the changed parameters become file-unit overrides of the
bundled model (:func:`reducer_fmu.model.with_overrides`; values within 1e-12 relative of
the file's are "unchanged" so a start value that went through XML does not count as a
change). The bundled tables are used when the overridden model's excitation inputs (every
table of the model except the structural ones, which the preprocessor does not read) hash
like the bundled model's and the tables carry the bundled model's hash; otherwise the
preprocessor recomputes them (about 1 s). The log says which. The modal model and the
tables are cached per process (small LRU), so instances with equal parameters share them.
The modes start at the quasi-static response to the inputs set at that moment.

Status codes in pythonfmu 0.7.0
-------------------------------
``do_step`` returning False gives fmi2Discard (the instance stays usable). The return
value of every other callback is ignored (fmi2OK), fmi2Error cannot be produced, and any
Python exception gives fmi2Fatal *and* kills the instance for good: pythonfmu's exception
handler releases the instance's Python objects without clearing its pointers, so any
later call on it, ``fmi2FreeInstance`` included, works on freed objects (a host that
frees the instance after the error, as FMI hosts do, crashed later in the garbage
collector while these tests were written). So nothing here raises out of a callback
after instantiation:

* bad inputs or step sizes (NaN/inf, negative or above-table speed, torque <= 0 = coast
  or outside the tables, step <= 0 or > :data:`MAX_STEP_S`): fmi2Discard and a logged
  message; the state is not advanced, the next valid step continues from it. An
  unexpected error in ``do_step`` is logged and gives fmi2Discard too.
* invalid parameters (or invalid inputs at initialisation): a logged message (status
  error) at ``fmi2ExitInitializationMode``, which then returns fmi2OK (the only safe
  status); every later ``do_step`` gives fmi2Discard with that message, so no result is
  produced from a model that does not exist. The instance can be terminated and freed.
* a corrupt or foreign FMU state: ``fmi2DeSerializeFMUstate`` returns a "refused" state,
  ``fmi2SetFMUstate`` logs why it refuses it and keeps the current state; the next
  ``do_step`` gives fmi2Discard until a valid state is set.

Communication steps
-------------------
Any step size in (0, :data:`MAX_STEP_S`] works: :mod:`reducer_fmu.dynamics` sub-steps it
(exact first-order hold); a step that would need more than :data:`MAX_SUBSTEPS` sub-steps
(or more than the tables' padding allows) is split into equal chunks of one propagator.
Inputs are held over the step.

Hosts
-----
Load one extraction of the FMU per process for all its instances and free every
instance (``fmi2Terminate``, ``fmi2FreeInstance``) before the process exits: with three
separately extracted copies of this FMU left alive at exit, the interpreter's exit
corrupted the heap in about half the runs (pythonfmu 0.7.0 / fmpy 0.3.32; not seen with
either precaution).

FMU state
---------
Complete: the dynamics state ``[phi, t, eta, eta']``, the last outputs, the current input
values and a configuration key (module, model hash, cut-off, gain) that a restoring
instance must match. Serialised with ``numpy.savez`` plus a schema string and read with
``allow_pickle=False``; anything else is refused. Step sizes are canonicalised to 12
significant digits before the propagator cache, so a replay after a restore is
bit-identical whatever step sizes the instance saw before.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

import numpy as np
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

if not __package__:
    # Inside the FMU this file is a top-level module next to the bundled package. If the
    # host imported reducer_fmu already, that copy wins (logged, see package_report).
    _HERE = str(Path(__file__).resolve().parent)
    if _HERE not in sys.path:
        sys.path.insert(0, _HERE)

import reducer_fmu  # noqa: E402
from reducer_fmu import dynamics, excitation  # noqa: E402
from reducer_fmu import model as model_file  # noqa: E402

MODEL_IDENTIFIER = "EVReducer"
BUILD_INFO = "build_info.json"
STATE_SCHEMA = "EVReducer FMU state v1"
STATE_KEYS = ("schema", "config", "x", "y", "inputs")
DEFAULT_STEP_S = 5e-5
DEFAULT_STOP_S = 1.0
MAX_SUBSTEPS = 256  # sub-steps per propagator: larger steps are split into equal chunks
MAX_STEP_S = 100.0  # a longer communication step is refused (it would run for minutes)
CACHE_SIZE = 4
UNCHANGED_RTOL = 1e-12

SEATS = ("input_left", "input_right", "output_left", "output_right")
OUTPUTS = tuple(dynamics.OUTPUT_NAMES) + ("pinion_angle",)
INPUTS = ("motor_speed", "motor_torque")


@dataclass(frozen=True)
class Parameter:
    """An FMU parameter: SI value = ``scale`` x model-file value of ``key`` (None: not a model key)."""

    name: str
    key: str | None
    scale: float
    unit: str | None
    display_unit: str | None
    description: str
    integer: bool = False
    boolean: bool = False


PARAMETERS = (
    Parameter("Ra", "surface.ra_um", model_file.UM, "m", "um",
              "arithmetic mean roughness Ra of both flanks (eq. 1)"),
    Parameter("waviness_pp", "surface.pinion.waviness_pp_um", model_file.UM, "m", "um",
              "peak-to-valley amplitude PP of the pinion flank waviness (eq. 7)"),
    Parameter("waviness_angle", "surface.pinion.waviness_angle_deg", model_file.DEG, "rad", "deg",
              "inclination of the pinion waviness crests to the tooth trace (eq. 5)"),
    Parameter("waviness_waves_per_rev", "surface.pinion.waviness_waves_per_rev", 1.0, None, None,
              "waviness waves around the whole pinion", integer=True),
    Parameter("mesh_damping_ratio", "damping.mesh_damping_ratio", 1.0, None, None,
              "mesh damping ratio zeta_m (eq. 32)"),
    Parameter("modal_damping_ratio_1", "damping.ratio_1", 1.0, None, None,
              "Rayleigh damping target ratio at [damping].frequency_1_hz (eq. 29)"),
    Parameter("modal_damping_ratio_2", "damping.ratio_2", 1.0, None, None,
              "Rayleigh damping target ratio at [damping].frequency_2_hz (eq. 29)"),
    Parameter("cutoff_frequency", None, 1.0, "Hz", None,
              "modes up to this natural frequency are integrated; the others respond "
              "quasi-statically (residual mesh compliance)"),
    Parameter("excitation_gain", None, 1.0, None, None,
              "scale of the mesh excitation: 1 physical, 0 none (diagnostic)"),
)

CHANNEL_PARAMETERS = tuple(
    Parameter(f"channel_{c}", None, 1.0, None, None, text, boolean=True) for c, text in (
        ("te", "excitation channel: transmission error (loaded STE fluctuation along the mesh normal)"),
        ("load_centre", "excitation channel: moment of the mesh force moving along the face width and the path"),
        ("friction", "excitation channel: sliding-friction forces and their moments")))

_WAVINESS_FIELDS = (  # (parameter suffix, legacy key, component key, scale, unit, display unit, integer, text)
    ("pp", "waviness_pp_um", "pp_um", model_file.UM, "m", "um", False, "peak-to-valley amplitude PP"),
    ("angle", "waviness_angle_deg", "angle_deg", model_file.DEG, "rad", "deg", False,
     "inclination of the crests to the tooth trace"),
    ("waves_per_rev", "waviness_waves_per_rev", "waves_per_rev", 1.0, None, None, True, "waves around the whole gear"),
    ("phase", "waviness_phase_deg", "phase_deg", model_file.DEG, "rad", "deg", False, "phase at the reference point"),
)


def parameters_for(m) -> tuple:
    """Every FMU parameter for model ``m``: :data:`PARAMETERS`, the channel switches and one
    parameter per field of every waviness component of the model (module docstring)."""
    out = list(PARAMETERS) + list(CHANNEL_PARAMETERS)
    have = {p.name for p in out}
    for member in ("pinion", "gear"):
        prefix = "waviness" if member == "pinion" else "gear_waviness"
        n_extra = len(getattr(m.surface, member).components)
        for k in range(1, 2 + n_extra):
            for suffix, legacy, comp, scale, unit, disp, integer, text in _WAVINESS_FIELDS:
                name = f"{prefix}_{suffix}" if k == 1 else f"{prefix}_{k}_{suffix}"
                if name in have:
                    continue
                key = (f"surface.{member}.{legacy}" if k == 1 else f"surface.{member}.components.{k - 2}.{comp}")
                out.append(Parameter(name, key, scale, unit, disp, f"{text} of waviness component {k} of the "
                                     f"{member} (eq. 7)", integer=integer))
    return tuple(out)


_OUTPUT_TEXT = {
    "dte": ("m", "um", "dynamic transmission error along the transverse line of action"),
    "mesh_force": ("N", None, "dynamic contact force along the contact normal (static load included)"),
    "output_speed": ("rad/s", "rpm", "output shaft speed"),
    "output_torque": ("N.m", None, "output shaft torque after the mesh sliding loss"),
    "mesh_power_loss": ("W", None, "mesh sliding friction power loss"),
    "ste": ("m", "um", "loaded static transmission error at the current pinion angle"),
    "pinion_angle": ("rad", "deg", "pinion rotation since the start of the simulation (not wrapped)"),
}


# ------------------------------------------------------------------ package identity
def package_digest(package_dir) -> str:
    """SHA-256 (16 hex digits) of a package's ``*.py`` files: relative paths and contents."""
    root = Path(package_dir)
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


_PACKAGE_REPORTS: dict = {}


def package_report(resources: Path, build_info: dict) -> str:
    """Which ``reducer_fmu`` this process runs (path, digest) versus the one bundled at build time."""
    key = str(resources)
    if key not in _PACKAGE_REPORTS:
        used = Path(reducer_fmu.__file__).resolve().parent
        bundled = (resources / "reducer_fmu").resolve()
        digest = package_digest(used)
        expected = build_info.get("package_digest", "?")
        where = ("this FMU's bundled copy" if used == bundled
                 else "a copy imported earlier in this process (by the host or another FMU instance)")
        if digest == expected:
            verdict = f"digest {digest} matches the bundled package"
        else:
            verdict = (f"WARNING: digest {digest} differs from the bundled package's {expected}: "
                       f"the outputs may differ from those of the FMU alone")
        _PACKAGE_REPORTS[key] = (f"reducer_fmu from {used} ({where}); {verdict}", digest == expected)
    return _PACKAGE_REPORTS[key]


# ------------------------------------------------------------------ process-wide caches
class _LRU(OrderedDict):
    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key], True
        value = make()
        self[key] = value
        while len(self) > CACHE_SIZE:
            self.popitem(last=False)
        return value, False


_BUNDLES: dict = {}  # resources path -> (build_info, model, tables)
_TABLES = _LRU()  # excitation key (+ operating point) -> tables
_MODELS = _LRU()  # (model hash, tables key, cutoff, gain) -> DynamicModel
_STRUCTURES = _LRU()  # structure key -> assembled Structure (surface errors do not enter it)
OPERATING_POINT_TABLES = "operating_point_tables"

_STRUCTURE_KEYS = frozenset(name for name, _ in model_file.STRUCTURE_TABLES + model_file.DYNAMICS_TABLES)


def excitation_key(m) -> str:
    """Hash of the model tables the excitation preprocessor reads (all but the structural and dynamics ones)."""
    return model_file.model_hash({k: v for k, v in m.raw.items() if k not in _STRUCTURE_KEYS})


def structure_key(m) -> str:
    """Hash of the model without its surface errors (the structure does not read them)."""
    return model_file.model_hash({k: v for k, v in m.raw.items() if k != "surface"})


def _structure(m):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # as dynamics.build_dynamic_model: bit-stable
        return dynamics.build_structure(m)


def _bundle(resources: Path):
    key = str(resources)
    if key not in _BUNDLES:
        info = json.loads((resources / BUILD_INFO).read_text(encoding="utf-8"))
        m = model_file.load_model(resources / info["model_file"])
        _BUNDLES[key] = (info, m, None)
    return _BUNDLES[key]


def _bundled_tables(resources: Path):
    info, m, tables = _bundle(resources)
    if tables is None:
        tables = excitation.load_tables(resources / info["tables_file"])
        _BUNDLES[str(resources)] = (info, m, tables)
    return tables


def _file_value(p: Parameter, value):
    """SI parameter value -> model-file value (12 significant digits, so overrides hash stably)."""
    if p.integer:
        return int(value)
    if p.boolean:
        return bool(value)
    return float(f"{value / p.scale:.12g}")


def _raw_get(raw: dict, dotted: str):
    node = raw
    for part in dotted.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _schema_key(dotted: str):
    table = model_file.SCHEMA
    *tables, name = dotted.split(".")
    for t in tables:
        if t.isdigit():  # an item of an array of tables
            continue
        table = (dict(table.subtables) | dict(table.arrays))[t]
    return next(k for k in table.keys if k.name == name)


def _bounds(p: Parameter) -> tuple:
    """(min, max) in SI from the model schema (a strict bound is written as the limit)."""
    if p.key is None:  # cutoff_frequency, excitation_gain (booleans have no bounds)
        return 0.0, None
    k = _schema_key(p.key)
    lo = k.ge if k.ge is not None else k.gt
    hi = k.le if k.le is not None else k.lt
    # 15 digits: 10 um is written 1e-05, not 9.999999999999999e-06
    return tuple(None if b is None else float(f"{b * p.scale:.15g}") for b in (lo, hi))


def _canonical_step(h: float) -> float:
    # fmpy's steps jitter in the last bits ((n+1)h - nh); 12 digits make the propagator
    # (and so a replay after a state restore) independent of that history
    return float(f"{h:.12g}")


# ------------------------------------------------------------------ the slave
class EVReducer(Fmi2Slave):

    author = "reducer-fmu"
    description = ("EV reducer gear whine: tooth-surface errors -> mesh excitation -> modal "
                   "structure -> housing acceleration at the 4 bearing seats")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=DEFAULT_STOP_S, step_size=DEFAULT_STEP_S)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._res = Path(self.resources)
        info, base, _ = _bundle(self._res)
        self._info = info
        self._base = base
        self.version = info.get("package_version")
        self._y = np.zeros(len(dynamics.OUTPUT_NAMES))  # dynamics.step's outputs
        self._x = np.zeros(dynamics.STATE_SIZE_FIXED)  # pinion_angle is x[0]
        self._dm = None
        self._props = OrderedDict()  # canonical step -> (propagator, chunks)
        self._by_step = {}  # step size as received -> the same entry (skips canonicalising)
        self._config = None
        self._failure = None
        self._start_time = 0.0
        self._initialized = False
        self._refused = False
        self.motor_speed = float(base.operating.speed)
        self.motor_torque = float(base.operating.torque)
        self._defaults = {}
        self._parameters = parameters_for(base)
        self._validity_warned = False
        on = dynamics.enabled_channels(base)
        for p in self._parameters:
            if p.key is not None:
                value = _raw_get(base.raw, p.key)
                value = int(value) if p.integer else float(value) * p.scale
            elif p.name == "cutoff_frequency":
                value = float(dynamics.DEFAULT_CUTOFF_HZ)
            elif p.boolean:
                value = p.name.removeprefix("channel_") in on
            else:
                value = 1.0
            self._defaults[p.name] = value
            setattr(self, p.name, value)
        for name in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        setter=lambda v, name=name: setattr(self, name, float(v))))
        for p in self._parameters:
            cls = Boolean if p.boolean else Integer if p.integer else Real
            self.register_variable(cls(p.name, causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       setter=lambda v, p=p: self._set_parameter(p, v)))
        self.operating_point_tables = False
        self._bracket = None  # (torque lo, hi, speed lo, hi) served by operating-point tables
        self.register_variable(Boolean(OPERATING_POINT_TABLES, causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       setter=lambda v: self._set_flag(bool(v))))
        for i, name in enumerate(OUTPUTS):
            # dotted names are not attribute paths: nested=False and an explicit getter
            getter = (lambda i=i: self._y[i]) if name != "pinion_angle" else (lambda: self._x[0])
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, getter=getter), nested=False)
        report, _ = package_report(self._res, info)
        self.log(f"{MODEL_IDENTIFIER} ({info.get('module', '?')}, model {info.get('model_hash', '?')}): {report}")

    # ---------------------------------------------------------------- model description
    def to_xml(self, model_options=dict()):
        from reducer_fmu.fmi_description import (CoSimCapabilities, annotate_model_description,
                                                 set_cosimulation_capabilities)
        root = super().to_xml(model_options)
        # pythonfmu writes start values with 16 digits; repr reads back to the same double
        for sv in root.iter("ScalarVariable"):
            real = sv.find("Real")
            if real is not None and real.get("start") is not None:
                real.set("start", repr(float(getattr(self, sv.get("name")))))
        annotate_model_description(root, self.interface_table())
        return set_cosimulation_capabilities(root, CoSimCapabilities(
            variable_step=True, get_set_state=True, serialize_state=True))

    def interface_table(self) -> dict:
        """``{name: VariableMeta}`` of every variable (fmi_description.annotate_model_description)."""
        from reducer_fmu.fmi_description import VariableMeta

        tables = _bundled_tables(self._res)
        knowns = INPUTS + tuple(p.name for p in self._parameters)
        top = float(np.max(tables["speed"]))
        table = {
            "motor_speed": VariableMeta(
                unit="rad/s", display_unit="rpm", min=0.0, max=top, nominal=float(self._base.operating.speed),
                description="input shaft (motor, pinion) speed; 0 .. the tables' top speed; below the "
                            "first table speed friction and STE are those of that speed"),
            "motor_torque": VariableMeta(
                unit="N.m", min=float(np.min(tables["torque"])), max=float(np.max(tables["torque"])),
                nominal=float(self._base.operating.torque),
                description="input shaft torque, drive flank (> 0; coast is not modelled)"),
        }
        for p in self._parameters:
            lo, hi = _bounds(p)
            if p.integer or p.boolean:
                table[p.name] = VariableMeta(description=p.description)
            else:
                table[p.name] = VariableMeta(unit=p.unit, display_unit=p.display_unit, min=lo, max=hi,
                                             description=p.description)
        table[OPERATING_POINT_TABLES] = VariableMeta(
            description="build the excitation tables only at the operating point of the inputs at "
                        "initialisation (constant-speed studies); later inputs must stay in its table columns")
        for name in OUTPUTS:
            if name.startswith("housing."):
                _, seat, axis = name.split(".")
                unit, display, text = "m/s2", None, (f"housing acceleration at bearing seat {seat}, "
                                                     f"global {axis[1]} axis")
            else:
                unit, display, text = _OUTPUT_TEXT[name]
            # computed in do_step only: no direct feed-through at a communication point
            table[name] = VariableMeta(unit=unit, display_unit=display, description=text,
                                       dependencies=(), initial_dependencies=knowns)
        return table

    # ---------------------------------------------------------------- setters
    def _set_flag(self, value: bool):
        if self._initialized:
            self.log(f"parameter {OPERATING_POINT_TABLES} is fixed: set it before initialisation; ignored",
                     Fmi2Status.warning)
            return
        self.operating_point_tables = value

    def _set_parameter(self, p: Parameter, value):
        if self._initialized:
            self.log(f"parameter {p.name} is fixed: set it before initialisation; {value!r} ignored",
                     Fmi2Status.warning)
            return
        setattr(self, p.name, bool(value) if p.boolean else int(value) if p.integer else float(value))

    # ---------------------------------------------------------------- lifecycle
    def setup_experiment(self, start_time=0.0, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def exit_initialization_mode(self):
        try:
            self._configure()
        except Exception as exc:  # noqa: BLE001 - an exception here would kill the instance
            msg = (f"initialisation failed: {exc}" if isinstance(exc, ValueError)
                   else f"initialisation failed ({type(exc).__name__}): {exc}")
            self._failure = msg
            self.log(f"{msg}; every do_step will be discarded", Fmi2Status.error)

    def _overrides(self) -> tuple[dict, list]:
        overrides, changed = {}, []
        for p in self._parameters:
            value = getattr(self, p.name)
            if p.integer or p.boolean:
                value = type(self._defaults[p.name])(value)
            elif not math.isfinite(value):
                raise ValueError(f"parameter {p.name} is not finite ({value})")
            if p.key is None:
                continue
            default = self._defaults[p.name]
            if p.integer or p.boolean:
                same = value == default
            else:
                same = abs(value - default) <= UNCHANGED_RTOL * abs(default)
            if not same:
                overrides[p.key] = _file_value(p, value)
                changed.append(f"{p.name}={value!r}")
        return overrides, changed

    def _configure(self):
        overrides, changed = self._overrides()
        cutoff, gain = float(self.cutoff_frequency), float(self.excitation_gain)
        if not cutoff > 0.0:
            raise ValueError(f"parameter cutoff_frequency must be > 0 Hz, got {cutoff!r}")
        if not gain >= 0.0:
            raise ValueError(f"parameter excitation_gain must be >= 0 (1 physical, 0 none), got {gain!r}")
        base = self._base
        try:
            m = model_file.with_overrides(base, **overrides) if overrides else base
        except model_file.ModelError as exc:
            raise ValueError(f"invalid parameter value ({', '.join(changed)}): {exc}") from None
        if any(k.startswith("damping.ratio") for k in overrides) and m.damping.rayleigh_from != "modal_ratios":
            self.log("modal_damping_ratio_1/2 have no effect: the model's [damping] uses "
                     "rayleigh_from = coefficients", Fmi2Status.warning)
        bundled = _bundled_tables(self._res)
        reuse = excitation_key(m) == excitation_key(base) and str(bundled["model_hash"]) == base.hash
        speed0, torque0 = float(self.motor_speed), float(self.motor_torque)
        self._bracket = None
        if reuse:
            tables, tables_key = bundled, "bundled"
            self.log(f"excitation tables: bundled (model {base.hash})"
                     + (f"; changed parameters {', '.join(changed)} do not enter the excitation" if changed else ""))
        else:
            t0 = time.perf_counter()
            if self.operating_point_tables:
                if not (math.isfinite(speed0) and math.isfinite(torque0)):
                    raise ValueError(f"{OPERATING_POINT_TABLES}: the inputs at initialisation are not finite")
                tables_key = f"{excitation_key(m)}@{torque0!r},{speed0!r}"
                tables, hit = _TABLES.get_or(tables_key, lambda: excitation.build_tables_at(m, torque0, speed0))
                c = tables["computed"]
                tq, sp = np.asarray(tables["torque"])[c.any(axis=1)], np.asarray(tables["speed"])[c.any(axis=0)]
                self._bracket = (float(tq.min()), float(tq.max()), float(sp.min()), float(sp.max()))
                scope = f"at the operating point {torque0:g} N.m, {speed0:.6g} rad/s ({int(c.sum())} column(s))"
            else:
                tables_key = excitation_key(m)
                tables, hit = _TABLES.get_or(tables_key, lambda: excitation.build_tables(m))
                scope = "on the whole grid"
            self.log(f"excitation tables: {'recomputed earlier in this process' if hit else 'recomputed'} {scope} "
                     f"for {', '.join(changed) or 'the model'} (model {m.hash}, bundled tables are for "
                     f"{bundled['model_hash']}) in {time.perf_counter() - t0:.2f} s")
        channels = tuple(c for c in dynamics.mesh_forces.CHANNELS if getattr(self, f"channel_{c}"))
        structure, _ = _STRUCTURES.get_or(structure_key(m), lambda: _structure(m))
        dm, _ = _MODELS.get_or((m.hash, tables_key, repr(cutoff), repr(gain), channels),
                               lambda: dynamics.build_dynamic_model(m, tables, cutoff, gain, structure,
                                                                    channels=channels))
        speed, torque = float(self.motor_speed), float(self.motor_torque)
        try:
            x = dynamics.initial_state(dm, speed, torque, 0.0, self._start_time)
        except dynamics.InputError as exc:
            raise ValueError(f"inputs at initialisation: {exc}") from None
        self._dm, self._x = dm, x
        self._props.clear()
        self._by_step.clear()
        self._config = f"{self._info.get('module', '?')}|{m.hash}|{cutoff!r}|{gain!r}|{'+'.join(channels)}"
        self._y = dynamics.outputs(dm, self._propagators(DEFAULT_STEP_S)[0], x, speed, torque)
        self._initialized, self._failure = True, None
        self._validity_warned = False
        self.log(f"initialised: {dm.n_modes} modes up to {cutoff:g} Hz, excitation gain {gain:g}, "
                 f"channels {', '.join(channels) or 'none'}, model {m.hash}")
        self._check_validity(torque, speed)

    def _check_validity(self, torque, speed):
        """Log once per instance when the inputs reach a point outside the linear model (tables' flags)."""
        if self._validity_warned:
            return
        msg = dynamics.validity_message(self._dm, torque, speed)
        if msg is not None:
            self._validity_warned = True
            self.log(f"{msg}; results there are outside what the linearised model can predict "
                     f"(this warning is given once per instance)", Fmi2Status.warning)

    def _propagators(self, h: float):
        """(propagator, chunks): ``chunks`` equal steps of ``prop.h`` make the step ``h``."""
        entry = self._by_step.get(h)
        if entry is None:
            entry = self._propagator_for(_canonical_step(h))
            if len(self._by_step) >= 64:
                self._by_step.clear()
            self._by_step[h] = entry
        return entry

    def _propagator_for(self, hc: float):
        if hc in self._props:
            self._props.move_to_end(hc)
            return self._props[hc]
        dm = self._dm
        m_max = min(MAX_SUBSTEPS, len(dm.sub_steps) - 2)
        m_total = math.ceil(float(dm.speed[-1]) * hc / dm.d_angle - 1e-9)
        chunks = max(1, math.ceil(m_total / m_max))
        entry = (dynamics.propagator(dm, hc / chunks), chunks)
        self._props[hc] = entry
        while len(self._props) > 8:
            self._props.popitem(last=False)
        return entry

    def do_step(self, current_time, step_size):
        try:
            return self._do_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal
            self.log(f"do_step at t = {current_time!r} s: internal error {type(exc).__name__}: {exc}; "
                     f"step discarded", Fmi2Status.discard)
            return False

    def _do_step(self, current_time, step_size):
        if not self._initialized:
            self.log(f"do_step at t = {current_time!r} s: the instance cannot step: "
                     f"{self._failure or 'it is not initialised'}; step discarded", Fmi2Status.discard)
            return False
        if not (step_size > 0.0 and step_size <= MAX_STEP_S):
            self.log(f"do_step at t = {current_time!r} s: communication step {step_size!r} s must be "
                     f"> 0 and <= {MAX_STEP_S:g} s; step discarded", Fmi2Status.discard)
            return False
        speed, torque = self.motor_speed, self.motor_torque
        if self._bracket is not None:
            t_lo, t_hi, s_lo, s_hi = self._bracket
            if not (t_lo <= torque <= t_hi and s_lo <= speed <= s_hi):
                self.log(f"do_step at t = {current_time!r} s: inputs {torque!r} N.m, {speed!r} rad/s leave the "
                         f"excitation tables built for the operating point ({OPERATING_POINT_TABLES} = true: "
                         f"{t_lo:g}-{t_hi:g} N.m, {s_lo:.6g}-{s_hi:.6g} rad/s); step discarded", Fmi2Status.discard)
                return False
        prop, chunks = self._propagators(step_size)
        x = self._x
        try:
            for _ in range(chunks):
                x, y = dynamics.step(self._dm, prop, x, speed, torque)
        except dynamics.InputError as exc:
            self.log(f"do_step at t = {current_time!r} s: {exc}; step discarded, state kept at "
                     f"t = {self._x[1]!r} s", Fmi2Status.discard)
            return False
        self._x, self._y = x, y
        if not self._validity_warned:
            self._check_validity(torque, speed)
        return True

    def terminate(self):
        pass

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        if not self._initialized:
            return {"schema": STATE_SCHEMA, "refused": "state taken while the instance could not step "
                                                       f"({self._failure or 'not initialised'})"}
        return {"schema": STATE_SCHEMA, "config": self._config, "x": self._x.copy(), "y": self._y.copy(),
                "inputs": np.array([self.motor_speed, self.motor_torque], dtype=float)}

    def _set_fmu_state(self, state):
        reason = self._check_state(state)
        if reason is not None:
            if self._initialized:
                self._failure = f"a refused FMU state was set ({reason}); set a valid state to continue"
                self._initialized = False
                self._refused = True
            self.log(f"fmi2SetFMUstate refused: {reason}; the state is unchanged and do_step is "
                     f"discarded until a valid state is set", Fmi2Status.error)
            return
        self._x = state["x"].copy()
        self._y = state["y"].copy()
        self.motor_speed, self.motor_torque = (float(v) for v in state["inputs"])
        if self._refused:
            self._initialized, self._failure, self._refused = True, None, False

    def _check_state(self, state) -> str | None:
        """Why ``state`` cannot be restored here, or None."""
        if not isinstance(state, dict) or state.get("schema") != STATE_SCHEMA:
            return "not an EVReducer state"
        if "refused" in state:
            return str(state["refused"])
        if set(state) != set(STATE_KEYS):
            return f"fields {sorted(state)}, expected {sorted(STATE_KEYS)}"
        if self._dm is None:
            return "this instance is not initialised (set the same parameters and initialise it first)"
        if state["config"] != self._config:
            return (f"the state is for configuration {state['config']!r}, this instance is "
                    f"{self._config!r} (module|model hash|cut-off|gain|channels)")
        for k, shape in {"x": self._x.shape, "y": self._y.shape, "inputs": (2,)}.items():
            a = state[k]
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != shape:
                return f"state field {k!r}: expected float64 {shape}"
        if not np.all(np.isfinite(state["x"])):
            return "the dynamics state is not finite"
        return None

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        buf = BytesIO()
        if "refused" in state:
            np.savez(buf, schema=np.str_(state["schema"]), refused=np.str_(state["refused"]))
        else:
            np.savez(buf, schema=np.str_(state["schema"]), config=np.str_(state["config"]),
                     x=state["x"], y=state["y"], inputs=state["inputs"])
        return buf.getvalue()

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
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
            for k in ("x", "y", "inputs"):
                if k in state and (state[k].dtype != np.float64 or state[k].ndim != 1):
                    raise ValueError(f"field {k!r} is not a float64 vector")
        except Exception as exc:  # noqa: BLE001 - garbage in any form is refused the same way
            return {"schema": STATE_SCHEMA,
                    "refused": f"not a serialised {MODEL_IDENTIFIER} state ({type(exc).__name__}: {exc})"}
        return state
