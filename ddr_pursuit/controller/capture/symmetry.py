"""Quadrant symmetries of the reduced space (eq. 6.4), verified in tests/test_capture_value.py.

* ``x -> -x`` with ``u1 <-> u2`` (CW <-> CCW), ``v2 -> -v2``.
* ``y -> -y`` with ``(u1, u2) -> (-u2, -u1)`` (FORWARD <-> BACKWARD, CW <-> CCW),
  ``v2 -> pi - v2``.

Both map the dynamics onto themselves and the capture circle onto itself, so the value is
even in ``x`` and in ``y``; the game is solved in the first quadrant and unfolded here.
"""
from __future__ import annotations

import math

from ..wheels import BACKWARD, CCW, CW, FORWARD, STOP

__all__ = ["quadrant", "unfold_control", "unfold_heading", "MIRROR_X", "MIRROR_Y"]

#: control code -> its image under ``x -> -x`` / ``y -> -y``.
MIRROR_X = (FORWARD, BACKWARD, CCW, CW, STOP)
MIRROR_Y = (BACKWARD, FORWARD, CCW, CW, STOP)


def quadrant(x: float, y: float) -> int:
    """Quadrant 1..4 of ``(x, y)`` [m]; points on an axis belong to the quadrant with ``>= 0``."""
    if y >= 0.0:
        return 1 if x >= 0.0 else 2
    return 4 if x >= 0.0 else 3


def unfold_control(code: int, x: float, y: float) -> int:
    """First-quadrant control ``code`` -> the control at ``(x, y)`` [m]."""
    if y < 0.0:
        code = MIRROR_Y[code]
    if x < 0.0:
        code = MIRROR_X[code]
    return code


def unfold_heading(v2: float, x: float, y: float) -> float:
    """First-quadrant evader heading ``v2`` [rad] -> heading at ``(x, y)`` [m], wrapped to (-pi, pi]."""
    if y < 0.0:
        v2 = math.pi - v2
    if x < 0.0:
        v2 = -v2
    return math.atan2(math.sin(v2), math.cos(v2))
