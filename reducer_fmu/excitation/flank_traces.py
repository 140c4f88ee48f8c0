"""The measured-flank trace file: profile and lead traces of a gear measuring machine (CSV).

Gear measuring machines export, for every measured tooth and flank, a profile trace
(deviation along the roll length at one face position) and a lead trace (deviation
across the face width at one roll length). This module reads such traces from one
documented CSV layout (docs/excitation.md, README) into the whole-gear coordinate of the
waviness model (method.md eqs. 4-7), checking every row, and writes that layout
(synthetic traces: :func:`trace_points`, :func:`write_traces`).

CSV layout (one row per measured point; blank lines and lines starting with ``#`` are
skipped; header names, any order, extra columns ignored):

===============  ==========================================================================
column           meaning
===============  ==========================================================================
``tooth``        tooth number 1..z, counted in the order the teeth enter the mesh
``flank``        ``left`` or ``right``; the model says which is the drive flank
``trace``        ``profile`` or ``lead``
``position_mm``  profile: roll length from the base-circle tangent point (``rho = rb x roll
                 angle``; from a diameter d: ``rho = sqrt((d/2)^2 - rb^2)``);
                 lead: face position from the face end that enters contact first (0..b)
``deviation_um`` deviation from the nominal flank, positive = material added (ISO 1328)
``at_mm``        optional: the trace's other coordinate (face position of a profile trace,
                 roll length of a lead trace); default mid face / mid active profile
===============  ==========================================================================

Conventions. The waviness ``eps`` of the model is material *missing* (eq. 23), so
``eps = -deviation``. A point of tooth ``t`` (0-based) at roll length ``rho`` and face
position ``z`` has the whole-gear coordinate ``u = t pbt + rho`` (the study's unwrapping
of all teeth into one closed curve: the profile traces of consecutive teeth follow each
other around the base circle of length ``z pbt``, eq. 4's helix twist being absorbed in
the roll length measured on each section).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reducer_fmu.model.csv_data import data_rows
from reducer_fmu.model.units import MM, UM
from .geometry import PairGeometry

REQUIRED_COLUMNS = ("tooth", "flank", "trace", "position_mm", "deviation_um")
FLANKS = ("left", "right")
TRACES = ("profile", "lead")


class FlankFileError(ValueError):
    """A measured-flank CSV is malformed; the message names the file and the line."""


@dataclass(frozen=True)
class MemberGeometry:
    """What the traces of one member need: tooth count, base pitch, face width, roll range (m)."""

    member: int
    z_teeth: int
    pbt: float
    b: float
    rho_min: float  # start of the active profile (roll length), m
    rho_max: float  # end of the active profile, m
    rho_tip: float  # roll length of the tip circle, m

    @property
    def sigma(self) -> int:
        """Sign of the helix term of the plane-wave model (+1 pinion, -1 gear)."""
        return 1 if self.member == 1 else -1

    @property
    def circumference(self) -> float:
        """Length of the whole-gear coordinate u, ``z pbt`` (m)."""
        return self.z_teeth * self.pbt


def member_geometry(g: PairGeometry, member: int) -> MemberGeometry:
    """:class:`MemberGeometry` of member 1 (pinion) or 2 (gear) of pair ``g``."""
    t = math.tan(g.alpha_wt)
    if member == 1:
        lo, hi = g.rb1 * t + g.s_start, g.rb1 * t + g.s_end
        return MemberGeometry(1, g.z1, g.pbt, g.b, lo, hi, math.sqrt(g.ra1**2 - g.rb1**2))
    if member == 2:
        lo, hi = g.rb2 * t - g.s_end, g.rb2 * t - g.s_start
        return MemberGeometry(2, g.z2, g.pbt, g.b, lo, hi, math.sqrt(g.ra2**2 - g.rb2**2))
    raise ValueError(f"member must be 1 (pinion) or 2 (gear), got {member!r}")


@dataclass(frozen=True)
class Traces:
    """The drive-flank points of one member's measured traces (SI, see the module docstring).

    ``tooth`` is 0-based; ``kind`` 0 = profile, 1 = lead; ``trace`` numbers each trace
    (one tooth, one kind) 0..n_traces-1; ``position`` is the coordinate along the trace
    (roll length or face position, m); ``rho``, ``z`` the point's roll length and face
    position; ``eps`` the waviness (m, material missing).
    """

    path: str
    geometry: MemberGeometry
    tooth: np.ndarray
    kind: np.ndarray
    trace: np.ndarray
    position: np.ndarray
    rho: np.ndarray
    z: np.ndarray
    eps: np.ndarray
    other_flank_rows: int

    @property
    def u(self) -> np.ndarray:
        """Whole-gear coordinate ``tooth pbt + rho`` (m): all teeth on one closed curve."""
        return self.tooth * self.geometry.pbt + self.rho

    @property
    def teeth_measured(self) -> tuple:
        return tuple(int(t) + 1 for t in np.unique(self.tooth))

    @property
    def teeth_missing(self) -> tuple:
        have = set(self.teeth_measured)
        return tuple(t for t in range(1, self.geometry.z_teeth + 1) if t not in have)


def _fail(path, line, message):
    raise FlankFileError(f"{path}: line {line}: {message}")


def read_traces(path, geometry: MemberGeometry, drive_flank: str) -> Traces:
    """Read a measured-flank CSV (module docstring) and keep the drive flank's points.

    Raises :class:`FlankFileError` naming the file and the (1-based) line on any defect:
    missing header column, a cell that is not a number or not one of the allowed words,
    a tooth outside 1..z, a position outside the flank, a trace with fewer than 3 points,
    or no drive-flank point at all.
    """
    if drive_flank not in FLANKS:
        raise ValueError(f"drive_flank must be one of {FLANKS}, got {drive_flank!r}")
    path = Path(path)
    header, body, header_line = data_rows(path, "measured-flank file", ",".join(REQUIRED_COLUMNS), FlankFileError)
    col = {}
    for name in REQUIRED_COLUMNS + ("at_mm",):
        if header.count(name) > 1:
            _fail(path, header_line, f"header column {name!r} repeated")
        if name in header:
            col[name] = header.index(name)
        elif name != "at_mm":
            _fail(path, header_line, f"header column {name!r} missing (header is {header}; need "
                                     f"{', '.join(REQUIRED_COLUMNS)}, optionally at_mm)")
    geo = geometry
    mid = {"profile": 0.5 * geo.b, "lead": 0.5 * (geo.rho_min + geo.rho_max)}
    out = {k: [] for k in ("tooth", "kind", "position", "at", "dev")}
    trace_lines: dict = {}
    other = 0
    for lineno, row in body:
        def cell(name):
            j = col[name]
            return row[j].strip() if j < len(row) else ""

        tooth_s = cell("tooth")
        try:
            tooth = int(tooth_s)
        except ValueError:
            _fail(path, lineno, f"column tooth: expected an integer 1..{geo.z_teeth}, got {tooth_s!r}")
        if not 1 <= tooth <= geo.z_teeth:
            _fail(path, lineno, f"column tooth: {tooth} is outside 1..{geo.z_teeth} (teeth of this member)")
        flank = cell("flank").lower()
        if flank not in FLANKS:
            _fail(path, lineno, f"column flank: expected left or right, got {cell('flank')!r}")
        kind = cell("trace").lower()
        if kind not in TRACES:
            _fail(path, lineno, f"column trace: expected profile or lead, got {cell('trace')!r}")
        values = {}
        for name in ("position_mm", "deviation_um") + (("at_mm",) if "at_mm" in col and cell("at_mm") else ()):
            try:
                v = float(cell(name))
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                _fail(path, lineno, f"column {name}: expected a finite number, got {cell(name)!r}")
            values[name] = v
        if flank != drive_flank:
            other += 1
            continue
        pos = values["position_mm"] * MM
        at = values["at_mm"] * MM if "at_mm" in values else mid[kind]
        rho, z = (pos, at) if kind == "profile" else (at, pos)
        tol = 1e-6
        if not 0.0 < rho <= geo.rho_tip * (1 + tol):
            _fail(path, lineno, f"roll length {rho / MM:g} mm is off the flank (0 .. "
                                f"{geo.rho_tip / MM:.4g} mm, the tip's roll length)")
        if not -tol * geo.b <= z <= geo.b * (1 + tol):
            _fail(path, lineno, f"face position {z / MM:g} mm is off the face width (0 .. {geo.b / MM:g} mm)")
        key = (tooth, kind)
        trace_lines.setdefault(key, []).append(lineno)
        out["tooth"].append(tooth - 1)
        out["kind"].append(TRACES.index(kind))
        out["position"].append(pos)
        out["at"].append(at)
        out["dev"].append(values["deviation_um"] * UM)
    if not out["tooth"]:
        raise FlankFileError(f"{path}: no point on the drive flank ({drive_flank}); "
                             f"{other} rows of the other flank")
    for (tooth, kind), where in trace_lines.items():
        if len(where) < 3:
            _fail(path, where[0], f"the {kind} trace of tooth {tooth} has {len(where)} point(s), need >= 3")
    tooth = np.array(out["tooth"], dtype=int)
    kind = np.array(out["kind"], dtype=int)
    keys = tooth * 2 + kind
    _, trace = np.unique(keys, return_inverse=True)
    pos = np.array(out["position"])
    at = np.array(out["at"])
    rho = np.where(kind == 0, pos, at)
    z = np.where(kind == 0, at, pos)
    return Traces(path=str(path), geometry=geo, tooth=tooth, kind=kind, trace=trace, position=pos,
                  rho=rho, z=z, eps=-np.array(out["dev"]), other_flank_rows=other)



def profile_spacing(tr: Traces) -> float:
    """Typical distance between the points of a profile trace (m)."""
    prof = tr.kind == 0
    d = np.diff(np.unique(tr.position[prof]))
    return float(np.median(d)) if d.size else tr.geometry.pbt / 100.0


def trace_points(geometry: MemberGeometry, teeth, n_profile: int = 200, n_lead: int = 200,
                 profile_face: float | None = None, lead_roll: float | None = None) -> dict:
    """Where a measuring machine samples one profile and one lead trace per tooth (SI).

    ``teeth`` 1-based; profile over the active profile at ``profile_face`` (default mid
    face), lead over the face width at ``lead_roll`` (default mid active profile).
    Returns arrays ``tooth`` (1-based), ``trace`` ("profile"/"lead"), ``position``,
    ``at``, ``rho``, ``z`` (m), one entry per point.
    """
    geo = geometry
    zf = 0.5 * geo.b if profile_face is None else profile_face
    rl = 0.5 * (geo.rho_min + geo.rho_max) if lead_roll is None else lead_roll
    rho_p = np.linspace(geo.rho_min, geo.rho_max, n_profile)
    z_l = np.linspace(0.0, geo.b, n_lead)
    out = {k: [] for k in ("tooth", "trace", "position", "at", "rho", "z")}
    for t in teeth:
        for kind, pos, at, rho, z in (("profile", rho_p, zf, rho_p, np.full(n_profile, zf)),
                                      ("lead", z_l, rl, np.full(n_lead, rl), z_l)):
            out["tooth"] += [int(t)] * len(pos)
            out["trace"] += [kind] * len(pos)
            out["position"] += list(pos)
            out["at"] += [at] * len(pos)
            out["rho"] += list(rho)
            out["z"] += list(z)
    return {k: np.array(v) for k, v in out.items()}


def write_traces(path, points: dict, deviation, flank: str = "left", header: str = "") -> Path:
    """Write traces in the layout of :func:`read_traces` (``deviation`` in m, material added positive)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines.append(",".join(REQUIRED_COLUMNS + ("at_mm",)))
    for t, kind, pos, at, dev in zip(points["tooth"], points["trace"], points["position"], points["at"],
                                     np.asarray(deviation, dtype=float)):
        lines.append(f"{t},{flank},{kind},{pos / MM:.6f},{dev / UM:.6f},{at / MM:.6f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
