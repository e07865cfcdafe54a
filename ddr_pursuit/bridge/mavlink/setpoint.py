"""Wheel commands -> ArduPilot Rover Guided-mode setpoint (SET_POSITION_TARGET_LOCAL_NED).

Mapping (documented in docs/notes/mavlink.md):

* rim speeds ``u = r * w`` [m/s] from wheel rates ``w`` [rad/s] (left, right);
* forward speed ``v = r (wl + wr) / 2`` [m/s] -> ``vx`` in MAV_FRAME_BODY_NED (8);
* rotation ``omega = r (wr - wl) / (2 b)`` [rad/s], CCW-positive -> NED yaw rate is
  clockwise-positive, so ``yaw_rate = -omega``;
* ``type_mask = 0x05E7`` (use vx, vy, yaw_rate) or ``0x05FF`` (yaw rate only: pivot
  turn) when ``v == 0`` and ``omega != 0``.

The wheel pair is first scaled by one common factor into ``|u| <= vp_max``
(keeps the path curvature), and a non-finite input becomes a stop: a setpoint
is never non-finite or out of range.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.params import RobotParams
from ddr_pursuit.controller.wheels import rims_to_unicycle, saturate_rims

from .dialect import mavlink
from .link import check_id

__all__ = ["TYPE_MASK_VEL_YAWRATE", "TYPE_MASK_YAWRATE", "wheels_to_body", "SetpointWriter"]

#: ignore position, vz, acceleration, yaw; use vx, vy, yaw_rate.
TYPE_MASK_VEL_YAWRATE = 0x05E7
#: ignore everything but yaw_rate (turn in place).
TYPE_MASK_YAWRATE = 0x05FF


def wheels_to_body(w_left: float, w_right: float, robot: RobotParams) -> tuple[float, float, int]:
    """Wheel rates [rad/s] -> (vx forward [m/s], yaw_rate NED [rad/s], type_mask).

    Never returns a non-finite or out-of-range value: ``|vx| <= vp_max`` and
    ``|yaw_rate| <= vp_max / b``.
    """
    u1, u2 = saturate_rims(w_left * robot.r, w_right * robot.r, robot.vp_max)
    v, omega = rims_to_unicycle(u1, u2, robot.b)
    if not (math.isfinite(v) and math.isfinite(omega)):  # e.g. inf * 0 in saturation
        return 0.0, 0.0, TYPE_MASK_VEL_YAWRATE
    yaw_rate = -omega + 0.0  # + 0.0 turns -0.0 into 0.0
    if v == 0.0 and yaw_rate != 0.0:
        return 0.0, yaw_rate, TYPE_MASK_YAWRATE
    return v, yaw_rate, TYPE_MASK_VEL_YAWRATE


class SetpointWriter:
    """One preallocated SET_POSITION_TARGET_LOCAL_NED, refilled in place every tick.

    The target ids are checked here (0..255, ParameterError otherwise): packing,
    the stop setpoint's included, can then never fail on them.
    """

    __slots__ = ("robot", "msg", "last_vx", "last_yaw_rate")

    def __init__(self, robot: RobotParams, target_system: int, target_component: int = 1) -> None:
        self.robot = robot
        sysid = check_id("target_system", target_system)
        compid = check_id("target_component", target_component)
        self.msg = mavlink.MAVLink_set_position_target_local_ned_message(
            0, sysid, compid, mavlink.MAV_FRAME_BODY_NED, TYPE_MASK_VEL_YAWRATE,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.last_vx = 0.0
        self.last_yaw_rate = 0.0

    def fill(self, w_left: float, w_right: float, time_boot_ms: int):
        """Fill the message from wheel rates [rad/s]; ``time_boot_ms`` [ms]. Returns it."""
        vx, yr, mask = wheels_to_body(w_left, w_right, self.robot)
        m = self.msg
        m.time_boot_ms = time_boot_ms & 0xFFFFFFFF
        m.type_mask = mask
        m.vx = vx
        m.yaw_rate = yr
        self.last_vx, self.last_yaw_rate = vx, yr
        return m

    def fill_stop(self, time_boot_ms: int):
        """Zero velocity and zero yaw rate (the stop setpoint)."""
        return self.fill(0.0, 0.0, time_boot_ms)
