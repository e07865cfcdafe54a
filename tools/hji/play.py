"""Closed-loop play in the reduced space: any pursuer policy against any evader policy.

Used to cross-check strategies: the numerical value's feedback (``NumericPursuer``,
``NumericEvader``) against the analytic ones. Kinematics: thesis eq. 6.4, with
the pursuer's rim speeds held over one decision period and integrated exactly
(rotation about the instantaneous centre) and the evader's heading held too.
"""
from __future__ import annotations

import math

import numpy as np

from .solver import Solution, _pursuer_flow

__all__ = ["NumericPursuer", "NumericEvader", "play"]


def _lookahead(sol: Solution, x: float, y: float, motions: np.ndarray, ve: float, dirs: np.ndarray,
               delta: float) -> np.ndarray:
    """``V`` [s] after ``delta`` [s] of each (motion, direction) pair from ``(x, y)``: shape (n_u, n_a)."""
    fx, fy = _flows(x, y, motions, delta)
    px = fx[:, None] + delta * ve * np.sin(dirs)[None, :]
    py = fy[:, None] + delta * ve * np.cos(dirs)[None, :]
    return sol.value(px, py)


def _flows(x: float, y: float, motions: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`tools.hji.solver._pursuer_flow` of one point under every motion."""
    vx, vy, om = motions[:, 0], motions[:, 1], motions[:, 2]
    turn = np.abs(om) >= 1e-12
    oms = np.where(turn, om, 1.0)
    xc, yc = -vy / oms, vx / oms
    c, s = np.cos(om * dt), np.sin(om * dt)
    dx, dy = x - xc, y - yc
    fx = np.where(turn, xc + c * dx + s * dy, x - vx * dt)
    fy = np.where(turn, yc - s * dx + c * dy, y - vy * dt)
    return fx, fy


class NumericPursuer:
    """``argmin_u max_a V(z + delta f)``: the pursuer's feedback from the numerical value.

    ``motions``/``wheels`` from :func:`tools.hji.motions.ddr_motions`; returns rim speeds [m/s].
    """

    def __init__(self, sol: Solution, motions, wheels, ve: float, delta: float | None = None, n_dirs: int = 48):
        self.sol, self.motions, self.wheels = sol, np.asarray(motions), np.asarray(wheels)
        self.ve = float(ve)
        self.delta = 2.0 * sol.dt if delta is None else float(delta)
        self.dirs = 2.0 * np.pi * np.arange(n_dirs) / n_dirs

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        q = _lookahead(self.sol, x, y, self.motions, self.ve, self.dirs, self.delta)
        k = int(np.argmin(np.max(q, axis=1)))
        return float(self.wheels[k, 0]), float(self.wheels[k, 1])


class NumericEvader:
    """``argmax_a min_u V(z + delta f)``: the evader's secure feedback from the numerical value.

    Returns the evader's heading in the reduced space [rad] (from +y towards +x).
    Secure (max-min) rather than along ``grad V`` so that it is defined on kinks
    of the value too.
    """

    def __init__(self, sol: Solution, motions, ve: float, delta: float | None = None, n_dirs: int = 96):
        self.sol, self.motions = sol, np.asarray(motions)
        self.ve = float(ve)
        self.delta = 2.0 * sol.dt if delta is None else float(delta)
        self.dirs = 2.0 * np.pi * np.arange(n_dirs) / n_dirs

    def __call__(self, x: float, y: float) -> float:
        q = _lookahead(self.sol, x, y, self.motions, self.ve, self.dirs, self.delta)
        return float(self.dirs[int(np.argmax(np.min(q, axis=0)))])


def play(pursuer, evader, x0: float, y0: float, *, vp: float, ve: float, b: float, l: float,
         period: float = 0.01, t_max: float = 60.0, r_max: float = math.inf) -> tuple[float, np.ndarray]:
    """Run ``pursuer(x, y) -> (u1, u2)`` [m/s] against ``evader(x, y) -> heading`` [rad].

    Both decide every ``period`` [s] from the current reduced state [m]; the
    pursuer's rims are clipped to ``[-vp, vp]``. Returns the capture time [s]
    (``inf`` if not captured by ``t_max``, NaN if the distance exceeds ``r_max`` [m],
    e.g. the numerical value's domain) and the trajectory, shape (n, 2) [m].
    """
    x, y, t = float(x0), float(y0), 0.0
    path = [(x, y)]
    l2 = l * l
    while t < t_max:
        if x * x + y * y <= l2:
            return t, np.asarray(path)
        u1, u2 = pursuer(x, y)
        u1 = min(max(float(u1), -vp), vp)
        u2 = min(max(float(u2), -vp), vp)
        a = evader(x, y)
        mo = (0.0, 0.5 * (u1 + u2), (u2 - u1) / (2.0 * b))
        # Small sub-steps so that crossing the circle is timed to << period.
        n_sub = 5
        dt = period / n_sub
        for _ in range(n_sub):
            fx, fy = _pursuer_flow(np.array(x), np.array(y), mo, dt)
            x = float(fx) + dt * ve * math.sin(a)
            y = float(fy) + dt * ve * math.cos(a)
            t += dt
            if x * x + y * y <= l2:
                break
        path.append((x, y))
        if x * x + y * y > r_max * r_max:
            return math.nan, np.asarray(path)
    return math.inf, np.asarray(path)
