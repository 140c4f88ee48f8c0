"""Whole-gear waviness (method.md section 4, eqs. 4-7): a spectrum of plane waves per member.

Each member (pinion, gear) carries a waviness *spectrum*: a list of components, each a
plane wave on the developed flank of the whole gear, continuous from tooth to tooth,
its crests inclined at the waviness angle ``theta`` to the tooth trace (peak-to-valley
amplitude PP, waves per revolution q, angle, phase), plus optionally a measured map
(:mod:`reducer_fmu.excitation.measured_flanks`). A component whose q is a multiple of the tooth
count is tooth-periodic (it repeats on every tooth, so it excites only the mesh orders);
any other q is a ghost component (orders q and z1 k +/- q for the pinion). The field of a
member is the sum of its components (and map); the initial separation at a contact
(``epsilon`` of eq. 23) is the sum of both members' fields.

Where the spectrum comes from (:func:`member_spectrum`), per member table of the model
(``[surface.pinion]``, ``[surface.gear]``):

1. the table's own ``waviness_*`` keys: the first component (the layout of the first
   model files, kept so that they load unchanged);
2. each ``[[surface.<member>.components]]`` entry: components 2, 3, ...;
3. ``[surface.<member>.measured]``: the components fitted to measured traces
   (``use = "fit"``) or the reconstructed measured map (``use = "map"``), added to the
   above (set those to PP = 0 to use the measurement alone).

Units are SI (m, rad). Sign of the waviness: ``eps > 0`` is material missing from the
flank, i.e. an initial gap at the contact; the deflection of eq. 23 is ``delta = x - eps``.

Coordinates (see :mod:`reducer_fmu.excitation.geometry`): ``u1 = k pbt + rho1`` (pinion) and
``u2 = rho2 - k pbt`` (gear) are flank coordinates unwrapped around the whole base
circle (period ``z pbt = 2 pi rb``), ``z`` is the axial position ``0..b``. A
material point keeps its ``u``; two teeth at the same ``u`` are ground at the same
instant by a generating wheel, which is why a grinding error periodic in time is a
field periodic in ``u``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import measured_flanks
from .geometry import ContactGrid, PairGeometry, contact_grid, roll_distances

def _member(member) -> int:
    if member in (1, 2):
        return int(member)
    raise ValueError(f"member must be 1 (pinion) or 2 (gear), got {member!r}")


def _is_wavy(wav) -> bool:
    return wav is not None and wav.pp > 0.0 and wav.waves_per_rev > 0


def waviness(u, z, wav, pbt: float, z_teeth: int, member: int):
    """Whole-gear waviness at unwrapped flank coordinate ``u`` and axial position ``z``.

    A plane wave on the developed flank of the whole gear (intent of eqs. 4-7)::

        pinion (member 1): eps = (PP/2) sin(2 pi q (u + z tan theta) / (z1 pbt) + phase)
        gear   (member 2): eps = (PP/2) sin(2 pi q (u - z tan theta) / (z2 pbt) + phase)

    Parameters
    ----------
    u : array_like
        Unwrapped flank coordinate, m: ``u1 = k pbt + rho1`` or ``u2 = rho2 - k pbt``
        (for gear tooth t, ``u2 = t pbt + rho2``); period ``z_teeth pbt = 2 pi rb``.
    z : array_like
        Axial position, m (0..b), broadcast against ``u``.
    wav : waviness table of the model (``surface.pinion`` / ``surface.gear``)
        ``pp`` peak-to-valley amplitude PP (m), ``theta`` waviness angle (rad),
        ``waves_per_rev`` q (int, 0 = no waviness), ``phase`` (rad).
    pbt : float
        Transverse base pitch, m.
    z_teeth : int
        Number of teeth of this member.
    member : {1, 2}
        1 pinion, 2 gear: selects the sign of the helix term.

    Returns
    -------
    ndarray
        Waviness, m; positive = material missing (initial gap, eq. 23).

    Notes
    -----
    *Angle.* ``theta`` is the inclination of the crests to the tooth trace (a line of
    constant ``u``), positive in the sense of that member's contact lines: on the
    developed flank the pinion's contact line keeps ``u1 + z tan(beta_b)`` constant and
    the gear's keeps ``u2 - z tan(beta_b)`` constant, so at ``theta = beta_b`` a whole
    contact line lies on one crest.

    *Relation to the study.* Eq. 4, ``Delta phi = 2 Delta Z tan(beta)/D``, is the
    twist of a helical tooth between two sections ``Delta Z`` apart; on the base circle
    it is the roll distance ``rb Delta phi = Delta Z tan(beta_b)`` (as ``tan(beta)/r =
    tan(beta_b)/rb``). It is absorbed in ``u`` (each section's roll distance is measured
    from its own base point) and is why the contact lines are inclined at ``beta_b`` on
    the developed flank. Eq. 5, ``tan theta = Ph_p/Ph_h``, holds here with ``Ph_p`` the
    profile-direction shift of a crest over a lead-direction length ``Ph_h`` (read as
    phase *rates* per unit length the ratio would be inverted: the phase gradient is
    ``kappa`` along the profile and ``kappa tan theta`` along the lead, ``kappa = 2 pi q /
    (z pbt)``). Eq. 6: between slices ``Delta z`` apart the phase steps by ``kappa
    Delta z tan theta``; with ``nr`` slices over ``b`` and ``Z`` teeth this is
    ``Ph_h/(nr Z)`` for ``Ph_h = 2 pi q b tan(theta)/pbt``. Eq. 7 (garbled as printed)
    maps as: ``waves`` -> q, ``len`` -> ``z pbt`` (the developed length of the whole
    gear), ``x`` -> ``u``, ``Delta psi_row (j - 1)`` -> ``z tan theta``. The field is
    periodic in ``u`` with period ``z pbt``, so it continues from tooth to tooth and
    each tooth's map is a window of the whole-gear field.
    """
    m = _member(member)
    u = np.asarray(u, dtype=float)
    z = np.asarray(z, dtype=float)
    if not _is_wavy(wav):
        return np.zeros(np.broadcast_shapes(u.shape, z.shape))
    sign = 1.0 if m == 1 else -1.0
    kappa = 2.0 * np.pi * wav.waves_per_rev / (z_teeth * pbt)
    return 0.5 * wav.pp * np.sin(kappa * (u + sign * z * math.tan(wav.theta)) + wav.phase)


@dataclass(frozen=True, eq=False)
class Spectrum:
    """The waviness of one member: plane-wave ``components`` and an optional measured ``map``.

    ``components`` hold objects with ``pp``, ``waves_per_rev``, ``theta``, ``phase`` (SI,
    as :func:`waviness` reads them); ``map`` is a :class:`reducer_fmu.excitation.measured_flanks.MeasuredMap`
    (callable ``map(u, z)``) or None; ``fit`` the :class:`~reducer_fmu.excitation.waviness_fit.FlankFit`
    of measured traces, if any.
    """

    member: int
    components: tuple
    map: object = None
    fit: object = None

    @property
    def wavy(self) -> bool:
        return self.map is not None or any(_is_wavy(c) for c in self.components)


def member_spectrum(g: PairGeometry, wav, member: int) -> Spectrum:
    """The :class:`Spectrum` of a member table of the model (module docstring, items 1-3).

    ``wav`` is ``model.surface.pinion`` or ``.gear`` (or None: no waviness); any object
    with ``pp``, ``theta``, ``waves_per_rev``, ``phase`` is taken as a single component.
    """
    m = _member(member)
    if wav is None:
        return Spectrum(m, ())
    comps = (wav,) + tuple(getattr(wav, "components", ()) or ())
    measured = getattr(wav, "measured", None)
    if measured is None:
        return Spectrum(m, comps)
    fit, mmap = measured_flanks.member_measurement(g, measured, m)
    if measured.use == "map":
        return Spectrum(m, comps, map=mmap, fit=fit)
    return Spectrum(m, comps + tuple(fit.components), fit=fit)


def member_field(g: PairGeometry, u, z, wav, member: int) -> np.ndarray:
    """Waviness of one member at ``(u, z)`` (m): the sum over its :func:`member_spectrum`.

    With a single component this is exactly :func:`waviness` of that component (the
    further terms are added to it, none when there are none).
    """
    m = _member(member)
    spec = wav if isinstance(wav, Spectrum) else member_spectrum(g, wav, m)
    zt = g.z1 if m == 1 else g.z2
    if not spec.components:
        out = np.zeros(np.broadcast_shapes(np.shape(u), np.shape(z)))
    else:
        out = waviness(u, z, spec.components[0], g.pbt, zt, m)
        for c in spec.components[1:]:
            out = out + waviness(u, z, c, g.pbt, zt, m)
    if spec.map is not None:
        out = out + spec.map(u, z)
    return out


def components(g: PairGeometry, surface, member: int) -> tuple:
    """Plane-wave components of member 1 (pinion) or 2 (gear), wavy ones only (PP > 0, q > 0).

    Includes the components fitted to measured traces (``use = "fit"``); a measured map
    (``use = "map"``) is not a list of components: its fitted components are returned.
    """
    wav = surface.pinion if _member(member) == 1 else surface.gear
    spec = member_spectrum(g, wav, member)
    comps = spec.components + (tuple(spec.map.components) if spec.map is not None else ())
    return tuple(c for c in comps if _is_wavy(c))


def mesh_separation(g: PairGeometry, grid: ContactGrid, surface) -> np.ndarray:
    """Initial separation ``eps = eps1 + eps2`` at every slice of every candidate pair.

    Parameters
    ----------
    g : PairGeometry
    grid : ContactGrid
        From :func:`reducer_fmu.excitation.geometry.contact_grid`.
    surface : model surface table
        ``surface.pinion`` and ``surface.gear`` waviness tables.

    Returns
    -------
    ndarray, shape ``grid.s.shape`` = (n_phi, n_pairs, n_slices)
        Sum of both members' waviness (every component, :func:`member_field`), m;
        positive = gap (eq. 23, ``delta = x - eps``).
        Defined also where ``grid.in_contact`` is False; mask it there.
    """
    z = np.broadcast_to(grid.z, grid.s.shape)
    return (member_field(g, grid.u1, z, surface.pinion, 1)
            + member_field(g, grid.u2, z, surface.gear, 2))


def active_profile(g: PairGeometry, member: int) -> tuple[float, float]:
    """Roll distances (m) of the start (root side) and end (tip) of the active profile."""
    rho1, rho2 = roll_distances(g, np.array([g.s_start, g.s_end]))
    if _member(member) == 1:
        return float(rho1[0]), float(rho1[1])
    return float(rho2[1]), float(rho2[0])


def flank_map(g: PairGeometry, surface, member: int, tooth: int, n_profile: int,
              n_axial: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Waviness over one tooth's developed active flank, for plots.

    Parameters
    ----------
    g : PairGeometry
    surface : model surface table
    member : {1, 2}
        1 pinion, 2 gear.
    tooth : int
        Tooth number of that member (any integer; taken modulo the tooth count by the
        periodicity of the field).
    n_profile, n_axial : int
        Grid points along the profile and across the face width (>= 2).

    Returns
    -------
    rho : ndarray, shape (n_profile,)
        Roll distance from the start to the end of the active profile, m.
    z : ndarray, shape (n_axial,)
        Axial position 0..b, m.
    eps : ndarray, shape (n_profile, n_axial)
        Waviness, m, ``eps[i, j]`` at ``(rho[i], z[j])``; the flank point is
        ``u = tooth pbt + rho`` for either member.
    """
    m = _member(member)
    if n_profile < 2 or n_axial < 2:
        raise ValueError(f"n_profile and n_axial must be >= 2, got {n_profile}, {n_axial}")
    rho = np.linspace(*active_profile(g, m), n_profile)
    z = np.linspace(0.0, g.b, n_axial)
    wav = surface.pinion if m == 1 else surface.gear
    eps = member_field(g, tooth * g.pbt + rho[:, None], z[None, :], wav, m)
    return rho, z, eps


def excitation_period(g: PairGeometry, surface) -> float:
    """Pinion rotation (rad) after which the whole mesh excitation repeats.

    The contact pattern repeats every mesh cycle ``2 pi/z1``. At the mesh all pinion
    contact points of one slice share ``u1 = rb1 tan(alpha_wt) + s_start + rb1 phi -
    z tan(beta_b)``, so the pinion waviness there is periodic in ``phi`` with period
    ``2 pi/q1``; likewise ``u2 = rb2 tan(alpha_wt) - s_start - rb1 phi + z tan(beta_b)``
    makes the gear waviness periodic with period ``2 pi z2/(q2 z1)``. The smallest
    common period is ``P = 2 pi n / z1`` with ``n = lcm(z1/gcd(z1, q1), z2/gcd(z2, q2))``,
    a factor being 1 for a member without waviness (q = 0 or PP = 0). With several
    components a member's factor is the lcm over its wavy components; a measured map
    repeats once per revolution of its member (factor z). A ``surface`` with a coast
    flank (``surface.coast``, model.py) takes the lcm over both flanks: the coast flank's
    fields are periodic in the pinion angle with the same periods (reducer_fmu.excitation.coast_flank).

    Returns
    -------
    float
        P, rad of pinion rotation: ``2 pi/z1`` for ideal teeth, ``2 pi`` for pinion
        waviness with ``gcd(q1, z1) = 1``, the hunting period ``2 pi z2/gcd(z1, z2)``
        when both members are wavy with q coprime to their tooth counts.
    """
    def factor(wav, member, zt):
        spec = member_spectrum(g, wav, member)
        n = zt if spec.map is not None else 1  # a measured map repeats once per revolution
        for c in spec.components:
            if _is_wavy(c):
                n = math.lcm(n, zt // math.gcd(zt, c.waves_per_rev))
        return n

    n = math.lcm(factor(surface.pinion, 1, g.z1), factor(surface.gear, 2, g.z2))
    coast = getattr(surface, "coast", None)
    if coast is not None:  # the coast flank's tables share the angle axis (reducer_fmu.excitation.coast_flank)
        n = math.lcm(n, factor(coast.pinion, 1, g.z1), factor(coast.gear, 2, g.z2))
    return 2.0 * math.pi * n / g.z1


@dataclass(frozen=True)
class LineAverage:
    """Waviness averaged along the instantaneous contact lines.

    ``mean`` and ``count`` have shape (n_phi, n_pairs) like ``ContactGrid.pair_index``.
    """

    phi: np.ndarray  # (n_phi,) pinion angle, rad
    mean: np.ndarray  # mean of eps1 + eps2 over the in-contact slices of each pair, m (NaN: no contact)
    count: np.ndarray  # number of in-contact slices of each pair
    rms: float  # contact-length weighted RMS of ``mean`` about its weighted mean, m


def contact_line_average(g: PairGeometry, surface, phi, n_slices: int) -> LineAverage:
    """Average the separation along each tooth pair's contact line; its fluctuation.

    Parameters
    ----------
    g : PairGeometry
    surface : model surface table
    phi : array_like, shape (n_phi,)
        Pinion angles, rad. For a meaningful RMS, cover whole excitation periods
        (:func:`excitation_period`) uniformly.
    n_slices : int
        Slices across the face width.

    Returns
    -------
    LineAverage
        ``rms`` weights each pair's mean by its number of in-contact slices (its
        share of the total contact length), so a pair just entering with one slice
        weighs one slice, not one line.

    Notes
    -----
    At ``theta = beta_b`` the contact line lies on a crest and its mean is the full
    ``(PP/2) sin(q1 phi + c)``: RMS ``PP/(2 sqrt 2)``, the largest possible. Otherwise the
    phase runs along the line at ``kappa (tan theta -/+ tan beta_b)`` per metre of z and
    the mean of ``n`` consecutive slices shrinks by the Dirichlet factor
    ``|sin(n d/2)/(n sin(d/2))|``, ``d`` the phase step per slice.
    """
    grid = contact_grid(g, phi, n_slices)
    eps = mesh_separation(g, grid, surface)
    count = grid.in_contact.sum(axis=2)
    total = np.where(grid.in_contact, eps, 0.0).sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
    w = count.astype(float)
    if w.sum() == 0.0:
        raise ValueError("no slice is in contact at the given angles")
    m = np.where(count > 0, mean, 0.0)
    centre = (w * m).sum() / w.sum()
    rms = math.sqrt(float((w * (m - centre) ** 2).sum() / w.sum()))
    return LineAverage(phi=grid.phi, mean=mean, count=count, rms=rms)
