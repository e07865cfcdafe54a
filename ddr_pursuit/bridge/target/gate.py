"""The one admission path of every real target source: timeout, range, frame placement and the plausibility gate.

A sample is ``(stamp [ns], a, b, polar)``: either world x, y [m] (``polar``
False) or range [m], bearing [rad] in the robot's frame (``polar`` True, placed
in the world with the robot's pose). :meth:`TargetGate.admit` refuses, and
counts by reason in :attr:`TargetGate.rejections` (a
:class:`bridge.target.reasons.Rejections`), a sample older than the timeout
(``stale``) or stamped that far in the future (``future_stamp``), one outside
the field (``out_of_range``: a range or coordinate beyond :data:`FIELD_M`, a
bearing beyond :data:`MAX_BEARING`), a robot-frame one without a known pose
(``no_pose``), and one that moved faster than the evader can (``jump``), is not
newer than the last (``reordered``) or is not finite (``non_finite``), the last
three by :class:`bridge.ros2.gate.JumpGate`. An accepted one is in
:attr:`TargetGate.x`, :attr:`TargetGate.y`, :attr:`TargetGate.stamp_ns`.
Scalar float math, no containers built per accepted sample: safe on the
loop's receive step. Nothing here raises on any number, however large.

The udp, python and mavlink sources all admit through this class, so a
timeout or a gate means the same on every source.
"""
from __future__ import annotations

import math

from ddr_pursuit.bridge.ros2.gate import JumpGate
from ddr_pursuit.bridge.target.reasons import Rejections

__all__ = ["TargetGate", "FIELD_M", "MAX_BEARING"]

_NAN3 = (math.nan, math.nan, math.nan)
#: no target is further than this from the odometry origin or the robot [m] (a game field is far smaller)
FIELD_M = 1e5
#: a bearing beyond this is refused [rad] (atan2 gives [-pi, pi], some trackers [0, 2 pi))
MAX_BEARING = 2.0 * math.pi


def _seconds(age) -> str:
    """``age`` [s] (float) or [ns] (int, any size) as seconds in words, without a float overflow."""
    if isinstance(age, int):
        return f"{age / 1e9:.6g}" if abs(age) < 10**24 else ("-" if age < 0 else "") + "over 1e15"
    return f"{age:.6g}"


class TargetGate:
    """Timeout + range + placement + jump gate for one target source.

    ``ve_max`` [m/s] the evader's top speed; the gate allows ``gate_margin`` [-] x that plus
    ``slack_m`` [m] per sample interval (robot-frame samples: plus ``vp_max`` [m/s] and
    ``omega_max`` [rad/s] x the range, the robot's own motion); a sample older than ``timeout_s`` [s]
    is stale, one stamped more than that ahead a future stamp; after ``timeout_s`` without an accepted
    sample the gate takes the next finite one as a new reference (``reacquired``). ``surface`` names
    the source in the debug log of refusals (``rejections`` may be a source's own, shared with its decoder).
    """

    __slots__ = ("timeout_ns", "timeout_s", "jump", "stale", "no_pose", "out_of_range", "x", "y", "stamp_ns",
                 "_pose", "rejections")

    def __init__(self, *, ve_max: float, vp_max: float = 0.0, omega_max: float = 0.0, timeout_s: float = 0.5,
                 gate_margin: float = 1.5, slack_m: float = 0.1, surface: str = "target",
                 rejections: Rejections | None = None) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise ValueError(f"timeout_s={timeout_s!r}: must be finite and > 0")
        self.timeout_s = float(timeout_s)
        self.timeout_ns = int(timeout_s * 1e9)
        self.jump = JumpGate(gate_margin * ve_max, robot_speed=gate_margin * vp_max, spin=gate_margin * omega_max,
                             slack=slack_m, reset_s=timeout_s)
        self.stale = self.no_pose = self.out_of_range = 0
        self.x = self.y = math.nan
        self.stamp_ns: int | None = None
        self._pose = None
        self.rejections = rejections if rejections is not None else Rejections(surface)

    def bind(self, pose) -> None:
        """``pose()`` -> (x [m], y [m], theta [rad]) of the robot, NaN when unknown (robot-frame samples)."""
        self._pose = pose

    def admit(self, now_ns: int, stamp_ns: int, a: float, b: float, polar: bool) -> bool:
        """True if the sample seen at ``stamp_ns`` [ns] (``now_ns``'s clock) is fresh, in range, placeable and
        plausible; then it is in ``x``, ``y`` [m] (world) and ``stamp_ns``. False: refused and counted."""
        age = now_ns - stamp_ns
        if age > self.timeout_ns:
            return self._refuse_age("stale", age)
        if age < -self.timeout_ns:
            return self._refuse_age("future_stamp", age)
        return self._place(stamp_ns, a, b, polar)

    def admit_age(self, now_ns: int, age_s: float, a: float, b: float, polar: bool) -> bool:
        """:meth:`admit` for a sample ``age_s`` [s] old (negative: stamped ahead) by another clock, any float:
        it is checked against the timeout before it becomes a stamp, so no age overflows an int."""
        if not age_s <= self.timeout_s:  # NaN too: an age nobody can know is no fresher than a stale one
            return self._refuse_age("stale", age_s)
        if age_s < -self.timeout_s:
            return self._refuse_age("future_stamp", age_s)
        return self._place(now_ns - int(round(age_s * 1e9)), a, b, polar)

    def _refuse_age(self, reason: str, age) -> bool:
        """Count a refusal by age: ``age`` [s] a float, or [ns] an int of any size (a Python feed's stamp)."""
        self.stale += 1
        self.rejections.add(reason, lambda: f"age {_seconds(age)} s, the timeout is {self.timeout_s:g} s")
        return False

    def _place(self, stamp_ns: int, a: float, b: float, polar: bool) -> bool:
        if polar:
            if not (math.isfinite(a) and math.isfinite(b)):
                self.jump.nonfinite += 1  # counted where the jump gate counts the world frame's
                self.rejections.add("non_finite", lambda: f"range {a!r}, bearing {b!r}")
                return False
            if not (0.0 <= a <= FIELD_M and -MAX_BEARING <= b <= MAX_BEARING):
                return self._refuse_range(a, b, True)
            xp, yp, th = self._pose() if self._pose is not None else _NAN3
            if not (math.isfinite(xp) and math.isfinite(yp) and math.isfinite(th)):
                self.no_pose += 1
                self.rejections.add("no_pose", "the robot's pose is not known yet")
                return False
            x, y = xp + a * math.cos(th + b), yp + a * math.sin(th + b)
            robot_range = a
        else:
            x, y, robot_range = a, b, None
        if not (-FIELD_M <= x <= FIELD_M and -FIELD_M <= y <= FIELD_M):
            if math.isfinite(x) and math.isfinite(y):
                return self._refuse_range(x, y, False)
        jump = self.jump
        if not jump.check(x, y, stamp_ns, robot_range=robot_range):
            return self._refuse_jump(jump.last_reason, x, y)
        self.x, self.y, self.stamp_ns = x, y, stamp_ns
        return True

    def _refuse_range(self, a: float, b: float, polar: bool) -> bool:
        self.out_of_range += 1
        what = f"range {a:.6g} m, bearing {b:.6g} rad" if polar else f"x {a:.6g} m, y {b:.6g} m"
        self.rejections.add("out_of_range", lambda: f"{what}: beyond {FIELD_M:g} m or {MAX_BEARING:.4g} rad")
        return False

    def _refuse_jump(self, reason: str, x: float, y: float) -> bool:
        self.rejections.add(reason, lambda: f"at x {x:.6g} m, y {y:.6g} m")
        return False

    def counters(self) -> dict:
        """Samples [-]: accepted, stale (too old or too far ahead), no_pose, out_of_range, jumps (rejected by
        the gate), nonfinite, reordered, reacquired."""
        j = self.jump
        return {"accepted": j.accepted, "stale": self.stale, "no_pose": self.no_pose,
                "out_of_range": self.out_of_range, "jumps": j.jumps, "nonfinite": j.nonfinite,
                "reordered": j.reordered, "reacquired": j.reacquired}
