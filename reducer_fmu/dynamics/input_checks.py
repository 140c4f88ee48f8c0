"""The inputs the dynamic model accepts: pinion speed and input torque within its tables.

One check for every step (:mod:`reducer_fmu.dynamics.forced_response`, the linear drive
flank, and :mod:`reducer_fmu.dynamics.mesh_step`, the coast flank and the nonlinear mesh):
:func:`check_inputs` raises :class:`reducer_fmu.dynamics.modal_model.InputError` with a
message naming the input and what to do. Speed in rad/s, torque in N.m.
"""
from __future__ import annotations

import math

from .modal_model import DynamicModel, InputError


def check_inputs(dm: DynamicModel, speed: float, torque: float) -> None:
    """Raise :class:`InputError` with a message naming the input if it is outside the model's range.

    Accepted: pinion speed 0 .. the tables' top speed (rad/s; below the first table
    speed the friction and STE of that speed are used); input torque within the
    tables' range (N.m; negative: the coast flank, :func:`check_torque`;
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
        return check_torque(dm, torque)
    lo, hi = dm.torque[0], dm.torque[-1]
    if torque < lo * (1 - 1e-12) or torque > hi * (1 + 1e-12):
        hint = (f"; below {lo:g} N.m the flanks may part, which the linear mesh does not model: the nonlinear "
                f"mesh (nonlinear_mesh = true) goes through zero torque" if torque < lo else "")
        raise InputError(f"motor_torque {torque:.6g} N.m is outside the excitation tables ({lo:g} - {hi:g} N.m); "
                         f"widen [tables].torque_nm and rebuild{hint}")


def check_torque(dm, torque: float) -> None:
    """The torque part of :func:`check_inputs` for either flank and either mesh model."""
    lo, hi = dm.torque[0], dm.torque[-1]
    mag = abs(torque)
    if mag > hi * (1 + 1e-12):
        raise InputError(f"motor_torque {torque:.6g} N.m is outside the excitation tables (+/- {hi:g} N.m); "
                         f"widen [tables].torque_nm and rebuild")
    if torque < 0.0 and dm.coast is None:
        raise InputError(f"motor_torque {torque:.6g} N.m < 0 (coast flank) but the excitation tables have no "
                         f"coast flank: rebuild them")
    if dm.mesh_model == "linear" and mag < lo * (1 - 1e-12):
        raise InputError(f"motor_torque {torque:.6g} N.m: |T| is below the excitation tables' {lo:g} N.m, where "
                         f"the flanks may part, which the linear mesh does not model: the nonlinear mesh "
                         f"(nonlinear_mesh = true) goes through zero torque")
