"""The ``python`` target source: target positions put by the user's own code in the same process.

The user's perception thread calls :meth:`TargetFeed.put` (x, y [m] in the
robot's ``world`` frame, its odometry frame; or in the ``robot`` frame: x ahead,
y left, REP 103) or :meth:`TargetFeed.put_range_bearing` (range [m], bearing
[rad] counter-clockwise from ahead), stamped with when the target was SEEN, on
``time.monotonic_ns()`` (the loop's clock; default: now). A value that is not a
target (non-finite, a negative range, an unknown frame) raises
:class:`FeedError` (a ValueError) in the caller's thread, at once.

The feed is one slot: each put replaces an immutable tuple in one attribute
store (atomic under the interpreter lock), the loop reads that reference once a
tick (:class:`PythonTargetSource`), takes it only if it is a new one, and admits
it through the shared timeout and plausibility gate
(:class:`bridge.target.gate.TargetGate`); an unchanged slot costs the loop one
attribute read and one identity test, no allocation. Samples replaced before the
loop saw them are counted (``overwritten``), not queued: only the newest matters.
"""
from __future__ import annotations

import math
import threading
import time

from ddr_pursuit.bridge.target.gate import TargetGate

__all__ = ["FRAMES", "FeedError", "TargetFeed", "PythonTargetSource", "check_sample"]

#: frames :meth:`TargetFeed.put` takes: the robot's odometry ("world") frame, or the robot's own
FRAMES = ("world", "robot")


class FeedError(ValueError):
    """A put that is not a target; the message names the argument and the rule."""


def _finite(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FeedError(f"{name}={v!r}: must be a finite number")
    v = float(v)
    if not math.isfinite(v):
        raise FeedError(f"{name}={v!r}: must be a finite number")
    return v


def check_sample(a, b, frame: str, stamp_ns) -> tuple[int, float, float, bool]:
    """A put's arguments -> (stamp [ns], a, b, polar) with polar a, b = range [m], bearing [rad]; else FeedError.

    ``frame`` ``world``: a, b are x, y [m]; ``robot``: x ahead, y left [m] (made range/bearing);
    ``polar``: range [m] >= 0, bearing [rad]. ``stamp_ns`` an int [ns].
    """
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int):
        raise FeedError(f"stamp_ns={stamp_ns!r}: must be an integer (time.monotonic_ns())")
    polar = frame == "polar"
    a, b = _finite("range_m" if polar else "x", a), _finite("bearing_rad" if polar else "y", b)
    if frame == "world":
        return stamp_ns, a, b, False
    if frame == "robot":
        return stamp_ns, math.hypot(a, b), math.atan2(b, a), True
    if polar:
        if a < 0.0:
            raise FeedError(f"range_m={a!r}: must be >= 0")
        return stamp_ns, a, b, True
    raise FeedError(f"frame={frame!r}: one of {', '.join(FRAMES)}")


class TargetFeed:
    """One slot the user's threads put targets into and one run's loop takes them from.

    ``clock_ns`` is the stamp of a put without one [ns] (the loop's monotonic clock; tests inject one).
    """

    def __init__(self, clock_ns=time.monotonic_ns) -> None:
        self.clock_ns = clock_ns
        self.slot: tuple | None = None  # (stamp [ns], a, b, polar), replaced whole
        self.puts = 0                   # accepted puts [-]
        self._lock = threading.Lock()   # writers only: the loop never takes it

    def put(self, x: float, y: float, *, frame: str = "world", stamp_ns: int | None = None) -> None:
        """The target at ``x``, ``y`` [m] in ``frame`` (``world``: the odometry frame; ``robot``: x ahead,
        y left), seen at ``stamp_ns`` [ns, ``time.monotonic_ns()``; default now]. FeedError if not a target."""
        if frame not in FRAMES:
            raise FeedError(f"frame={frame!r}: one of {', '.join(FRAMES)}")
        self._put(x, y, frame, stamp_ns)

    def put_range_bearing(self, range_m: float, bearing_rad: float, *, stamp_ns: int | None = None) -> None:
        """The target ``range_m`` [m] away at ``bearing_rad`` [rad, counter-clockwise from ahead], seen at
        ``stamp_ns`` [ns; default now]. FeedError if not a target."""
        self._put(range_m, bearing_rad, "polar", stamp_ns)

    def __deepcopy__(self, memo) -> "TargetFeed":
        # a feed is a live hand-off between threads: a copy would never be fed (dataclasses.asdict of
        # run options deep-copies their fields), so every copy is the feed itself
        return self

    def __copy__(self) -> "TargetFeed":
        return self  # the same reason

    def _put(self, a, b, frame: str, stamp_ns) -> None:
        sample = check_sample(a, b, frame, self.clock_ns() if stamp_ns is None else stamp_ns)
        with self._lock:
            self.puts += 1
            self.slot = sample


class PythonTargetSource:
    """A run's side of a :class:`TargetFeed`: the newest put, admitted by the shared gate, into the evader box.

    ``ve_max`` [m/s], ``vp_max`` [m/s], ``omega_max`` [rad/s], ``timeout_s`` [s], ``gate_margin`` [-],
    ``slack_m`` [m]: :class:`bridge.target.gate.TargetGate`'s.
    """

    def __init__(self, feed: TargetFeed, *, ve_max: float, vp_max: float = 0.0, omega_max: float = 0.0,
                 timeout_s: float = 0.5, gate_margin: float = 1.5, slack_m: float = 0.1) -> None:
        if not isinstance(feed, TargetFeed):
            raise TypeError(f"feed={feed!r}: must be a bridge.target.feed.TargetFeed")
        self.feed = feed
        self.gate = TargetGate(ve_max=ve_max, vp_max=vp_max, omega_max=omega_max, timeout_s=timeout_s,
                               gate_margin=gate_margin, slack_m=slack_m, surface="target python")
        self.rejections = self.gate.rejections
        self._seen = feed.slot  # what was put before the run is not this run's target
        self._puts0 = feed.puts
        self.taken = 0          # new samples the loop read [-]
        self.x = self.y = math.nan
        self.last_ns: int | None = None

    def bind(self, pose) -> None:
        """``pose()`` -> (x [m], y [m], theta [rad]) of the robot, NaN when unknown (robot-frame puts)."""
        self.gate.bind(pose)

    @property
    def xy(self) -> tuple[float, float]:
        """The last accepted target in the world frame (x [m], y [m]); NaN before the first."""
        return self.x, self.y

    def publish(self, box, now_ns: int) -> None:
        """Put the newest put, if new and admitted, into ``box`` stamped with when it was seen [ns]."""
        s = self.feed.slot
        if s is self._seen:
            return
        self._seen = s
        self.taken += 1
        gate = self.gate
        if gate.admit(now_ns, s[0], s[1], s[2], s[3]):
            self.x, self.y, self.last_ns = gate.x, gate.y, gate.stamp_ns
            box.put(gate.x, gate.y, 0.0, gate.stamp_ns)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """A real target decides for itself (the simulated evader's hook)."""

    def counters(self) -> dict:
        """Puts [-]: put, taken, overwritten (replaced before the loop saw them), the admission's, and
        ``rejected``: its refusals by reason."""
        puts = self.feed.puts - self._puts0
        return {"put": puts, "taken": self.taken, "overwritten": max(0, puts - self.taken),
                **self.gate.counters(), "rejected": self.rejections.as_dict()}
