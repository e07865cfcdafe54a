"""The world frame and the reduced (pursuer) frame of the capture game (thesis eq. 6.2)."""
from __future__ import annotations

import math

__all__ = ["to_reduced", "reduced_heading_to_world", "wrap"]


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi] [rad]."""
    return math.remainder(a, 2.0 * math.pi)


def to_reduced(xp: float, yp: float, thp: float, xe: float, ye: float) -> tuple[float, float]:
    """Evader position in the pursuer frame (thesis eq. 6.2): x to the right, y ahead [m]."""
    dx, dy = xe - xp, ye - yp
    s, c = math.sin(thp), math.cos(thp)
    return dx * s - dy * c, dx * c + dy * s


def reduced_heading_to_world(thp: float, v2: float) -> float:
    """Evader heading in the reduced frame (from +y toward +x) -> world heading [rad] (eq. 6.2: psi = theta_p - v2)."""
    return thp - v2
