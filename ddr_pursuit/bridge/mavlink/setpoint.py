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

The vehicle's own limits (:class:`~.limits.VehicleLimits`, read at connect) are
applied last, so nothing is sent that the autopilot would clip: ``|vx| <= WP_SPEED``,
``|yaw_rate| <= ATC_STR_RAT_MAX``, the yaw rate changed by at most
``ATC_STR_ACC_MAX * dt`` and the speed by ``ATC_ACCEL_MAX * dt`` (``ATC_DECEL_MAX``
towards zero) per setpoint, ``dt`` from the setpoints' ``time_boot_ms``. Every
clip is counted by kind (``clipped``). The stop setpoint is never slewed: zero
goes out at once, and the vehicle brakes at its own limit.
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

    __slots__ = ("robot", "msg", "last_vx", "last_yaw_rate", "limits", "clipped", "_last_ms")

    def __init__(self, robot: RobotParams, target_system: int, target_component: int = 1, limits=None) -> None:
        self.robot = robot
        sysid = check_id("target_system", target_system)
        compid = check_id("target_component", target_component)
        self.msg = mavlink.MAVLink_set_position_target_local_ned_message(
            0, sysid, compid, mavlink.MAV_FRAME_BODY_NED, TYPE_MASK_VEL_YAWRATE,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.last_vx = 0.0
        self.last_yaw_rate = 0.0
        self.limits = limits        # VehicleLimits or None
        self.clipped = {"speed": 0, "turn_rate": 0, "accel": 0, "turn_accel": 0}
        self._last_ms: int | None = None  # time_boot_ms of the last setpoint [ms]

    def fill(self, w_left: float, w_right: float, time_boot_ms: int):
        """Fill the message from wheel rates [rad/s]; ``time_boot_ms`` [ms]. Returns it."""
        vx, yr, mask = wheels_to_body(w_left, w_right, self.robot)
        if self.limits is not None:
            vx, yr = self._clip(vx, yr, time_boot_ms)
            mask = TYPE_MASK_YAWRATE if vx == 0.0 and yr != 0.0 else TYPE_MASK_VEL_YAWRATE
        self._last_ms = time_boot_ms
        return self._put(vx, yr, mask, time_boot_ms)

    def _clip(self, vx: float, yr: float, t_ms: int) -> tuple[float, float]:
        """(vx [m/s], yaw_rate [rad/s]) inside the vehicle's limits, slewed from the last setpoint."""
        lim, c = self.limits, self.clipped
        v_max, r_max = lim.speed_max, lim.turn_rate_max
        if v_max is not None and abs(vx) > v_max:
            vx = math.copysign(v_max, vx)
            c["speed"] += 1
        if r_max is not None and abs(yr) > r_max:
            yr = math.copysign(r_max, yr)
            c["turn_rate"] += 1
        dt = 0.0 if self._last_ms is None else min(max((t_ms - self._last_ms) * 1e-3, 0.0), 0.5)
        last = self.last_vx
        a = lim.decel_max if abs(vx) < abs(last) or vx * last < 0.0 else lim.accel_max
        if a is not None and abs(vx - last) > a * dt:
            vx = last + math.copysign(a * dt, vx - last)
            c["accel"] += 1
        ra = lim.turn_accel_max
        if ra is not None and abs(yr - self.last_yaw_rate) > ra * dt:
            yr = self.last_yaw_rate + math.copysign(ra * dt, yr - self.last_yaw_rate)
            c["turn_accel"] += 1
        return vx + 0.0, yr + 0.0

    def _put(self, vx: float, yr: float, mask: int, time_boot_ms: int):
        m = self.msg
        m.time_boot_ms = time_boot_ms & 0xFFFFFFFF
        m.type_mask = mask
        m.vx = vx
        m.yaw_rate = yr
        self.last_vx, self.last_yaw_rate = vx, yr
        return m

    def fill_stop(self, time_boot_ms: int):
        """Zero velocity and zero yaw rate (the stop setpoint), at once: never slewed."""
        self._last_ms = time_boot_ms
        return self._put(0.0, 0.0, TYPE_MASK_VEL_YAWRATE, time_boot_ms)
