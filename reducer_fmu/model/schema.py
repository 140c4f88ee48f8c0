"""Model files: load a reducer description from TOML, validate it, convert to SI.

A model file (``models/*.toml``) labels its units in the key names (``_mm``,
``_um``, ``_deg``, ``_rpm``, ``_nm``); everything returned by :func:`load_model`
is SI (m, rad, rad/s, N.m, Pa, Pa.s). The schema below is the single place
that says which keys exist, their unit, their type and their physical bounds.

Every defect of a model file raises one :class:`ModelError` whose message names
the file and the key path, e.g. ``models/x.toml: [pair].helix_angle_deg: must be
< 90, got 95``.

A key with a ``default`` may be left out (older files keep loading with the behaviour
they had: e.g. ``[structure].form`` defaults to the study's 180-DOF form); a key whose
default is None is "required only where a cross-check says so" (the attribute is then
None). An ``array`` table is a TOML array of tables (``[[sensors]]``): a tuple of
dataclasses, empty when absent.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

DEFAULT_MODEL = "models/ev_reducer.toml"  # the model every job defaults to, relative to the repository root
MM = 1e-3
UM = 1e-6
DEG = math.pi / 180.0
RPM = 2.0 * math.pi / 60.0


class ModelError(ValueError):
    """A model file is malformed; the message names the file and the key."""


REQUIRED = object()  # marker: a key without a default


# --------------------------------------------------------------------------- schema
@dataclass(frozen=True)
class Key:
    """One key of a model file: its TOML name, SI attribute, type, scale, bounds."""

    name: str
    attr: str
    kind: str  # "int" | "float" | "str" | "float_list" | "choice" | "bool"
    scale: float = 1.0  # multiply the file value by this to get SI
    gt: float | None = None  # strict lower bound (file units)
    ge: float | None = None
    lt: float | None = None  # strict upper bound (file units)
    le: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None  # for float_list
    doc: str = ""
    default: Any = REQUIRED  # file-unit value used when the key is absent (REQUIRED: must be given)


@dataclass(frozen=True)
class Table:
    """A TOML table: its keys and sub-tables, turned into a frozen dataclass."""

    cls_name: str
    keys: tuple[Key, ...]
    subtables: tuple[tuple[str, "Table"], ...] = ()
    optional: bool = False  # whole table may be absent (then the attribute is None)
    array: bool = False  # a TOML array of tables ([[name]]): a tuple, () when absent
    # arrays of tables (TOML ``[[name]]``), each optional: absent = empty tuple
    arrays: tuple[tuple[str, "Table"], ...] = ()
    # names accepted here but built by a later step of parse_model (attribute None until then)
    deferred: tuple[str, ...] = ()


def _waviness_component_table() -> Table:
    return Table("WavinessComponent", (
        Key("pp_um", "pp", "float", UM, ge=0.0, le=100.0, doc="peak-to-valley amplitude PP (eq. 7)"),
        Key("waves_per_rev", "waves_per_rev", "int", ge=0,
            doc="waves q around the whole gear; a multiple of the tooth count is tooth-periodic, "
                "any other q a ghost order"),
        Key("angle_deg", "theta", "float", DEG, gt=-90.0, lt=90.0,
            doc="inclination of the crests to the tooth trace (eq. 5)"),
        Key("phase_deg", "phase", "float", DEG, doc="phase of the wave at the reference point"),
    ))


def _measured_table(name: str) -> Table:
    return Table(f"MeasuredFlanks{name.title()}", (
        Key("file", "file", "str",
            doc="measured profile and lead traces (CSV, docs/excitation.md), relative to the model file"),
        Key("use", "use", "choice", choices=("fit", "map"),
            doc="fit: the fitted sinusoidal components; map: the measured whole-gear map itself"),
        Key("drive_flank", "drive_flank", "choice", choices=("left", "right"),
            doc="which of the file's flanks is the drive flank (the other is not modelled)"),
        Key("max_components", "max_components", "int", ge=1, le=20,
            doc="most sinusoidal components the fit may use"),
    ), optional=True)


def _waviness_table(name: str) -> Table:
    # The four waviness_* keys are the first component of the member's waviness spectrum
    # (the layout of the first model files, kept); [[surface.<member>.components]] adds more.
    return Table(f"Waviness{name.title()}", (
        Key("waviness_pp_um", "pp", "float", UM, ge=0.0, le=100.0,
            doc="peak-to-valley amplitude PP of the waviness (eq. 7)"),
        Key("waviness_angle_deg", "theta", "float", DEG, gt=-90.0, lt=90.0,
            doc="inclination of the crests to the tooth trace, positive in the sense of the contact lines (eq. 5)"),
        Key("waviness_waves_per_rev", "waves_per_rev", "int", ge=0,
            doc="waves q around the whole gear (lobes from grinding)"),
        Key("waviness_phase_deg", "phase", "float", DEG,
            doc="phase of the wave at the reference point"),
    ), subtables=(("measured", _measured_table(name)),),
        arrays=(("components", _waviness_component_table()),))


# Tables read by the dynamic model only (not by the excitation preprocessor, whose tables
# always carry every channel). Optional: absent means every channel on.
DYNAMICS_TABLES = (
    ("channels", Table("Channels", (
        Key("te", "te", "bool", doc="transmission-error channel (the loaded STE fluctuation along the mesh normal)"),
        Key("load_centre", "load_centre", "bool",
            doc="load-centre channel: moment of the mesh force moving along the face width and the path"),
        Key("friction", "friction", "bool", doc="sliding-friction channel: friction forces and their moments"),
    ), optional=True)),
    ("mesh", Table("Mesh", (
        Key("model", "model", "choice", choices=("linear", "nonlinear"), default="linear",
            doc="linear: the mean mesh spring and the tabulated STE (default where valid); nonlinear: the "
                "per-slice contact law of both flanks with backlash, contact loss and impact"),
        Key("normal_backlash_um", "normal_backlash", "float", UM, ge=0.0, le=1000.0,
            doc="normal backlash j_bn between the flanks (the nonlinear mesh's free play)"),
    ), optional=True)),
)


# ------------------------------------------------------------- structural model
# Tables of the structural model (method.md section 7). They are optional so that a
# model file for the excitation alone still loads (the attributes are then None).
def _shaft_table(name: str) -> Table:
    return Table(f"Shaft{name.title()}", (
        Key("length_mm", "length", "float", MM, gt=0.0, doc="shaft length, z from 0 to length"),
        Key("section_bounds_mm", "section_bounds", "float_list", MM, ge=0.0,
            doc="n+1 increasing axial positions delimiting n stepped sections, 0 .. length"),
        Key("section_outer_diameter_mm", "section_D", "float_list", MM, gt=0.0,
            doc="outer diameter D of each section"),
        Key("section_inner_diameter_mm", "section_d", "float_list", MM, ge=0.0,
            doc="inner (bore) diameter d of each section, 0 = solid (eq. 28)"),
        Key("bearing_positions_mm", "bearing_positions", "float_list", MM, ge=0.0, length=2,
            doc="axial centres of the left (smaller z) and right bearings"),
        Key("gear_position_mm", "gear_position", "float", MM, ge=0.0,
            doc="axial centre of the gear (the gear planes of both shafts coincide)"),
        Key("youngs_modulus_pa", "E", "float", gt=0.0),
        Key("poisson_ratio", "nu", "float", gt=-1.0, lt=0.5),
        Key("density_kg_per_m3", "rho", "float", gt=0.0),
    ))


def _blank_table(name: str) -> Table:
    return Table(f"GearBlank{name.title()}", (
        Key("rim_inner_diameter_mm", "rim_inner_d", "float", MM, ge=0.0,
            doc="inner diameter of the rim (outer edge of the web)"),
        Key("web_width_mm", "web_width", "float", MM, ge=0.0),
        Key("hub_outer_diameter_mm", "hub_outer_d", "float", MM, ge=0.0),
        Key("hub_width_mm", "hub_width", "float", MM, ge=0.0),
        Key("bore_diameter_mm", "bore_d", "float", MM, ge=0.0),
        Key("added_mass_kg", "added_mass", "float", ge=0.0,
            doc="explicit extra mass centred on the gear node (e.g. a bolted differential case)"),
        Key("added_polar_inertia_kg_m2", "added_polar", "float", ge=0.0),
        Key("added_diametral_inertia_kg_m2", "added_diametral", "float", ge=0.0),
    ))


def _bearing_table(name: str) -> Table:
    return Table(f"Bearing{name.title().replace('_', '')}", (
        Key("kxx_n_per_m", "kxx", "float", ge=0.0, doc="radial stiffness along global x"),
        Key("kyy_n_per_m", "kyy", "float", ge=0.0, doc="radial stiffness along global y"),
        Key("kzz_n_per_m", "kzz", "float", ge=0.0, doc="axial stiffness"),
        Key("k_thx_nm_per_rad", "k_thx", "float", ge=0.0, doc="tilting stiffness about x"),
        Key("k_thy_nm_per_rad", "k_thy", "float", ge=0.0, doc="tilting stiffness about y"),
        Key("k_rr_nm_per_rad", "k_rr", "float", ge=0.0, doc="rotation about the shaft axis (eq. 35)"),
    ))


STRUCTURE_TABLES = (
    ("structure", Table("StructureData", (
        Key("nodes_per_shaft", "nodes_per_shaft", "int", ge=3, le=200),
        Key("output_shaft_angle_deg", "mounting_angle", "float", DEG, gt=-360.0, lt=360.0,
            doc="mounting angle of the output-shaft centre relative to the input shaft, from +x about +z"),
        Key("pinion_hand", "pinion_hand", "choice", choices=("right", "left")),
        Key("shear_model", "shear_model", "choice", choices=("hutchinson", "cowper")),
        Key("form", "form", "choice", choices=("study", "reducer"), default="study",
            doc="study: eq. 37's 180-DOF assembly (4 housing nodes, mounts and k_rr at the seats); "
                "reducer: housing superelement mounted at its feet, driveline, sensors"),
    ), optional=True)),
    ("shafts", Table("Shafts", (), subtables=(
        ("input", _shaft_table("input")), ("output", _shaft_table("output"))), optional=True)),
    ("gear_blanks", Table("GearBlanks", (), subtables=(
        ("pinion", _blank_table("pinion")), ("gear", _blank_table("gear"))), optional=True)),
    ("bearings", Table("Bearings", (), subtables=tuple(
        (n, _bearing_table(n)) for n in ("input_left", "input_right", "output_left", "output_right")),
        optional=True)),
    ("housing", Table("HousingData", (
        Key("source", "source", "choice", choices=("parametric", "file", "solid"),
            doc="parametric: the study form's beam-frame box; solid: the built-in die-cast housing "
                "(solid FE, [housing.solid]); file: a reduced housing exported from an FE code"),
        Key("stiffness_file", "stiffness_file", "str",
            doc="with source = file: study form, .mtx/.npz of K_h (24 x 24, SI); reducer form, the "
                "superelement (.npz, .mtx, .op4 with its interface map), relative to the model file"),
        Key("mass_file", "mass_file", "str", doc="with source = file: M_h likewise ('' = K file holds both)"),
        Key("youngs_modulus_pa", "E", "float", gt=0.0),
        Key("poisson_ratio", "nu", "float", gt=-1.0, lt=0.5),
        Key("density_kg_per_m3", "rho", "float", gt=0.0),
        # the beam frame (source = parametric) only
        Key("wall_outer_diameter_mm", "wall_outer_diameter", "float", MM, gt=0.0, default=None),
        Key("wall_inner_diameter_mm", "wall_inner_diameter", "float", MM, ge=0.0, default=None),
        Key("plate_outer_diameter_mm", "plate_outer_diameter", "float", MM, gt=0.0, default=None),
        Key("plate_inner_diameter_mm", "plate_inner_diameter", "float", MM, ge=0.0, default=None),
        Key("plate_margin_mm", "plate_margin", "float", MM, gt=0.0, default=None),
        Key("lumped_mass_kg", "lumped_mass", "float", ge=0.0, default=None),
        Key("wall_stiffness_scale", "wall_stiffness_scale", "float", gt=0.0, default=None),
        Key("plate_stiffness_scale", "plate_stiffness_scale", "float", gt=0.0, default=None),
        Key("mass_scale", "mass_scale", "float", gt=0.0, default=None),
        Key("wall_divisions", "wall_divisions", "int", ge=1, le=50, default=None),
        # the reducer form's superelement
        Key("reduction", "reduction", "choice", choices=("craig_bampton", "static"), default="static",
            doc="craig_bampton: constraint modes + fixed-interface modes up to mode_cutoff_hz; "
                "static: static (Guyan) condensation to the interface (the study's eq. 36)"),
        Key("mode_cutoff_hz", "mode_cutoff", "float", 2.0 * math.pi, gt=0.0, default=None,
            doc="fixed-interface modes kept up to this frequency (stored as rad/s); at least 1.5 x "
                "the FMU's integration cut-off"),
        Key("seat_coupling", "seat_coupling", "choice", choices=("distributing", "rigid"),
            default="distributing", doc="bearing seat master node to its bore surface: RBE3-like "
                                        "distributing or RBE2-like rigid coupling"),
        Key("superelement_file", "superelement_file", "str", default="",
            doc="shipped/cached reduced housing (.npz) next to the model file; used when its input "
                "hash matches, rebuilt otherwise"),
    ), subtables=(("solid", Table("SolidHousing", (
        Key("wall_thickness_mm", "wall_thickness", "float", MM, gt=0.0, doc="side walls, top and bottom"),
        Key("end_wall_thickness_mm", "end_wall_thickness", "float", MM, gt=0.0,
            doc="the two end walls carrying the bearing bosses"),
        Key("boss_wall_thickness_mm", "boss_wall_thickness", "float", MM, gt=0.0,
            doc="radial wall of each bearing boss around its bore"),
        Key("cavity_margin_mm", "cavity_margin", "float", MM, gt=0.0,
            doc="radial clearance from the gear tip circles to the inner walls"),
        Key("seat_bore_diameter_mm", "seat_bore_diameter", "float_list", MM, gt=0.0, length=4,
            doc="bore (bearing outer ring) diameter of each seat, seat order"),
        Key("seat_width_mm", "seat_width", "float_list", MM, gt=0.0, length=4,
            doc="axial width of each bore (bearing width), seat order"),
        Key("foot_diameter_mm", "foot_size", "float", MM, gt=0.0,
            doc="round mounting pads at the bottom corners; the pad face is the bolted, clamped area"),
        Key("foot_height_mm", "foot_height", "float", MM, gt=0.0, doc="pad height below the bottom wall"),
        Key("element_size_mm", "element_size", "float", MM, gt=0.0, doc="gmsh target element size"),
    ), optional=True)),), optional=True)),
    ("mounts", Table("Mounts", (
        Key("translational_stiffness_n_per_m", "translational", "float_list", ge=0.0, length=3,
            doc="x, y, z stiffness to ground at each mount point (study form: the 4 housing master "
                "nodes; reducer form: each foot's bolt node)"),
        Key("rotational_stiffness_nm_per_rad", "rotational", "float_list", ge=0.0, length=3,
            doc="thx, thy, thz stiffness to ground at each mount point"),
    ), optional=True)),
    ("driveline", Table("Driveline", (
        Key("rotor_inertia_kg_m2", "rotor_inertia", "float", gt=0.0, doc="e-motor rotor polar inertia"),
        Key("coupling_stiffness_nm_per_rad", "coupling_stiffness", "float", gt=0.0,
            doc="rotor shaft + input spline torsional stiffness, rotor to the input shaft's motor end"),
        Key("differential_mass_kg", "differential_mass", "float", ge=0.0,
            doc="differential case and gears, a rigid body on the output gear node"),
        Key("differential_polar_inertia_kg_m2", "differential_polar", "float", ge=0.0),
        Key("differential_diametral_inertia_kg_m2", "differential_diametral", "float", ge=0.0),
        Key("half_shaft_stiffness_nm_per_rad", "half_shaft_stiffness", "float", gt=0.0,
            doc="each half shaft, from an output-shaft end to its wheel"),
        Key("wheel_inertia_kg_m2", "wheel_inertia", "float", gt=0.0, doc="each wheel with tyre and hub"),
        Key("tyre_stiffness_nm_per_rad", "tyre_stiffness", "float", gt=0.0,
            doc="each tyre's torsional (carcass + tread) stiffness from the wheel to the road (ground)"),
    ), optional=True)),
    ("damping", Table("Damping", (
        Key("model", "model", "choice", choices=("rayleigh", "modal"), default="rayleigh",
            doc="modal: a ratio per mode (modal_ratio or [damping.bands]); rayleigh: eq. 29"),
        Key("modal_ratio", "modal_ratio", "float", ge=0.0, lt=1.0, default=None,
            doc="with model = modal: the ratio of every mode ([damping.bands] overrides it by band)"),
        Key("rayleigh_from", "rayleigh_from", "choice", choices=("coefficients", "modal_ratios"), default=None),
        Key("rayleigh_alpha_per_s", "alpha", "float", ge=0.0, default=None, doc="C = alpha M + beta K (eq. 29)"),
        Key("rayleigh_beta_s", "beta", "float", ge=0.0, default=None),
        Key("ratio_1", "ratio_1", "float", ge=0.0, lt=1.0, default=None),
        Key("frequency_1_hz", "omega_1", "float", 2.0 * math.pi, gt=0.0, default=None),
        Key("ratio_2", "ratio_2", "float", ge=0.0, lt=1.0, default=None),
        Key("frequency_2_hz", "omega_2", "float", 2.0 * math.pi, gt=0.0, default=None),
        Key("mesh_damping_ratio", "zeta_m", "float", ge=0.03, le=0.17, doc="zeta_m of eq. 32"),
    ), subtables=(("bands", Table("DampingBands", (
        Key("upper_frequency_hz", "upper", "float_list", gt=0.0,
            doc="upper edge of each band, increasing (the last band extends to infinity)"),
        Key("ratio", "ratio", "float_list", ge=0.0, lt=1.0, doc="modal damping ratio in each band"),
    ), optional=True)),), optional=True)),
    ("sensors", Table("Sensor", (
        Key("name", "name", "str", doc="output name part: housing.<name>.a<x,y,z>"),
        Key("position_mm", "position", "float_list", MM, length=3,
            doc="a point on the housing surface, global frame (the gear plane is z = 0)"),
        Key("patch_diameter_mm", "patch_diameter", "float", MM, gt=0.0, default=10.0,
            doc="accelerometer base: the sensor reads the mean motion of this surface patch"),
    ), array=True)),
    ("calibration", Table("CalibrationData", (
        Key("target_frequencies_hz", "target_frequencies", "float_list", 2.0 * math.pi, gt=0.0,
            doc="reference natural frequencies (stored as rad/s), paired with the model's by order"),
        Key("strict_modes", "strict_modes", "int", ge=0, doc="the first modes held to strict_tolerance"),
        Key("strict_tolerance", "strict_tolerance", "float", gt=0.0, lt=1.0),
        Key("tolerance", "tolerance", "float", gt=0.0, lt=1.0),
    ), optional=True)),
)

SCHEMA = Table("Model", (), subtables=(
    ("meta", Table("Meta", (
        Key("name", "name", "str"),
        Key("description", "description", "str"),
    ))),
    ("pair", Table("PairData", (
        Key("pinion_teeth", "z1", "int", ge=5),
        Key("gear_teeth", "z2", "int", ge=5),
        Key("normal_module_mm", "mn", "float", MM, gt=0.0),
        Key("normal_pressure_angle_deg", "alpha_n", "float", DEG, gt=0.0, lt=45.0),
        Key("helix_angle_deg", "beta", "float", DEG, ge=0.0, lt=90.0),
        Key("face_width_mm", "b", "float", MM, gt=0.0),
        Key("addendum_coefficient", "ha", "float", gt=0.0, le=2.0),
        Key("dedendum_coefficient", "hf", "float", gt=0.0, le=2.5),
        Key("root_radius_coefficient", "rho_f", "float", ge=0.0, le=1.0),
        Key("profile_shift_pinion", "x1", "float", ge=-1.0, le=1.5),
        Key("profile_shift_gear", "x2", "float", ge=-1.0, le=1.5),
        Key("pinion_body_inner_radius_mm", "r_int1", "float", MM, gt=0.0),
        Key("gear_body_inner_radius_mm", "r_int2", "float", MM, gt=0.0),
    ))),
    ("material", Table("Material", (
        Key("youngs_modulus_pa", "E", "float", gt=0.0),
        Key("poisson_ratio", "nu", "float", gt=-1.0, lt=0.5),
        Key("density_kg_per_m3", "rho", "float", gt=0.0),
    ))),
    ("lubricant", Table("Lubricant", (
        Key("dynamic_viscosity_pa_s", "eta0", "float", gt=0.0, lt=10.0),
        Key("pressure_viscosity_coefficient_per_pa", "alpha_pv", "float", gt=0.0, lt=1e-6),
    ))),
    ("surface", Table("Surface", (
        Key("ra_um", "ra", "float", UM, gt=0.0, le=10.0,
            doc="arithmetic mean roughness Ra of both flanks (eq. 1)"),
    ), subtables=(("pinion", _waviness_table("pinion")), ("gear", _waviness_table("gear"))),
        deferred=("coast",))),  # [surface.coast]: the coast flank's errors (_coast_surface)
    ("friction", Table("FrictionData", (
        Key("model", "model", "choice", choices=("xu2007", "regression", "constant")),
        Key("constant_mu", "constant_mu", "float", ge=0.0, lt=1.0),
        Key("regression_coefficients", "regression", "float_list", length=10,
            doc="b0..b9 of eqs. 2-3 (units: Ph GPa, eta0 mPa.s, Ve m/s, R m, h/Ra)"),
    ))),
    ("operating", Table("Operating", (
        Key("input_torque_nm", "torque", "float", gt=0.0),
        Key("input_speed_rpm", "speed", "float", RPM, gt=0.0),
    ))),
    ("numerics", Table("Numerics", (
        Key("slices", "slices", "int", ge=1, le=1000),
        Key("positions_per_mesh_cycle", "positions_per_mesh_cycle", "int", ge=4, le=4096),
        Key("quadrature_points", "quadrature_points", "int", ge=4, le=200),
    ))),
    ("tables", Table("TableGrid", (
        Key("torque_nm", "torque", "float_list", gt=0.0),
        Key("speed_rpm", "speed", "float_list", RPM, gt=0.0),
    ))),
) + STRUCTURE_TABLES + DYNAMICS_TABLES)


# ----------------------------------------------------------------- dataclass build
_CLASSES: dict[str, type] = {}


def _class_for(table: Table) -> type:
    if table.cls_name not in _CLASSES:
        fields = ([(k.attr, Any) for k in table.keys] + [(n, Any) for n, _ in table.subtables]
                  + [(n, Any) for n, _ in table.arrays] + [(n, Any, None) for n in table.deferred])
        _CLASSES[table.cls_name] = dataclasses.make_dataclass(
            table.cls_name, fields, frozen=True,
            namespace={"__doc__": f"SI values of a model-file table ({table.cls_name})."})
    return _CLASSES[table.cls_name]


@dataclass(frozen=True)
class Model:
    """A validated reducer model in SI units.

    Attributes mirror the TOML tables (``pair``, ``material``, ``lubricant``,
    ``surface``, ``friction``, ``operating``, ``numerics``, ``tables`` and the optional
    structural-model tables ``structure``, ``shafts``, ``gear_blanks``, ``bearings``,
    ``housing``, ``mounts``, ``damping``, ``calibration``, ``driveline``, None when absent,
    and ``sensors``, a tuple, empty when absent);
    ``source`` is the file it came from and ``raw`` the parsed TOML (file units).
    """

    meta: Any
    pair: Any
    material: Any
    lubricant: Any
    surface: Any
    friction: Any
    operating: Any
    numerics: Any
    tables: Any
    # structural model (method.md section 7); None when the file has no such table
    structure: Any = None
    shafts: Any = None
    gear_blanks: Any = None
    bearings: Any = None
    housing: Any = None
    mounts: Any = None
    damping: Any = None
    calibration: Any = None
    driveline: Any = None
    sensors: tuple = ()
    # dynamic model (DYNAMICS_TABLES); None when absent
    channels: Any = None
    mesh: Any = None
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def hash(self) -> str:
        """SHA-256 (16 hex digits) of the model content, independent of comments and order.

        Files the model reads (measured flanks) enter by their content, so editing such a
        file changes the hash as editing the model would.
        """
        files = referenced_files(self)
        if not files:
            return model_hash(self.raw)
        return model_hash({"model": self.raw, "files": {k: _file_digest(p) for k, p in files.items()}})


def referenced_files(m) -> dict:
    """``{key path: Path}`` of the data files a model reads besides itself (measured flanks).

    In the file the paths are relative to the model file's folder; loading resolves them.
    """
    out = {}
    surface = getattr(m, "surface", None)
    for member in ("pinion", "gear"):
        wav = getattr(surface, member, None)
        meas = getattr(wav, "measured", None)
        if meas is not None:
            out[f"surface.{member}.measured.file"] = Path(meas.file)
    return out


def _resolve_files(values: dict, source: str) -> dict:
    """Measured-flank file names made absolute, relative to the model file's folder."""
    base = Path(source.split(" (with overrides)")[0]).parent if source else Path(".")
    surface = values["surface"]
    for member in ("pinion", "gear"):
        wav = getattr(surface, member)
        if wav.measured is not None:
            path = str((base / wav.measured.file).resolve())
            wav = dataclasses.replace(wav, measured=dataclasses.replace(wav.measured, file=path))
            surface = dataclasses.replace(surface, **{member: wav})
    values["surface"] = surface
    return values


def _file_digest(path: Path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return "missing"


def model_hash(raw: dict) -> str:
    blob = json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


# ----------------------------------------------------------------------- validation
def _type_name(v: Any) -> str:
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
            raise where(f"must be an integer, got {_type_name(v)} {v!r}")
        _check_bounds(key, v, where)
        return int(v)
    if key.kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise where(f"must be a number, got {_type_name(v)} {v!r}")
        _check_bounds(key, float(v), where)
        return float(v) * key.scale
    if key.kind == "bool":
        if not isinstance(v, bool):
            raise where(f"must be true or false, got {_type_name(v)} {v!r}")
        return v
    if key.kind in ("str", "choice"):
        if not isinstance(v, str):
            raise where(f"must be a string, got {_type_name(v)} {v!r}")
        if key.kind == "choice" and v not in key.choices:
            raise where(f"must be one of {', '.join(key.choices)}; got {v!r}")
        return v
    if key.kind == "float_list":
        if not isinstance(v, list) or not v:
            raise where(f"must be a non-empty array of numbers, got {_type_name(v)} {v!r}")
        if key.length is not None and len(v) != key.length:
            raise where(f"must have {key.length} values, got {len(v)}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise where(f"item {i} must be a number, got {_type_name(x)} {x!r}")
            _check_bounds(key, float(x), lambda m, i=i: where(f"item {i} {m}"))
            out.append(float(x) * key.scale)
        return tuple(out)
    raise AssertionError(key.kind)


def _build(table: Table, data: Any, path: str, src: str) -> Any:
    label = f"[{path}]" if path else "top level"
    if not isinstance(data, dict):
        raise ModelError(f"{src}: {label}: must be a table, got {_type_name(data)}")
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
                raise ModelError(f"{src}: [[{sub_path}]]: must be an array of tables, got {_type_name(items)}")
            values[name] = tuple(_build(sub, item, f"{sub_path}[{i}]", src) for i, item in enumerate(items))
            continue
        values[name] = _build(sub, data[name], sub_path, src)
    for name, sub in table.arrays:
        sub_path = f"{path}.{name}" if path else name
        items = data.get(name, [])
        if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
            raise ModelError(f"{src}: [[{sub_path}]]: must be an array of tables, got {_type_name(items)}")
        values[name] = tuple(_build(sub, item, f"{sub_path}.{i}", src) for i, item in enumerate(items))
    for name in table.deferred:
        values[name] = None
    if table is SCHEMA:
        return values
    return _class_for(table)(**values)


def _check_consistency(m: Model, src: str) -> None:
    """Cross-key checks that no single bound can express."""
    p = m.pair
    if p.hf <= p.ha:
        raise ModelError(f"{src}: [pair].dedendum_coefficient: must exceed addendum_coefficient "
                         f"({p.hf:g} <= {p.ha:g}) or there is no tip clearance")
    for name, zi, rint, x in (("pinion", p.z1, p.r_int1, p.x1), ("gear", p.z2, p.r_int2, p.x2)):
        mt = p.mn / math.cos(p.beta)
        r_root = mt * zi / 2.0 - (p.hf - x) * p.mn
        if rint >= r_root:
            raise ModelError(f"{src}: [pair].{name}_body_inner_radius_mm: must be below the root "
                             f"radius {r_root / MM:.3f} mm, got {rint / MM:g}")
    if list(m.tables.torque) != sorted(set(m.tables.torque)):
        raise ModelError(f"{src}: [tables].torque_nm: must be strictly increasing")
    if list(m.tables.speed) != sorted(set(m.tables.speed)):
        raise ModelError(f"{src}: [tables].speed_rpm: must be strictly increasing")
    _check_structure(m, src)
    for key, path in referenced_files(m).items():
        if not path.is_file():
            *table, name = key.split(".")
            raise ModelError(f"{src}: [{'.'.join(table)}].{name}: no such file {str(path)!r} "
                             f"(paths are relative to the model file)")


def _check_structure(m: Model, src: str) -> None:
    """Cross-key checks of the structural-model tables (when present)."""
    if m.shafts is not None:
        for name in ("input", "output"):
            sh = getattr(m.shafts, name)
            where = f"{src}: [shafts.{name}]"
            b = sh.section_bounds
            if list(b) != sorted(set(b)):
                raise ModelError(f"{where}.section_bounds_mm: must be strictly increasing")
            if abs(b[0]) > 1e-12 or abs(b[-1] - sh.length) > 1e-9:
                raise ModelError(f"{where}.section_bounds_mm: must run from 0 to length_mm "
                                 f"({sh.length / MM:g}), got {b[0] / MM:g} .. {b[-1] / MM:g}")
            for key, vals in (("section_outer_diameter_mm", sh.section_D),
                              ("section_inner_diameter_mm", sh.section_d)):
                if len(vals) != len(b) - 1:
                    raise ModelError(f"{where}.{key}: needs one value per section ({len(b) - 1}), "
                                     f"got {len(vals)}")
            for i, (D, d) in enumerate(zip(sh.section_D, sh.section_d)):
                if not d < D:
                    raise ModelError(f"{where}.section_inner_diameter_mm: item {i} must be below the "
                                     f"outer diameter ({D / MM:g}), got {d / MM:g}")
            zb = sh.bearing_positions
            if not 0.0 <= zb[0] < zb[1] <= sh.length:
                raise ModelError(f"{where}.bearing_positions_mm: need 0 <= left < right <= length_mm, "
                                 f"got {zb[0] / MM:g}, {zb[1] / MM:g}")
            if not 0.0 <= sh.gear_position <= sh.length:
                raise ModelError(f"{where}.gear_position_mm: must lie on the shaft (0 .. "
                                 f"{sh.length / MM:g}), got {sh.gear_position / MM:g}")
    if m.gear_blanks is not None:
        mt = m.pair.mn / math.cos(m.pair.beta)
        for name, z in (("pinion", m.pair.z1), ("gear", m.pair.z2)):
            gb = getattr(m.gear_blanks, name)
            radii = (gb.bore_d, gb.hub_outer_d, gb.rim_inner_d, mt * z)
            if list(radii) != sorted(radii):
                raise ModelError(f"{src}: [gear_blanks.{name}]: need bore <= hub outer <= rim inner <= "
                                 f"reference diameter ({mt * z / MM:.3f} mm), got "
                                 + ", ".join(f"{r / MM:g}" for r in radii[:3]))
    if m.damping is not None:
        _check_damping(m.damping, f"{src}: [damping]")
    if m.housing is not None:
        _check_housing(m, src)
    form = m.structure.form if m.structure is not None else "study"
    names = set()
    for i, sensor in enumerate(m.sensors):
        where = f"{src}: [[sensors]][{i}].name"
        if not sensor.name.isidentifier() or not sensor.name.isascii():
            raise ModelError(f"{where}: must be a plain identifier (letters, digits, _), got {sensor.name!r}")
        if sensor.name in names or sensor.name in _SEATS:
            raise ModelError(f"{where}: {sensor.name!r} is used twice (or is a bearing-seat name)")
        names.add(sensor.name)
    if form == "study":
        if m.sensors:
            raise ModelError(f"{src}: [[sensors]]: the study form has only the 4 seat nodes on the housing; "
                             f"sensors need [structure].form = \"reducer\"")
        if m.driveline is not None:
            raise ModelError(f"{src}: [driveline]: the study form has no driveline (k_rr stands in for it); "
                             f"use [structure].form = \"reducer\"")
    elif m.structure is not None:
        if m.driveline is None:
            raise ModelError(f"{src}: [driveline]: missing table (the reducer form needs it)")
        if m.bearings is not None:
            for seat in _SEATS:
                if getattr(m.bearings, seat).k_rr != 0.0:
                    raise ModelError(f"{src}: [bearings.{seat}].k_rr_nm_per_rad: must be 0 in the reducer form "
                                     f"(a ball bearing has no torsional stiffness; [driveline] restrains the "
                                     f"gear train)")
        if m.housing is not None and m.housing.source == "parametric":
            raise ModelError(f"{src}: [housing].source: the beam frame belongs to the study form; use "
                             f"\"solid\" or \"file\" with [structure].form = \"reducer\"")


_SEATS = ("input_left", "input_right", "output_left", "output_right")
_FRAME_KEYS = ("wall_outer_diameter", "wall_inner_diameter", "plate_outer_diameter", "plate_inner_diameter",
               "plate_margin", "lumped_mass", "wall_stiffness_scale", "plate_stiffness_scale", "mass_scale",
               "wall_divisions")
_RAYLEIGH_KEYS = ("rayleigh_from", "alpha", "beta", "ratio_1", "omega_1", "ratio_2", "omega_2")


def _file_key(table: Table, attr: str) -> str:
    return next(k.name for k in table.keys if k.attr == attr)


def _check_damping(d, where: str) -> None:
    table = dict(STRUCTURE_TABLES)["damping"]
    if d.model == "rayleigh":
        for attr in _RAYLEIGH_KEYS:
            if getattr(d, attr) is None:
                raise ModelError(f"{where}.{_file_key(table, attr)}: missing key (needed with model = \"rayleigh\")")
        if d.rayleigh_from == "modal_ratios" and d.omega_1 == d.omega_2:
            raise ModelError(f"{where}.frequency_2_hz: must differ from frequency_1_hz")
        return
    if d.modal_ratio is None:
        raise ModelError(f"{where}.modal_ratio: missing key (needed with model = \"modal\")")
    if d.bands is not None:
        up, ratio = d.bands.upper, d.bands.ratio
        if len(up) != len(ratio):
            raise ModelError(f"{where}.bands.ratio: needs one ratio per band ({len(up)}), got {len(ratio)}")
        if list(up) != sorted(set(up)):
            raise ModelError(f"{where}.bands.upper_frequency_hz: must be strictly increasing")


def _check_housing(m, src: str) -> None:
    h = m.housing
    table = dict(STRUCTURE_TABLES)["housing"]
    where = f"{src}: [housing]"
    frame = h.source == "parametric"
    for attr in _FRAME_KEYS:
        given = getattr(h, attr) is not None
        if frame and not given:
            raise ModelError(f"{where}.{_file_key(table, attr)}: missing key (needed with source = \"parametric\")")
        if given and h.source == "solid":
            raise ModelError(f"{where}.{_file_key(table, attr)}: used only with source = \"parametric\" "
                             f"(the beam frame); remove it")
    if frame:
        for part in ("wall", "plate"):
            if not getattr(h, f"{part}_inner_diameter") < getattr(h, f"{part}_outer_diameter"):
                raise ModelError(f"{where}.{part}_inner_diameter_mm: must be below {part}_outer_diameter_mm")
    if h.source == "file" and not h.stiffness_file:
        raise ModelError(f"{where}.stiffness_file: required with source = \"file\"")
    if h.source == "solid":
        if h.solid is None:
            raise ModelError(f"{where}.solid: missing table (needed with source = \"solid\")")
        if h.reduction == "craig_bampton" and h.mode_cutoff is None:
            raise ModelError(f"{where}.mode_cutoff_hz: missing key (needed with reduction = \"craig_bampton\")")
    elif h.solid is not None:
        raise ModelError(f"{where}.solid: used only with source = \"solid\"; remove it")


def _coast_surface(data: dict, drive, src: str):
    """The coast flank's surface errors: ``[surface.coast]`` over the drive flank's ``[surface]``.

    ``[surface.coast]`` mirrors ``[surface]`` (``ra_um``, ``[surface.coast.pinion]``,
    ``[surface.coast.gear]`` with their ``waviness_*`` keys and
    ``[[surface.coast.<member>.components]]``); every key left out takes the drive flank's
    value (a components list given there replaces the drive's list). The result is
    validated like ``[surface]`` itself, so a wrong key names ``[surface.coast...]`` and
    the file. The waviness lives in the coast flank's own coordinates, the mirror images of
    the drive flank's (docs/excitation.md, "Coast flank"); a drive-flank measurement
    (``measured``) is inherited as such (its fit or map, mirrored); measured traces of the
    coast flank itself are not read yet, so ``[surface.coast.<member>.measured]`` is refused.
    Returns a ``Surface`` whose own ``coast`` is None, or None without ``[surface.coast]``: the
    coast flank then carries the drive flank's errors (:func:`coast_surface`), also after
    ``dataclasses.replace`` of the drive's.
    """
    surface = data.get("surface", {})
    coast = surface.get("coast")
    if coast is None:
        return None
    if not isinstance(coast, dict):
        raise ModelError(f"{src}: [surface.coast]: must be a table, got {_type_name(coast)}")
    if "coast" in coast:
        raise ModelError(f"{src}: [surface.coast].coast: unknown key (a coast flank has no coast flank)")
    merged = {k: v for k, v in surface.items() if k != "coast"}
    for name, value in coast.items():
        if name in ("pinion", "gear") and isinstance(value, dict):
            if "measured" in value:
                raise ModelError(f"{src}: [surface.coast.{name}].measured: measured traces of the coast flank "
                                 f"are not supported yet (the coast flank inherits the drive flank's "
                                 f"[surface.{name}.measured] when this is left out)")
            own = {k: v for k, v in surface[name].items() if k != "measured"}
            merged[name] = {**own, **value}
        else:
            merged[name] = value
    out = _build(dict(SCHEMA.subtables)["surface"], merged, "surface.coast", src)
    for name in ("pinion", "gear"):  # the drive's measurement, its file path already resolved
        out = dataclasses.replace(out, **{name: dataclasses.replace(getattr(out, name),
                                                                    measured=getattr(drive, name).measured)})
    return out


def coast_surface(surface):
    """The coast flank's surface errors of a model's ``surface``: ``surface.coast``, or the
    drive flank's own when the model has no ``[surface.coast]``."""
    return getattr(surface, "coast", None) or surface


def parse_model(data: dict, source: str = "<model>") -> Model:
    """Validate parsed TOML ``data`` (file units) and return the SI :class:`Model`.

    ``model.surface.coast`` holds the coast flank's surface errors when the file has a
    ``[surface.coast]`` (None otherwise: the drive flank's apply; :func:`coast_surface`).
    """
    values = _resolve_files(_build(SCHEMA, data, "", source), source)
    values["surface"] = dataclasses.replace(values["surface"],
                                            coast=_coast_surface(data, values["surface"], source))
    m = Model(**values, source=source, raw=data)
    _check_consistency(m, source)
    return m


def load_model(path: str | Path) -> Model:
    """Read and validate a model file; raise :class:`ModelError` naming file and key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML: {exc}") from None
    return parse_model(data, str(path))


def with_overrides(m: Model, **file_values: Any) -> Model:
    """A copy of ``m`` with keys replaced, given as ``"table.sub.key"=value`` in file units.

    Goes through the same validation as a file, so an override that is out of
    bounds raises the same error a file would.
    """
    raw = json.loads(json.dumps(m.raw))
    for dotted, v in file_values.items():
        *tables, key = dotted.split(".")
        node = raw
        for t in tables:
            if isinstance(node, list):  # an array of tables, addressed by its 0-based index
                try:
                    node = node[int(t)]
                except (ValueError, IndexError):
                    raise ModelError(f"{m.source}: override {dotted!r}: no item {t!r} "
                                     f"(the array has {len(node)})") from None
            else:
                node = node.setdefault(t, {})
        node[key] = v
    return parse_model(raw, m.source + " (with overrides)")

