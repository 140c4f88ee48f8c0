"""Validity of the linear mesh model per (torque, speed) column of the excitation tables (C3).

The dynamic model is linearised about the static operating point with the mean dry mesh
stiffness ``km_modal`` inside its modes (eq. 39). A column of the tables is valid when no
contact in geometric contact opens at any mesh position (``contact_loss_fraction == 0``) and
the loaded mean mesh stiffness (loaded slices only) is within :data:`VALIDITY_LIMIT` of
``km_modal``. Stiffness in N/m along the transverse line of action; fractions in 1. The
arrays are stored in the tables by :mod:`reducer_fmu.excitation.tables` for each flank (drive, and
the coast flank under ``coast_`` keys); :func:`validity` reads them back.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VALIDITY_LIMIT = 0.10  # largest relative difference of the loaded mean km from the modal model's


def validity_arrays(out: dict, km_modal: float) -> dict:
    """``km_loaded_mean``, ``stiffness_deviation``, ``valid`` (n_torque, n_speed) of one flank's tables
    from its ``km_loaded`` (n_angle, n_torque, n_speed) and ``contact_loss_fraction``."""
    km_loaded_mean = out["km_loaded"].mean(axis=0)
    deviation = km_loaded_mean / km_modal - 1.0
    with np.errstate(invalid="ignore"):  # NaN columns (not computed) compare False: not known valid
        valid = (out["contact_loss_fraction"] == 0.0) & (np.abs(deviation) <= VALIDITY_LIMIT)
    return {"km_loaded_mean": km_loaded_mean, "stiffness_deviation": deviation, "valid": valid}


@dataclass(frozen=True)
class Validity:
    """Where the linear model holds, per (torque, speed) column of the tables (C3).

    ``torque`` (N.m) and ``speed`` (rad/s) axes; arrays (n_torque, n_speed):
    ``contact_loss_fraction`` (share of mesh positions where a contact in geometric
    contact carries no load), ``stiffness_deviation`` (loaded mean km over the modal
    model's, minus 1), ``valid`` (no contact loss and ``|deviation| <= limit``);
    ``km_modal`` (N/m) the stiffness compared against, ``limit`` (0.10).
    """

    torque: np.ndarray
    speed: np.ndarray
    contact_loss_fraction: np.ndarray
    stiffness_deviation: np.ndarray
    valid: np.ndarray
    km_modal: float
    limit: float

    def reasons(self, i: int, j: int) -> list[str]:
        """Why column (torque i, speed j) is outside the linear model (empty when valid)."""
        out = []
        if self.contact_loss_fraction[i, j] > 0.0:
            out.append(f"contact loss at {100 * self.contact_loss_fraction[i, j]:.0f} % of the mesh positions")
        if abs(self.stiffness_deviation[i, j]) > self.limit:
            out.append(f"loaded mean mesh stiffness {100 * self.stiffness_deviation[i, j]:+.0f} % from the modal "
                       f"model's {self.km_modal:.4g} N/m (limit {100 * self.limit:.0f} %)")
        return out


def validity(tables: dict, km_modal: float | None = None, flank: str = "drive") -> Validity | None:
    """The validity flags stored in ``tables`` (:func:`reducer_fmu.excitation.tables.build_tables`), or
    None for tables without them (or without the coast flank's, for ``flank="coast"``).

    ``km_modal`` (N/m) re-evaluates the stiffness criterion against another modal
    stiffness than the one stored (the dynamic model passes the stiffness it was built with).
    ``flank="coast"`` reads the coast flank's ``coast_`` arrays (against the same modal stiffness).
    """
    pre = {"drive": "", "coast": "coast_"}[flank]
    if pre + "contact_loss_fraction" not in tables:
        return None
    loss = np.asarray(tables[pre + "contact_loss_fraction"], dtype=float)
    limit = float(tables["validity_limit"])
    k = float(tables["km_modal"]) if km_modal is None else float(km_modal)
    deviation = np.asarray(tables[pre + "km_loaded_mean"], dtype=float) / k - 1.0
    return Validity(torque=np.asarray(tables["torque"], dtype=float), speed=np.asarray(tables["speed"], dtype=float),
                    contact_loss_fraction=loss, stiffness_deviation=deviation,
                    valid=(loss == 0.0) & (np.abs(deviation) <= limit), km_modal=k, limit=limit)
