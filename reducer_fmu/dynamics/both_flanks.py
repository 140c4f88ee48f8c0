"""Both flanks and the nonlinear mesh: their data in the dynamic model (issue 12).

:func:`with_flanks` adds to the drive flank's modal model
(:mod:`reducer_fmu.dynamics.modal_model`) what :mod:`reducer_fmu.dynamics.mesh_step` steps
with the mesh force as an input (:mod:`reducer_fmu.dynamics.nonlinear_mesh`): the coast
flank's tables and columns (:class:`CoastTables`, from the ``coast_`` arrays of
:mod:`reducer_fmu.excitation.tables`, each flank with its own load-centre and friction
columns), the coast mesh vector, and with ``mesh_model = "nonlinear"`` both flanks'
per-slice contact laws with backlash (:mod:`reducer_fmu.excitation.contact_law`).
SI throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from reducer_fmu.excitation.contact_law import contact_law
from .mesh_forces import flank_columns
from .nonlinear_mesh import mesh_input
from reducer_fmu.structure.mesh import coast_mesh_vector
from .table_lookup import padded_rows


@dataclass(frozen=True, eq=False)
class CoastTables:
    """The coast flank's tables in :class:`reducer_fmu.dynamics.modal_model.DynamicModel`'s layout.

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
    rows = [padded_rows(ste - mean, n_angle, nts)] + [padded_rows(d, n_angle, nts) for d in
                                                      (du if du is not None else ())]
    names = tuple(c.name for c in cols)
    chans = tuple(c.channel for c in cols)
    gamma = (modal.Phi[:, keep].T @ Q).T if Q is not None else np.zeros((0, dm.n_modes))
    x_t = np.ascontiguousarray(np.stack(rows, axis=1))
    return CoastTables(x_t=x_t, ste_mean=mean, loss_t=padded_rows(tables["coast_power_loss"], n_angle, nts),
                       x_gamma=np.ascontiguousarray(gamma), x_names=names, x_channel=chans), Q
