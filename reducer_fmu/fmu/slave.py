"""FMI 2.0 co-simulation slave of the reducer (pythonfmu 0.7.0): the pythonfmu FMU.

:mod:`reducer_fmu.fmu.build` copies this file into the FMU as a top-level module with a
build-unique name (``evreducer_<model hash>_<code digest>``; pythonfmu imports slaves as
top-level modules, so two FMUs with one script name would run one module). The FMU's
``resources/`` holds that script, a clean copy of the ``reducer_fmu`` package, the model
file, its excitation tables, the compiled core ``libevr_core.so`` and ``build_info.json``
(:mod:`reducer_fmu.fmu.bundle`). The variables are :mod:`reducer_fmu.fmu.variables`'s;
the physics is :mod:`reducer_fmu.dynamics.forced_response` (method.md eqs. 38-42), stepped by the
compiled C core (:mod:`reducer_fmu.fmu.native.binding`, the native FMU's numerics) when it
loads, else by numpy; this module only maps FMI onto it. Docs: ``docs/fmu.md``.

Outputs (:func:`reducer_fmu.fmu.variables.output_names`): the housing accelerations of the
bundled model, the 12 at the bearing seats first, then 3 per ``[[sensors]]`` entry
(``housing.<sensor>.a<x,y,z>``), then the fixed scalar outputs.
Parameters (:func:`reducer_fmu.fmu.variables.parameters_for` the bundled model): the
surface errors (every waviness component), damping (``modal_damping_ratio`` with modal
damping, ``modal_damping_ratio_1``/``_2`` with Rayleigh), cut-off, excitation gain and the
excitation channel switches ``channel_te``/``channel_load_centre``/``channel_friction``
(Boolean; a channel off has no columns in the modal model, :mod:`reducer_fmu.dynamics.forced_response`).
When the inputs reach a (torque, speed) column of the tables flagged outside the linear
model (:func:`reducer_fmu.dynamics.forced_response.validity_message`), one warning is logged per instance.

Initialisation
--------------
At ``exit_initialization_mode`` (:mod:`reducer_fmu.fmu.configuration`) the changed
parameters become file-unit overrides of the bundled model
(:func:`reducer_fmu.model.schema.with_overrides`; values within 1e-12 relative of the
file's are "unchanged" so a start value that went through XML does not count). The
bundled tables are used when the overridden model's excitation inputs hash like the
bundled model's; otherwise the preprocessor recomputes them (about 1 s). The log says
which, and which numerical core steps. With ``operating_point_tables`` true the
recomputed tables cover only the columns the inputs at that moment interpolate from
(:func:`reducer_fmu.excitation.tables.build_tables_at`), and a later step whose inputs leave them
is refused. The structure is assembled once per structural model in the process (surface
errors do not enter it). The modes start at the quasi-static response to the inputs set
at that moment.

Refusals and status codes in pythonfmu 0.7.0
--------------------------------------------
``do_step`` returning False gives fmi2Discard (the instance stays usable); the return
value of every other callback is ignored (fmi2OK), fmi2Error cannot be produced, and a
Python exception gives fmi2Fatal and leaves freed objects behind in pythonfmu's wrapper,
so nothing raises out of a callback. pythonfmu forwards log messages only when the host
turned debug logging on (``loggingOn`` / ``fmi2SetDebugLogging``), whatever their status.
A refusal therefore reaches the user by every way left:

* the status (fmi2Discard from ``fmi2DoStep``);
* a log message (status discard or error, category ``logStatusDiscard``/``logStatusError``);
* the Integer outputs ``status`` and ``refused_steps``;
* one line on the process's standard error for the first :data:`STDERR_REFUSALS` refusals
  of an instance and a count at ``fmi2Terminate`` (``REDUCER_FMU_STDERR=0`` silences it),
  because with debug logging off nothing else is printed.

Warnings (status warning: outside the linear model's validity, an ignored fixed parameter,
a jump in time) go to the FMI logger and, for the first :data:`STDERR_REFUSALS` of an
instance, to standard error too (``REDUCER_FMU_STDERR=0`` silences them), for the same
reason. Every logged message has its ``%`` doubled: FMI 2.0 hosts treat it as a printf format.

Refused: bad inputs or step sizes (NaN/inf, negative or above-table speed, torque <= 0 =
coast or outside the tables, outside the operating-point tables' columns, step <= 0 or
> 100 s); the state is not advanced, the next
valid step continues from it. Invalid parameters (or inputs) at initialisation: logged at
``fmi2ExitInitializationMode`` and every ``do_step`` is refused. A corrupt or foreign FMU
state: ``fmi2SetFMUstate`` logs why and keeps the current state; steps are refused until
a valid state is set.

Time: a ``currentCommunicationPoint`` that differs from the FMU's own time by more than
1e-3 of the step (FMI: the master passes the FMU's time unless it restored a state) is
accepted with a logged warning; the FMU's time jumps to it.

Communication steps: any size in (0, 100 s]; steps that span more than 256 table
increments at the top speed are split into equal chunks of one propagator.

Hosts: load one extraction per process for all its instances. The pythonfmu 0.7.0
exit-time fault is guarded at the first instantiation (:mod:`reducer_fmu.fmu.pythonfmu_exit`).
"""
from __future__ import annotations

import os
import sys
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
from reducer_fmu.fmu.native import resource as core_resource
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.fmu import bundle as fmu_bundle, state as fmu_state, pythonfmu_exit  # noqa: E402
from reducer_fmu.fmu import compiled_core, configuration  # noqa: E402
from reducer_fmu.fmu import variables as iface  # noqa: E402
from reducer_fmu.fmu.propagators import StepPropagators, canonical_step  # noqa: E402
from reducer_fmu.model import schema as model_file  # noqa: E402
from reducer_fmu.model.conversion import ModelError  # noqa: E402

MODEL_IDENTIFIER = iface.MODEL_IDENTIFIER
MAX_STEP_S = core_resource.MAX_STEP_S
TIME_TOLERANCE = 1e-3  # of the step: a larger gap between host and FMU time is a jump
STDERR_REFUSALS = 10
STDERR_ENV = "REDUCER_FMU_STDERR"
PARAMETERS = iface.PARAMETERS
OPERATING_POINT_TABLES = iface.OPERATING_POINT_TABLES
STATUS_OK, STATUS_WARNING, STATUS_DISCARD = 0, 1, 2


class EVReducer(Fmi2Slave):

    author = "reducer-fmu"
    # the description names the model's locations: written in to_xml (iface.model_description_text)
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=iface.DEFAULT_STOP_S,
                                           step_size=iface.DEFAULT_STEP_S)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._res = Path(self.resources)
        exit_guard = pythonfmu_exit.guard_exit(self._res, MODEL_IDENTIFIER)
        info, base = fmu_bundle.bundle(self._res)
        self._info, self._base = info, base
        self.version = info.get("package_version")
        self._y = np.zeros(len(iface.model_outputs(base)))  # seats, sensors, the fixed outputs
        self._x = np.zeros(dynamics.STATE_SIZE_FIXED)  # pinion_angle is x[0]
        self._dm = self._core = None
        self._propagators = None  # StepPropagators of self._dm
        self._config = self._failure = None
        self._start_time = 0.0
        self._initialized = self._refused_state = False
        self.status = STATUS_OK
        self.refused_steps = 0
        self.operating_point_tables = False
        self._bracket = None  # (torque lo, hi, speed lo, hi) served by operating-point tables
        self._stderr_left = STDERR_REFUSALS if os.environ.get(STDERR_ENV, "1") != "0" else 0
        self._stderr_warnings_left = STDERR_REFUSALS if self._stderr_left else 0
        self.motor_speed = float(base.operating.speed)
        self.motor_torque = float(base.operating.torque)
        self._defaults = {}
        self._parameters = iface.parameters_for(base)
        self._validity_warned = False
        for p in self._parameters:
            self._defaults[p.name] = iface.parameter_default(p, base)
            setattr(self, p.name, self._defaults[p.name])
        tables = fmu_bundle.bundled_tables(self._res)
        self._vars = iface.variables(base, _OutputNames(base), tables["speed"], tables["torque"])
        self._output_rows = {}  # value reference -> row of self._y, for get_real
        for v in self._vars:
            self._register(v)
        report, _ = fmu_bundle.package_report(reducer_fmu.__file__, self._res, info)
        self.log(f"{MODEL_IDENTIFIER} ({info.get('module', '?')}, model {info.get('model_hash', '?')}): {report}")
        self.log(exit_guard)

    def _register(self, v: iface.Variable) -> None:
        if v.causality == "input":
            self.register_variable(Real(v.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        setter=lambda x, name=v.name: setattr(self, name, float(x))))
        elif v.type == "Boolean" and v.parameter is not None:  # a channel switch
            self.register_variable(Boolean(v.name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.fixed,
                                           setter=lambda x, p=v.parameter: self._set_parameter(p, x)))
        elif v.type == "Boolean":
            self.register_variable(Boolean(v.name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.fixed,
                                           setter=lambda x: self._set_flag(bool(x))))
        elif v.causality == "parameter":
            cls = Integer if v.type == "Integer" else Real
            self.register_variable(cls(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       setter=lambda x, p=v.parameter: self._set_parameter(p, x)))
        elif v.type == "Integer":
            self.register_variable(Integer(v.name, causality=Fmi2Causality.output,
                                           variability=Fmi2Variability.discrete,
                                           getter=lambda name=v.name: getattr(self, name)))
        else:
            i = v.native[1]
            # dotted names are not attribute paths: nested=False and an explicit getter
            var = Real(v.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                       getter=lambda i=i: self._y[i])
            self.register_variable(var, nested=False)
            self._output_rows[var.value_reference] = i

    def get_real(self, vrs):
        """The Real values of ``vrs``; outputs only (a host's call every step): read from the output
        array in one call, the values pythonfmu's getters give. pythonfmu's own loop (a type check and
        a getter call per value) was most of a host's time per step with the model's ~30 outputs."""
        rows = self._output_rows
        try:
            picked = [rows[vr] for vr in vrs]
        except (KeyError, TypeError):  # an input or a parameter among them, or an unknown reference
            return super().get_real(vrs)
        y = self._y.tolist()
        return [y[i] for i in picked]

    # ---------------------------------------------------------------- model description
    def to_xml(self, model_options=dict()):
        from reducer_fmu.fmu.cosim_capabilities import CoSimCapabilities, set_cosimulation_capabilities
        from reducer_fmu.fmu.description import annotate_model_description
        root = super().to_xml(model_options)
        root.set("description", iface.model_description_text(iface.model_outputs(self._base)))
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
        return iface.interface_table(self._vars)

    # ---------------------------------------------------------------- setters
    def _set_flag(self, value: bool):
        if self._initialized:
            self.log(f"parameter {OPERATING_POINT_TABLES} is fixed: set it before initialisation; ignored",
                     Fmi2Status.warning)
            return
        self.operating_point_tables = value

    def _set_parameter(self, p: iface.Parameter, value):
        if self._initialized:
            self.log(f"parameter {p.name} is fixed: set it before initialisation; {iface.plain(value)} ignored",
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
            self.status = STATUS_DISCARD
            self._refuse(f"{msg}; every do_step will be discarded", Fmi2Status.error)

    def _configure(self):
        overrides, changed = configuration.parameter_overrides(self, self._parameters, self._defaults)
        cutoff, gain = float(self.cutoff_frequency), float(self.excitation_gain)
        if not cutoff > 0.0:
            raise ValueError(f"parameter cutoff_frequency must be > 0 Hz, got {iface.plain(cutoff)}")
        if not gain >= 0.0:
            raise ValueError(f"parameter excitation_gain must be >= 0 (1 physical, 0 none), got {iface.plain(gain)}")
        base = self._base
        try:
            m = model_file.with_overrides(base, **overrides) if overrides else base
        except ModelError as exc:
            raise ValueError(f"invalid parameter value ({', '.join(changed)}): {exc}") from None
        if any(k.startswith("damping.ratio") for k in overrides) and m.damping.rayleigh_from != "modal_ratios":
            self.log("modal_damping_ratio_1/2 have no effect: the model's [damping] uses "
                     "rayleigh_from = coefficients", Fmi2Status.warning)
        speed0, torque0 = float(self.motor_speed), float(self.motor_torque)
        self._bracket = None
        tables, tables_key, self._bracket = configuration.excitation_tables(
            m, base, self._res, changed, self.operating_point_tables, torque0, speed0, self.log)
        channels = tuple(c for c in dynamics.mesh_forces.CHANNELS if getattr(self, f"channel_{c}"))
        mesh_model = "nonlinear" if self.nonlinear_mesh else "linear"
        dm = configuration.dynamic_model(m, tables, tables_key, cutoff, gain, channels, mesh_model,
                                         resources=self._res, log=self.log)
        speed, torque = float(self.motor_speed), float(self.motor_torque)
        try:
            x = dynamics.initial_state(dm, speed, torque, 0.0, self._start_time)
        except dynamics.InputError as exc:
            raise ValueError(f"inputs at initialisation: {exc}") from None
        self._dm = dm
        self._propagators = StepPropagators(dm)
        self._config = (f"{self._info.get('module', '?')}|{m.hash}|{cutoff!r}|{gain!r}|{'+'.join(channels)}"
                        f"|{mesh_model}")
        core_text = self._start_core(dm, speed, torque)
        h_start = float(self.periodic_start_step)
        if not h_start >= 0.0:
            raise ValueError(f"parameter periodic_start_step must be >= 0 s (0: quasi-static start), got "
                             f"{iface.plain(h_start)}")
        if h_start > 0.0:
            x, core_text = self._periodic_start(dm, h_start, speed, torque, core_text)
        if self._core is None:
            self._x = x
            self._y[:-1] = dynamics.outputs(dm, self._propagators(iface.DEFAULT_STEP_S)[0], x, speed, torque)
            self._y[-1] = x[0]
        self._initialized, self._failure = True, None
        self.status, self.refused_steps = STATUS_OK, 0
        self._validity_warned = False
        self.log(f"initialised: {dm.n_modes} modes up to {cutoff:g} Hz, excitation gain {gain:g}, "
                 f"channels {', '.join(channels) or 'none'}, {mesh_model} mesh, model {m.hash}; {core_text}")
        self._check_validity(torque, speed)

    def _check_validity(self, torque, speed):
        """Log once per instance when the inputs reach a point outside the linear model (tables' flags)."""
        if self._dm.mesh_model != "linear":  # the nonlinear mesh models the contact loss the flags are about
            return
        msg = dynamics.validity_message(self._dm, torque, speed)
        if msg is not None:
            self._validity_warned = True
            self.log(f"{msg}; results there are outside what the linearised model can predict: the nonlinear "
                     f"mesh (parameter nonlinear_mesh = true) models contact loss "
                     f"(this warning is given once per instance)", Fmi2Status.warning)

    def _periodic_start(self, dm, h, speed, torque, text):
        """``(state, text)``: the start state on the periodic steady state for steps of ``h``
        (reducer_fmu.dynamics.periodic_start), in the compiled core when it runs (it keeps the state
        and outputs), else in numpy; a residual above the tolerance is logged as a warning."""
        from reducer_fmu.dynamics import periodic_start

        try:
            if self._core is not None:
                ratio, periods = self._core.periodic_start(h, speed, torque)
                x = self._core.state
            else:
                prop, chunks = self._propagators(h)

                def step(s):
                    for _ in range(chunks):
                        s = dynamics.step(dm, prop, s, speed, torque)[0]
                    return s
                x, ratio, periods = periodic_start.periodic_state(dm, speed, torque, canonical_step(h), step, 0.0,
                                                                  self._start_time)
        except ValueError as exc:  # InputError, CoreError
            text = str(exc)
            raise ValueError(text if text.startswith("periodic_start_step") else f"periodic_start_step: {text}") from None
        if ratio > periodic_start.RESIDUAL_TOLERANCE:
            self.log(f"periodic start: the residual over a period is still {ratio:.2g} of the quasi-static start's "
                     f"after {periods} periods (tolerance {periodic_start.RESIDUAL_TOLERANCE:g}): the run starts "
                     f"there, with that share of the start transient", Fmi2Status.warning)
        return x, f"{text}; periodic start for steps of {h:.9g} s ({periods} periods, residual {ratio:.1e})"

    def _start_core(self, dm, speed, torque) -> str:
        """Step in the compiled core when it loads (same numbers as numpy to 1e-12); say which."""
        self._core = None  # a core that fails to start leaves none
        self._core, text = compiled_core.start_core(self._res, dm, speed, torque, self._start_time)
        if self._core is not None:
            self._x, self._y = self._core.state, self._core.outputs
        return text

    def log(self, msg: str, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu's log with the message made safe for the host's printf (FMI 2.0: the message is a
        format string, so a '%' is written '%%'); a warning also goes to standard error (module
        docstring), since pythonfmu forwards nothing unless the host turned debug logging on."""
        super().log(str(msg).replace("%", "%%"), status, category)
        if status == Fmi2Status.warning and getattr(self, "_stderr_warnings_left", 0) > 0:
            self._stderr_warnings_left -= 1
            more = "" if self._stderr_warnings_left else " (further warnings go to the FMI logger only)"
            print(f"{MODEL_IDENTIFIER} {self.instance_name}: warning: {msg}{more}", file=sys.stderr, flush=True)

    def _refuse(self, msg: str, status=Fmi2Status.discard) -> bool:
        """Say a refusal every way pythonfmu allows (module docstring); returns False (fmi2Discard)."""
        self.log(msg, status)
        if self._stderr_left > 0:
            self._stderr_left -= 1
            more = "" if self._stderr_left else f" (further refusals are counted in refused_steps; {STDERR_ENV}=0 " \
                                                f"silences these lines)"
            print(f"{MODEL_IDENTIFIER} {self.instance_name}: {msg}{more}", file=sys.stderr, flush=True)
        return False

    def do_step(self, current_time, step_size):
        try:
            ok = self._do_step(float(current_time), float(step_size))
        except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal
            ok = self._refuse(f"do_step at t = {iface.plain(current_time)} s: internal error "
                              f"{type(exc).__name__}: {exc}; step discarded")
        if not ok:
            self.status = STATUS_DISCARD
            self.refused_steps += 1
        return ok

    def _do_step(self, t: float, h: float) -> bool:
        if not self._initialized:
            return self._refuse(f"do_step at t = {iface.plain(t)} s: the instance cannot step: "
                                f"{self._failure or 'it is not initialised'}; step discarded")
        if not (h > 0.0 and h <= MAX_STEP_S):
            return self._refuse(f"do_step at t = {iface.plain(t)} s: communication step {iface.plain(h)} s must be "
                                f"> 0 and <= {MAX_STEP_S:g} s; step discarded")
        own = float(self._x[1])
        jumped = not abs(t - own) <= TIME_TOLERANCE * h
        speed, torque = float(self.motor_speed), float(self.motor_torque)
        if self._bracket is not None:
            t_lo, t_hi, s_lo, s_hi = self._bracket
            if not (t_lo <= torque <= t_hi and s_lo <= speed <= s_hi):
                return self._refuse(f"do_step at t = {iface.plain(t)} s: inputs {iface.plain(torque)} N.m, "
                                    f"{iface.plain(speed)} rad/s leave the excitation tables built for the operating "
                                    f"point ({OPERATING_POINT_TABLES} = true: {t_lo:g}-{t_hi:g} N.m, "
                                    f"{s_lo:.6g}-{s_hi:.6g} rad/s); step discarded")
        try:
            if self._core is not None:  # either mesh model, either flank (evr_core.c dispatches)
                self._core.step(h, speed, torque)
            else:
                prop, chunks = self._propagators(h)
                x = self._x
                for _ in range(chunks):
                    x, y = dynamics.step(self._dm, prop, x, speed, torque)
                self._x[:] = x
                self._y[:-1] = y
                self._y[-1] = x[0]
        except ValueError as exc:  # dynamics.InputError, native_core.CoreError
            return self._refuse(f"do_step at t = {iface.plain(t)} s: {exc}; step discarded, state kept at "
                                f"t = {iface.plain(own)} s")
        self._x[1] = t + h  # the host's clock: no drift between its sum of steps and ours
        if jumped:
            # FMI: the master passes the FMU's own time unless it restored a state; after a
            # refused step hosts often move on, so the jump is accepted and said
            self.log(f"do_step: currentCommunicationPoint {iface.plain(t)} s differs from the FMU's time "
                     f"{iface.plain(own)} s by {t - own:.6g} s; accepted: the FMU's time jumped to "
                     f"{iface.plain(t)} s (the interval was not simulated)", Fmi2Status.warning)
            self.status = STATUS_WARNING
        else:
            self.status = STATUS_OK
        if not self._validity_warned:
            self._check_validity(torque, speed)
        return True

    def terminate(self):
        if self.refused_steps and os.environ.get(STDERR_ENV, "1") != "0":
            print(f"{MODEL_IDENTIFIER} {self.instance_name}: terminated after {self.refused_steps} refused "
                  f"communication step(s)", file=sys.stderr, flush=True)

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        if not self._initialized:
            return fmu_state.refused("state taken while the instance could not step "
                                     f"({self._failure or 'not initialised'})")
        return {"schema": fmu_state.STATE_SCHEMA, "config": self._config, "x": self._x.copy(), "y": self._y.copy(),
                "inputs": np.array([self.motor_speed, self.motor_torque], dtype=float),
                "counters": np.array([self.status, self.refused_steps], dtype=float)}

    def _set_fmu_state(self, state):
        reason = fmu_state.check_state(state, self._config if self._dm is not None else None,
                                       self._x.shape, self._y.shape)
        if reason is not None:
            if self._initialized:
                self._failure = f"a refused FMU state was set ({reason}); set a valid state to continue"
                self._initialized = False
                self._refused_state = True
            self.log(f"fmi2SetFMUstate refused: {reason}; the state is unchanged and do_step is "
                     f"discarded until a valid state is set", Fmi2Status.error)
            return
        self._x[:] = state["x"]  # in place: with the compiled core these are its arrays
        self._y[:] = state["y"]
        self.motor_speed, self.motor_torque = (float(v) for v in state["inputs"])
        self.status, self.refused_steps = (int(v) for v in state["counters"])
        if self._refused_state:
            self._initialized, self._failure, self._refused_state = True, None, False

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return fmu_state.to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        return fmu_state.from_bytes(data, MODEL_IDENTIFIER)


class _OutputNames:
    """The slice of a DynamicModel :func:`iface.variables` reads before the model exists: its
    acceleration rows from the model file (the seats, then ``[[sensors]]``)."""

    cutoff_hz = dynamics.DEFAULT_CUTOFF_HZ

    def __init__(self, model):
        self.acc_names = dynamics.acc_output_names(model)
