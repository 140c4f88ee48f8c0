"""Steps of the dynamic model on the coast flank and with the nonlinear mesh (issue 12).

:mod:`reducer_fmu.dynamics.forced_response` steps the linear drive-flank model in one matrix product. This
module adds the two cases where the mesh force is an input to the same modal model
(:mod:`reducer_fmu.dynamics.nonlinear_mesh`):

* ``mesh_model = "nonlinear"``: both flanks' per-slice contact laws with backlash
  (:mod:`reducer_fmu.excitation.contact_law`), the motor torque applied to the rotor, any torque
  with ``|T|`` up to the tables' top (through zero);
* ``mesh_model = "linear"`` with a negative torque: the coast flank's linear model, its
  mean mesh spring along the coast mesh vector and its own STE table.

Tables. The flank in contact reads its own tables at ``|T|``: the drive arrays for
``T > 0``, the coast flank's ``coast_`` arrays (:mod:`reducer_fmu.excitation.tables`) for ``T < 0``,
each with its own load-centre and friction columns. Below the smallest table torque
``T_min`` (only the nonlinear mesh goes there) the further columns are those at ``T_min``
scaled by ``|T| / T_min``: friction and the load-centre moment are proportional to the load.
With the nonlinear mesh the transmission error is the contact law itself: ``channel_te`` and
``excitation_gain`` act on the tabulated columns only (the linear coast honours both).

Outputs (the linear model's, :data:`reducer_fmu.dynamics.forced_response.SCALAR_OUTPUTS`), signed in the
drive flank's sense: ``dte`` the drive flank's transverse approach (m; on the coast flank
``-(j_t + coast approach)``), ``ste`` likewise the loaded STE of the flank in contact (the nonlinear mesh: of its own
contact law, the linear coast: of the coast flank's table),
``mesh_force`` the drive flank's normal force minus the coast flank's plus the mesh
damper's (N), ``mesh_contact`` +1 / -1 / 0 (drive, coast, neither), ``contact_loss_time``
(s) and ``impact_count``; the last two count on sub-steps, in the nonlinear mesh only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import forced_response as dyn
from .modal_model import flank_columns
from reducer_fmu.excitation.contact_law import contact_law
from .nonlinear_mesh import LINEAR_COAST, NONLINEAR, STATE_EXTRA, advance, mesh_input, static_state
from reducer_fmu.structure.mesh import coast_mesh_vector


@dataclass(frozen=True, eq=False)
class CoastTables:
    """The coast flank's tables in :class:`reducer_fmu.dynamics.forced_response.DynamicModel`'s layout.

    ``x_t`` (n_torque * n_speed, 1 + n_cx, n_angle + pad): the coast STE fluctuation (m,
    transverse, its own approach), then its further columns; ``ste_mean`` per column (m);
    ``loss_t`` sliding loss (W); ``x_gamma`` (n_cx, n_modes) modal forces of the further
    columns per unit; ``x_names``; ``x_channel`` the channel of each further column.
    """

    x_t: np.ndarray
    ste_mean: np.ndarray
    loss_t: np.ndarray
    x_gamma: np.ndarray
    x_names: tuple
    x_channel: tuple = ()


def with_flanks(dm, model, tables: dict, st, modal, keep, Q, mesh_model: str):
    """``dm`` with the coast flank and the nonlinear mesh's data (module docstring)."""
    mesh_cfg = getattr(model, "mesh", None)
    if mesh_model == "nonlinear" and mesh_cfg is None:
        raise ValueError(f"{model.source}: the nonlinear mesh needs [mesh] normal_backlash_um in the model file")
    backlash_n = mesh_cfg.normal_backlash if mesh_cfg is not None else 0.0
    cb = dm.cos_beta_b
    rotor = st.dof_groups.get("rotor") if st.dof_groups else None
    if mesh_model == "nonlinear" and rotor is None:
        raise ValueError(f"{model.source}: [mesh] model = \"nonlinear\" needs the driveline of the reducer form "
                         f"([structure] form = \"reducer\"): the motor torque acts on the rotor")
    Vc = coast_mesh_vector(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                           pinion_centre=st.coordinates[st.pinion_node])
    coast, Qc = _coast_tables(dm, model, tables, st, modal, keep, Vc)
    if coast is None and mesh_model == "linear":
        return replace(dm, backlash_t=backlash_n / cb)
    law = contact_law(tables, backlash_n, math.acos(cb)) if mesh_model == "nonlinear" else None
    mi = mesh_input(st, modal, keep, Vc, None if rotor is None else int(rotor[0]), Q, Qc, law)
    return replace(dm, mesh_model=mesh_model, mesh_input=mi, coast=coast, backlash_t=backlash_n / cb)


def _coast_tables(dm, model, tables, st, modal, keep, Vc):
    """:class:`CoastTables` and the coast columns' generalised forces, or (None, None) without coast tables."""
    if "coast_ste" not in tables:
        return None, None
    n_angle = len(tables["angle"])
    nts = len(tables["torque"]) * len(tables["speed"])
    ste = np.asarray(tables["coast_ste"], dtype=float).reshape(n_angle, nts)
    mean = ste.mean(axis=0)
    wanted = [c for c in dm.channel_names if c != "te"]
    cols, Q, du, _ = flank_columns(model, st, tables, wanted, n_angle, nts, flank="coast")
    rows = [dyn.padded_rows(ste - mean, n_angle, nts)] + [dyn.padded_rows(d, n_angle, nts) for d in
                                                          (du if du is not None else ())]
    names = tuple(c.name for c in cols)
    chans = tuple(c.channel for c in cols)
    gamma = (modal.Phi[:, keep].T @ Q).T if Q is not None else np.zeros((0, dm.n_modes))
    x_t = np.ascontiguousarray(np.stack(rows, axis=1))
    return CoastTables(x_t=x_t, ste_mean=mean, loss_t=dyn.padded_rows(tables["coast_power_loss"], n_angle, nts),
                       x_gamma=np.ascontiguousarray(gamma), x_names=names, x_channel=chans), Q


def check_torque(dm, torque: float) -> None:
    """The torque part of :func:`reducer_fmu.dynamics.forced_response.check_inputs` for either flank and either mesh model."""
    lo, hi = dm.torque[0], dm.torque[-1]
    mag = abs(torque)
    if mag > hi * (1 + 1e-12):
        raise dyn.InputError(f"motor_torque {torque:.6g} N.m is outside the excitation tables (+/- {hi:g} N.m); "
                             f"widen [tables].torque_nm and rebuild")
    if torque < 0.0 and dm.coast is None:
        raise dyn.InputError(f"motor_torque {torque:.6g} N.m < 0 (coast flank) but the excitation tables have no "
                             f"coast flank: rebuild them")
    if dm.mesh_model == "linear" and mag < lo * (1 - 1e-12):
        raise dyn.InputError(f"motor_torque {torque:.6g} N.m: |T| is below the excitation tables' {lo:g} N.m, where "
                             f"the flanks may part, which the linear mesh does not model: the nonlinear mesh "
                             f"(nonlinear_mesh = true) goes through zero torque")


def _flank(dm, torque: float):
    """``(x_t, ste_mean, loss_t, x_gamma, r_x)`` of the flank that carries ``torque``."""
    mi = dm.mesh_input
    if torque < 0.0:
        c = dm.coast
        return c.x_t, c.ste_mean, c.loss_t, c.x_gamma, mi.r_cx
    x_t = dm.x_t if dm.n_x else dm.dste_t[:, None, :]
    gx = dm.x_gamma if dm.n_x else np.zeros((0, dm.n_modes))
    return x_t, dm.ste_mean, dm.loss_t, gx, mi.r_x


def _read(dm, x_t, angles, torque, speed):
    """The flank's table rows at the sub-step angles: (1 + n_x, len(angles)), the column rows and weights."""
    rows, w = dyn._columns(dm, max(abs(torque), dm.torque[0]), speed)
    return dyn._all_windows(dm, angles, rows, w, x_t), rows, w


def _mode(dm) -> str:
    return NONLINEAR if dm.mesh_model == "nonlinear" else LINEAR_COAST


def _inputs(dm, torque, u):
    """Further columns (n_x, k) with the gain and the below-T_min scaling, and the coast STE along the normal."""
    scale = dm.excitation_gain * min(1.0, abs(torque) / dm.torque[0])
    e_c = dm.cos_beta_b * dm.excitation_gain * dm.te_gain * u[0]
    return u[1:] * scale, e_c


def step(dm, prop, state: np.ndarray, speed: float, torque: float):
    """:func:`reducer_fmu.dynamics.forced_response.step` on the coast flank or with the nonlinear mesh (module docstring)."""
    dyn.check_inputs(dm, speed, torque)
    mode = _mode(dm)
    x_t, ste_mean, loss_t, gx, rx = _flank(dm, torque)
    ss = prop.sub
    angles = state[0] + (speed * prop.h / ss.m) * dm.sub_steps[:ss.m + 1]
    u, rows, w = _read(dm, x_t, angles, torque, speed)
    ux, e_c = _inputs(dm, torque, u)
    n2 = 2 * dm.n_modes
    f0 = dyn.STATE_SIZE_FIXED
    extra = state[f0 + n2:] if mode == NONLINEAR else np.zeros(STATE_EXTRA)
    z, extra, res = advance(dm.mesh_input, ss, state[f0:f0 + n2], extra, angles, torque, ux, gx, rx, mode, e_c)
    new = np.empty_like(state)
    new[0] = angles[-1]
    new[1] = state[1] + prop.h
    new[f0:f0 + n2] = z
    if mode == NONLINEAR:
        new[f0 + n2:] = extra
    y = _outputs(dm, z, res.f, res.delta, res.forces, extra, new[0], speed, torque, float(u[0, -1]), ste_mean,
                 loss_t, rows, w)
    return new, y


def _outputs(dm, z, f, delta, forces, extra, angle, speed, torque, du, ste_mean, loss_t, rows, w) -> np.ndarray:
    n = dm.n_modes
    eta, etad = z[:n], z[n:]
    na = dm.n_acc
    y = np.empty(na + len(dyn.SCALAR_OUTPUTS))
    y[:na] = dm.phi_out @ (f - 2.0 * dm.zeta * dm.omega * etad - dm.omega**2 * eta)
    cb, jt = dm.cos_beta_b, dm.backlash_t
    mean = float(ste_mean[rows] @ w)
    rate = float(dm.mesh_input.v[0] @ etad)
    f_d, f_c = forces
    if dm.mesh_model == "nonlinear":
        y[na] = delta[0] / cb
        y[na + 1] = f_d - f_c + dm.c_n * rate
    else:  # linear coast: q is the vibration about the static coast deflection
        y[na] = -(jt + mean + delta[1] / cb)
        y[na + 1] = -(abs(torque) / (dm.rb1 * cb) + f_c) + dm.c_n * rate
    if dm.mesh_model == "nonlinear":  # the law's own static TE: consistent with dte, and valid below the tables
        y[na + 5] = dm.mesh_input.law.static_te(torque / dm.rb1, angle)
    else:
        y[na + 5] = -(jt + mean + du)
    out_speed = speed / dm.ratio
    loss = dyn._scalar_at(dm, loss_t, angle, rows, w) if speed > 0.0 else 0.0
    if abs(torque) < dm.torque[0]:
        loss *= abs(torque) / dm.torque[0]
    y[na + 2] = out_speed
    y[na + 3] = (torque * speed - loss) / out_speed if speed > 0.0 else torque * dm.ratio
    y[na + 4] = loss
    if dm.mesh_model == "nonlinear":
        y[na + 6:na + 9] = extra
    else:
        y[na + 6:na + 9] = (-1.0 if torque < 0.0 else 1.0), 0.0, 0.0
    return y


def initial_state(dm, speed: float, torque: float, angle: float = 0.0, time: float = 0.0) -> np.ndarray:
    """:func:`reducer_fmu.dynamics.forced_response.initial_state` through this module: quasi-static under the held inputs."""
    dyn.check_inputs(dm, speed, torque)
    mode = _mode(dm)
    x_t, _, _, gx, rx = _flank(dm, torque)
    u, _, _ = _read(dm, x_t, np.array([float(angle)]), torque, speed)
    ux, e_c = _inputs(dm, torque, u)
    eta, _, delta = static_state(dm.mesh_input, dm.omega, torque, float(angle), ux[:, 0], gx, rx, mode,
                                 float(e_c[0]))
    n = dm.n_modes
    x = np.zeros(dyn.STATE_SIZE_FIXED + 2 * n + (STATE_EXTRA if mode == NONLINEAR else 0))
    x[0], x[1] = angle, time
    x[dyn.STATE_SIZE_FIXED:dyn.STATE_SIZE_FIXED + n] = eta
    if mode == NONLINEAR:
        x[-STATE_EXTRA:] = _contact_of(dm, delta, float(angle)), 0.0, 0.0
    return x


def _contact_of(dm, delta, angle: float) -> float:
    """+1 / -1 / 0: the flank that carries load at the approaches ``delta`` (m, normal)."""
    law = dm.mesh_input.law
    cb = dm.cos_beta_b
    fd, _, fc, _ = law.forces(delta[0] / cb, delta[1] / cb - law.backlash_t, angle)
    return 1.0 if fd > 0.0 else (-1.0 if fc > 0.0 else 0.0)


def outputs(dm, prop, state: np.ndarray, speed: float, torque: float) -> np.ndarray:
    """:func:`reducer_fmu.dynamics.forced_response.outputs` through this module (the state's outputs, without stepping)."""
    mode = _mode(dm)
    x_t, ste_mean, loss_t, gx, rx = _flank(dm, torque)
    angle = float(state[0])
    u, rows, w = _read(dm, x_t, np.array([angle]), torque, speed)
    ux, e_c = _inputs(dm, torque, u)
    n2 = 2 * dm.n_modes
    f0 = dyn.STATE_SIZE_FIXED
    extra = state[f0 + n2:] if mode == NONLINEAR else np.zeros(STATE_EXTRA)
    # a zero-length step: the state's inputs and outputs at its own angle
    ss = replace(prop.sub, m=0)
    z, extra, res = advance(dm.mesh_input, ss, state[f0:f0 + n2], extra, np.array([angle]), torque, ux, gx, rx,
                            mode, e_c)
    return _outputs(dm, z, res.f, res.delta, res.forces, extra, angle, speed, torque, float(u[0, -1]), ste_mean,
                    loss_t, rows, w)
