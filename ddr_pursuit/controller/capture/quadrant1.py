"""The solved first quadrant: region, surface, control, value and evader heading.

Generalises Algorithm 1 (thesis 6.7.4): instead of comparing polar radii against the
surfaces (eq. 6.67, 6.75, 6.81) it inverts the characteristic families directly, which
also yields the value (time to capture) and the evader's optimal heading:

* region I   -- primary solution, :func:`~controller.capture.primary.primary_inverse`;
* region II  -- TS arcs, :func:`~controller.capture.arcs.ts_arc_inverse`;
* region III -- corrected US tributaries, :func:`~controller.capture.arcs.tributary_inverse`;
* US         -- the positive y-axis beyond ``y_c`` (Lemma 6.25), a singular arc: the evader
  runs at ``atan(b/y)`` off the axis (either side), the DDR curves to hold the bearing.

Where two arcs reach one state the evader picks the later capture (the pursuer's
control is the same, CW, on both); where none does, the straight-line-escape maximum of
:mod:`controller.capture.rotation` is used. When the barrier splits the space
(Theorem 6.19) only region I (and the y-axis up to ``y_c``) is capture; the rest is escape.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..errors import StateError
from ..params import CaptureParams
from ..wheels import CW, FORWARD
from .arcs import arc_point, tributary_inverse, tributary_point, ts_arc_inverse, us_gradient_angle, us_value
from .primary import primary_inverse, switch_time

__all__ = ["Q1Solution", "solve_q1", "control_q1", "in_region1", "escape_heading"]

#: relative tolerance for "on a surface" [-]
SURFACE_TOL = 1e-9


@dataclass(frozen=True)
class Q1Solution:
    """First-quadrant answer: region, surface, control code (FORWARD or CW), value [s]
    (``inf`` on escape), evader heading ``v2`` [rad]."""

    region: str
    surface: str | None
    control: int
    value: float
    heading: float


def in_region1(p: CaptureParams, x: float, y: float) -> tuple[float, float] | None:
    """``(s [rad], tau [s])`` if ``(x, y)`` [m] (``x >= 0``) is in region I, else ``None``."""
    sol = primary_inverse(p, x, y)
    if sol is None:
        return None
    s, tau = sol
    if s < 0.0 or s > p.S:
        return None
    # beyond the TS (corrected 6.30); the tolerance keeps states computed *on* the TS in I
    if tau * math.sin(s) * p.vp_max > p.b * math.cos(s) * (1.0 + SURFACE_TOL):
        return None
    return s, tau


def escape_heading(p: CaptureParams, phi: float) -> float:
    """Barrier-keeping escape heading [rad] at bearing ``phi`` [rad] (first quadrant) when the
    barrier splits the space: ``max(phi, S)``.

    The capture set is then the convex hull of the capture circle and ``(0, +-y_c)`` (its
    front edge is the barrier, the ``s = S`` primary line, tangent to the circle at the BUP
    since ``cos S = rho_v``). With the margin ``m(z) = max_beta (u(beta).z - l)`` over the
    normals ``beta in [S, pi - S]`` of its edges and arcs, the evader's max-min heading for
    ``dm/dt`` is ``grad m``, i.e. ``u(S)`` in front (``phi < S``) and radial beside. On the
    barrier ``min_u dm/dt = Ve - Vp max(cos S, t/b) >= 0`` (``t <= l tan S <= rho_v b``
    exactly when the barrier splits): the state never enters the capture set
    (docs/theory.md, "Escape play").
    """
    return phi if phi > p.S else p.S


def _region1_surface(p: CaptureParams, s: float, tau: float) -> str | None:
    tol = SURFACE_TOL * (1.0 + tau)
    if abs(tau - switch_time(p, s)) <= tol:
        return "TS"
    if abs(s - p.S) <= SURFACE_TOL:
        return "BS"
    return None


#: below this bearing [rad] off the US (x / y) the arc inverses degenerate: the US limit is used [-]
NEAR_US = 1e-6

#: beyond this many (l + b) from the origin the far-field form is used [-]
FAR_FIELD = 1e6


def _stays_in_q1(p: CaptureParams, point, sigma: float, n: int = 12) -> bool:
    """An arc is a valid characteristic only if it stays in the closed first quadrant and
    outside the capture circle (no wrap-around through the DS or the US)."""
    tol = 1e-9 * (p.l + p.b)
    for k in range(1, n):
        px, py = point(sigma * k / n)
        if px < -tol or py < -tol or px * px + py * py < p.l * p.l * (1.0 - 1e-12):
            return False
    return True


def _arcs(p: CaptureParams, x: float, y: float, r: float, phi: float, fine: int):
    """Latest-capture arc through the state: ``(region, value [s], heading [rad])`` or ``None``."""
    best = None
    for s, sigma in ts_arc_inverse(p, r, phi, 48 * fine):
        v = switch_time(p, s) + sigma
        if (best is None or v > best[1]) and _stays_in_q1(p, lambda q, s=s: arc_point(p, s, switch_time(p, s), q), sigma):
            best = ("II", v, s + p.vp_max * sigma / p.b)
    for y0, sigma, b0 in tributary_inverse(p, r, phi, 64 * fine):
        v = us_value(p, y0) + sigma
        if (best is None or v > best[1]) and _stays_in_q1(p, lambda q, y0=y0: tributary_point(p, y0, q), sigma):
            best = ("III", v, b0 + p.vp_max * sigma / p.b)
    return best


def _far_field(p: CaptureParams, r: float, phi: float) -> Q1Solution:
    """Far away (``r >> l, b``) the tributary is a quarter-turn with a radial escape:
    ``sigma = b phi / Vp``, ``V = us_value(r + Ve sigma) + sigma``, heading ``phi``
    (relative error O((l + b)/r), eq. 6.64-6.67 become exact in this limit)."""
    sigma = p.b * phi / p.vp_max
    v = min(us_value(p, r + p.ve_max * sigma) + sigma, 1.7e308)  # finite even for r ~ 1e308
    return Q1Solution("III", None, CW, v, phi)


def control_q1(p: CaptureParams, x: float, y: float) -> int:
    """The control code of :func:`solve_q1` alone (FORWARD in region I and on the y-axis, CW
    elsewhere), without the arcs' root search that the value and the heading need."""
    if x <= 1e-12 * y or in_region1(p, x, y) is not None:
        return FORWARD
    return CW


def solve_q1(p: CaptureParams, splits: bool, x: float, y: float) -> Q1Solution:
    """Solve the state ``(x, y)`` [m], ``x >= 0``, ``y >= 0``, strictly outside the capture circle."""
    if x <= 1e-12 * y:  # bearing below 1e-12 rad: on the axis (the arc roots degenerate there)
        x = 0.0
    r = math.hypot(x, y)
    phi = math.atan2(x, y)
    surface = "DS" if y == 0.0 else None
    if x == 0.0:
        if y <= p.y_c:
            return Q1Solution("I", "US" if y == p.y_c else None, FORWARD, us_value(p, y), 0.0)
        if splits:
            return Q1Solution("escape", None, FORWARD, math.inf, escape_heading(p, 0.0))
        # singular US: the evader leaves the axis at atan(b/y) (this side; the other is the mirror)
        return Q1Solution("III", "US", FORWARD, us_value(p, y), us_gradient_angle(p, y))
    if r > FAR_FIELD * (p.l + p.b):
        if splits:
            return Q1Solution("escape", surface, CW, math.inf, escape_heading(p, phi))
        return replace(_far_field(p, r, phi), surface=surface)
    hit = in_region1(p, x, y)
    if hit is not None:
        s, tau = hit
        return Q1Solution("I", _region1_surface(p, s, tau), FORWARD, tau, s)
    if splits:
        # Evader outside the closed barrier: it escapes by keeping the barrier (escape_heading)
        return Q1Solution("escape", surface, CW, math.inf, escape_heading(p, phi))
    if x <= NEAR_US * y and y > p.y_c:
        # Within 1e-6 rad of the US, outside region I: the tributaries' roots degenerate (no
        # characteristic was found for some such states). The value is continuous across the
        # US, so its limit from this side is the US's: us_value(y), off by ~ b x / (Vp y) [s].
        return Q1Solution("III", surface, CW, us_value(p, y), us_gradient_angle(p, y))
    best = _arcs(p, x, y, r, phi, 1)
    if best is None:  # a narrow bracket can slip through the coarse scan: look closer
        best = _arcs(p, x, y, r, phi, 6)
    if best is None and r < 100.0 * (p.l + p.b):
        from .rotation import rotation_escape_value  # not seen on test grids; numeric last resort
        v, psi = rotation_escape_value(p, x, y)
        best = ("II", v, psi) if math.isfinite(v) else None
    if best is None:
        raise StateError(f"state ({x!r}, {y!r}): no characteristic reaches it (please report)")
    return Q1Solution(best[0], surface, CW, best[1], best[2])
