"""A model's housing superelement: its file, or by input hash the shipped file, the cache or a build.

``[housing] source = "file"``: the superelement is read from the model's files
(:func:`.superelement_io.read_superelement`, paths relative to the model file). ``source =
"solid"``: the built-in housing, found by its input hash (:mod:`.superelement`). Look-up
order: this process's memo, the model's ``[housing].superelement_file`` (the default model
ships one in ``models/``), then the cache folder (``$REDUCER_FMU_CACHE`` or
``~/.cache/reducer-fmu``) ``housing/<hash>.npz``; a miss builds it (:mod:`.housing_build`,
minutes at the default mesh) and writes the cache. Returned at the model's E and rho
(:meth:`.superelement.Superelement.rescaled`).
"""
from __future__ import annotations

from pathlib import Path

from reducer_fmu._cache_folder import cache_dir
from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.structure.gear_train import seat_positions, shaft_centres
from .housing_build import build_solid, solid_spec
from .housing_solid import SolidHousingGeometry
from .superelement import Superelement, input_hash
from .superelement_io import read_superelement, save_npz, stored_hash


_MEMO: dict = {}  # input hash -> Superelement at its reference E, rho (this process)


def solid_geometry(model):
    """:class:`.housing_solid.SolidHousingGeometry` of a model with ``[housing] source = "solid"``."""
    s = model.housing.solid
    g = pair_geometry(model.pair)
    return SolidHousingGeometry(
        seats=tuple(tuple(float(v) for v in row) for row in seat_positions(model)),
        bore_radius=tuple(d / 2 for d in s.seat_bore_diameter), seat_width=tuple(s.seat_width),
        ring_inner_radius=tuple(d / 2 for d in s.ring_inner_diameter),
        tip_radius_input=float(g.ra1), tip_radius_output=float(g.ra2), wall_thickness=s.wall_thickness,
        end_wall_thickness=s.end_wall_thickness, boss_wall_thickness=s.boss_wall_thickness,
        cavity_margin=s.cavity_margin, rib_thickness=s.rib_thickness, end_wall_ribs=int(s.end_wall_ribs),
        end_wall_rib_height=s.end_wall_rib_height, side_wall_rib_height=s.side_wall_rib_height,
        side_wall_rib_pitch=s.side_wall_rib_pitch, flange_thickness=s.flange_thickness,
        flange_overhang=s.flange_overhang, bolts_per_side=int(s.bolts_per_side),
        bolt_clamp_diameter=s.bolt_clamp_diameter, element_size=s.element_size,
        origin=tuple(float(v) for v in shaft_centres(model)[0]),
        angle=float(model.structure.mounting_angle))


def solid_input_hash(model) -> str:
    """Input hash of the model's built-in housing (module docstring)."""
    geom = solid_geometry(model)
    return input_hash(solid_spec(model, geom.seats, geom))


def housing_superelement(model, progress=None, use_cache: bool = True) -> Superelement:
    """The model's housing superelement at its ``[housing]`` E and rho (module docstring).

    ``source = "file"``: read it (:func:`.superelement_io.read_superelement`, paths relative
    to the model file). ``source = "solid"``: the shipped file or the cache when the input
    hash matches, otherwise built (and written to the cache when ``use_cache``).
    """
    h = model.housing
    base = Path(model.source).parent if model.source else Path(".")
    if h.source == "file":
        return read_superelement(base / h.stiffness_file, base / h.mass_file if h.mass_file else None)
    if h.source != "solid":
        raise ValueError(f"{model.source}: [housing].source = {h.source!r} has no superelement (use solid or file)")
    geom = solid_geometry(model)
    spec = solid_spec(model, geom.seats, geom)
    key = input_hash(spec)
    se = _MEMO.get(key)
    if se is None:
        candidates = ([base / h.superelement_file] if h.superelement_file else []) \
            + [cache_dir() / "housing" / f"{key}.npz"]
        for p in candidates:
            if p.exists() and stored_hash(p) == key:
                se = read_superelement(p)
                break
        if se is None:
            se = build_solid(geom, h.E, h.nu, h.rho, h.seat_coupling,
                             [(s.name, s.position, s.patch_diameter) for s in model.sensors], h.reduction,
                             h.mode_cutoff, spec_hash=key, progress=progress,
                             ring=(h.solid.ring_E, h.solid.ring_nu, h.solid.ring_rho))
            if use_cache:
                save_npz(se, cache_dir() / "housing" / f"{key}.npz")
        _MEMO[key] = se
    return se.rescaled(h.E, h.rho)


def superelement_path(model) -> Path | None:
    """The file :func:`housing_superelement` reads for ``model`` (None: not yet built)."""
    h = model.housing
    base = Path(model.source).parent if model.source else Path(".")
    if h.source == "file":
        return base / h.stiffness_file
    key = solid_input_hash(model)
    for p in ([base / h.superelement_file] if h.superelement_file else []) + [cache_dir() / "housing" / f"{key}.npz"]:
        if p.exists() and stored_hash(p) == key:
            return p
    return None
