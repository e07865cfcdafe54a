"""Rotation-in-place arcs in retro-time (thesis eq. 6.43, 6.55-6.67), first quadrant.

After the DDR's switch (retro-time ``tau1`` [s] on a straight line that ends at the UP
angle ``s`` [rad]) the pursuer rotates clockwise (``u1 = +Vp, u2 = -Vp``) and the evader
keeps one realistic-space heading. Eq. 6.43 is equivalent to the compact form (verified
numerically against the retro ODE 6.27, see tests/test_capture_arcs.py)::

    p(sigma) = Rot(a) [ (l - Ve (tau1 + sigma)) u(s) + Vp tau1 e_y ],   a = Vp sigma / b

with ``u(s) = (sin s, cos s)``, ``Rot(a)`` turning a bearing (measured from +y towards
+x) by ``+a``, and value ``V = tau1 + sigma``. The evader's reduced-space heading along the
arc is ``v2 = s + a`` (eq. 6.41 with ``(u2-u1)/2b = -Vp/b``).

* TS family (region II): ``tau1 = tau_s(s)``, ``s in (s_c, S]``.
* US tributaries (region III). The thesis (6.50, 6.55-6.67) starts them with the
  gradient ``(0, lam)`` of the s = 0 primary, so the evader runs radially away and
  ``r_III(phi) = y_c - rho_v b phi`` (:func:`r_iii_thesis`). That is not the value's
  gradient on the US (docs/thesis-notes.md (chapter 6)): the US beyond ``y_c`` is a *singular* arc
  (switching function ``B = 0``, the DDR curves to hold the bearing while the evader
  runs at ``atan(b/y)`` off the axis), value :func:`us_value`, gradient direction
  ``beta0 = atan(b/y0)`` (:func:`us_gradient_angle`). The tributary is then
  ``p = Rot(a)[(0, y0) - Ve sigma u(beta0)]``, value ``us_value(y0) + sigma``, evader
  heading ``beta0 + a``.

Pure scalar float math (numpy-free) so that the exact classifier stays self-contained.
"""
from __future__ import annotations

import math

from ..params import CaptureParams
from .primary import primary_point, switch_time

__all__ = [
    "arc_point", "tributary_point", "r_iii_thesis", "us_gradient_angle", "us_value",
    "tributary_inverse", "ts_arc_inverse", "us_closing_speed",
]


def arc_point(p: CaptureParams, s: float, tau1: float, sigma: float) -> tuple[float, float]:
    """Eq. 6.43 (compact form): state [m] after retro-rotation ``sigma`` [s] from the switch
    at retro-time ``tau1`` [s] of the line ending at ``s`` [rad]."""
    a = p.vp_max * sigma / p.b
    k = p.l - p.ve_max * (tau1 + sigma)
    qx, qy = k * math.sin(s), k * math.cos(s) + p.vp_max * tau1
    ca, sa = math.cos(a), math.sin(a)
    return qx * ca + qy * sa, -qx * sa + qy * ca


def _gauss_legendre(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Nodes and weights of n-point Gauss-Legendre on [-1, 1] (Golub-Welsch-free Newton form)."""
    xs, ws = [], []
    for i in range(1, n + 1):
        x = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) < 1e-16:
                break
        xs.append(x)
        ws.append(2.0 / ((1.0 - x * x) * dp * dp))
    return tuple(xs), tuple(ws)


_GL_X, _GL_W = _gauss_legendre(48)


def us_closing_speed(p: CaptureParams, y: float) -> float:
    """Closing speed [m/s] on the singular US at ``(0, y)`` [m]: ``Vp - Ve sqrt(1 + b^2/y^2)``.

    The evader leaves the axis at ``atan(b/y)``; the DDR keeps it on the heading with a
    singular (non-bang-bang) control, paying ``b |omega|`` of its speed for the turn
    (eq. 6.85). Maximising ``-Vp + b Ve sin(beta)/y + Ve cos(beta)`` over the evader's
    ``beta`` gives this rate.
    """
    return p.vp_max - p.ve_max * math.sqrt(1.0 + (p.b / y) ** 2)


def us_value(p: CaptureParams, y0: float) -> float:
    """Value [s] on the positive y-axis at ``(0, y0)`` [m].

    Up to ``y_c``: the s = 0 primary line, ``(y0 - l)/(Vp - Ve)`` (Lemma 6.16). Beyond it,
    the singular US (finding, docs/thesis-notes.md (chapter 6); the thesis's ``(y0 - l)/(Vp - Ve)`` is
    beaten by an evader moving sideways): ``l/Ve + int_{y_c}^{y0} dy / (Vp - Ve sqrt(1 + b^2/y^2))``,
    computed as ``(y0 - y_c)/(Vp - Ve)`` plus a smooth remainder in ``t = 1/y`` (48-point
    Gauss-Legendre). ``inf`` if the closing speed is not positive at ``y_c`` (the barrier
    splits the space: the two conditions coincide).
    """
    vp, ve, b = p.vp_max, p.ve_max, p.b
    if y0 <= p.y_c:
        return (y0 - p.l) / (vp - ve)
    if us_closing_speed(p, p.y_c) <= 0.0:
        return math.inf
    c = vp - ve
    lo, hi = 1.0 / y0, 1.0 / p.y_c
    half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
    acc = 0.0
    for xk, wk in zip(_GL_X, _GL_W):
        t = mid + half * xk
        q = math.sqrt(1.0 + b * b * t * t)
        # (f(1/t) - 1/c) / t^2 without cancellation
        acc += wk * ve * b * b / ((1.0 + q) * (vp - ve * q) * c)
    # clamp: for y0 ~ 1e308 the sum overflows, and inf means "escape"
    return min(p.l / ve + (y0 - p.y_c) / c + half * acc, 1.7e308)


def us_gradient_angle(p: CaptureParams, y0: float) -> float:
    """Direction [rad] (from +y towards +x) of grad V just right of the US at ``(0, y0)`` [m]:
    ``atan(b/y0)`` -- the singular arc's switching function ``B = y V_x/b - V_y`` vanishes.

    At ``y0 = y_c`` this is ``atan(rho_v rho_d) = s_c``: the first tributary is the TS arc
    from ``s_c``, so the regions II and III meet without a gap.
    """
    return math.atan2(p.b, y0)


def tributary_point(p: CaptureParams, y0: float, sigma: float) -> tuple[float, float]:
    """Corrected US tributary: state [m] after retro-rotation ``sigma`` [s] from ``(0, y0)`` [m]."""
    b0 = us_gradient_angle(p, y0)
    a = p.vp_max * sigma / p.b
    d = p.ve_max * sigma
    qx, qy = -d * math.sin(b0), y0 - d * math.cos(b0)
    ca, sa = math.cos(a), math.sin(a)
    return qx * ca + qy * sa, -qx * sa + qy * ca


def r_iii_thesis(p: CaptureParams, phi: float) -> float:
    """Eq. 6.67 as printed (sign of the ``phi`` term fixed): radius [m] of the thesis's
    tributary from ``y_c`` at bearing ``phi`` [rad]. Kept for comparison only."""
    return p.y_c - p.rho_v * p.b * phi


def _trib_residual(p: CaptureParams, y0: float, r: float, phi: float) -> tuple[float, float, float] | None:
    b0 = us_gradient_angle(p, y0)
    d = r * r - (y0 * math.sin(b0)) ** 2
    if d < 0.0:
        return None
    vs = y0 * math.cos(b0) - math.sqrt(d)  # first arrival at radius r
    if vs < 0.0:
        return None
    qx, qy = -vs * math.sin(b0), y0 - vs * math.cos(b0)
    sigma = vs / p.ve_max
    return math.atan2(qx, qy) + p.vp_max * sigma / p.b - phi, sigma, b0


def _ts_residual(p: CaptureParams, s: float, r: float, phi: float) -> tuple[float, float] | None:
    """For the TS arc from ``s``: the ``sigma`` [s] with ``|p| = r`` and the bearing error [rad]."""
    tau1 = switch_time(p, s)
    tx, ty = primary_point(p, s, tau1)
    us, uc = math.sin(s), math.cos(s)
    c = tx * us + ty * uc
    disc = c * c - (tx * tx + ty * ty) + r * r
    if disc < 0.0:
        return None
    vs = c - math.sqrt(disc)  # first arrival at radius r (r decreases along the arc first)
    if vs < 0.0:
        return None
    sigma = vs / p.ve_max
    k = p.l - p.ve_max * (tau1 + sigma)
    qx, qy = k * us, k * uc + p.vp_max * tau1
    return sigma, math.atan2(qx, qy) + p.vp_max * sigma / p.b - phi


def _edge(f, good: float, bad: float) -> tuple[float, float]:
    """Bisect the edge of the domain of ``f`` between a valid and an invalid argument."""
    fg = f(good)
    for _ in range(40):
        m = 0.5 * (good + bad)
        fm = f(m)
        if fm is None:
            bad = m
        else:
            good, fg = m, fm
    return good, fg


def _roots(f, lo: float, hi: float, n: int) -> list[float]:
    """Roots of the scalar function ``f`` on ``[lo, hi]`` (``None`` = outside its domain).

    Samples ``n + 1`` points, adds the domain edges found between valid and invalid
    samples (roots often sit next to an edge: arcs of zero length), then refines every
    sign change by bisection.
    """
    xs = [lo + (hi - lo) * k / n for k in range(n + 1)]
    fs = [f(x) for x in xs]
    pts = []
    for k in range(n + 1):
        if k > 0 and (fs[k] is None) != (fs[k - 1] is None):
            good, bad = (xs[k - 1], xs[k]) if fs[k] is None else (xs[k], xs[k - 1])
            pts.append(_edge(f, good, bad))
            if fs[k] is None:
                pts.sort()
        if fs[k] is not None:
            pts.append((xs[k], fs[k]))
    pts.sort()
    out = []
    for (a, fa), (c, fc) in zip(pts, pts[1:]):
        if fa == 0.0:
            out.append(a)
            continue
        if (fa > 0.0) == (fc > 0.0):
            continue
        for _ in range(48):
            m = 0.5 * (a + c)
            fm = f(m)
            if fm is None:
                break
            if (fm > 0.0) == (fa > 0.0):
                a, fa = m, fm
            else:
                c = m
        out.append(0.5 * (a + c))
    if pts and pts[-1][1] == 0.0:
        out.append(pts[-1][0])
    return out


def ts_arc_inverse(p: CaptureParams, r: float, phi: float, n: int = 48) -> list[tuple[float, float]]:
    """All TS arcs (eq. 6.43 from the TS) through polar ``(r [m], phi [rad])``: ``[(s, sigma)]``.

    Only arcs that stay outside the capture circle and in the first quadrant count.
    """
    def f(s):
        res = _ts_residual(p, s, r, phi)
        return None if res is None else res[1]
    sols = []
    for s in _roots(f, p.s_c, p.S, n):
        res = _ts_residual(p, s, r, phi)
        if res is not None and abs(res[1]) < 1e-6:
            sols.append((s, res[0]))
    return sols


def tributary_inverse(p: CaptureParams, r: float, phi: float, n: int = 48) -> list[tuple[float, float, float]]:
    """Corrected US tributaries through polar ``(r [m], phi [rad])``: ``[(y0 [m], sigma [s], beta0 [rad])]``."""
    def f(y0):
        res = _trib_residual(p, y0, r, phi)
        return None if res is None else res[0]
    hi = r + 2.0 * math.pi * p.ve_max * p.b / p.vp_max
    out = []
    for y0 in _roots(f, p.y_c, hi, n):
        res = _trib_residual(p, y0, r, phi)
        if res is not None and abs(res[0]) < 1e-6:
            out.append((y0, res[1], res[2]))
    return out



