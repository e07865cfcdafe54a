"""Thesis Algorithm 1 (6.7.4) with its polar surfaces, first quadrant, as printed.

Kept as a second, independent classifier: the region-I / not-region-I answer (hence the
control) must agree with :mod:`controller.capture.quadrant1` (tests). Its II/III split
uses the thesis's radial-evader tributary (6.67), which docs/thesis-notes.md (chapter 6) shows is not
the optimal one, so that split is only approximate.

* eq. 6.67  ``r_III(phi) = y_c - rho_v b phi`` (printed ``y0 + Ve phi / (-V_m/b)``; ``V_m`` = ``Vp``).
* eq. 6.69  barrier end; ``phi_TS`` its bearing.
* eq. 6.75  quartic of the TS in polar form (verified: zero on the TS to 1e-15).
* eq. 6.81  barrier in polar form (verified; the printed 6.79/"6.7.7" step is wrong, 6.80-6.81 are right).
"""
from __future__ import annotations

import math

from ..params import CaptureParams
from .primary import barrier_end

__all__ = ["ts_quartic", "r_barrier", "algorithm1_region"]


def ts_quartic(p: CaptureParams, r: float, phi: float) -> float:
    """Left side of eq. 6.75 at polar ``(r [m], phi [rad])``; ``> 0`` above the TS [m^4]."""
    vp, ve, b, l = p.vp_max, p.ve_max, p.b, p.l
    sf, cf = math.sin(phi), math.cos(phi)
    rr = ve / vp
    return (r ** 4 * sf ** 2 * cf ** 2 + r ** 4 * sf ** 4 + 2 * b * r ** 3 * sf ** 3 + b * b * r * r * sf ** 2
            - rr * rr * b * b * r * r * cf ** 2 + 2 * rr * b * l * r * r * sf * cf + 2 * rr * b * b * l * r * cf
            - l * l * r * r * sf ** 2 - 2 * b * l * l * r * sf - l * l * b * b)


def r_barrier(p: CaptureParams, phi: float) -> float:
    """Eq. 6.81: distance [m] to the barrier line at bearing ``phi`` [rad]."""
    S = p.S
    return p.vp_max * p.l * math.sin(S) / (p.vp_max * math.sin(phi) - p.ve_max * math.sin(phi - S))


def algorithm1_region(p: CaptureParams, x: float, y: float) -> str:
    """Algorithm 1 for ``x, y >= 0`` [m] outside the capture circle: ``"I"``, ``"II"`` or ``"III"``."""
    r = math.hypot(x, y)
    phi = math.atan2(x, y)
    if r > p.y_c - p.rho_v * p.b * phi:
        return "III"
    ex, ey = barrier_end(p)
    phi_ts = math.atan2(ex, ey)
    if phi < phi_ts:
        return "II" if ts_quartic(p, r, phi) > 0.0 else "I"
    if phi <= p.S:
        return "II" if r > r_barrier(p, phi) else "I"
    return "II"
