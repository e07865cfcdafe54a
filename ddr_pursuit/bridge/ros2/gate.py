"""The target's plausibility gate: a position that moved faster than the target can move is rejected.

Pure arithmetic, no DDS: used by :class:`bridge.ros2.target.TargetSource`.
"""
from __future__ import annotations

import math

__all__ = ["JumpGate"]


class JumpGate:
    """Accepts a stamped position only if it is reachable from the last accepted one.

    A sample at ``(x, y)`` [m], stamped ``t_ns`` [ns], is accepted when it is
    finite, newer than the last accepted one, and within ``reach * dt + slack``
    of it, with ``dt`` [s] the stamp difference. ``reach`` is ``speed`` [m/s],
    the fastest the target can move (the evader's top speed with a margin),
    plus, for a sample measured in the robot's frame (``robot_range`` [m] given:
    its distance from the robot), ``robot_speed + spin * robot_range``: the
    robot's own top speed [m/s] and turn rate [rad/s] move such a sample as much
    as the target does (without odometry), or through the timing mismatch of
    pose and target (with it). ``slack`` [m] is the measurement noise.

    When nothing was accepted for ``reset_s`` [s] (the input has gone stale and
    the robot stopped) the next finite sample is accepted as a new reference
    (:attr:`reacquired`): a target that really moved while unseen is picked up
    again after one stop, never followed through a jump. After a refusal,
    :attr:`last_reason` names it: ``non_finite``, ``reordered`` or ``jump``.
    """

    __slots__ = ("speed", "robot_speed", "spin", "slack", "reset_ns", "x", "y", "t_ns", "accepted", "jumps",
                 "nonfinite", "reordered", "reacquired", "last_reason")

    def __init__(self, speed: float, *, robot_speed: float = 0.0, spin: float = 0.0, slack: float = 0.05,
                 reset_s: float = 0.5) -> None:
        for name, v in (("speed", speed), ("robot_speed", robot_speed), ("spin", spin), ("slack", slack),
                        ("reset_s", reset_s)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}={v!r}: must be finite and >= 0")
        self.speed, self.robot_speed, self.spin, self.slack = float(speed), float(robot_speed), float(spin), float(slack)
        self.reset_ns = int(reset_s * 1e9)
        self.x = self.y = math.nan
        self.t_ns: int | None = None
        self.accepted = self.jumps = self.nonfinite = self.reordered = self.reacquired = 0
        self.last_reason = ""

    def check(self, x: float, y: float, t_ns: int, robot_range: float | None = None) -> bool:
        """True (and the new reference) if the sample is plausible; False and a counter otherwise.

        ``robot_range`` [m]: the sample was measured in the robot's frame at this distance (None: in the world).
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            self.nonfinite += 1
            self.last_reason = "non_finite"
            return False
        last = self.t_ns
        if last is not None:
            dt_ns = t_ns - last
            if dt_ns <= 0:
                self.reordered += 1  # a duplicate or an older sample must not refresh the stamp
                self.last_reason = "reordered"
                return False
            if dt_ns <= self.reset_ns:
                reach = self.speed
                if robot_range is not None:
                    reach += self.robot_speed + self.spin * robot_range
                if math.hypot(x - self.x, y - self.y) > reach * dt_ns * 1e-9 + self.slack:
                    self.jumps += 1
                    self.last_reason = "jump"
                    return False
            else:
                self.reacquired += 1
        self.x, self.y, self.t_ns = x, y, t_ns
        self.accepted += 1
        return True

    def counters(self) -> dict:
        """Counters [-]: accepted, jumps, nonfinite, reordered, reacquired."""
        return {"accepted": self.accepted, "jumps": self.jumps, "nonfinite": self.nonfinite,
                "reordered": self.reordered, "reacquired": self.reacquired}
