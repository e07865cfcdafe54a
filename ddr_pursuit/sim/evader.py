"""The omnidirectional evader (thesis 3.1, 6.1): a point with a speed bound, and what it observes.

The evader's motion is exact: a constant velocity over each step. Strategies
(``sim.evaders``) map an :class:`Observation` to a velocity; the body clips
it to ``ve_max`` and treats a non-finite velocity as "stand still".
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.errors import StateError
from ddr_pursuit.controller.frames import reduced_heading_to_world, to_reduced, wrap
from ddr_pursuit.controller.params import check_positive

__all__ = ["Observation", "Evader", "to_reduced", "reduced_heading_to_world", "wrap"]


class Observation:
    """What both players see at one lockstep instant (full state feedback).

    Attributes: ``t`` [s]; pursuer pose ``xp, yp`` [m], ``thp`` [rad]; pursuer
    ``v`` [m/s] and ``omega`` [rad/s] (from its actual wheel speeds); evader
    ``xe, ye`` [m] and its velocity ``evx, evy`` [m/s] chosen for this step
    (set by the runner after the evader decides; tracking pursuers need it,
    thesis 3.23-3.24 assume it known).
    """

    __slots__ = ("t", "xp", "yp", "thp", "v", "omega", "xe", "ye", "evx", "evy")

    def __init__(self) -> None:
        self.t = 0.0
        self.xp = self.yp = self.thp = self.v = self.omega = 0.0
        self.xe = self.ye = self.evx = self.evy = 0.0

    @property
    def distance(self) -> float:
        """Pursuer-evader distance [m]."""
        return math.hypot(self.xe - self.xp, self.ye - self.yp)

    @property
    def reduced(self) -> tuple[float, float]:
        """Evader in the pursuer frame (x, y) [m]."""
        return to_reduced(self.xp, self.yp, self.thp, self.xe, self.ye)

    @property
    def rod_angle(self) -> float:
        """phi of chapter 3: angle of the rod from the evader to the pursuer [rad] (eq. 3.9)."""
        return math.atan2(self.yp - self.ye, self.xp - self.xe)


class Evader:
    """Point evader with speed bound ``ve_max`` [m/s] at ``(x, y)`` [m]."""

    __slots__ = ("ve_max", "x", "y", "vx", "vy")

    def __init__(self, ve_max: float, xy: tuple[float, float]) -> None:
        self.ve_max = check_positive("ve_max", ve_max)
        x, y = float(xy[0]), float(xy[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise StateError(f"evader position {xy!r}: must be finite")
        self.x, self.y = x, y
        self.vx = self.vy = 0.0

    def set_velocity(self, vx: float, vy: float) -> tuple[float, float]:
        """Accept a velocity [m/s]: non-finite -> 0, norm clipped to ``ve_max``. Returns the accepted one."""
        if not (math.isfinite(vx) and math.isfinite(vy)):
            vx = vy = 0.0
        s = math.hypot(vx, vy)
        if s > self.ve_max:
            k = self.ve_max / s
            vx, vy = vx * k, vy * k
        self.vx, self.vy = vx, vy
        return vx, vy

    def step(self, dt: float) -> None:
        """Move at the accepted velocity for ``dt`` [s]."""
        self.x += self.vx * dt
        self.y += self.vy * dt
