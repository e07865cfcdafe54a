"""Own pose from wheel angles (dead reckoning on the drives' encoder feedback).

Between two readings the wheel angles advance by ``dl, dr`` [rad]; assuming
constant wheel speeds in between, the robot moved along the exact arc with
``ds = r (dl + dr) / 2`` [m] and ``dth = r (dr - dl) / (2 b)`` [rad]
(thesis 6.1 integrated over the interval, :func:`sim.plant.arc_step`'s closed
form written for displacements). A NaN reading is skipped.

CAN frames carry no stamp: a reading's age (the drive's sampling to its frame on
our side) cannot be measured from here. What can be seen is when new feedback
arrives: :class:`ArrivalJitter` keeps the intervals between new readings (the
loop's ``now_ns`` of each), whose median is the feedback period and whose spread
above it the jitter a pose stamped on arrival hides.
"""
from __future__ import annotations

import math
from array import array

from ddr_pursuit.controller.params import check_positive

__all__ = ["WheelOdometry", "ArrivalJitter"]


class ArrivalJitter:
    """Intervals [ns] between new feedback readings (``note(now_ns)`` on each; a fixed ring, nothing built per
    call). ``name`` names the source in reports. Non-increasing times (a clock fault) are skipped, counted."""

    __slots__ = ("name", "_ring", "_n", "_last", "backwards")

    def __init__(self, name: str = "can feedback", size: int = 256) -> None:
        self.name = str(name)
        self._ring = array("q", [0] * max(2, int(size)))
        self._n = 0
        self._last: int | None = None
        self.backwards = 0

    def note(self, now_ns: int) -> None:
        """A new reading arrived at ``now_ns`` [ns]."""
        last = self._last
        if last is not None:
            if now_ns <= last:
                self.backwards += 1
                return
            self._ring[self._n % len(self._ring)] = now_ns - last
            self._n += 1
        self._last = now_ns

    def quantile(self, q: float) -> float:
        """The ``q`` quantile (0..1) of the kept intervals [s]; NaN before two readings."""
        n = min(self._n, len(self._ring))
        if n == 0 or not 0.0 <= q <= 1.0:
            return math.nan
        v = sorted(self._ring[:n])
        return v[min(n - 1, int(q * (n - 1) + 0.5))] * 1e-9

    def summary(self) -> dict:
        """``{"n", "median_s", "p95_s", "max_s", "backwards"}`` [-, s] (None before two readings; allocates)."""
        med, p95, top = self.quantile(0.5), self.quantile(0.95), self.quantile(1.0)
        return {"n": self._n + (self._last is not None), "median_s": None if med != med else med,
                "p95_s": None if p95 != p95 else p95, "max_s": None if top != top else top,
                "backwards": self.backwards}

    def words(self) -> str:
        """``interval 10 ms median, 12 ms p95 (no stamp: the age is not measurable)`` for reports."""
        s = self.summary()
        if s["median_s"] is None:
            return "no feedback interval yet"
        return (f"interval {s['median_s'] * 1e3:.1f} ms median, {s['p95_s'] * 1e3:.1f} ms p95, max {s['max_s'] * 1e3:.1f} "
                "ms (CAN frames carry no stamp: the age is not measurable)")


class WheelOdometry:
    """Pose ``x, y`` [m], ``theta`` [rad] (unwrapped) integrated from wheel angles [rad].

    Parameters
    ----------
    b : float
        Half track [m].
    r : float
        Wheel radius [m].
    pose : (x [m], y [m], theta [rad])
        Pose at the first reading.
    """

    __slots__ = ("b", "r", "x", "y", "theta", "_l", "_r", "updates", "arrivals")

    def __init__(self, b: float, r: float, pose=(0.0, 0.0, 0.0)) -> None:
        self.b = check_positive("b", b)
        self.r = check_positive("r", r)
        self.arrivals = ArrivalJitter()
        self.reset(pose)

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        """Restart at ``pose``; the next reading becomes the reference."""
        self.x, self.y, self.theta = (float(v) for v in pose)
        self._l = self._r = math.nan
        self.updates = 0

    def update(self, left: float, right: float, now_ns: int | None = None) -> bool:
        """Take wheel angles ``left, right`` [rad] (new feedback that arrived at ``now_ns`` [ns]: its interval
        noted in ``arrivals``); False (pose held) if either is NaN/inf."""
        if now_ns is not None:
            self.arrivals.note(now_ns)
        if not (math.isfinite(left) and math.isfinite(right)):
            return False
        if self._l != self._l:  # first reading: reference only
            self._l, self._r = left, right
            return True
        dl, dr = left - self._l, right - self._r
        self._l, self._r = left, right
        ds = 0.5 * self.r * (dl + dr)
        dth = self.r * (dr - dl) / (2.0 * self.b)
        th = self.theta
        if abs(dth) < 1e-9:
            thm = th + 0.5 * dth
            self.x += ds * math.cos(thm)
            self.y += ds * math.sin(thm)
        else:
            R = ds / dth
            self.x += R * (math.sin(th + dth) - math.sin(th))
            self.y -= R * (math.cos(th + dth) - math.cos(th))
        self.theta = th + dth
        self.updates += 1
        return True

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], theta [rad]) with theta wrapped to (-pi, pi]."""
        th = math.remainder(self.theta, 2.0 * math.pi)
        return self.x, self.y, (math.pi if th == -math.pi else th)
