"""A target source from outside the tree: a point circling the scenario's evader start.

A target source has ``publish(box, now_ns)`` (put the target's world position, stamped, into the
controller's evader box), ``decide(t, xp, yp, thp)`` (a real source ignores it), ``xy`` (its last
position [m]), ``last_ns`` (the ``now_ns`` of the last publish [ns], None before the first; the CAN
transport times ``decide`` by it) and, optionally, ``counters()`` (reported in the run summary under ``target``).
"""
from __future__ import annotations

import math

__all__ = ["CircleTarget", "circle_target"]


def circle_target(opts, scenario, games) -> CircleTarget:
    """The ``target.source = "circle"`` factory: a circle of radius 0.5 m around the evader's start,
    run at half the evader's speed bound ``ve_max`` [m/s]."""
    return CircleTarget(scenario.evader_xy, 0.5, 0.5 * scenario.params.ve_max)


class CircleTarget:
    """A point on a circle of ``radius`` [m] around ``centre`` (x [m], y [m]) at ``speed`` [m/s],
    its angle a function of the injected time alone (simulated time gives the same run every time)."""

    def __init__(self, centre, radius: float, speed: float) -> None:
        self.cx, self.cy = float(centre[0]), float(centre[1])
        self.radius, self.omega = float(radius), float(speed) / float(radius)
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self.published = 0
        self.xy = (self.cx + self.radius, self.cy)

    def publish(self, box, now_ns: int) -> None:
        """Put the position at ``now_ns`` [ns] into ``box``, stamped ``now_ns``."""
        if self.t0_ns is None:
            self.t0_ns = now_ns
        a = self.omega * (now_ns - self.t0_ns) * 1e-9
        self.xy = (self.cx + self.radius * math.cos(a), self.cy + self.radius * math.sin(a))
        box.put(self.xy[0], self.xy[1], 0.0, now_ns)
        self.last_ns = now_ns
        self.published += 1

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """A scripted target does not react to the pursuer."""

    def counters(self) -> dict:
        """For the run summary: which source this was and how many samples it gave [-]."""
        return {"source": "circle", "published": self.published}
