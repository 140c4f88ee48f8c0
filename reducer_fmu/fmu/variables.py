"""The reducer FMU's variables, shared by both FMU kinds (pythonfmu and native C).

One ordered list (:func:`variables`) gives every variable's name, value reference, type,
causality, variability, start value and metadata (unit, display unit, range,
description, dependencies). The pythonfmu slave registers its variables in this order,
so pythonfmu numbers them as listed; the native build writes the same list into its
``modelDescription.xml`` and into the resource file (:mod:`reducer_fmu.fmu.native.resource`),
where the C code finds, per value reference, what the variable is.

Interface (SI on the wire; rpm, um, deg are display units only)
---------------------------------------------------------------
Inputs (held over a communication step): ``motor_speed`` (rad/s, pinion), ``motor_torque``
(N.m). Parameters (:func:`parameters_for` the model: :data:`PARAMETERS`, the excitation
channel switches :data:`CHANNEL_PARAMETERS` and one parameter per field of every
waviness component; variability fixed: set before ``fmi2ExitInitializationMode``; start
values are the model file's): ``Ra``, ``waviness_pp``, ``waviness_angle``,
``waviness_waves_per_rev`` (the first component of the pinion's waviness spectrum),
``mesh_damping_ratio``, ``modal_damping_ratio`` (``[damping] model = "modal"``, one ratio
for every mode) or ``modal_damping_ratio_1``/``_2`` (the Rayleigh target ratios; a parameter
appears only when the model file has its key), ``cutoff_frequency`` (Hz; with a Craig-Bampton
housing at most its fixed-interface modes' top / 1.5),
``excitation_gain``; Boolean ``channel_te``, ``channel_load_centre``,
``channel_friction``; ``waviness_phase``, ``waviness_<k>_{pp,angle,waves_per_rev,phase}``
for the pinion's components k = 2, 3, ..., and ``gear_waviness_...`` likewise for the
gear (k = 1 without the number). Real outputs
(:func:`output_names`): the acceleration rows of the DynamicModel
(``housing.<seat>.a<x,y,z>`` for the 4 bearing seats, then ``housing.<sensor>.a<x,y,z>``
per ``[[sensors]]`` entry, m/s2), ``dte`` (m), ``mesh_force`` (N), ``output_speed``
(rad/s), ``output_torque`` (N.m), ``mesh_power_loss`` (W), ``ste`` (m), ``pinion_angle``
(rad). Integer outputs (:data:`STATUS_OUTPUTS`): ``status``, the FMI status of the last
``fmi2DoStep`` (0 OK, 1 warning, 2 discard, 3 error) and ``refused_steps``, the count of
refused steps since initialisation, so a host that records outputs sees refusals even
with logging off.

Boolean parameter :data:`OPERATING_POINT_TABLES` (default false): the pythonfmu FMU
builds the excitation tables only at the (torque, speed) columns that the inputs at
initialisation interpolate from (:func:`reducer_fmu.excitation.tables.build_tables_at`, ~10x
faster initialisation, outputs identical there; a later input outside those columns is
discarded with a message). For constant-speed studies (``reducer doe`` sets it).

Real parameter ``periodic_start_step`` (s, default 0, both kinds): with h > 0 the modes start on
the periodic steady state of the inputs at initialisation for communication steps of h, which
must divide the excitation period (:mod:`reducer_fmu.dynamics.periodic_start`); ``reducer doe``
sets it to its window's step.

In the native FMU, parameters that need the Python preprocessor (surface errors,
cut-off, :data:`OPERATING_POINT_TABLES`; :attr:`Parameter.native`) are constants of the
build: declared ``causality="local" variability="constant"`` with the build's value
(the tables are the whole grid's); the others (damping ratios, excitation gain, channel
switches) stay tunable parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.model.keys import SCHEMA
from reducer_fmu.model.units import DEG, UM
from .description import VariableMeta

MODEL_IDENTIFIER = "EVReducer"
INPUTS = ("motor_speed", "motor_torque")
FIXED_OUTPUTS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss", "ste", "mesh_contact",
                 "contact_loss_time", "impact_count", "pinion_angle")
STATUS_OUTPUTS = ("status", "refused_steps")
OPERATING_POINT_TABLES = "operating_point_tables"
# whole nanoseconds (libcosim's clock): 20 us = 50 kHz, Nyquist 25 kHz above the 20 kHz cut-off
DEFAULT_STEP_S = 2e-5
DEFAULT_STOP_S = 1.0

# native kinds (the C code's variable table; reducer_fmu/fmu/native/evr_model.h)
(NATIVE_INPUT, NATIVE_OUTPUT, NATIVE_GAIN, NATIVE_DAMPING, NATIVE_SWITCH, NATIVE_CONSTANT, NATIVE_STATUS, NATIVE_MESH,
 NATIVE_PERIODIC) = range(9)


@dataclass(frozen=True)
class Parameter:
    """An FMU parameter: SI value = ``scale`` x model-file value of ``key`` (None: not a model key).

    ``native``: how the native FMU honours it: ``"constant"`` (fixed at build),
    ``"gain"``, ``"damping"`` (zeta is affine in it: :func:`reducer_fmu.fmu.native.resource.damping_basis`),
    ``"switch"`` or ``"mesh"`` (the mesh model; constant when the build carries no contact law).
    """

    name: str
    key: str | None
    scale: float
    unit: str | None
    display_unit: str | None
    description: str
    integer: bool = False
    native: str = "constant"
    boolean: bool = False


PARAMETERS = (
    Parameter("Ra", "surface.ra_um", UM, "m", "um",
              "arithmetic mean roughness Ra of both flanks (eq. 1)"),
    Parameter("waviness_pp", "surface.pinion.waviness_pp_um", UM, "m", "um",
              "peak-to-valley amplitude PP of the pinion flank waviness (eq. 7)"),
    Parameter("waviness_angle", "surface.pinion.waviness_angle_deg", DEG, "rad", "deg",
              "inclination of the pinion waviness crests to the tooth trace (eq. 5)"),
    Parameter("waviness_waves_per_rev", "surface.pinion.waviness_waves_per_rev", 1.0, None, None,
              "waviness waves around the whole pinion", integer=True),
    Parameter("mesh_damping_ratio", "damping.mesh_damping_ratio", 1.0, None, None,
              "mesh damping ratio zeta_m (eq. 32)", native="damping"),
    Parameter("modal_damping_ratio", "damping.modal_ratio", 1.0, None, None,
              "modal damping ratio of every structural mode ([damping] model = modal)", native="damping"),
    Parameter("modal_damping_ratio_1", "damping.ratio_1", 1.0, None, None,
              "Rayleigh damping target ratio at [damping].frequency_1_hz (eq. 29)", native="damping"),
    Parameter("modal_damping_ratio_2", "damping.ratio_2", 1.0, None, None,
              "Rayleigh damping target ratio at [damping].frequency_2_hz (eq. 29)", native="damping"),
    Parameter("cutoff_frequency", None, 1.0, "Hz", None,
              "modes up to this natural frequency are integrated; the others respond "
              "quasi-statically (residual mesh compliance)"),
    Parameter("excitation_gain", None, 1.0, None, None,
              "scale of the mesh excitation: 1 physical, 0 none (diagnostic)", native="gain"),
)
PARAMETER_BY_NAME = {p.name: p for p in PARAMETERS}

# the mesh model (reducer_fmu.dynamics.mesh_step): false = linear (the model file's [mesh] model by default)
NONLINEAR_MESH = Parameter("nonlinear_mesh", None, 1.0, None, None,
                           "mesh model (default: the model file's [mesh] model): false = linear (mean mesh "
                           "spring, tabulated STE, where the tables' validity flags allow), true = per-slice contact "
                           "law of both flanks with backlash, contact loss and impact, through zero torque",
                           boolean=True, native="mesh")

# the start state (reducer_fmu.dynamics.periodic_start): 0 = quasi-static, h > 0 = the periodic steady state
PERIODIC_START_STEP = Parameter("periodic_start_step", None, 1.0, "s", None,
                                "0: the modes start quasi-static; h > 0: they start on the periodic steady state of "
                                "the inputs at initialisation for communication steps of h (s), which must divide "
                                "the excitation period at that speed (linear mesh, drive flank): no settling needed",
                                native="periodic")

# one switch per excitation channel, in dynamics.mesh_forces.CHANNELS order: the native
# FMU's switch index is the channel's position there (core_resource writes it per column)
CHANNEL_PARAMETERS = tuple(
    Parameter(f"channel_{c}", None, 1.0, None, None, text, native="switch", boolean=True) for c, text in (
        ("te", "excitation channel: transmission error (loaded STE fluctuation along the mesh normal)"),
        ("load_centre", "excitation channel: moment of the mesh force moving along the face width and the path"),
        ("friction", "excitation channel: sliding-friction forces and their moments")))
assert tuple(p.name.removeprefix("channel_") for p in CHANNEL_PARAMETERS) == dynamics.mesh_forces.CHANNELS

_WAVINESS_FIELDS = (  # (parameter suffix, legacy key, component key, scale, unit, display unit, integer, text)
    ("pp", "waviness_pp_um", "pp_um", UM, "m", "um", False, "peak-to-valley amplitude PP"),
    ("angle", "waviness_angle_deg", "angle_deg", DEG, "rad", "deg", False,
     "inclination of the crests to the tooth trace"),
    ("waves_per_rev", "waviness_waves_per_rev", "waves_per_rev", 1.0, None, None, True, "waves around the whole gear"),
    ("phase", "waviness_phase_deg", "phase_deg", DEG, "rad", "deg", False, "phase at the reference point"),
)


# flank micro-geometry amounts (reducer_fmu.excitation.micro_geometry), per member, drive flank: <member>_<attr>
MODIFICATION_AMOUNTS = ("lead_crowning", "lead_slope", "end_relief", "profile_crowning", "profile_slope",
                        "tip_relief", "root_relief")


def modification_parameters() -> tuple:
    """One Real parameter per micro-geometry amount of each member's drive flank (m; um in the model file):
    ``pinion_lead_crowning``, ``gear_tip_relief``, ...; a model without the key has the key's default (0)."""
    table = dict(dict(dict(SCHEMA.subtables)["surface"].subtables)["pinion"].subtables)["modification"]
    keys = {k.attr: k for k in table.keys}
    return tuple(Parameter(f"{member}_{attr}", f"surface.{member}.modification.{keys[attr].name}", UM, "m", "um",
                           f"{member} flank modification: {keys[attr].doc}")
                 for member in ("pinion", "gear") for attr in MODIFICATION_AMOUNTS)


def model_parameters(m) -> tuple:
    """The :data:`PARAMETERS` that apply to model ``m`` (those whose model-file key it has:
    the Rayleigh ratios or the modal ratio, as its ``[damping]`` model has them)."""
    out = []
    for p in PARAMETERS:
        if p.key is not None:
            try:
                raw_get(m.raw, p.key)
            except (KeyError, IndexError):
                continue
        out.append(p)
    return tuple(out)


def parameters_for(m) -> tuple:
    """Every FMU parameter for model ``m``: its :func:`model_parameters`, the channel switches and
    one parameter per field of every waviness component of the model (module docstring)."""
    out = list(model_parameters(m)) + list(CHANNEL_PARAMETERS) + [NONLINEAR_MESH, PERIODIC_START_STEP]
    out += list(modification_parameters())
    have = {p.name for p in PARAMETERS} | {p.name for p in out}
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


def raw_get(raw: dict, dotted: str):
    """The model-file value at ``dotted`` (a numeric part indexes an array of tables)."""
    node = raw
    for part in dotted.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def file_value(p: Parameter, value):
    """SI parameter value -> model-file value (12 significant digits, so overrides hash stably)."""
    if p.integer:
        return int(value)
    if p.boolean:
        return bool(value)
    return float(f"{value / p.scale:.12g}")

_OUTPUT_TEXT = {
    "dte": ("m", "um", "dynamic transmission error along the transverse line of action"),
    "mesh_force": ("N", None, "dynamic contact force along the contact normal (static load included): "
                              "+ drive flank, - coast flank"),
    "output_speed": ("rad/s", "rpm", "output shaft speed"),
    "output_torque": ("N.m", None, "output shaft torque after the mesh sliding loss"),
    "mesh_power_loss": ("W", None, "mesh sliding friction power loss"),
    "ste": ("m", "um", "loaded static transmission error at the current pinion angle"),
    "mesh_contact": (None, None, "flank in contact at the step end: +1 drive, -1 coast, 0 neither (contact lost)"),
    "contact_loss_time": ("s", None, "time since initialisation with neither flank loaded (nonlinear mesh)"),
    "impact_count": (None, None, "re-engagements of a flank after a contact loss since initialisation "
                                 "(nonlinear mesh)"),
    "pinion_angle": ("rad", "deg", "pinion rotation since the start of the simulation (not wrapped)"),
}
_STATUS_TEXT = {
    "status": "FMI status of the last fmi2DoStep: 0 OK, 1 warning, 2 discard, 3 error (refused step)",
    "refused_steps": "number of refused communication steps since initialisation",
}


def acceleration_names(dm) -> tuple:
    """Names of the DynamicModel's acceleration rows (``housing.<seat>.a<x,y,z>``, then the sensors')."""
    names = getattr(dm, "acc_names", None)
    if names is not None:
        return tuple(names)
    return tuple(dynamics.OUTPUT_NAMES[:dm.phi_out.shape[0]])


def output_names(dm) -> tuple:
    """The FMU's Real outputs, in order: acceleration rows, then :data:`FIXED_OUTPUTS`."""
    return acceleration_names(dm) + FIXED_OUTPUTS


def model_outputs(m) -> tuple:
    """The Real outputs of the FMU of model file ``m`` without building its modal model (the same as
    :func:`output_names` of its DynamicModel): the seats' and ``[[sensors]]``' rows, then :data:`FIXED_OUTPUTS`."""
    return dynamics.acc_output_names(m) + FIXED_OUTPUTS


def parameter_default(p: Parameter, model) -> float | int | bool:
    """The start value of ``p`` for ``model`` (SI; a channel switch: the model's ``[channels]``)."""
    if p.key is not None:
        try:
            node = raw_get(model.raw, p.key)
        except (KeyError, IndexError):  # a key with a default (a flank modification the file leaves out)
            node = _schema_key(p.key).default
        return int(node) if p.integer else float(node) * p.scale
    if p.name == "cutoff_frequency":
        return float(dynamics.DEFAULT_CUTOFF_HZ)
    if p is PERIODIC_START_STEP:
        return 0.0
    if p is NONLINEAR_MESH:
        return model.mesh_model == "nonlinear"
    if p.boolean:
        return p.name.removeprefix("channel_") in dynamics.enabled_channels(model)
    return 1.0


def _schema_key(dotted: str):
    table = SCHEMA
    *tables, name = dotted.split(".")
    for t in tables:
        if t.isdigit():  # an item of an array of tables
            continue
        table = (dict(table.subtables) | dict(table.arrays))[t]
    return next(k for k in table.keys if k.name == name)


def parameter_bounds(p: Parameter) -> tuple:
    """(min, max) in SI from the model schema (a strict bound is written as the limit)."""
    if p.key is None:  # cutoff_frequency, excitation_gain (booleans have no bounds)
        return 0.0, None
    k = _schema_key(p.key)
    lo = k.ge if k.ge is not None else k.gt
    hi = k.le if k.le is not None else k.lt
    # 15 digits: 10 um is written 1e-05, not 9.999999999999999e-06
    return tuple(None if b is None else float(f"{b * p.scale:.15g}") for b in (lo, hi))


@dataclass(frozen=True)
class Variable:
    """One FMU variable. ``vr``: value reference (registration order); ``native``: (kind, index)
    in the C code's variable table."""

    name: str
    vr: int
    type: str  # "Real", "Integer" or "Boolean"
    causality: str
    variability: str
    start: float | int | None
    meta: VariableMeta
    native: tuple = field(default=(NATIVE_CONSTANT, 0))
    parameter: Parameter | None = None


def variables(model, dm, speed_axis, torque_axis, kind: str = "python") -> list[Variable]:
    """Every variable of the FMU of ``model`` with modal model ``dm`` and table axes (SI).

    ``kind``: ``"python"`` (all parameters fixed parameters) or ``"native"`` (the
    parameters the C code cannot honour are local constants).
    """
    top = float(speed_axis[-1])
    params = parameters_for(model)
    # the native FMU steps the nonlinear mesh only when its resource carries the contact law
    has_law = getattr(getattr(dm, "mesh_input", None), "law", None) is not None
    tunable = [p.name for p in params
               if kind == "python" or (p.native != "constant" and (p.native != "mesh" or has_law))]
    knowns = INPUTS + tuple(tunable)
    out: list[Variable] = []

    def add(**kw):
        out.append(Variable(vr=len(out), **kw))

    add(name="motor_speed", type="Real", causality="input", variability="continuous",
        start=float(model.operating.speed), native=(NATIVE_INPUT, 0),
        meta=VariableMeta(unit="rad/s", display_unit="rpm", min=0.0, max=top, nominal=float(model.operating.speed),
                          description="input shaft (motor, pinion) speed; 0 .. the tables' top speed; below the "
                                      "first table speed friction and STE are those of that speed"))
    add(name="motor_torque", type="Real", causality="input", variability="continuous",
        start=float(model.operating.torque), native=(NATIVE_INPUT, 1),
        meta=VariableMeta(unit="N.m", min=-float(torque_axis[-1]), max=float(torque_axis[-1]),
                          nominal=float(model.operating.torque),
                          description="input shaft torque: > 0 drive flank, < 0 coast flank (regeneration); "
                                      f"the linear mesh needs |T| >= {float(torque_axis[0]):g} N.m, the "
                                      "nonlinear mesh goes through zero"))
    n_damping = 0
    for p in params:
        lo, hi = parameter_bounds(p)
        fixed_here = kind == "native" and (p.native == "constant" or (p.native == "mesh" and not has_law))
        text = p.description + (" (fixed when the native FMU was built)" if fixed_here else "")
        meta = (VariableMeta(description=text) if p.integer or p.boolean else
                VariableMeta(unit=p.unit, display_unit=p.display_unit, min=lo, max=hi, description=text))
        if p.native == "damping" and not fixed_here:
            native = (NATIVE_DAMPING, n_damping)
            n_damping += 1
        elif p.native == "gain" and not fixed_here:
            native = (NATIVE_GAIN, 0)
        elif p.native == "switch" and not fixed_here:
            native = (NATIVE_SWITCH, dynamics.mesh_forces.CHANNELS.index(p.name.removeprefix("channel_")))
        elif p.native == "mesh" and not fixed_here:
            native = (NATIVE_MESH, 0)
        elif p.native == "periodic":
            native = (NATIVE_PERIODIC, 0)
        else:
            native = (NATIVE_CONSTANT, 0)
        add(name=p.name, type="Boolean" if p.boolean else "Integer" if p.integer else "Real",
            causality="local" if fixed_here else "parameter",
            variability="constant" if fixed_here else "fixed",
            start=parameter_default(p, model) if p.name != "cutoff_frequency" else float(dm.cutoff_hz),
            meta=meta, native=native, parameter=p)
    text = ("build the excitation tables only at the operating point of the inputs at initialisation "
            "(constant-speed studies); later inputs must stay in its table columns")
    add(name=OPERATING_POINT_TABLES, type="Boolean", causality="local" if kind == "native" else "parameter",
        variability="constant" if kind == "native" else "fixed", start=False,
        meta=VariableMeta(description=text + ("; fixed when the native FMU was built (whole-grid tables)"
                                              if kind == "native" else "")))
    for i, name in enumerate(output_names(dm)):
        if name.startswith("housing."):
            _, where, axis = name.split(".")
            where = f"bearing seat {where}" if where in dynamics.SEAT_ORDER else f"sensor {where}"
            unit, display, text = "m/s2", None, f"housing acceleration at {where}, global {axis[1]} axis"
        else:
            unit, display, text = _OUTPUT_TEXT[name]
        # computed in do_step only: no direct feed-through at a communication point
        add(name=name, type="Real", causality="output", variability="continuous", start=None,
            native=(NATIVE_OUTPUT, i),
            meta=VariableMeta(unit=unit, display_unit=display, description=text, dependencies=(),
                              initial_dependencies=knowns))
    for i, name in enumerate(STATUS_OUTPUTS):
        add(name=name, type="Integer", causality="output", variability="discrete", start=None,
            native=(NATIVE_STATUS, i),
            meta=VariableMeta(description=_STATUS_TEXT[name], dependencies=(), initial_dependencies=knowns))
    return out


def interface_table(vs: list[Variable]) -> dict:
    """``{name: VariableMeta}`` for :func:`reducer_fmu.fmu.description.annotate_model_description`."""
    return {v.name: v.meta for v in vs}


def plain(x) -> str:
    """A number for a log message: the shortest repr of the float (no numpy repr)."""
    x = float(x)
    return repr(x) if math.isfinite(x) else str(x)


def model_description_text(acc_names, kind: str = "") -> str:
    """The FMU's ``description``: the chain and the locations it has (from its acceleration outputs
    ``housing.<location>.a<x,y,z>``): the bearing seats and the ``[[sensors]]``, each named."""
    locs = list(dict.fromkeys(n.split(".")[1] for n in acc_names if n.startswith("housing.")))
    seats = [loc for loc in locs if loc in dynamics.SEAT_ORDER]
    sensors = [loc for loc in locs if loc not in seats]
    where = f"the {len(seats)} bearing seats ({', '.join(seats)})"
    if sensors:
        where += f" and {len(sensors)} sensor{'s' if len(sensors) > 1 else ''} ({', '.join(sensors)})"
    return (f"EV reducer gear whine{f' ({kind})' if kind else ''}: tooth-surface errors -> mesh excitation -> "
            f"modal structure -> housing acceleration at {len(locs)} locations: {where}")
