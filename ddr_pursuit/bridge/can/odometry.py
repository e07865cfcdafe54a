"""Own pose from wheel angles (dead reckoning on the drives' encoder feedback).

Between two readings the wheel angles advance by ``dl, dr`` [rad]; assuming
constant wheel speeds in between, the robot moved along the exact arc with
``ds = r (dl + dr) / 2`` [m] and ``dth = r (dr - dl) / (2 b)`` [rad]
(thesis 6.1 integrated over the interval, :func:`sim.plant.arc_step`'s closed
form written for displacements). A NaN reading is skipped.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.params import check_positive

__all__ = ["WheelOdometry"]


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

    __slots__ = ("b", "r", "x", "y", "theta", "_l", "_r", "updates")

    def __init__(self, b: float, r: float, pose=(0.0, 0.0, 0.0)) -> None:
        self.b = check_positive("b", b)
        self.r = check_positive("r", r)
        self.reset(pose)

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        """Restart at ``pose``; the next reading becomes the reference."""
        self.x, self.y, self.theta = (float(v) for v in pose)
        self._l = self._r = math.nan
        self.updates = 0

    def update(self, left: float, right: float) -> bool:
        """Take wheel angles ``left, right`` [rad]; False (pose held) if either is NaN/inf."""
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
