"""The one admission path of every real target source: timeout, frame placement and the plausibility gate.

A sample is ``(stamp [ns], a, b, polar)``: either world x, y [m] (``polar``
False) or range [m], bearing [rad] in the robot's frame (``polar`` True, placed
in the world with the robot's pose). :meth:`TargetGate.admit` refuses, and
counts by kind, a sample older than the timeout or stamped that far in the
future (``stale``), a robot-frame one without a known pose (``no_pose``), and
one that moved faster than the evader can (``jumps``, by
:class:`bridge.ros2.gate.JumpGate`); an accepted one is in :attr:`TargetGate.x`,
:attr:`TargetGate.y`, :attr:`TargetGate.stamp_ns`. Scalar float math, no
containers built per sample: safe on the loop's receive step.

The udp, python and mavlink sources all admit through this class, so a
timeout or a gate means the same on every source.
"""
from __future__ import annotations

import math

from ddr_pursuit.bridge.ros2.gate import JumpGate

__all__ = ["TargetGate"]

_NAN3 = (math.nan, math.nan, math.nan)


class TargetGate:
    """Timeout + placement + jump gate for one target source.

    ``ve_max`` [m/s] the evader's top speed; the gate allows ``gate_margin`` [-] x that plus
    ``slack_m`` [m] per sample interval (robot-frame samples: plus ``vp_max`` [m/s] and
    ``omega_max`` [rad/s] x the range, the robot's own motion); a sample older than ``timeout_s`` [s]
    (or stamped more than that ahead) is stale; after ``timeout_s`` without an accepted sample the
    gate takes the next finite one as a new reference (``reacquired``).
    """

    __slots__ = ("timeout_ns", "jump", "stale", "no_pose", "x", "y", "stamp_ns", "_pose")

    def __init__(self, *, ve_max: float, vp_max: float = 0.0, omega_max: float = 0.0, timeout_s: float = 0.5,
                 gate_margin: float = 1.5, slack_m: float = 0.1) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise ValueError(f"timeout_s={timeout_s!r}: must be finite and > 0")
        self.timeout_ns = int(timeout_s * 1e9)
        self.jump = JumpGate(gate_margin * ve_max, robot_speed=gate_margin * vp_max, spin=gate_margin * omega_max,
                             slack=slack_m, reset_s=timeout_s)
        self.stale = self.no_pose = 0
        self.x = self.y = math.nan
        self.stamp_ns: int | None = None
        self._pose = None

    def bind(self, pose) -> None:
        """``pose()`` -> (x [m], y [m], theta [rad]) of the robot, NaN when unknown (robot-frame samples)."""
        self._pose = pose

    def admit(self, now_ns: int, stamp_ns: int, a: float, b: float, polar: bool) -> bool:
        """True if the sample seen at ``stamp_ns`` [ns] (``now_ns``'s clock) is fresh, placeable and plausible;
        then it is in ``x``, ``y`` [m] (world) and ``stamp_ns``. False: refused and counted."""
        age = now_ns - stamp_ns
        if age > self.timeout_ns or age < -self.timeout_ns:
            self.stale += 1
            return False
        if polar:
            xp, yp, th = self._pose() if self._pose is not None else _NAN3
            if not (math.isfinite(xp) and math.isfinite(yp) and math.isfinite(th)):
                self.no_pose += 1
                return False
            x, y = xp + a * math.cos(th + b), yp + a * math.sin(th + b)
            ok = self.jump.check(x, y, stamp_ns, robot_range=a)
        else:
            x, y = a, b
            ok = self.jump.check(x, y, stamp_ns)
        if ok:
            self.x, self.y, self.stamp_ns = x, y, stamp_ns
        return ok

    def counters(self) -> dict:
        """Samples [-]: accepted, stale, no_pose, jumps (rejected by the gate), nonfinite, reordered, reacquired."""
        j = self.jump
        return {"accepted": j.accepted, "stale": self.stale, "no_pose": self.no_pose, "jumps": j.jumps,
                "nonfinite": j.nonfinite, "reordered": j.reordered, "reacquired": j.reacquired}
