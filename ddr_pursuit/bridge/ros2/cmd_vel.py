"""The ``cmd_vel`` output: the wheel command as ``geometry_msgs/Twist`` (or ``TwistStamped``) for
``diff_drive_controller`` or any base.

Thesis model (6.1) with wheel radius ``r`` [m] and half track ``b`` [m]:
``linear.x = r (left + right) / 2`` [m/s], ``angular.z = r (right - left) / (2 b)``
[rad/s] (REP 103: x forward, z up, counter-clockwise positive; the thesis's
CCW is positive too). ``diff_drive_controller``'s ``wheel_separation`` is
``2 b``. Every other Twist field is zero. A non-finite command is sent as a
zero Twist and counted; a finite one is clipped to the robot's limits
(``|linear.x| <= vp_max``, ``|angular.z| <= vp_max / b``), so nothing
non-finite or out of range ever goes out.

``stamped`` sends ``geometry_msgs/TwistStamped`` instead (``header.frame_id`` the
robot's frame, the stamp the send time in ROS time): Jazzy's
``diff_drive_controller`` takes only that on ``~/cmd_vel``; Humble's takes it
with ``use_stamped_vel: true`` (a plain Twist on ``~/cmd_vel_unstamped`` otherwise).
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.wheels import rims_to_unicycle

from .node import Ros2Node
from .qos import check_topic
from .stamp import StampClock
from .types import Header, Twist, TwistStamped

__all__ = ["CmdVelOutput", "wheels_to_twist"]

#: how long :meth:`CmdVelOutput.stop` waits for reliable readers to acknowledge the zero Twist [s]
STOP_ACK_S = 0.5


def wheels_to_twist(left: float, right: float, r: float, b: float) -> tuple[float, float]:
    """Wheel rates ``left, right`` [rad/s] -> ``(linear.x [m/s], angular.z [rad/s])``."""
    return rims_to_unicycle(left * r, right * r, b)


class CmdVelOutput:
    """A Twist writer on ``topic`` for a robot with wheel radius ``r`` [m], half track ``b`` [m], top speed
    ``vp_max`` [m/s]; ``qos`` the ROS 2 profile (``default``: reliable, as ``diff_drive_controller`` subscribes);
    ``stamped`` TwistStamped in ``frame`` stamped by ``clock`` instead."""

    def __init__(self, node: Ros2Node, topic: str = "/cmd_vel", *, r: float, b: float, vp_max: float,
                 qos: str = "default", stamped: bool = False, frame: str = "base_link",
                 clock: StampClock | None = None) -> None:
        for name, v in (("r", r), ("b", b), ("vp_max", vp_max)):
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"{name}={v!r}: must be finite and > 0")
        self.topic = check_topic(topic)
        self.r, self.b, self.v_max, self.w_max = float(r), float(b), float(vp_max), float(vp_max) / float(b)
        self.stamped = bool(stamped)
        self.clock = clock if clock is not None else StampClock()
        self.writer = node.writer(self.topic, TwistStamped if stamped else Twist, qos)
        # reused: one message object for the whole run
        self.msg: TwistStamped | Twist
        self._twist: Twist                 # the part written every tick
        self._header: Header | None        # the stamped message's header, None for a bare Twist
        if stamped:
            sm = TwistStamped(Header(frame_id=frame))
            self.msg, self._twist, self._header = sm, sm.twist, sm.header
        else:
            tw = Twist()
            self.msg, self._twist, self._header = tw, tw, None
        self._now_ns = 0
        self.sent = self.zeros = self.nonfinite = self.clipped = self.errors = 0
        self.last = (0.0, 0.0)

    def send(self, left: float, right: float, now_ns: int = 0) -> tuple[float, float]:
        """Write the Twist of wheel rates ``left, right`` [rad/s] at loop time ``now_ns`` [ns] (the stamp of a
        TwistStamped); returns what went out ``(v [m/s], w [rad/s])``."""
        self._now_ns = now_ns
        v, w = wheels_to_twist(left, right, self.r, self.b)
        if not (math.isfinite(v) and math.isfinite(w)):
            self.nonfinite += 1
            v = w = 0.0
        vm, wm = self.v_max, self.w_max
        if v > vm or v < -vm or w > wm or w < -wm:
            self.clipped += 1
            v = vm if v > vm else (-vm if v < -vm else v)
            w = wm if w > wm else (-wm if w < -wm else w)
        self._write(v, w)
        return v, w

    def _write(self, v: float, w: float) -> None:
        t = self._twist
        t.linear.x, t.angular.z = v, w
        if self._header is not None:
            st = self._header.stamp
            st.sec, st.nanosec = self.clock.to_ros(self._now_ns)
        try:
            self.writer.write(self.msg)
        except Exception:  # a full reliable history timed out: counted, the next tick sends again
            self.errors += 1
            return
        self.sent += 1
        if v == 0.0 and w == 0.0:
            self.zeros += 1
        self.last = (v, w)

    def stop(self, now_ns: int | None = None, ack_s: float = STOP_ACK_S) -> bool:
        """Write a zero Twist (stamped ``now_ns`` [ns], default the last send's) and wait up to ``ack_s`` [s]
        until reliable readers acknowledged it.

        Returns True if acknowledged (or no reliable reader is matched). Never raises.
        """
        if now_ns is not None:
            self._now_ns = now_ns
        self._write(0.0, 0.0)
        try:
            return bool(self.writer.wait_for_acks(int(ack_s * 1e9)))
        except Exception:
            return False

    def counters(self) -> dict:
        """Twists sent, of them zero, non-finite commands zeroed, clipped, failed writes [-]; the last (v, w)."""
        return {"twists_out": self.sent, "zero_twists_out": self.zeros, "nonfinite_zeroed": self.nonfinite,
                "clipped": self.clipped, "write_errors": self.errors,
                "last_twist": [round(self.last[0], 6), round(self.last[1], 6)]}
