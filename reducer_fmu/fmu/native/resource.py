"""The native core's resource file: a DynamicModel as the numbers the C step reads.

:func:`write_core_resource` is the one exporter (DynamicModel -> resource file, CONTRACTS
C1): the native FMU carries its output in ``resources/evreducer.core``, a native DOE run
rewrites it per run, and the pythonfmu slave hands the same bytes to the compiled core
in memory. The C reader is ``reducer_fmu/fmu/native/evr_model.c``; the layout is documented
in ``docs/fmu.md`` ("The native FMU's resource file") and :data:`LAYOUT`.

Generic in the model's sizes: excitation columns (:func:`channels`: every column of
:attr:`reducer_fmu.dynamics.forced_response.DynamicModel.channel_columns`, the "te" STE fluctuation
first, then the load-centre and friction columns, several per channel) and acceleration
rows (:func:`reducer_fmu.fmu.variables.acceleration_names`). A column carries the index of
its channel's switch (its channel's place in :data:`reducer_fmu.dynamics.mesh_forces.CHANNELS`):
the native FMU's Boolean ``channel_<name>`` sets every column of the channel. A new channel
or sensor row changes the numbers written here, not the C code. A column's residual seat
displacement (``ChannelColumn.seat_residual``) is not written: it is quasi-static, so it
enters no acceleration output (only :func:`reducer_fmu.dynamics.forced_response.seat_response`'s
displacement).

All numbers little-endian: int32 sizes, float64 values, tables row-major by (torque,
speed) column with the angle along the row, *not* padded (the C code wraps the angle
index modulo the period).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reducer_fmu.fmu import variables as iface
from reducer_fmu.dynamics.mesh_forces import CHANNELS

MAGIC = b"EVRCORE3"  # 3: the mesh-input block (coast flank, nonlinear mesh); 2: the switch group
END_MAGIC = b"EVREND01"
N_SCALARS = 12
N_COEF = 5  # per column: approach, mesh_force, ste, switch, switch group
VARIABLE_TYPES = ("Real", "Integer", "Boolean")  # type codes of the variable table (evr_model.h)
MAX_STEP_S = 100.0  # a longer communication step is refused (it would run for minutes)
MAX_SUBSTEPS = 256  # sub-steps per propagator: larger steps are split into equal chunks
RESOURCE_NAME = "evreducer.core"
DAMPING_STEP = 0.01  # change of a damping ratio for its (exact, affine) slope; inside every bound

LAYOUT = """\
bytes 0-7     magic "EVRCORE3"
int32 x 8     n_modes, n_channels, n_acc, n_torque, n_speed, n_angle, n_damping, n_vars
char x 64     GUID of the modelDescription this file belongs to (NUL padded)
float64 x 12  k_n, c_n, cos_beta_b, rb1, ratio z2/z1, d_angle, period, excitation_gain,
              cutoff_hz, max_step_s, max_substeps, 0
float64       omega (n), zeta (n), v_modes (n), phi_acc (n_acc, n),
              damping parameters at build (n_damping),
              d [zeta (n), c_n] / d parameter (n_damping, n + 1),
              torque axis (n_torque), speed axis (n_speed), ste_mean (n_torque*n_speed),
              loss (n_torque*n_speed, n_angle),
              per column (n_channels of them): gamma (n),
                           [approach, mesh_force, ste, switch, switch group] (5),
                           table (n_torque*n_speed, n_angle),
              variables (n_vars, 7): vr, type (0 Real 1 Integer 2 Boolean), kind, index, start, min, max
uint32        length of the names block; names of the variables, NUL separated
uint32        length of the validity block; per (torque, speed) column (n_torque*n_speed)
              why it is outside the linear model, "" when valid, NUL separated
uint32        length of the mesh block (bytes; 0: no mesh input, the linear drive flank only)
mesh block    int32 x 8: mesh model at build (0 linear, 1 nonlinear), has_law, has_coast, n_x, n_cx,
                         n_max drive, n_max coast, 0
              float64 x 8: backlash_t, law d_angle, law period, torque lower bound T_min, 0, 0, 0, 0
              float64: gamma (3, n), v (2, n), r (2, 3), r_x (2, n_x)   (nonlinear_mesh.MeshInput;
                       the drive flank's further columns are the channel columns 1 .. n_channels-1)
              has_law: per flank (drive, coast): eps (n_angle, n_max), cum_k (n_angle, n_max + 1),
                       cum_ke (n_angle, n_max + 1)                        (contact_law.FlankLaw)
              has_coast: ste_mean (n_torque*n_speed), loss (n_torque*n_speed, n_angle),
                       STE fluctuation (n_torque*n_speed, n_angle), r_cx (2, n_cx),
                       per coast column (n_cx): gamma (n), switch group (1), table (n_torque*n_speed, n_angle)
                                                                          (both_flanks.CoastTables)
bytes         end marker "EVREND01"
"""


@dataclass(frozen=True)
class Channel:
    """An excitation column: modal force per unit table value ``gamma`` (n_modes,), its
    periodic ``table`` (n_columns, n_angle) and per unit value its residual (truncated-mode)
    normal mesh approach (m), its direct mesh-force term (N) and its share of the ``ste``
    output; ``switch``: 1 on, 0 off; ``group``: the switch parameter that sets it (its
    channel's index in :data:`reducer_fmu.dynamics.mesh_forces.CHANNELS`)."""

    name: str
    gamma: np.ndarray
    table: np.ndarray
    approach: float
    mesh_force: float
    ste: float
    switch: float = 1.0
    group: int = 0


def channels(dm) -> tuple[Channel, ...]:
    """The excitation columns of ``dm`` in input-vector order (:attr:`DynamicModel.channel_columns`).

    A model that carries its own ``channels`` (a tuple of :class:`Channel`) gives those.
    """
    own = getattr(dm, "channels", None)
    if own is not None:
        return tuple(own)
    return tuple(Channel(c.name, c.gamma, c.table, approach=c.approach, mesh_force=c.mesh_force, ste=c.ste,
                         switch=c.switch, group=CHANNELS.index(c.channel)) for c in dm.channel_columns)


@dataclass(frozen=True)
class DampingBasis:
    """zeta(p) = zeta + sum_k sens[k, :n] (p_k - p0[k]) for the named damping parameters, and the
    same for the mesh damping coefficient c_n (N s/m) in column n."""

    names: tuple
    p0: np.ndarray
    sens: np.ndarray  # (n_damping, n_modes + 1)


def damping_basis(model, dm, structure=None, modes=None) -> DampingBasis:
    """Sensitivities of the modal damping ratios to the FMU's damping parameters.

    The damping matrix ``C = C_s + C_el + c_n V V^T`` is linear in the structural
    parameters: Rayleigh ``C_s = alpha M + beta K_s`` in ``alpha, beta`` (a fixed 2x2 solve
    from the two target ratios), modal damping ``C_s = M Phi diag(2 zeta w) Phi^T M`` in the
    one ratio ``modal_ratio`` (:mod:`reducer_fmu.structure.damping`), and in ``c_n``
    (proportional to the mesh damping ratio); the modes do not depend on C: so each modal
    ratio is affine in the parameters the model has (:func:`reducer_fmu.fmu.variables.parameters_for`),
    and one unit change of each gives the exact slope. With ``rayleigh_from = "coefficients"``
    the target ratios have no effect (slope 0). ``structure``, ``modes``: the model's and its
    ``structure_modes``, when known (the build has them: not computed again).
    """
    from threadpoolctl import threadpool_limits

    from reducer_fmu.dynamics.modal_model import modal_damping_ratios
    from reducer_fmu.model.schema import with_overrides
    from reducer_fmu.structure.assembly import build_structure
    from reducer_fmu.structure.modal import modal_analysis

    params = [p for p in iface.parameters_for(model) if p.native == "damping"]  # variables()' order
    with threadpool_limits(limits=1, user_api="blas"):
        st = structure if structure is not None else build_structure(model)
        res, ratios = (modal_analysis(st), None) if modes is None else modes
        c_n = st.mesh.c
        keep = res.frequencies_hz <= dm.cutoff_hz
        base = (modal_damping_ratios(st, res) if ratios is None else ratios)[keep]
        sens, p0 = [], []
        for p in params:
            v0 = iface.parameter_default(p, model)
            p0.append(v0)
            _, hi = iface.parameter_bounds(p)
            step = DAMPING_STEP if hi is None or v0 + DAMPING_STEP * p.scale <= hi else -DAMPING_STEP
            other = with_overrides(model, **{p.key: v0 / p.scale + step})
            st_other = build_structure(other)
            z = modal_damping_ratios(st_other, res)[keep]
            sens.append(np.append(z - base, st_other.mesh.c - c_n) / (step * p.scale))
    return DampingBasis(tuple(p.name for p in params), np.array(p0, dtype=float),
                        np.array(sens, dtype=float).reshape(len(params), dm.omega.size + 1))


def _f8(*arrays) -> bytes:
    return b"".join(np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays)


def mesh_block(dm, n_angle: int, nts: int, mesh_model: str | None = None) -> bytes:
    """The mesh-input block of the resource (:data:`LAYOUT`): b"" for a model without one.

    The C core steps the coast flank and the nonlinear mesh from it exactly as
    :func:`reducer_fmu.dynamics.mesh_step.step` does. The drive flank's further columns are the
    channel columns after the TE column (:attr:`DynamicModel.channel_columns`); a model with
    columns of its own (``dm.channels``) gets no mesh block in the linear mesh (the linear
    drive flank only).
    """
    mesh_model = dm.mesh_model if mesh_model is None else mesh_model
    if mesh_model not in ("linear", "nonlinear"):
        raise ValueError(f"mesh model must be 'linear' or 'nonlinear', got {mesh_model!r}")
    mi = getattr(dm, "mesh_input", None)
    if mi is None:
        if mesh_model == "nonlinear":
            raise ValueError("the dynamic model has no mesh input: it cannot step the nonlinear mesh")
        return b""
    if getattr(dm, "channels", None) is not None or len(channels(dm)) != 1 + dm.n_x:
        # columns of its own (a synthetic model) do not map onto the mesh input's further columns
        if mesh_model == "nonlinear":
            raise ValueError("the nonlinear mesh needs the model's own channel columns (TE first, then its "
                             "further columns)")
        return b""
    law, coast = mi.law, dm.coast
    if mesh_model == "nonlinear" and law is None:
        raise ValueError("the dynamic model has no contact law: it cannot step the nonlinear mesh")
    n = dm.n_modes
    n_x = dm.n_x
    n_cx = 0 if coast is None else coast.x_gamma.shape[0]
    if mi.r_x.shape != (2, n_x) or mi.r_cx.shape != (2, n_cx):
        raise ValueError(f"mesh input residuals {mi.r_x.shape} / {mi.r_cx.shape} do not fit {n_x} / {n_cx} columns")
    nmax = (0, 0) if law is None else (law.drive.eps.shape[1], law.coast.eps.shape[1])
    head = struct.pack("<8i", int(mesh_model == "nonlinear"), int(law is not None), int(coast is not None), n_x,
                       n_cx, nmax[0], nmax[1], 0)
    scal = [dm.backlash_t, dm.d_angle if law is None else law.d_angle, dm.period if law is None else law.period,
            float(dm.torque[0]), 0.0, 0.0, 0.0, 0.0]
    parts = [head, _f8(scal, mi.gamma, mi.v, mi.r, mi.r_x)]
    if law is not None:
        for fl in (law.drive, law.coast):
            if fl.n_pos != n_angle:
                raise ValueError(f"contact law at {fl.n_pos} angles, the tables have {n_angle}")
            parts.append(_f8(fl.eps, fl.cum_k, fl.cum_ke))
    if coast is not None:
        groups = getattr(coast, "x_channel", None) or ()
        if len(groups) != n_cx:
            raise ValueError("the coast flank's further columns need their channels (CoastTables.x_channel)")
        parts.append(_f8(coast.ste_mean, coast.loss_t[:, :n_angle], coast.x_t[:, 0, :n_angle], mi.r_cx))
        for c in range(n_cx):
            parts.append(_f8(coast.x_gamma[c], [CHANNELS.index(groups[c])], coast.x_t[:, 1 + c, :n_angle]))
    return b"".join(parts)


def validity_reasons(dm) -> list[str]:
    """Per (torque, speed) table column, why the linear model does not hold there ("" when it does;
    :func:`reducer_fmu.dynamics.forced_response.validity_message` words it the same way): the drive
    flank's ``nts`` columns, then the coast flank's (read at ``|T|`` for ``T < 0``)."""
    nts = dm.torque.size * dm.speed.size
    ns = dm.speed.size
    out = []
    for flagged, val in ((getattr(dm, "invalid_columns", None), dm.validity),
                         (getattr(dm, "coast_invalid_columns", None), getattr(dm, "coast_validity", None))):
        out += ([""] * nts if flagged is None else
                ["; ".join(val.reasons(*divmod(r, ns))) if flagged[r] else "" for r in range(nts)])
    return out


def write_core_resource(dm, target=None, *, guid: str = "", variables=(), damping: DampingBasis | None = None,
                        max_step_s: float = MAX_STEP_S, mesh_model: str | None = None) -> bytes:
    """The resource file of ``dm`` (bytes); also written to ``target`` when given.

    ``variables``: :func:`reducer_fmu.fmu.variables.variables` (the value references the C
    FMI layer serves; empty for the pythonfmu slave's in-memory core). ``damping``: the
    damping parameters the C code may change (:func:`damping_basis`; None: none).
    ``mesh_model``: the mesh model the C core starts in ("linear" | "nonlinear"; default
    ``dm.mesh_model``); the native FMU writes a nonlinear ``dm`` (it carries the contact
    law) with the model file's mesh model as the start.
    """
    chans = channels(dm)
    n = dm.omega.size
    nts = dm.torque.size * dm.speed.size
    n_angle = chans[0].table.shape[1]
    phi_acc = np.asarray(dm.phi_out, dtype=float)
    basis = damping or DampingBasis((), np.zeros(0), np.zeros((0, n + 1)))
    if len(guid.encode()) > 64:
        raise ValueError("GUID longer than 64 bytes")
    parts = [MAGIC, struct.pack("<8i", n, len(chans), phi_acc.shape[0], dm.torque.size, dm.speed.size, n_angle,
                                len(basis.names), len(variables)),
             guid.encode().ljust(64, b"\0")]
    scalars = [dm.k_n, dm.c_n, dm.cos_beta_b, dm.rb1, dm.ratio, dm.d_angle, dm.period, dm.excitation_gain,
               dm.cutoff_hz, max_step_s, MAX_SUBSTEPS, 0.0]
    assert len(scalars) == N_SCALARS
    arrays = [np.array(scalars), dm.omega, dm.zeta, dm.v_modes, phi_acc, basis.p0, basis.sens, dm.torque, dm.speed,
              dm.ste_mean, dm.loss_t[:, :n_angle]]
    for ch in chans:
        if ch.table.shape != (nts, n_angle) or ch.gamma.shape != (n,):
            raise ValueError(f"channel {ch.name}: table {ch.table.shape} / gamma {ch.gamma.shape} do not fit "
                             f"({nts}, {n_angle}) / ({n},)")
        coef = np.array([ch.approach, ch.mesh_force, ch.ste, ch.switch, ch.group])
        assert coef.size == N_COEF
        arrays += [ch.gamma, coef, ch.table]
    rows = []
    for v in variables:
        kind, index = v.native
        lo = v.meta.min if v.meta.min is not None else math.nan
        hi = v.meta.max if v.meta.max is not None else math.nan
        start = v.start if v.start is not None else math.nan
        rows.append([v.vr, VARIABLE_TYPES.index(v.type), kind, index, float(start), lo, hi])
    arrays.append(np.array(rows, dtype=float).reshape(len(variables), 7))
    parts += [np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays]
    names = b"".join(v.name.encode() + b"\0" for v in variables)
    reasons = b"".join(text.encode() + b"\0" for text in validity_reasons(dm))
    block = mesh_block(dm, n_angle, nts, mesh_model)
    parts += [struct.pack("<I", len(names)), names, struct.pack("<I", len(reasons)), reasons,
              struct.pack("<I", len(block)), block, END_MAGIC]
    data = b"".join(parts)
    if target is not None:
        target = Path(target)
        partial = target.with_name(f".{target.name}.tmp")
        partial.write_bytes(data)
        partial.replace(target)  # a reader never sees half a file
    return data
