"""Wheel mapping for a differential-drive robot, and the bang-bang control codes.

Thesis model (6.1): ``v = (u1 + u2) / 2`` [m/s], ``omega = (u2 - u1) / (2 b)``
[rad/s], where ``u1`` is the left and ``u2`` the right wheel *rim* speed [m/s].
A real wheel of radius ``r`` [m] turns at ``u / r`` [rad/s].

Everything here is scalar float arithmetic: safe for the hot path.
"""
from __future__ import annotations

import math

__all__ = [
    "FORWARD", "BACKWARD", "CW", "CCW", "STOP", "CONTROL_NAMES", "CONTROL_SIGNS",
    "unicycle_to_rims", "rims_to_unicycle", "saturate_rims", "rims_to_wheel_rates",
    "wheel_rates_to_rims",
]

#: Bang-bang controls of chapter 6 as small ints (cheap to return on the hot path).
FORWARD, BACKWARD, CW, CCW, STOP = 0, 1, 2, 3, 4
CONTROL_NAMES = ("forward", "backward", "cw", "ccw", "stop")
#: (left, right) rim-speed signs of each code; multiply by ``vp_max`` [m/s].
#: CW: u1 = +Vp, u2 = -Vp gives omega = (u2-u1)/2b < 0 (clockwise), thesis Lemma 6.3.
CONTROL_SIGNS = ((1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (0.0, 0.0))


def unicycle_to_rims(v: float, omega: float, b: float) -> tuple[float, float]:
    """(v [m/s], omega [rad/s]) -> (u1 left, u2 right) rim speeds [m/s]."""
    return v - omega * b, v + omega * b


def rims_to_unicycle(u1: float, u2: float, b: float) -> tuple[float, float]:
    """(u1 left, u2 right) rim speeds [m/s] -> (v [m/s], omega [rad/s])."""
    return 0.5 * (u1 + u2), (u2 - u1) / (2.0 * b)


def saturate_rims(u1: float, u2: float, u_max: float) -> tuple[float, float]:
    """Scale (u1, u2) [m/s] by one common factor so that both satisfy ``|u| <= u_max``.

    A common factor keeps the curvature ``omega / v`` (the path) unchanged,
    which is what the wheel-rate bound (3.28) asks for. Non-finite input gives
    ``(0.0, 0.0)``: never command a NaN.
    """
    if not (math.isfinite(u1) and math.isfinite(u2)):
        return 0.0, 0.0
    m = abs(u1) if abs(u1) > abs(u2) else abs(u2)
    if m > u_max:
        k = u_max / m
        return u1 * k, u2 * k
    return u1, u2


def rims_to_wheel_rates(u1: float, u2: float, r: float) -> tuple[float, float]:
    """Rim speeds [m/s] -> wheel angular speeds [rad/s]."""
    return u1 / r, u2 / r


def wheel_rates_to_rims(w1: float, w2: float, r: float) -> tuple[float, float]:
    """Wheel angular speeds [rad/s] -> rim speeds [m/s]."""
    return w1 * r, w2 * r
