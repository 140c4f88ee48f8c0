"""Forced response of the reducer to the mesh excitation, step by step (eqs. 38-42).

This is the in-process model the FMU runs; nothing here knows about FMI.

Excitation (eq. 42, linearised about the static operating point). The mesh force of
the study is ``km(t) STE(t)`` along the mesh vector V. Taken literally with the loaded
STE of ideal teeth (``STE = P / km``) that product is the constant load P and ideal
gears would not whine, which contradicts the study's own ideal-surface results. The
consistent reading, the classical transmission-error excitation, is a displacement
excitation across the mesh spring: with the mean stiffness inside K (eq. 39), the
contact force is ``F_n = P_n + k_n (delta - e_n) + c_n delta'``, where
``delta = V q`` is the dynamic normal approach and ``e_n = cos(beta_b) (STE(t) -
mean STE)`` the fluctuation of the loaded STE in the normal direction; moving the
known part to the right-hand side gives the generalised force
``F(t) = k_n e_n(t) V = k_t (STE(t) - mean STE) / cos(beta_b) V``. The static part
(``P_n = T / (rb1 cos beta_b)``) deflects the structure but does not vibrate it,
so the vibration model carries only the fluctuation. The time variation of km
enters through the loaded STE (the parametric term ``(km - k_mean) delta`` is
second order and left out).

Modal model (eqs. 40-41). Mass-normalised modes of the mounted structure up to a
cut-off frequency; modal damping from the diagonal of ``Phi^T C Phi``: the structural
damping (exact per-mode ratios by default, or Rayleigh; reducer_fmu.structure.damping)
plus the mesh damper's share (the off-diagonal coupling the mesh damper adds is
neglected, as modal integration needs). A Craig-Bampton housing must carry
fixed-interface modes up to 1.5 x the cut-off (checked). Modes above the cut-off respond quasi-statically: their
static contribution to the mesh approach is kept (residual compliance
``V^T (K^-1 - Phi Omega^-2 Phi^T) V``); their acceleration is not.

Time stepping. One communication step ``h`` is split into ``m`` equal sub-steps so
that the pinion advances at most one table increment per sub-step at the tables'
top speed; the STE is read from the tables at every sub-step and taken linear in
between, and each modal SDOF is propagated exactly for that piecewise-linear force
(exact first-order hold, :mod:`reducer_fmu.structure.integrators`). Because the
force is the scalar ``u(t)`` times a fixed modal vector, the ``m`` sub-steps collapse
into one matrix product per communication step (:class:`Propagator`), so the cost is
independent of the modal count to first order and exact for any ``h``.

Excitation channels (docs/excitation.md). The transmission-error channel ``te`` above is
the first of an ordered tuple of channels; :mod:`reducer_fmu.mesh_forces` adds
``load_centre`` (the moment of the static mesh force moving along the face width and
the path) and ``friction`` (sliding-friction forces and moments), each as columns: a
generalised-force vector Q (n_dof,) times a table ``u(angle, torque, speed)`` read like
the STE. Per column the modal force is ``Phi^T Q``, and the truncated modes keep their
static share of the mesh approach (``V^T (K^-1 - Phi Omega^-2 Phi^T) Q``) and of the
seat displacements. The step's input vector is ``[x, u_te(0..m), u_col1(0..m), ...]``
(:attr:`DynamicModel.channel_columns` lists them); a channel switched off has no columns (the
TE channel off keeps its column with a zero gain), so with only ``te`` on the step is
the single-channel step, operation for operation. ``excitation_gain`` scales every
channel. The model is linear in the columns: responses to channels superpose
(:mod:`reducer_fmu.channel_response` runs each channel alone).

Validity (:func:`validity_message`): the tables flag (torque, speed) columns where the
linearisation does not hold (contact loss, or a loaded mean stiffness more than 10 %
from the modal model's, :func:`reducer_fmu.excitation.validity`).

Inputs are held constant over a communication step (pinion speed and torque).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from . import excitation, mesh_forces
from .structure.assembly import SEAT_ORDER, build_structure
from .structure.integrators import exact_coefficients
from .structure.modal import modal_analysis

DEFAULT_CUTOFF_HZ = 20_000.0
OUTPUT_AXES = ("ax", "ay", "az")
STATE_SIZE_FIXED = 2  # phi, t
MAX_WINDOW = 4096  # table increments one communication step may span (see propagator)


class InputError(ValueError):
    """An input value the model cannot take (out of the tables, non-finite, coast...)."""


@dataclass(frozen=True, eq=False)
class DynamicModel:
    """Everything a time step needs, as plain arrays (SI).

    ``omega``, ``zeta`` (n_modes,): modal circular frequencies (rad/s) and damping
    ratios; ``gamma`` (n_modes,): modal force per metre of transverse STE fluctuation
    (``Phi^T V k_t / cos(beta_b)``); ``v_modes`` (n_modes,): normal mesh approach per
    unit modal coordinate (``V Phi``); ``phi_out`` (n_acc, n_modes): x, y, z translations
    of the acceleration outputs ``acc_names``: the 4 bearing seats in :data:`SEAT_ORDER`,
    then the model's sensors (C1 of CONTRACTS.md); ``r_mesh``: residual normal compliance
    of the truncated modes along V (m/N). Tables, one row per (torque, speed) column and
    the angle along the row, padded with the first angles repeated so windows never
    wrap: ``dste_t`` STE minus its angle mean (m), ``loss_t`` sliding loss (W);
    ``ste_mean`` per column (m); axes ``torque`` (N.m) and ``speed`` (rad/s), angle step
    ``d_angle`` and ``period`` (rad).
    """

    omega: np.ndarray
    zeta: np.ndarray
    gamma: np.ndarray
    v_modes: np.ndarray
    phi_out: np.ndarray
    r_mesh: float
    r_out: np.ndarray  # (n_acc,) residual static displacement of the outputs per newton along V
    k_t: float
    k_n: float
    c_n: float
    cos_beta_b: float
    rb1: float
    ratio: float  # z2 / z1
    cutoff_hz: float
    natural_frequencies_hz: np.ndarray  # every mode of the structure, for reports
    mode_descriptions: tuple
    dste_t: np.ndarray  # (n_torque*n_speed, n_angle + pad): STE - angle mean, m
    ste_mean: np.ndarray  # (n_torque*n_speed,), m
    loss_t: np.ndarray  # like dste_t: sliding power loss, W
    torque: np.ndarray
    speed: np.ndarray
    d_angle: float
    period: float
    excitation_gain: float
    torque_axis: tuple  # the axes as Python floats (fast scalar look-up)
    speed_axis: tuple
    sub_steps: np.ndarray  # 0, 1, 2, ... (sub-step counter)
    window_x: np.ndarray  # 0, 1, 2, ... (angle-table positions of a window)
    acc_names: tuple = tuple(f"housing.{seat}.{ax}" for seat in SEAT_ORDER for ax in ("ax", "ay", "az"))
    # excitation channels beyond "te" (module docstring): one entry per column
    channel_names: tuple = ("te",)  # enabled channels, in mesh_forces.CHANNELS order
    te_gain: float = 1.0  # 1: the TE channel is on, 0: off
    x_names: tuple = ()  # column names
    x_channel: tuple = ()  # channel of each column
    x_units: tuple = ()
    x_gamma: np.ndarray = None  # (n_x, n_modes) modal force per unit u
    x_t: np.ndarray = None  # (n_torque * n_speed, 1 + n_x, n_angle + pad): the STE fluctuation, then the
    # further columns' fluctuation tables (one look-up reads every column of a step)
    x_mean: np.ndarray = None  # (n_x, n_torque * n_speed) angle means taken out
    x_r_mesh: np.ndarray = None  # (n_x,) residual normal mesh approach per unit u, m
    x_r_out: np.ndarray = None  # (n_x, n_acc) residual output displacement per unit u, m
    invalid_columns: np.ndarray = None  # (n_torque * n_speed,) bool: outside the linear model
    invalid_torques: tuple = ()  # per torque of the axis: some speed column of it is outside
    validity: object = None  # reducer_fmu.excitation.Validity against k_t, or None
    # both flanks and the nonlinear mesh (reducer_fmu.nonlinear_mesh, reducer_fmu.mesh_step)
    mesh_model: str = "linear"  # "linear" | "nonlinear"
    mesh_input: object = None  # nonlinear_mesh.MeshInput (None: no coast flank, no nonlinear mesh)
    coast: object = None  # mesh_step.CoastTables: the coast flank's tables and columns, or None
    backlash_t: float = 0.0  # transverse backlash j_t, m

    @property
    def n_modes(self) -> int:
        return self.omega.size

    @property
    def n_acc(self) -> int:
        return len(self.acc_names)

    @property
    def output_names(self) -> tuple:
        """This model's outputs, in :func:`step`'s order: ``acc_names`` then :data:`SCALAR_OUTPUTS`."""
        return tuple(self.acc_names) + SCALAR_OUTPUTS

    @property
    def n_x(self) -> int:
        """Number of excitation columns beyond the TE column."""
        return len(self.x_names)

    @property
    def channel_columns(self) -> tuple:
        """Every excitation column in input-vector order, as plain data (C1; the native exporter's view).

        :class:`ChannelColumn` each: the TE column first (table: the STE fluctuation, m),
        then the load-centre and friction columns; tables unpadded (n_torque*n_speed, n_angle).
        """
        n_angle = int(round(self.period / self.d_angle))
        nts = self.dste_t.shape[0]
        cols = [ChannelColumn("te", "ste", "m", self.gamma, self.dste_t[:, :n_angle],
                              approach=self.r_mesh * self.k_n * self.cos_beta_b,
                              mesh_force=-self.k_n * self.cos_beta_b, ste=1.0, switch=self.te_gain,
                              seat_residual=self.r_out * self.k_n * self.cos_beta_b)]
        for c in range(self.n_x):
            cols.append(ChannelColumn(self.x_channel[c], self.x_names[c], self.x_units[c], self.x_gamma[c],
                                      self.x_t[:, 1 + c, :n_angle], approach=float(self.x_r_mesh[c]),
                                      mesh_force=0.0, ste=0.0, switch=1.0, seat_residual=self.x_r_out[c]))
        return tuple(cols)


@dataclass(frozen=True)
class ChannelColumn:
    """One excitation column of a :class:`DynamicModel` (module docstring, C1).

    Per unit table value: ``gamma`` (n_modes,) modal force, ``approach`` the truncated
    modes' normal mesh approach (m), ``mesh_force`` its direct term in the ``mesh_force``
    output (N; the TE column's ``-k_n cos(beta_b)``, 0 for the others, which enter it
    through the approach), ``ste`` its share of the ``ste`` output, ``seat_residual``
    (n_acc,) the truncated modes' displacements of the acceleration outputs (m); ``switch`` 1 on, 0 off (the TE
    column stays in the input vector when off); ``table`` (n_torque*n_speed, n_angle)
    the fluctuation about the angle mean, in ``unit``. ``excitation_gain`` scales all.
    """

    channel: str
    name: str
    unit: str
    gamma: np.ndarray
    table: np.ndarray
    approach: float
    mesh_force: float
    ste: float
    switch: float
    seat_residual: np.ndarray


def enabled_channels(model, channels=None) -> tuple:
    """The channels switched on, in :data:`reducer_fmu.mesh_forces.CHANNELS` order.

    ``channels``: None = the model file's ``[channels]`` table (all on when the table is
    absent); otherwise an iterable of channel names, or a mapping name -> bool.
    """
    known = mesh_forces.CHANNELS
    if channels is None:
        sw = getattr(model, "channels", None)
        on = set(known) if sw is None else {c for c in known if getattr(sw, c)}
    elif hasattr(channels, "items"):
        on = {c for c, v in channels.items() if v}
    else:
        on = set(channels)
    unknown = on - set(known)
    if unknown:
        raise ValueError(f"unknown excitation channel(s) {', '.join(sorted(unknown))} "
                         f"(known: {', '.join(known)})")
    return tuple(c for c in known if c in on)


def build_dynamic_model(model, tables: dict, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                        excitation_gain: float = 1.0, structure=None, channels=None,
                        mesh_model: str | None = None) -> DynamicModel:
    """Modal model of ``model`` driven by the excitation ``tables`` (:func:`excitation.build_tables`).

    ``cutoff_hz``: keep the modes up to this frequency (default 20 kHz: twice the
    10 kHz Nyquist of the default 20 kHz communication rate, and above twice the
    third mesh harmonic at 6000 rpm, 13.8 kHz). ``excitation_gain`` scales the mesh
    excitation (1 = physical, 0 = none: a diagnostic). ``channels``: which excitation
    channels are on (:func:`enabled_channels`; default: the model file's switches).
    ``mesh_model``: "linear" or "nonlinear" (default: the model file's ``[mesh] model``;
    :mod:`reducer_fmu.mesh_step`). Raises ValueError if a channel is on and the tables lack
    its arrays, or if the nonlinear mesh is asked for and the model or tables cannot carry it.

    BLAS runs single-threaded here: the eigensolver's rounding depends on the thread
    count (1e-12 relative in the modes between 1 and 2 OpenBLAS threads), and the FMU
    must give bit-identical outputs whatever thread settings its host process has.
    """
    on = enabled_channels(model, channels)
    mesh = getattr(model, "mesh", None)
    mesh_model = (mesh.model if mesh is not None else "linear") if mesh_model is None else mesh_model
    if mesh_model not in ("linear", "nonlinear"):
        raise ValueError(f"mesh model must be 'linear' or 'nonlinear', got {mesh_model!r}")
    with threadpool_limits(limits=1, user_api="blas"):
        st = structure if structure is not None else build_structure(model)
        dm, res, keep, Q = _build_dynamic_model(model, tables, cutoff_hz, excitation_gain, st, on)
        from . import mesh_step  # the both-flanks layer is built on this module's model

        return mesh_step.with_flanks(dm, model, tables, st, res, keep, Q, mesh_model)


def _build_dynamic_model(model, tables, cutoff_hz, excitation_gain, structure, on):
    """``(DynamicModel, full modal result, kept-mode mask, the further columns' generalised forces (n_dof, n_x))``."""
    if not (cutoff_hz > 0.0 and math.isfinite(cutoff_hz)):
        raise ValueError(f"cut-off frequency must be finite and > 0 Hz, got {cutoff_hz}")
    st = structure if structure is not None else build_structure(model)
    res = modal_analysis(st)
    keep = res.frequencies_hz <= cutoff_hz
    if not np.any(keep):
        raise ValueError(f"no mode below the cut-off {cutoff_hz:g} Hz (lowest {res.frequencies_hz[0]:.1f} Hz)")
    Phi = res.Phi[:, keep]
    omega = np.sqrt(res.omega2[keep])
    if np.any(omega <= 0.0):
        raise ValueError("the mounted structure has a rigid-body mode; the FMU needs a grounded model")
    zeta = modal_damping_ratios(st, res)[keep]
    se = st.superelement
    if se is not None and se.reduction == "craig_bampton" and se.top_fixed_interface_hz < 1.5 * cutoff_hz:
        raise ValueError(f"the housing superelement's fixed-interface modes reach {se.top_fixed_interface_hz:.0f} Hz, "
                         f"below 1.5 x the cut-off {cutoff_hz:g} Hz: lower the cut-off or rebuild the housing with "
                         f"[housing].mode_cutoff_hz >= {1.5 * cutoff_hz:g}")
    mesh = st.mesh
    V = np.zeros(st.n_dof)
    V[mesh.dof_map()] = mesh.V
    v_modes = V @ Phi
    cb = math.cos(mesh.beta_b)
    k_t = st.k_mesh_transverse
    gamma = v_modes * (k_t / cb)
    # residual (static) response of the discarded modes to a unit force along V: their
    # static modal sum (every mode of the model is known). The same as the full static
    # solution minus the kept modes' part, without that subtraction's cancellation: the
    # reducer form's soft driveline makes K ill-conditioned (~1e13)
    rows = [d for _, dofs in st.acc_outputs for d in dofs]
    acc_names = tuple(f"housing.{name}.{ax}" for name, _ in st.acc_outputs for ax in OUTPUT_AXES)
    drop = ~keep
    if np.any(res.omega2[drop] <= 0.0):
        raise ValueError("the mounted structure has a rigid-body mode; the FMU needs a grounded model")
    v_drop = V @ res.Phi[:, drop]
    r_mesh = float(np.sum(v_drop**2 / res.omega2[drop]))
    r_out = res.Phi[rows][:, drop] @ (v_drop / res.omega2[drop])
    n_angle = len(tables["angle"])
    nts = len(tables["torque"]) * len(tables["speed"])
    speed_axis = np.asarray(tables["speed"], dtype=float)
    d_angle = float(tables["period"]) / n_angle
    pad = MAX_WINDOW + 2  # one step's window of table increments must fit in the padding

    def transposed(a):
        return padded_rows(a, n_angle, nts)

    ste = np.asarray(tables["ste"], dtype=float).reshape(n_angle, nts)
    ste_mean = ste.mean(axis=0)
    dste_t = transposed(ste - ste_mean)
    # the further columns' residuals as the TE column's: the discarded modes' static modal sum
    Phi_drop, w2_drop = res.Phi[:, drop], res.omega2[drop]
    extra, Q = _extra_columns(model, st, tables, on, Phi, residual_of=lambda Q: Phi_drop @ ((Phi_drop.T @ Q) / w2_drop[:, None]),
                           rows=rows, transposed=transposed, n_angle=n_angle, nts=nts, dste_t=dste_t)
    val = excitation.validity(tables, km_modal=k_t)
    # operating-point tables (excitation.build_tables_at): only the computed columns are flagged;
    # the others are never read with a nonzero weight
    flagged = None if val is None else ~val.valid & np.asarray(tables.get("computed", True), dtype=bool)
    invalid = None if val is None else flagged.reshape(nts)
    invalid_torques = () if val is None else tuple(bool(v) for v in flagged.any(axis=1))
    dm = DynamicModel(
        omega=omega, zeta=zeta, gamma=gamma, v_modes=v_modes, phi_out=Phi[rows], r_mesh=r_mesh, r_out=r_out,
        k_t=k_t, k_n=mesh.k, c_n=mesh.c, cos_beta_b=cb, rb1=st.geometry.rb1,
        ratio=st.geometry.z2 / st.geometry.z1, cutoff_hz=float(cutoff_hz),
        natural_frequencies_hz=res.frequencies_hz.copy(), mode_descriptions=res.descriptions,
        dste_t=dste_t, ste_mean=ste_mean, loss_t=transposed(tables["power_loss"]),
        torque=np.asarray(tables["torque"], dtype=float), speed=speed_axis,
        d_angle=d_angle, period=float(tables["period"]), excitation_gain=float(excitation_gain),
        torque_axis=tuple(float(v) for v in tables["torque"]), speed_axis=tuple(float(v) for v in speed_axis),
        sub_steps=np.arange(pad, dtype=float), window_x=np.arange(pad + 2, dtype=float), acc_names=acc_names,
        channel_names=on, te_gain=1.0 if "te" in on else 0.0, invalid_columns=invalid, invalid_torques=invalid_torques,
        validity=val, **extra)
    return dm, res, keep, Q


def padded_rows(a, n_angle: int, nts: int) -> np.ndarray:
    """A table (n_angle, n_torque, n_speed) as rows per (torque, speed) column, padded with its first
    angles repeated (:class:`DynamicModel`): (n_torque * n_speed, n_angle + MAX_WINDOW + 2)."""
    pad = MAX_WINDOW + 2
    a = np.asarray(a, dtype=float).reshape(n_angle, nts).T
    reps = int(math.ceil((n_angle + pad) / n_angle))
    return np.ascontiguousarray(np.tile(a, (1, reps))[:, :n_angle + pad])


def _extra_columns(model, st, tables, on, Phi, residual_of, rows, transposed, n_angle, nts, dste_t) -> dict:
    """Modal data of the load-centre and friction columns that are on (:mod:`reducer_fmu.mesh_forces`)."""
    wanted = [c for c in on if c != "te"]
    cols = []
    if wanted:
        fr = mesh_forces.frame(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                               pinion_centre=st.coordinates[st.pinion_node])
        cols = [c for c in mesh_forces.columns(tables, fr) if c.channel in wanted]
        missing = [c for c in wanted if not any(col.channel == c for col in cols)]
        if missing:
            raise ValueError(f"excitation channel(s) {', '.join(missing)} are on but the tables have no "
                             f"arrays for them (built with channels=False?): rebuild the tables")
    n_x = len(cols)
    if not n_x:
        return {}, None
    Q = np.zeros((st.n_dof, n_x))
    for c, col in enumerate(cols):
        Q[st.mesh.dof_map(), c] = col.vector
    gamma = (Phi.T @ Q).T  # (n_x, n_modes)
    resid = residual_of(Q)  # (n_dof, n_x): the truncated modes' static response
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    u = np.stack([np.asarray(col.u, dtype=float).reshape(n_angle, nts) for col in cols])
    mean = u.mean(axis=1)
    x_t = np.ascontiguousarray(np.stack([dste_t] + [transposed(u[c] - mean[c]) for c in range(n_x)], axis=1))
    return dict(x_names=tuple(c.name for c in cols), x_channel=tuple(c.channel for c in cols),
                x_units=tuple(c.unit for c in cols), x_gamma=np.ascontiguousarray(gamma), x_t=x_t, x_mean=mean,
                x_r_mesh=V @ resid, x_r_out=resid[rows].T.copy()), Q


def modal_damping_ratios(structure, modal) -> np.ndarray:
    """Modal damping ratios from the diagonal of ``Phi^T C Phi`` (rigid modes: 0).

    The mesh damper makes C non-proportional; its off-diagonal modal coupling is
    neglected, as decoupled modal integration needs.
    """
    omega = np.sqrt(modal.omega2)
    c = np.einsum("im,ij,jm->m", modal.Phi, structure.C, modal.Phi)
    return np.divide(c, 2.0 * omega, out=np.zeros_like(c), where=omega > 0)


@dataclass(frozen=True, eq=False)
class Propagator:
    """Exact propagation over one communication step of ``m`` equal sub-steps.

    With ``x`` the modal state ``[eta, eta']`` (2 n) and ``u`` the STE fluctuation at
    the ``m + 1`` sub-step ends (m), followed by each further column's ``u`` at the same
    sub-step ends, the new state is ``G @ [x, u]``: the per-mode 2x2 transition of the
    whole step and the exact first-order-hold response to the piecewise-linear ``u``
    (the modal force is ``gamma u`` per column) in one matrix. ``O @ [x, u_end]`` gives
    the n_acc accelerations (seats, then sensors), the normal mesh approach and its rate at
    the step end.
    """

    h: float
    m: int
    G: np.ndarray  # (2 n, 2 n + (m + 1) (1 + n_x))
    O: np.ndarray  # (n_acc + 2, 2 n + 1 + n_x)
    H: np.ndarray  # (2 n + n_acc + 2, 2 n + (m + 1) (1 + n_x)): [G; O acting through G], one product per step
    sub: object = None  # nonlinear_mesh.SubStep of the mesh-input steps (coast, nonlinear mesh), or None


def propagator(dm: DynamicModel, h: float) -> Propagator:
    """Precompute the exact first-order-hold propagation of one communication step ``h`` (s)."""
    if not (h > 0.0 and math.isfinite(h)):
        raise InputError(f"communication step must be finite and > 0 s, got {h}")
    n = dm.n_modes
    m = max(1, math.ceil(float(dm.speed[-1]) * h / dm.d_angle - 1e-9))
    if m > MAX_WINDOW:
        raise InputError(f"communication step {h:g} s spans {m} table increments at the top speed "
                         f"(at most {MAX_WINDOW}): split it into shorter steps")
    c = exact_coefficients(dm.omega, dm.zeta, h / m, hold="foh").matrix  # (2, 4, n)
    A = c[:, :2, :]
    te_gain = dm.excitation_gain * dm.te_gain
    gain = te_gain * dm.gamma
    b0, b1 = c[:, 2, :] * gain, c[:, 3, :] * gain  # per unit u at the sub-step start / end
    powers = [np.broadcast_to(np.eye(2)[:, :, None], A.shape).copy()]
    for _ in range(m):
        powers.append(np.einsum("ijn,jkn->ikn", A, powers[-1]))
    W = np.zeros((2, n, m + 1))
    for j in range(m):  # sub-step j contributes A^(m-1-j) (b0 u_j + b1 u_{j+1})
        Ap = powers[m - 1 - j]
        W[:, :, j] += np.einsum("ijn,jn->in", Ap, b0)
        W[:, :, j + 1] += np.einsum("ijn,jn->in", Ap, b1)
    n_x = dm.n_x
    G = np.zeros((2 * n, 2 * n + (m + 1) * (1 + n_x)))
    idx = np.arange(n)
    for i in range(2):
        for k in range(2):
            G[i * n + idx, k * n + idx] = powers[m][i, k]
    G[:, 2 * n:2 * n + m + 1] = W.reshape(2 * n, m + 1)
    if n_x:
        gx = dm.excitation_gain * dm.x_gamma  # (n_x, n)
        b0x, b1x = c[:, 2, None, :] * gx[None], c[:, 3, None, :] * gx[None]  # (2, n_x, n)
        Wx = np.zeros((2, n_x, n, m + 1))
        for j in range(m):
            Ap = powers[m - 1 - j]
            Wx[:, :, :, j] += np.einsum("ijn,jxn->ixn", Ap, b0x)
            Wx[:, :, :, j + 1] += np.einsum("ijn,jxn->ixn", Ap, b1x)
        G[:, 2 * n + m + 1:] = Wx.transpose(0, 2, 1, 3).reshape(2 * n, n_x * (m + 1))
    # outputs: eta'' = gain u - 2 zeta w eta' - w^2 eta; approach = V Phi eta + residual
    na = dm.n_acc
    O = np.zeros((na + 2, 2 * n + 1 + n_x))
    O[:na, :n] = dm.phi_out * -(dm.omega**2)
    O[:na, n:2 * n] = dm.phi_out * -(2.0 * dm.zeta * dm.omega)
    O[:na, 2 * n] = dm.phi_out @ gain
    O[na, :n] = dm.v_modes
    O[na, 2 * n] = te_gain * dm.r_mesh * dm.k_n * dm.cos_beta_b
    O[na + 1, n:2 * n] = dm.v_modes
    if n_x:
        O[:na, 2 * n + 1:] = dm.phi_out @ gx.T
        O[na, 2 * n + 1:] = dm.excitation_gain * dm.x_r_mesh
    # outputs at the step end in terms of the step's inputs [x_old, u]: O [G z, u_m]
    H_out = O[:, :2 * n] @ G
    for col in range(1 + n_x):
        H_out[:, 2 * n + (m + 1) * col + m] += O[:, 2 * n + col]
    sub = None
    if dm.mesh_input is not None:
        from .nonlinear_mesh import sub_step

        sub = sub_step(dm.omega, dm.zeta, dm.mesh_input, float(h), m)
    return Propagator(h=float(h), m=m, G=G, O=O, H=np.ascontiguousarray(np.vstack([G, H_out])), sub=sub)


def initial_state(dm: DynamicModel, speed: float, torque: float, angle: float = 0.0,
                  time: float = 0.0) -> np.ndarray:
    """State vector ``[phi (rad), t (s), eta (n), eta' (n)]``: quasi-static at the first inputs.

    The modes start at their static response to the excitation at ``angle`` (no
    velocity), which avoids the start-up transient of a structure at rest.
    """
    if dm.mesh_model == "nonlinear" or torque < 0.0:
        from . import mesh_step

        return mesh_step.initial_state(dm, speed, torque, angle, time)
    check_inputs(dm, speed, torque)
    cols, w = _columns(dm, torque, speed)
    du = _scalar_at(dm, dm.dste_t, angle, cols, w)
    x = np.zeros(STATE_SIZE_FIXED + 2 * dm.n_modes)
    x[0], x[1] = angle, time
    force = (dm.excitation_gain * dm.te_gain) * dm.gamma * du
    if dm.n_x:
        force = force + dm.excitation_gain * (_extra_at(dm, angle, cols, w) @ dm.x_gamma)
    x[STATE_SIZE_FIXED:STATE_SIZE_FIXED + dm.n_modes] = force / dm.omega**2
    return x


def check_inputs(dm: DynamicModel, speed: float, torque: float) -> None:
    """Raise :class:`InputError` with a message naming the input if it is outside the model's range.

    Accepted: pinion speed 0 .. the tables' top speed (rad/s; below the first table
    speed the friction and STE of that speed are used); input torque within the
    tables' range (N.m; negative: the coast flank, :func:`reducer_fmu.mesh_step.check_torque`;
    through zero only with the nonlinear mesh).
    """
    if not math.isfinite(speed):
        raise InputError(f"motor_speed is not finite ({speed})")
    if not math.isfinite(torque):
        raise InputError(f"motor_torque is not finite ({torque})")
    if speed < 0.0:
        raise InputError(f"motor_speed {speed:.6g} rad/s is negative: reverse rotation is not modelled")
    if speed > dm.speed[-1] * (1 + 1e-12):
        raise InputError(f"motor_speed {speed:.6g} rad/s ({speed * 60 / (2 * math.pi):.1f} rpm) is above the "
                         f"excitation tables' top speed {dm.speed[-1] * 60 / (2 * math.pi):.1f} rpm")
    if dm.mesh_model == "nonlinear" or torque <= 0.0:
        if dm.mesh_input is None and torque <= 0.0:
            raise InputError(f"motor_torque {torque:.6g} N.m <= 0: the excitation tables have no coast flank "
                             f"(rebuild them) and the linear mesh does not go through zero torque")
        from . import mesh_step

        return mesh_step.check_torque(dm, torque)
    lo, hi = dm.torque[0], dm.torque[-1]
    if torque < lo * (1 - 1e-12) or torque > hi * (1 + 1e-12):
        hint = (f"; below {lo:g} N.m the flanks may part, which the linear mesh does not model: the nonlinear "
                f"mesh (nonlinear_mesh = true) goes through zero torque" if torque < lo else "")
        raise InputError(f"motor_torque {torque:.6g} N.m is outside the excitation tables ({lo:g} - {hi:g} N.m); "
                         f"widen [tables].torque_nm and rebuild{hint}")


def _axis_weights(axis: tuple, value: float) -> tuple[int, float]:
    """Index and weight of linear interpolation on a sorted axis, clamped at its ends."""
    if len(axis) == 1 or value <= axis[0]:
        return 0, 0.0
    if value >= axis[-1]:
        return len(axis) - 2, 1.0
    i = bisect.bisect_right(axis, value) - 1
    return i, (value - axis[i]) / (axis[i + 1] - axis[i])


def _columns(dm: DynamicModel, torque: float, speed: float):
    """Rows (of the transposed tables) of the 4 (torque, speed) columns around the point, and their
    bilinear weights."""
    it, wt = _axis_weights(dm.torque_axis, torque)
    isp, ws = _axis_weights(dm.speed_axis, speed)
    ns = len(dm.speed_axis)
    i1, s1 = min(it + 1, len(dm.torque_axis) - 1), min(isp + 1, ns - 1)
    rows = np.array([it * ns + isp, it * ns + s1, i1 * ns + isp, i1 * ns + s1])
    return rows, np.array([(1 - wt) * (1 - ws), (1 - wt) * ws, wt * (1 - ws), wt * ws])


def _table_at(dm: DynamicModel, table_t: np.ndarray, angles: np.ndarray, cols, weights) -> np.ndarray:
    """Table value at ``angles`` (increasing from ``angles[0]``): periodic-linear in angle,
    bilinear in (torque, speed).

    ``table_t`` is (n_columns, n_angle + pad) with the first angles repeated at the end,
    so the window of angles of one step, starting inside the period, never wraps: the 4
    columns are cut to that window, blended, and interpolated in angle.
    """
    a0 = math.fmod(float(angles[0]), dm.period) / dm.d_angle
    i0 = int(a0)
    rel = (angles - angles[0]) / dm.d_angle + (a0 - i0)
    n = int(rel[-1]) + 2
    window = weights @ table_t[cols, i0:i0 + n]
    return np.interp(rel, dm.window_x[:n], window)


def _all_windows(dm: DynamicModel, angles: np.ndarray, cols, weights) -> np.ndarray:
    """:func:`_table_at` for the STE and every further column at once: (1 + n_x, len(angles))."""
    a0 = math.fmod(float(angles[0]), dm.period) / dm.d_angle
    i0 = int(a0)
    rel = (angles - angles[0]) / dm.d_angle + (a0 - i0)
    n = int(rel[-1]) + 2
    block = dm.x_t[cols, :, i0:i0 + n]  # (4 columns, 1 + n_x, n): blended in one product
    window = (weights @ block.reshape(len(cols), -1)).reshape(-1, n)
    j = rel.astype(np.intp)
    lo = window[:, j]
    return lo + (rel - j) * (window[:, j + 1] - lo)


def _extra_at(dm: DynamicModel, angle: float, cols, weights) -> np.ndarray:
    """Every further column's fluctuation at one angle (n_x,)."""
    return _all_windows(dm, np.array([float(angle)]), cols, weights)[1:, 0]


def _scalar_at(dm: DynamicModel, table_t: np.ndarray, angle: float, cols, weights) -> float:
    """:func:`_table_at` at one angle with scalar arithmetic (cheaper than arrays for one point)."""
    a0 = math.fmod(angle, dm.period) / dm.d_angle
    i0 = int(a0)
    v0, v1 = weights @ table_t[cols, i0:i0 + 2]
    return float(v0 + (a0 - i0) * (v1 - v0))


SCALAR_OUTPUTS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss", "ste", "mesh_contact",
                  "contact_loss_time", "impact_count")
# the outputs of a model without sensors (the study form); a model's own list is
# DynamicModel.output_names (seat rows first, its sensors appended, then SCALAR_OUTPUTS)
OUTPUT_NAMES = tuple(f"housing.{seat}.{ax}" for seat in SEAT_ORDER for ax in OUTPUT_AXES) + SCALAR_OUTPUTS


def acc_output_names(model) -> tuple:
    """Acceleration output names of a model file without building it: the seats, then ``[[sensors]]``."""
    names = tuple(SEAT_ORDER) + tuple(s.name for s in getattr(model, "sensors", ()))
    return tuple(f"housing.{name}.{ax}" for name in names for ax in OUTPUT_AXES)


def step(dm: DynamicModel, prop: Propagator, state: np.ndarray, speed: float, torque: float):
    """Advance one communication step ``prop.h`` with pinion speed (rad/s) and torque (N.m) held.

    Returns ``(new_state, y)``; ``y`` in the order of ``dm.output_names``: the housing
    accelerations (m/s2; the 4 seats' x, y, z, then each sensor's), ``dte`` dynamic transmission
    error along the transverse line of action (m), ``mesh_force`` contact force along
    the contact normal (N), ``output_speed`` (rad/s), ``output_torque`` (N.m, after the
    sliding loss), ``mesh_power_loss`` (W), ``ste`` loaded static TE at the new angle
    (m). The state is not modified. Raises :class:`InputError` for inputs outside
    :func:`check_inputs`.
    """
    if dm.mesh_model == "nonlinear" or torque < 0.0:
        from . import mesh_step

        return mesh_step.step(dm, prop, state, speed, torque)
    check_inputs(dm, speed, torque)
    rows, w = _columns(dm, torque, speed)
    angles = state[0] + (speed * prop.h / prop.m) * dm.sub_steps[:prop.m + 1]
    if dm.n_x:  # every column in one look-up
        u = _all_windows(dm, angles, rows, w)
        du = u[0]
        r = prop.H @ np.concatenate((state[STATE_SIZE_FIXED:], u.ravel()))
    else:
        du = _table_at(dm, dm.dste_t, angles, rows, w)
        r = prop.H @ np.concatenate((state[STATE_SIZE_FIXED:], du))
    n2 = 2 * dm.n_modes
    new = np.empty_like(state)
    new[0] = angles[-1]
    new[1] = state[1] + prop.h
    new[STATE_SIZE_FIXED:] = r[:n2]
    return new, _outputs(dm, r[n2:], new[0], speed, torque, float(du[-1]), rows, w)


def _outputs(dm, lin, angle, speed, torque, du, rows, w) -> np.ndarray:
    """Assemble ``dm.output_names`` from the linear outputs ``lin`` = (n_acc accelerations,
    normal approach, its rate) at the step end, the pinion angle and the STE fluctuation there."""
    na = dm.n_acc
    y = np.empty(na + len(SCALAR_OUTPUTS))
    y[:na] = lin[:na]
    e_n = dm.cos_beta_b * (dm.excitation_gain * dm.te_gain) * du
    ste_mean = _mean_ste(dm, rows, w)
    y[na] = ste_mean + lin[na] / dm.cos_beta_b
    y[na + 1] = torque / (dm.rb1 * dm.cos_beta_b) + dm.k_n * (lin[na] - e_n) + dm.c_n * lin[na + 1]
    out_speed = speed / dm.ratio
    loss = _scalar_at(dm, dm.loss_t, angle, rows, w) if speed > 0.0 else 0.0
    y[na + 2] = out_speed
    y[na + 3] = (torque * speed - loss) / out_speed if speed > 0.0 else torque * dm.ratio
    y[na + 4] = loss
    y[na + 5] = ste_mean + du
    y[na + 6:] = 1.0, 0.0, 0.0  # the drive flank in contact, nothing counted (mesh_step counts)
    return y


def _mean_ste(dm, rows, w) -> float:
    return float(dm.ste_mean[rows] @ w)


def mean_ste(dm: DynamicModel, torque: float, speed: float) -> float:
    """Angle-mean loaded STE (m) at an operating point (bilinear in the tables)."""
    return _mean_ste(dm, *_columns(dm, torque, speed))


def outputs(dm: DynamicModel, prop: Propagator, state: np.ndarray, speed: float, torque: float) -> np.ndarray:
    """Outputs (``dm.output_names``) at ``state`` for the held inputs, without stepping."""
    if dm.mesh_model == "nonlinear" or torque < 0.0:
        from . import mesh_step

        return mesh_step.outputs(dm, prop, state, speed, torque)
    rows, w = _columns(dm, torque, speed)
    du = _scalar_at(dm, dm.dste_t, float(state[0]), rows, w)
    z = np.append(state[STATE_SIZE_FIXED:], du)
    if dm.n_x:
        z = np.concatenate((z, _extra_at(dm, float(state[0]), rows, w)))
    lin = prop.O @ z
    return _outputs(dm, lin, float(state[0]), speed, torque, du, rows, w)


def seat_response(dm: DynamicModel, state: np.ndarray, torque: float, speed: float) -> dict:
    """Displacement (m), velocity (m/s) and acceleration (m/s2) of the acceleration outputs.

    Arrays (n_acc,) in ``dm.acc_names`` order (seats, then sensors). The displacement includes
    the static (residual) response of the discarded modes to the dynamic mesh force;
    velocity and acceleration are the kept modes' (the discarded ones respond
    quasi-statically, so their rates scale with the excitation's, below the cut-off).
    Only the vibration about the static deflection under the mean load is returned.
    """
    n = dm.n_modes
    eta, eta_d = state[STATE_SIZE_FIXED:STATE_SIZE_FIXED + n], state[STATE_SIZE_FIXED + n:]
    cols, w = _columns(dm, torque, speed)
    u = dm.excitation_gain * dm.te_gain * _scalar_at(dm, dm.dste_t, float(state[0]), cols, w)
    force = dm.gamma * u
    force_n = dm.k_n * dm.cos_beta_b * u  # generalised force along V, N
    residual = dm.r_out * force_n
    if dm.n_x:
        ux = dm.excitation_gain * _extra_at(dm, float(state[0]), cols, w)
        force = force + ux @ dm.x_gamma
        residual = residual + ux @ dm.x_r_out
    eta_dd = force - 2.0 * dm.zeta * dm.omega * eta_d - dm.omega**2 * eta
    return {"displacement": dm.phi_out @ eta + residual, "velocity": dm.phi_out @ eta_d,
            "acceleration": dm.phi_out @ eta_dd}


def simulate(dm: DynamicModel, speed, torque, h: float, state=None):
    """Run :func:`step` over input sequences (rad/s, N.m), one communication step each.

    Returns ``(times (n+1,), y (n+1, len(dm.output_names)), final state)``; row 0 is the
    initial state (quasi-static, :func:`initial_state`, unless given).
    """
    speed = np.asarray(speed, dtype=float)
    torque = np.broadcast_to(np.asarray(torque, dtype=float), speed.shape)
    prop = propagator(dm, h)
    if state is None:
        state = initial_state(dm, float(speed[0]), float(torque[0]))
    rows = [outputs(dm, prop, state, float(speed[0]), float(torque[0]))]
    times = [state[1]]
    for s_, T in zip(speed, torque):
        state, y = step(dm, prop, state, float(s_), float(T))
        rows.append(y)
        times.append(state[1])
    return np.array(times), np.array(rows), state


def validity_message(dm: DynamicModel, torque: float, speed: float) -> str | None:
    """Why the operating point is outside the linear model's validity, or None (also for tables without flags).

    The point is outside when any of the (up to 4) table columns it is interpolated
    from with a non-zero weight is flagged (:func:`reducer_fmu.excitation.validity`).
    """
    if dm.invalid_columns is None or not dm.invalid_columns.any():
        return None
    it, wt = _axis_weights(dm.torque_axis, torque)  # cheap first: is a flagged torque row in the blend?
    if not ((wt < 1.0 and dm.invalid_torques[it]) or (wt > 0.0 and dm.invalid_torques[it + 1])):
        return None
    rows, w = _columns(dm, torque, speed)
    bad = [int(r) for r, wt in zip(rows, w) if wt > 0.0 and dm.invalid_columns[r]]
    if not bad:
        return None
    ns = len(dm.speed_axis)
    i, j = divmod(bad[0], ns)
    v = dm.validity
    return (f"operating point {torque:.4g} N.m, {speed * 60 / (2 * math.pi):.0f} rpm is outside the linear "
            f"model's validity (table column {v.torque[i]:g} N.m, {v.speed[j] * 60 / (2 * math.pi):.0f} rpm: "
            + "; ".join(v.reasons(i, j)) + ")")
