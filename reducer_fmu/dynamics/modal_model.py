"""The modal model the FMU steps: modes, damping, excitation columns and tables (eqs. 38-42).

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
second order and left out; the nonlinear mesh keeps it, and differs from this model by at
most 0.4 % in the order-23 housing response at 10-300 N.m with the default surface errors:
``examples/mesh_model_comparison.py``, docs/nonlinear.md).

Modal model (eqs. 40-41). Mass-normalised modes of the mounted structure up to a
cut-off frequency; modal damping from the diagonal of ``Phi^T C Phi``: the structural
damping (exact per-mode ratios by default, or Rayleigh; reducer_fmu.structure.damping)
plus the mesh damper's share (the off-diagonal coupling the mesh damper adds is
neglected, as modal integration needs). A Craig-Bampton housing must carry
fixed-interface modes up to 1.5 x the cut-off (checked). Modes above the cut-off respond quasi-statically: their
static contribution to the mesh approach is kept (residual compliance
``V^T (K^-1 - Phi Omega^-2 Phi^T) V``); their acceleration is not.

Excitation channels (docs/excitation.md). The transmission-error channel ``te`` above is
the first of an ordered tuple of channels; :mod:`reducer_fmu.dynamics.mesh_forces` adds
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
(:mod:`reducer_fmu.dynamics.channel_response` runs each channel alone).

Validity (:func:`reducer_fmu.dynamics.forced_response.validity_message`): the tables flag (torque, speed) columns where the
linearisation does not hold (contact loss, or a loaded mean stiffness more than 10 %
from the modal model's, :func:`reducer_fmu.excitation.tables.validity`).

Both flanks and the nonlinear mesh (:mod:`reducer_fmu.dynamics.mesh_step`): the same modes carry the
coast flank and the per-slice contact law of both flanks with the mesh force as an input
(:mod:`reducer_fmu.dynamics.nonlinear_mesh`); :func:`build_dynamic_model` adds their data
(:mod:`reducer_fmu.dynamics.both_flanks`). The tables' layout and reading them:
:mod:`reducer_fmu.dynamics.table_lookup`.

Stepping it is :mod:`reducer_fmu.dynamics.forced_response` (the linear drive flank) and
:mod:`reducer_fmu.dynamics.mesh_step` (the coast flank, the nonlinear mesh).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .both_flanks import with_flanks
from reducer_fmu.excitation.validity import validity as table_validity
from . import mesh_forces
from .mesh_forces import flank_columns
from reducer_fmu.structure.global_assembly import SEAT_ORDER
from .table_lookup import MAX_WINDOW, padded_rows

DEFAULT_CUTOFF_HZ = 20_000.0
OUTPUT_AXES = ("ax", "ay", "az")
STATE_SIZE_FIXED = 2  # phi, t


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
    validity: object = None  # reducer_fmu.excitation.tables.Validity against k_t, or None
    coast_invalid_columns: np.ndarray = None  # the coast flank's, read at |T| for T < 0 (None: no flags)
    coast_validity: object = None
    # both flanks and the nonlinear mesh (reducer_fmu.dynamics.nonlinear_mesh, reducer_fmu.dynamics.mesh_step)
    mesh_model: str = "linear"  # "linear" | "nonlinear"
    mesh_input: object = None  # nonlinear_mesh.MeshInput (None: no coast flank, no nonlinear mesh)
    coast: object = None  # both_flanks.CoastTables: the coast flank's tables and columns, or None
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
    """The channels switched on, in :data:`reducer_fmu.dynamics.mesh_forces.CHANNELS` order.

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


def structure_modes(structure) -> tuple:
    """``(modal analysis, damping ratio of every mode)`` of a structure, as :func:`build_dynamic_model`
    computes them (single-threaded BLAS): a host that builds many models of one structure (a DOE's
    runs differ in their surface errors only) computes them once and passes them as ``modes``."""
    from reducer_fmu.structure.modal import modal_analysis  # scipy.linalg: not on an FMU's bundled-model path

    with threadpool_limits(limits=1, user_api="blas"):
        res = modal_analysis(structure)
        return res, modal_damping_ratios(structure, res)


def build_dynamic_model(model, tables: dict, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                        excitation_gain: float = 1.0, structure=None, channels=None,
                        mesh_model: str | None = None, modes=None) -> DynamicModel:
    """Modal model of ``model`` driven by the excitation ``tables`` (:func:`excitation.build_tables`).

    ``cutoff_hz``: keep the modes up to this frequency (default 20 kHz: twice the
    10 kHz Nyquist of the default 20 kHz communication rate, and above twice the
    third mesh harmonic at 6000 rpm, 13.8 kHz). ``excitation_gain`` scales the mesh
    excitation (1 = physical, 0 = none: a diagnostic). ``channels``: which excitation
    channels are on (:func:`enabled_channels`; default: the model file's switches).
    ``mesh_model``: "linear" or "nonlinear" (default: the model file's ``[mesh] model``;
    :mod:`reducer_fmu.dynamics.mesh_step`). ``modes``: :func:`structure_modes` of ``structure`` when
    known (computed here otherwise). Raises ValueError if a channel is on and the tables lack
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
    from reducer_fmu.structure.assembly import build_structure  # imported here, as in _build_dynamic_model

    with threadpool_limits(limits=1, user_api="blas"):
        st = structure if structure is not None else build_structure(model)
        dm, res, keep, Q = _build_dynamic_model(model, tables, cutoff_hz, excitation_gain, st, on, modes)
        return with_flanks(dm, model, tables, st, res, keep, Q, mesh_model)


def _build_dynamic_model(model, tables, cutoff_hz, excitation_gain, structure, on, modes=None):
    """``(DynamicModel, full modal result, kept-mode mask, the further columns' generalised forces (n_dof, n_x))``."""
    if not (cutoff_hz > 0.0 and math.isfinite(cutoff_hz)):
        raise ValueError(f"cut-off frequency must be finite and > 0 Hz, got {cutoff_hz}")
    # imported here: the assembly and scipy.linalg cost ~0.5 s at import, and an FMU that loads its
    # bundled modal model (reducer_fmu.fmu.bundle) never builds one
    from reducer_fmu.structure.assembly import build_structure
    from reducer_fmu.structure.modal import modal_analysis, residual_response

    st = structure if structure is not None else build_structure(model)
    res, zeta_all = modes if modes is not None else (modal_analysis(st), None)
    keep = res.frequencies_hz <= cutoff_hz
    if not np.any(keep):
        raise ValueError(f"no mode below the cut-off {cutoff_hz:g} Hz (lowest {res.frequencies_hz[0]:.1f} Hz)")
    Phi = res.Phi[:, keep]
    omega = np.sqrt(res.omega2[keep])
    if np.any(omega <= 0.0):
        raise ValueError("the mounted structure has a rigid-body mode; the FMU needs a grounded model")
    zeta = (modal_damping_ratios(st, res) if zeta_all is None else zeta_all)[keep]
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
    extra, Q = _extra_columns(model, st, tables, on, Phi, residual_of=lambda Q: residual_response(res, keep, Q),
                           rows=rows, transposed=transposed, n_angle=n_angle, nts=nts, dste_t=dste_t)
    val = table_validity(tables, km_modal=k_t)
    # operating-point tables (excitation.build_tables_at): only the computed columns are flagged;
    # the others are never read with a nonzero weight
    flagged = None if val is None else ~val.valid & np.asarray(tables.get("computed", True), dtype=bool)
    invalid = None if val is None else flagged.reshape(nts)
    invalid_torques = () if val is None else tuple(bool(v) for v in flagged.any(axis=1))
    cval = table_validity(tables, km_modal=k_t, flank="coast")
    cflag = None if cval is None else (~cval.valid & np.asarray(tables.get("computed", True), dtype=bool)).reshape(nts)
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
        validity=val, coast_invalid_columns=cflag, coast_validity=cval, **extra)
    return dm, res, keep, Q


def _extra_columns(model, st, tables, on, Phi, residual_of, rows, transposed, n_angle, nts, dste_t) -> dict:
    """Modal data of the load-centre and friction columns that are on (:mod:`reducer_fmu.dynamics.mesh_forces`)."""
    wanted = [c for c in on if c != "te"]
    cols, Q, du, mean = flank_columns(model, st, tables, wanted, n_angle, nts)
    missing = [c for c in wanted if not any(col.channel == c for col in cols)]
    if missing:
        raise ValueError(f"excitation channel(s) {', '.join(missing)} are on but the tables have no "
                         f"arrays for them (built with channels=False?): rebuild the tables")
    n_x = len(cols)
    if not n_x:
        return {}, None
    gamma = (Phi.T @ Q).T  # (n_x, n_modes)
    resid = residual_of(Q)  # (n_dof, n_x): the truncated modes' static response
    V = np.zeros(st.n_dof)
    V[st.mesh.dof_map()] = st.mesh.V
    x_t = np.ascontiguousarray(np.stack([dste_t] + [transposed(du[c]) for c in range(n_x)], axis=1))
    return dict(x_names=tuple(c.name for c in cols), x_channel=tuple(c.channel for c in cols),
                x_units=tuple(c.unit for c in cols), x_gamma=np.ascontiguousarray(gamma), x_t=x_t, x_mean=mean,
                x_r_mesh=V @ resid, x_r_out=resid[rows].T.copy()), Q


def modal_damping_ratios(structure, modal) -> np.ndarray:
    """Modal damping ratios from the diagonal of ``Phi^T C Phi`` (rigid modes: 0).

    The mesh damper makes C non-proportional; its off-diagonal modal coupling is
    neglected, as decoupled modal integration needs. ``C Phi`` by BLAS, then the column sums: a
    three-operand einsum ran the n_dof^2 n_modes products in one unblocked loop (0.2 CPU-s of the
    default model's 1 s build; the values agree to 4e-15 of the largest).
    """
    omega = np.sqrt(modal.omega2)
    c = np.einsum("im,im->m", modal.Phi, structure.C @ modal.Phi)
    return np.divide(c, 2.0 * omega, out=np.zeros_like(c), where=omega > 0)


SCALAR_OUTPUTS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss", "ste", "mesh_contact",
                  "contact_loss_time", "impact_count")
