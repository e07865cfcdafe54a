"""Our 1 Hz HEARTBEAT, and reading the autopilot's mode from its heartbeat."""
from __future__ import annotations

from .dialect import mavlink, mavutil

__all__ = ["HeartbeatSender", "mode_name", "is_guided", "ROVER_GUIDED", "PX4_OFFBOARD"]

ROVER_GUIDED = mavlink.ROVER_MODE_GUIDED   # ArduPilot Rover custom_mode 15
PX4_OFFBOARD = 6                           # PX4 main mode in custom_mode bits 16..23


def is_guided(autopilot: int, custom_mode: int) -> bool:
    """True if the autopilot is in the mode that follows our setpoints.

    ArduPilot: GUIDED (15). PX4: main mode OFFBOARD (6). Other autopilots: False.
    """
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return custom_mode == ROVER_GUIDED
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return (custom_mode >> 16) & 0xFF == PX4_OFFBOARD
    return False


def mode_name(autopilot: int, vehicle_type: int, base_mode: int, custom_mode: int) -> str:
    """Human-readable mode of the autopilot ("none" before any heartbeat)."""
    if custom_mode < 0:
        return "none"
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return mavutil.interpret_px4_mode(base_mode, custom_mode)
    names = mavutil.mode_mapping_bynumber(vehicle_type) if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else None
    if names and custom_mode in names:
        return names[custom_mode]
    return f"mode{custom_mode}"


class HeartbeatSender:
    """HEARTBEAT as MAV_TYPE_ONBOARD_CONTROLLER / MAV_AUTOPILOT_INVALID every ``period_ns`` [ns].

    Deadlines are absolute (``due += period``) so the rate does not drift; after
    a gap longer than one period it restarts from now instead of bursting.
    """

    __slots__ = ("period_ns", "_due_ns", "msg", "sent")

    def __init__(self, period_ns: int = 1_000_000_000) -> None:
        self.period_ns = int(period_ns)
        self._due_ns: int | None = None  # next heartbeat deadline [ns]
        self.msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
            mavlink.MAV_STATE_ACTIVE, 3)
        self.sent = 0

    def due(self, now_ns: int):
        """The heartbeat message if one is due at ``now_ns`` [ns], else None."""
        d = self._due_ns
        if d is not None and now_ns < d:
            return None
        self._due_ns = now_ns + self.period_ns if d is None or now_ns - d > self.period_ns else d + self.period_ns
        self.sent += 1
        return self.msg

    def set_state(self, state: int) -> None:
        """MAV_STATE_* reported from now on (e.g. MAV_STATE_CRITICAL while halted)."""
        self.msg.system_status = state
