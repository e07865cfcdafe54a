"""The robust capture law's robot and region model (:mod:`controller.capture.robust`, module doc 1-3):
the declared imperfections, the evader filter's gains, region I's half-widths per range and evader
speed (configure time) and one wheel of the wheel model (every tick)."""
from __future__ import annotations

import math
from functools import lru_cache
from math import sqrt

from ..errors import ParameterError
from .robust_tuning import _EVADER_ACCEL, APEX_MARGIN, HW_BINS, SPEED_LEVELS, UNDECLARED


class RobotImperfections:
    """What the robot description says about the robot's deviations from the thesis's model.

    Parameters
    ----------
    delay : float
        Age of the observation (pose and evader) when it reaches the policy [s], 0..0.5.
    accel_max : float
        Wheel angular-acceleration bound [rad/s^2]; 0 = unlimited.
    tau : float
        First-order motor lag time constant [s]; 0 = none.
    noise : float
        Standard deviation of the evader position measurement [m]; 0 = exact.
    undeclared : iterable of str
        The names above that nobody declared (their values are then :data:`UNDECLARED`'s defaults):
        the policy treats the robot as ideal only until it measures otherwise (module doc, 5).
    """

    __slots__ = ("delay", "accel_max", "tau", "noise", "undeclared")

    def __init__(self, delay: float = 0.0, accel_max: float = 0.0, tau: float = 0.0, noise: float = 0.0,
                 undeclared=()) -> None:
        for name, v, hi in (("delay", delay, 0.5), ("accel_max", accel_max, math.inf), ("tau", tau, 1.0),
                            ("noise", noise, 1.0)):
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= hi):
                raise ParameterError(f"{name}={v!r}: must be finite, >= 0 and <= {hi:g}")
        self.delay = float(delay)
        self.accel_max = float(accel_max)
        self.tau = float(tau)
        self.noise = float(noise)
        self.undeclared = frozenset(undeclared)
        if not self.undeclared <= set(UNDECLARED):
            raise ParameterError(f"undeclared={sorted(self.undeclared)!r}: names among {sorted(UNDECLARED)}")

    def __repr__(self) -> str:
        return (f"RobotImperfections(delay={self.delay!r}, accel_max={self.accel_max!r}, tau={self.tau!r}, "
                f"noise={self.noise!r})")


def kalata_gains(noise: float, dt: float, accel: float = _EVADER_ACCEL) -> tuple[float, float]:
    """Steady-state alpha-beta gains [-] (Kalata 1984) for position noise ``noise`` [m], period
    ``dt`` [s] and a target acceleration ``accel`` [m/s^2]; ``(1, 1)`` (two-point differencing,
    no lag) when ``noise`` is 0."""
    if noise <= 0.0:
        return 1.0, 1.0
    lam = accel * dt * dt / noise  # tracking index
    r = sqrt(lam * lam + 8.0 * lam)
    alpha = -(lam * lam + 8.0 * lam - (lam + 4.0) * r) / 8.0
    beta = (lam * lam + 4.0 * lam - lam * r) / 4.0
    return min(1.0, max(alpha, 1e-3)), min(1.0, max(beta, 1e-6))


def region1_halfwidths(params, rho_max: float, us_band: float = 0.0, n: int = 256,
                       n_angle: int = 720) -> tuple[float, ...]:
    """Half-width [rad] of the straight set around the +y axis at ``n`` radii up to ``rho_max`` [m].

    Entry ``i`` is the largest bearing ``phi`` [rad] (from +y towards +x) such that every sampled
    bearing ``p <= phi`` at ``rho = (i + 0.5) rho_max / n`` lies in region I of ``params``
    (:func:`controller.capture.rotation.region1_mask`, the test the policy table's cells use),
    and at least ``us_band`` [rad] (the US wedge): region I as an interval of bearings per
    range. The other quadrants follow by symmetry. Configure time (numpy).
    """
    import numpy as np

    from .rotation import region1_mask
    # radii below the circle are evaluated on it: the bin that holds the circle (its centre may lie
    # inside) must say "straight" there, not "rotate" (measured: with 0 there the law turned away
    # 2 mm before the circle and never captured at Ve/Vp >= 0.6); inside it (an estimate that may
    # be wrong by the noise) straight on is right too
    rho = np.maximum((np.arange(n) + 0.5) * (rho_max / n), params.l)
    phi = np.arange(1, n_angle + 1) * (0.5 * math.pi / n_angle)
    R, P = np.meshgrid(rho, phi, indexing="ij")
    inside, _ = region1_mask(params, R * np.sin(P), R * np.cos(P))
    k = np.where(inside.all(axis=1), n_angle, np.argmin(inside, axis=1))  # first bearing outside
    w = np.where(k > 0, phi[np.maximum(k - 1, 0)], 0.0)
    return tuple(float(v) for v in np.maximum(w, us_band))


def _wheel(w: float, cmd: float, n: int, h: float, decay: float, lag_int: float, amax: float):
    """One wheel over ``n`` sub-steps of ``h`` [s] towards ``cmd`` [rad/s] from ``w`` [rad/s]: the
    lag's exponential (``decay``, ``lag_int = tau (1 - decay)`` [s]) then the rate clip ``amax``
    [rad/s per sub-step], as the plant's drives apply them. Returns (speed [rad/s], angle [rad]).

    Closed forms where the sub-steps have one (the step's cost, docs/benchmarks.md): a wheel at its
    command stays there; an exponential whose first sub-step is within the clip stays within it (its
    steps shrink), so ``n`` sub-steps are one of ``decay ** n``; without a lag the clip is a ramp."""
    d0 = cmd - w
    if -1e-12 < d0 < 1e-12:
        return cmd * 1.0, cmd * h * n
    if -amax <= d0 * (1.0 - decay) <= amax:
        dn = decay ** n
        return cmd + (w - cmd) * dn, cmd * h * n + (w - cmd) * lag_int * (1.0 - dn) / (1.0 - decay)
    if decay == 0.0:
        # the ramp: m clipped sub-steps of +-amax (a trapezoid), then the command for the rest
        s = amax if d0 > 0.0 else -amax
        q = (d0 if d0 > 0.0 else -d0) / amax
        m = int(q)
        if m == q:
            m -= 1  # the last sub-step lands on the command exactly: the loop does not clip it
        if m >= n:
            return w + s * n, h * n * (w + 0.5 * s * n)
        return cmd * 1.0, h * m * (w + 0.5 * s * m) + cmd * h * (n - m)
    ang = 0.0
    for _ in range(n):
        nw = cmd + (w - cmd) * decay
        d = nw - w
        if d > amax or d < -amax:
            nw = w + (amax if d > 0.0 else -amax)
            ang += 0.5 * (w + nw) * h  # linear ramp: the trapezoid is exact
        else:
            ang += cmd * h + (w - cmd) * lag_int  # exact angle of the exponential approach
        w = nw
    return w, ang


@lru_cache(maxsize=16)
def _halfwidth_levels(params, rho_max: float, band: float, apex: float = 0.0) -> tuple[float, ...]:
    """:func:`region1_halfwidths` for each evader speed of ``SPEED_LEVELS`` below ``0.98 vp_max``,
    concatenated (``HW_BINS + 1`` each: the last is 0, beyond the table); cached: a configure-time product shared by every policy."""
    from ..params import CaptureParams
    hw: list[float] = []
    for m in SPEED_LEVELS:
        ve = params.ve_max * m
        if ve >= 0.98 * params.vp_max:
            break
        p = params if m == 1.0 else CaptureParams(params.vp_max, ve, params.b, params.l, params.r)
        w = region1_halfwidths(p, rho_max, band, HW_BINS)
        y_c = p.l * p.vp_max / p.ve_max * (1.0 + APEX_MARGIN)
        # below y_c (region I's apex: a wedge that vanishes at (0, y_c)) straight on within ``apex``
        hw.extend(max(v, apex) if (i + 0.5) * rho_max / HW_BINS < y_c else v for i, v in enumerate(w))
        hw.append(0.0)  # beyond the table
    return tuple(hw)
