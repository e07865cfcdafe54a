"""Frame conversions between MAVLink (NED) and the controller's plane frame.

Controller frame ("ENU-like"): ``x`` east [m], ``y`` north [m], heading
``theta`` counter-clockwise from +x (east) [rad], yaw rate ``omega``
counter-clockwise-positive [rad/s].

MAVLink local NED: ``x`` north [m], ``y`` east [m], ``z`` down [m]; ``yaw``
clockwise from north [rad]; body yaw rate about +z (down), i.e.
clockwise-positive seen from above [rad/s].

Hence ``x_c = y_ned``, ``y_c = x_ned``, ``theta = pi/2 - yaw`` and
``omega = -yaw_rate``. The map is its own inverse on positions (a reflection
about the north-east diagonal), which is why the heading flips direction.
Pure float math, no I/O.
"""
from __future__ import annotations

import math

__all__ = [
    "wrap_pi", "ned_to_plane", "plane_to_ned", "yaw_ned_to_theta", "theta_to_yaw_ned",
    "yaw_from_quaternion", "M_PER_E7_DEG", "global_to_ned", "ned_to_global",
]

_TWO_PI = 2.0 * math.pi
#: ArduPilot's LOCATION_SCALING_FACTOR: metres per 1e-7 degree of latitude [m].
M_PER_E7_DEG = 0.011131884502145034


def wrap_pi(a: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    r = (a + math.pi) % _TWO_PI - math.pi
    # just below -pi, (a + pi) is a tiny negative number whose modulo rounds up to 2 pi: +pi, not -pi
    return -math.pi if r >= math.pi else r


def ned_to_plane(x_n: float, y_e: float) -> tuple[float, float]:
    """NED (north [m], east [m]) -> controller (x east [m], y north [m])."""
    return y_e, x_n


def plane_to_ned(x: float, y: float) -> tuple[float, float]:
    """Controller (x east [m], y north [m]) -> NED (north [m], east [m])."""
    return y, x


def yaw_ned_to_theta(yaw: float) -> float:
    """NED yaw (clockwise from north) [rad] -> theta (CCW from east) [rad]."""
    return wrap_pi(0.5 * math.pi - yaw)


def theta_to_yaw_ned(theta: float) -> float:
    """theta (CCW from east) [rad] -> NED yaw (clockwise from north) [rad]."""
    return wrap_pi(0.5 * math.pi - theta)


def yaw_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """Yaw [rad] of a unit quaternion ``(w, x, y, z)`` body->NED (ZYX Euler)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def global_to_ned(lat_e7: int, lon_e7: int, lat0_e7: int, lon0_e7: int) -> tuple[float, float]:
    """(lat, lon) [1e-7 deg] -> (north, east) [m] from the origin ``(lat0, lon0)``.

    Flat-earth projection as ArduPilot's ``Location::get_distance_NE`` (good to
    well under 1 m over a few km).
    """
    north = (lat_e7 - lat0_e7) * M_PER_E7_DEG
    east = (lon_e7 - lon0_e7) * M_PER_E7_DEG * math.cos(math.radians(lat0_e7 * 1e-7))
    return north, east


def ned_to_global(north: float, east: float, lat0_e7: int, lon0_e7: int) -> tuple[int, int]:
    """(north, east) [m] from the origin -> (lat, lon) [1e-7 deg], rounded."""
    lat = lat0_e7 + north / M_PER_E7_DEG
    lon = lon0_e7 + east / (M_PER_E7_DEG * math.cos(math.radians(lat0_e7 * 1e-7)))
    return int(round(lat)), int(round(lon))
