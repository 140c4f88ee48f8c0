"""One DOE study: its factors, nested design, sampling plan, run specs and identity.

:func:`prepare_study` derives everything from the model and the FMU (settling from the
model's slowest mode, the window of whole excitation periods, the tracked orders, the
FMU's parameters); :func:`assemble_study` builds the design and run specs from those parts
(tests call it directly). The headline metrics are the housing's at the output-side
bearing seat (:data:`HEADLINE_SEAT`), as the study's accelerometer, in X, Y and Z.
Method: docs/doe.md.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from reducer_fmu.model.schema import DEFAULT_MODEL, with_overrides
from reducer_fmu.model.units import DEG, RPM, UM

from . import metrics as doe_metrics
from . import records as records
from .design import NESTED_DESIGN, batch_sizes, design_points, is_power_of_two, nested_design, resolve_factors
from .metrics import SamplingPlan, metric_columns, sampling_plan
from .worker import FmuSource, build_specs
from harness.orders.model_orders import tracked_orders
from harness.runup.ramp import CHANNELS, OptionError
from harness.runup.fmu_cache import cached_fmu
from harness.runup.fmu_model import modal_table, model_and_fmu
from harness.runup.settings import DEFAULT_SAMPLE_RATE

HEADLINE_SEAT = "output_right"
EXTRA_CHANNELS = ("dte", "mesh_force")
DEFAULT_SAMPLES = 32
DEFAULT_MAX_SAMPLES = 128
#: Study factor -> (FMU parameter, SI value per unit of the factor): the unit conversion
#: at the edge. Any Real parameter of the FMU is also a factor under its own name (SI).
FACTOR_PARAMETERS: dict[str, tuple[str, float]] = {
    "ra_um": ("Ra", UM),
    "waviness_pp_um": ("waviness_pp", UM),
    "waviness_angle_deg": ("waviness_angle", DEG),
}
DAMPING_PARAMETERS = ("mesh_damping_ratio", "modal_damping_ratio", "modal_damping_ratio_1", "modal_damping_ratio_2")
#: An order whose median amplitude is below this fraction of its channel's RMS is
#: "negligible": analysed and reported, flagged, and it does not hold the adaptive study back. Set
#: when the settled runs were periodic only to ~1e-4 of the RMS (the mesh-cycle settling steps'
#: artefact, docs/doe.md section 1); the periodic start repeats to ~1e-9, and the rule stays as a
#: threshold of significance against the channel's level.
NEGLIGIBLE_ORDER_RATIO = 1e-3
OPERATING_POINT_TABLES = "operating_point_tables"  # the FMU's Boolean (reducer_fmu.fmu.variables)
NONLINEAR_MESH = "nonlinear_mesh"  # the FMU's Boolean mesh model
PERIODIC_START_STEP = "periodic_start_step"  # the FMU's start on the periodic steady state (reducer_fmu.fmu.variables)
STARTS = ("periodic", "settle")
MESHES = ("nonlinear", "linear")



# ---------------------------------------------------------------------------- study
@dataclass
class Study:
    """Everything a study needs, from :func:`prepare_study` (SI inside, units in names).

    ``specs`` is the nested design up to ``design_size`` runs; a batch of ``n`` runs is
    ``specs[:n]``.
    """

    fmu: FmuSource
    rpm: float
    torque_nm: float
    factors: list
    unit_samples: np.ndarray
    seed: int
    specs: list
    plan: SamplingPlan
    channels: tuple
    units: dict
    orders: list
    metric_names: list
    columns: list
    identity: dict
    info: dict
    samples: int = DEFAULT_SAMPLES
    max_samples: int = DEFAULT_MAX_SAMPLES
    warnings: list = field(default_factory=list)

    @property
    def design_size(self) -> int:
        return len(self.specs)


def _check_operating_point(model, rpm: float, torque: float) -> None:
    top = model.tables.speed[-1] / RPM
    lo, hi = model.tables.torque[0], model.tables.torque[-1]
    if not (math.isfinite(rpm) and 0 < rpm <= top * (1 + 1e-9)):
        raise OptionError(f"--rpm {rpm:g}: must be > 0 and at most the excitation tables' top speed {top:g} rpm")
    if not (lo <= torque <= hi):
        raise OptionError(f"--torque {torque:g} N.m is outside the model's excitation tables "
                          f"({lo:g} - {hi:g} N.m; coast, torque <= 0, is not modelled)")


def _fmu_variables(fmu_path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    return {v.name: v for v in md.modelVariables}


def _num(text):
    return None if text in (None, "") else float(text)


def _least_damped_model(model, factors, variables):
    """The model with each damping factor at its least damped admissible end (settling bound)."""
    from reducer_fmu.fmu.variables import PARAMETERS

    keys = {p.name: p for p in PARAMETERS}
    overrides = {}
    for f in factors:
        if f.parameter in DAMPING_PARAMETERS and f.parameter in keys:
            low = f.low * f.scale
            vmin = _num(variables[f.parameter].min)
            if vmin is not None:
                low = max(low, vmin)  # runs below the FMU's minimum fail; they do not settle slower
            overrides[keys[f.parameter].key] = low / keys[f.parameter].scale
    return with_overrides(model, **overrides) if overrides else model


MODES_SIDECAR = ".modes-{}.npz"  # beside a cached FMU: <fmu>.modes-<model hash>.npz


def study_modal_table(model, fmu_file):
    """:func:`harness.runup.fmu_model.modal_table` of ``model``, kept beside an FMU of the FMU cache.

    The settling bound needs the structure's modes (the whole structure built and solved in this
    process, ~10 CPU-s on the default model, before any run starts). The cache's folder names carry
    the model hash and the ``reducer_fmu`` code digest, so the table is stored beside the FMU under
    the hash of the model it was computed for (the least-damped one) and read by every later study
    of that FMU; an FMU elsewhere (``--fmu``) gets no file beside it (its folder is the user's).
    """
    import os
    from pathlib import Path

    from harness.runup import fmu_cache

    fmu_file = Path(fmu_file)
    side = fmu_file.with_name(fmu_file.name + MODES_SIDECAR.format(model.hash))
    cached = fmu_file.resolve().is_relative_to(Path(fmu_cache.CACHE_DIR).resolve())
    if cached and side.exists():
        try:
            with np.load(side, allow_pickle=False) as d:
                return d["frequencies_hz"], [str(t) for t in d["descriptions"]], d["zeta"]
        except Exception:  # noqa: BLE001 - unreadable (BadZipFile, a torn file): recomputed, written again
            pass
    nat_hz, descriptions, zeta = modal_table(model)
    if cached:
        tmp = side.with_name(f"{side.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as f:
                np.savez(f, frequencies_hz=nat_hz, descriptions=np.asarray(descriptions, dtype=str), zeta=zeta)
            os.replace(tmp, side)  # whole or not at all: another study may read it now
        except OSError:
            tmp.unlink(missing_ok=True)  # a read-only cache: the next study computes it again
    return nat_hz, descriptions, zeta


def study_mesh(variables, mesh: str = "nonlinear") -> tuple[tuple, str]:
    """``(fixed parameters, what)``: the mesh model every run of the study takes, set explicitly
    (FMU parameter ``nonlinear_mesh``) rather than left to the FMU's default.

    ``"nonlinear"`` (the DOE's default): the per-slice contact law, right inside and outside the
    linear model's validity. The study's own runs leave it: on the default model at 4400 rpm,
    50 N.m the waviness factor (2.5 - 10 um) loses contact at up to 62 % of the mesh positions
    in 5 of 8 runs (their tables' flags), where the linear mesh is outside its range.
    ``"linear"``: the linearised mesh (each run's FMU warns when its point is outside the
    linear model's validity). Both start periodic (:mod:`reducer_fmu.dynamics.periodic_start`).
    """
    if mesh not in MESHES:
        raise OptionError(f"--mesh must be one of {', '.join(MESHES)}, got {mesh!r}")
    v = variables.get(NONLINEAR_MESH)
    if v is not None and v.causality == "parameter":
        return ((NONLINEAR_MESH, mesh == "nonlinear"),), mesh
    fixed = v is not None and str(v.start).lower() in ("true", "1")
    if fixed != (mesh == "nonlinear"):
        raise OptionError(f"--mesh {mesh}: this FMU's mesh is fixed {'nonlinear' if fixed else 'linear'} (a native FMU "
                          f"without the contact law): rebuild it or pass --mesh {'nonlinear' if fixed else 'linear'}")
    return (), mesh


def factor_aliases(model) -> dict[str, tuple[str, float]]:
    """:data:`FACTOR_PARAMETERS` and, for every waviness component of ``model`` (the FMU's
    ``waviness_<k>_pp``, ``gear_waviness_angle``, ...: :func:`reducer_fmu.fmu.variables.parameters_for`),
    its Real fields in display units: ``waviness_2_pp_um``, ``gear_waviness_angle_deg``,
    ``waviness_3_phase_deg``, ..., and every flank micro-geometry amount: ``pinion_lead_crowning_um``,
    ``gear_tip_relief_um``, ... (a raw parameter name is a factor in SI all the same)."""
    from reducer_fmu.fmu.variables import parameters_for

    out = dict(FACTOR_PARAMETERS)
    for p in parameters_for(model):
        flank = "waviness" in p.name or ".modification." in (p.key or "")  # waviness, micro-geometry amounts
        if flank and not (p.integer or p.boolean) and p.display_unit:
            out.setdefault(f"{p.name}_{p.display_unit}", (p.name, p.scale))
    return out


def wavy_model(model, factors):
    """The model as the study's wavy runs see it: each waviness amplitude that a factor varies
    (any component of either member) at the top of the factor's range, so a model without that
    waviness of its own gets the period and the orders its runs will have; else the model itself."""
    from reducer_fmu.fmu.variables import parameters_for

    amplitudes = {p.name: p for p in parameters_for(model) if "waviness" in p.name and p.name.endswith("_pp")}
    overrides = {amplitudes[f.parameter].key: f.high * f.scale / amplitudes[f.parameter].scale
                 for f in factors if f.parameter in amplitudes and f.high > 0}
    return with_overrides(model, **overrides) if overrides else model


def study_orders(model, factors, max_order: float | None = None) -> list:
    """The orders a study tracks: the run-up's :func:`harness.orders.model_orders.tracked_orders` of
    :func:`wavy_model`, with the run-up's default top order unless ``max_order`` is given."""
    return tracked_orders(wavy_model(model, factors), max_order)


def minimum_samples(n_factors: int) -> int:
    """Fewest runs the contribution analysis takes: one more than the full quadratic's
    ``1 + 2k + k(k-1)/2`` terms (the leave-one-out Q2 needs a spare run), 11 for 3 factors."""
    from .surrogates import quadratic_terms

    return len(quadratic_terms(range(int(n_factors)))) + 1


def factor_count(factor_specs) -> int:
    """How many factors ``--factor`` leaves, known before the FMU is built: the defaults, plus every
    name that neither overrides a default nor sets a default's FMU parameter (which replaces it)."""
    from .design import DEFAULT_FACTORS, parse_factor

    names = set(DEFAULT_FACTORS)
    replaced = {FACTOR_PARAMETERS[n][0] for n in DEFAULT_FACTORS if n in FACTOR_PARAMETERS}
    for spec in factor_specs or ():
        try:
            name = parse_factor(spec)[0]
        except ValueError:
            continue  # reported with its text by the full resolution
        if name not in names and name not in replaced:
            names.add(name)
    return len(names)


def check_sample_count(samples: int, n_factors: int) -> None:
    """Refuse a first batch too small for the analysis that follows it, before anything is built or run."""
    need = minimum_samples(n_factors)
    if samples < need:
        raise OptionError(f"--samples {samples} is too few: the contribution analysis of {n_factors} factors fits a "
                          f"full quadratic of {need - 1} terms and needs at least {need} runs; use --samples {need} "
                          f"or more (default {DEFAULT_SAMPLES})")


def prepare_study(model_path=DEFAULT_MODEL, fmu_path=None, rpm: float = 4400.0, torque: float = 50.0,
                  samples: int = DEFAULT_SAMPLES, seed: int = 0, factor_specs=(),
                  settling_time_constants: float = 5.0, settling_time: float | None = None,
                  mesh_cycles: int = 46, sample_rate: float = DEFAULT_SAMPLE_RATE, quiet: bool = True,
                  max_samples: int | None = None, design_size: int | None = None,
                  max_order: float | None = None, fmu_kind: str = "python", start: str | None = None,
                  mesh: str = "nonlinear", phases=None, ready=None) -> Study:
    """Design, sampling plan and run specs of one study (builds/caches the FMU if needed).

    Parameters are the command's options (rpm, N.m, s, Hz). ``design_size``: runs of the
    nested design to generate (default ``max_samples``; more when runs.csv holds an
    earlier, larger budget's runs). ``fmu_kind``: the FMU built from the model when no
    ``fmu_path`` is given (:data:`harness.runup.fmu_cache.FMU_KINDS`). ``start``: ``"periodic"`` (each run
    starts on the periodic steady state, FMU parameter ``periodic_start_step``: no settling) or
    ``"settle"`` (the settling time first); default periodic, or settle when ``settling_time`` is given.
    ``mesh``: the runs' mesh model (:func:`study_mesh`). ``phases``: a :class:`harness.doe.phases.Phases`
    that gets the FMU's build (or cache look-up) as phase "FMU". ``ready()`` is called once the options
    are checked against the FMU (built, its factors resolved), before the modal table and the design
    (``reducer doe`` starts its cluster there, not for a mistyped factor). Raises OptionError or
    :class:`harness.doe.design.StudyError` for options that cannot work.
    """
    from reducer_fmu.fmu.build import read_build_info
    from reducer_fmu.excitation.geometry import pair_geometry
    from reducer_fmu.excitation.waviness import excitation_period

    max_samples = max(int(samples), DEFAULT_MAX_SAMPLES) if max_samples is None else max_samples
    if int(samples) != samples or samples < 2:
        raise OptionError(f"--samples must be an integer >= 2, got {samples}")
    if int(max_samples) != max_samples or max_samples < samples:
        raise OptionError(f"--max-samples ({max_samples}) must be an integer >= --samples ({samples})")
    if not (settling_time_constants > 0):
        raise OptionError(f"--settling-time-constants must be > 0, got {settling_time_constants}")
    if settling_time is not None and not (settling_time >= 0 and math.isfinite(settling_time)):
        raise OptionError(f"--settling-time must be >= 0 s, got {settling_time}")
    if not (sample_rate > 0 and math.isfinite(sample_rate)):
        raise OptionError(f"--sample-rate must be > 0 Hz, got {sample_rate}")
    if mesh_cycles < 1:
        raise OptionError(f"--mesh-cycles must be >= 1, got {mesh_cycles}")
    if start is None:
        start = "settle" if settling_time is not None else "periodic"
    if start not in STARTS:
        raise OptionError(f"--start must be one of {', '.join(STARTS)}, got {start!r}")
    model, fmu_file = model_and_fmu(model_path, fmu_path)
    build_from = None if fmu_file else model_path
    _check_operating_point(model, rpm, torque)
    if fmu_file is None:
        t_fmu = time.perf_counter()
        fmu_file = cached_fmu(build_from, quiet=quiet, kind=fmu_kind)
        if phases is not None:
            phases.add("FMU", time.perf_counter() - t_fmu)
    variables = _fmu_variables(fmu_file)
    # a native FMU's build constants (surface errors) are factors too: each run rewrites its
    # resource file (harness.doe.worker)
    tunable = {n: v.type for n, v in variables.items() if v.causality == "parameter"}
    params = {**tunable, **{n: v.type for n, v in variables.items()
                            if v.causality == "local" and v.variability == "constant"}}
    factors = resolve_factors(factor_specs, params, factor_aliases(model))
    warnings = []
    for f in factors:
        v = variables[f.parameter]
        lo_si, hi_si = f.low * f.scale, f.high * f.scale
        vmin, vmax = _num(v.min), _num(v.max)
        if (vmin is not None and lo_si < vmin) or (vmax is not None and hi_si > vmax):
            warnings.append(f"factor {f.name} = {f.low:g}..{f.high:g} leaves the FMU's range of {f.parameter} "
                            f"[{vmin}, {vmax}]{' ' + v.unit if v.unit else ''}: runs outside it will fail")
    if not is_power_of_two(int(samples)):
        warnings.append(f"--samples {samples} is not a power of two: that batch is not exactly Latin-hypercube "
                        f"stratified (the doubling batches after it are)")
    channels = tuple(CHANNELS) + EXTRA_CHANNELS
    missing = [c for c in channels if c not in variables]
    if missing:
        raise OptionError(f"{fmu_file}: no output(s) {missing} (not a reducer FMU?)")
    if ready is not None:
        ready()
    units = {c: variables[c].unit or "" for c in channels}

    # settling: slowest free decay among the modes the FMU integrates
    cutoff = max([_num(variables["cutoff_frequency"].start) or math.inf]
                 + [f.high * f.scale for f in factors if f.parameter == "cutoff_frequency"])
    nat_hz, descriptions, zeta = study_modal_table(_least_damped_model(model, factors, variables), fmu_file)
    keep = (nat_hz > 0) & (nat_hz <= cutoff)
    tau = np.where(keep, 1.0 / (np.maximum(zeta, 1e-300) * 2 * math.pi * nat_hz), 0.0)
    slowest = int(np.argmax(tau))
    t_settle_model = doe_metrics.settling_time(nat_hz, zeta, settling_time_constants, cutoff)
    t_settle = t_settle_model if settling_time is None else float(settling_time)

    # window: whole excitation periods of the wavy pinion if any run has waviness
    period_model = wavy_model(model, factors)
    g = pair_geometry(model.pair)
    period = excitation_period(g, period_model.surface)
    speed = rpm * RPM
    mesh_fixed, mesh = study_mesh(variables, mesh)
    if start == "periodic" and PERIODIC_START_STEP not in tunable:
        warnings.append(f"the runs settle for {t_settle:.3g} s: this FMU has no parameter {PERIODIC_START_STEP} "
                        f"(built before it)")
        start = "settle"
    plan = sampling_plan(speed, g.mesh_angle, period, t_settle if start == "settle" else 0.0, mesh_cycles, sample_rate)
    orders = study_orders(model, factors, max_order)
    # a native FMU has whole-grid tables (the flag is one of its build constants)
    fixed = ((OPERATING_POINT_TABLES, True),) if OPERATING_POINT_TABLES in tunable else ()
    fixed += mesh_fixed
    if start == "periodic":  # the window's own step: the start is periodic for exactly these steps
        fixed += ((PERIODIC_START_STEP, plan.step_s),)

    build = read_build_info(fmu_file)
    model_info = {
        "fmu_file": str(fmu_file), "model_name": model.meta.name,
        "start": start, "mesh": mesh,
        "settling": {"time_s": t_settle if start == "settle" else 0.0, "from_model_s": t_settle_model,
                     "n_time_constants": settling_time_constants,
                     "given": settling_time is not None, "cutoff_hz": cutoff, "step_s": plan.settle_step_s,
                     "slowest_mode": {"frequency_hz": float(nat_hz[slowest]), "zeta": float(zeta[slowest]),
                                      "description": str(descriptions[slowest]),
                                      "time_constant_s": float(tau[slowest])}},
        "window": {"excitation_period_rad": period},
        "fmu_operating_point_tables": bool(fixed),
    }
    return assemble_study(FmuSource.of(fmu_file), build, rpm, torque, factors, samples, seed, plan, channels,
                          units, model_info, warnings, max_samples=max_samples,
                          design_size=design_size, orders=orders, fixed_parameters=fixed)


def assemble_study(fmu: FmuSource, build_info: dict, rpm: float, torque: float, factors: list,
                   samples: int, seed: int, plan: SamplingPlan, channels, units: dict,
                   model_info: dict, warnings=(), *, max_samples: int | None = None,
                   design_size: int | None = None, orders=(), fixed_parameters=()) -> Study:
    """The design, run specs, runs.csv columns and study identity from the model-derived parts.

    ``build_info``: the FMU's ``build_info.json`` (model hash, package digest);
    ``model_info``: settling and window facts for study.json and the report; ``orders``:
    :class:`harness.orders.model_orders.TrackedOrder` list.
    """
    max_samples = int(samples) if max_samples is None else int(max_samples)
    n_design = max(max_samples, int(design_size or 0), int(samples))
    box = {f.name: (f.low, f.high) for f in factors}
    design = nested_design(box, n_design, int(seed))
    points = design_points(box, design.samples, int(seed))
    order_values = [o.order for o in orders]
    specs = build_specs(factors, points, rpm * RPM, torque, plan, channels,
                        record_extra=(("rpm", float(rpm)), ("torque_nm", float(torque))), orders=order_values,
                        fixed_parameters=fixed_parameters)
    metric_names = metric_columns(channels, units, order_values)
    columns = records.csv_columns([f.name for f in factors] + ["rpm", "torque_nm"], metric_names)
    identity = {
        "fmu": {"model_hash": build_info.get("model_hash"), "package_digest": build_info.get("package_digest")},
        "rpm": float(rpm), "torque_nm": float(torque),
        "factors": [[f.name, f.low, f.high, f.parameter, f.scale] for f in factors],
        "design": NESTED_DESIGN, "seed": int(seed),
        "sampling": {"step_s": plan.step_s, "n_settle": plan.n_settle, "settle_step_s": plan.settle_step_s,
                     "n_window": plan.n_window},
        "channels": list(channels), "orders": order_values, "fixed_parameters": [list(p) for p in fixed_parameters],
    }
    info = {
        **model_info,
        "design": {"kind": NESTED_DESIGN, "seed": int(seed), "first_batch": int(samples),
                   "max_samples": max_samples, "batches": batch_sizes(int(samples), max_samples)},
        "window": {**model_info.get("window", {}), "n_periods": plan.n_periods, "mesh_cycles": plan.mesh_cycles,
                   "duration_s": plan.window_s, "sample_rate_hz": plan.sample_rate_hz,
                   "samples_per_mesh_cycle": plan.samples_per_mesh_cycle, "samples_per_rev": plan.samples_per_rev,
                   "revolutions": plan.window_revolutions},
        "simulated_time_per_run_s": plan.settle_s + plan.window_s,
        "headline_channel": f"housing.{HEADLINE_SEAT}",
        "tracked_orders": [{"order": o.order, "label": o.label, "kind": o.kind} for o in orders],
        "metrics": {"p2p": "max - min over the window", "rms": "sqrt(mean((y - mean y)^2)) over the window",
                    "o<N>_rms": "RMS amplitude of order N (cycles per pinion revolution) over the window: exact DFT "
                                "bin of whole revolutions sampled synchronously"},
        "units": dict(units),
    }
    return Study(fmu, float(rpm), float(torque), list(factors), design.unit_samples, int(seed), specs, plan,
                 tuple(channels), dict(units), list(orders), metric_names, columns, identity, info,
                 int(samples), max_samples, list(warnings))


# ---------------------------------------------------------------------------- headline
def headline_metrics(study: Study) -> list[str]:
    """Metric columns of the headline seat (3 directions x p2p, RMS, tracked orders)."""
    return [m for m in study.metric_names if m.startswith(f"housing.{HEADLINE_SEAT}.")]


def analysed_metrics(study: Study) -> list[str]:
    """Metrics contributions.json analyses: the headline ones and the dynamic TE's."""
    return [m for m in study.metric_names if m.startswith((f"housing.{HEADLINE_SEAT}.", "dte."))]


