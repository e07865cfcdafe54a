"""A best-responding evader: looks ahead over the pursuer's possible wheel commands.

At every decision the evader tries ``headings`` straight-line headings [rad] for a
``horizon`` [s]; for each it lets the pursuer answer with every wheel command of
``{-1, 0, +1}^2 x wmax`` (the bang-bang set, plus stop and one-wheel pivots), with the
wheels ramping from their present speeds under the plant's acceleration bound
``accel_max`` [rad/s^2] and lag ``tau`` [s] (the evader knows the robot). It scores each
end state by the game's value (the time to capture [s] under optimal play, bilinear
from a value grid of the assumed game; 0 if the circle is reached on the way) and
picks the heading whose *worst* answer is largest: a one-step max-min on the value,
vectorised with numpy. Outside the value grid the score is the distance over the
closing speed, which is monotone like the value there.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ddr_pursuit.controller.errors import ParameterError

from .evaders import EvaderStrategy, _flee_heading

__all__ = ["BestResponse", "value_grid_for"]


@lru_cache(maxsize=8)
def value_grid_for(params) -> tuple[np.ndarray, float]:
    """(value nodes [s] ``[j, i]`` over the first quadrant, node spacing [m]) for ``params``."""
    from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
    t = CapturePolicyTable.build(CaptureGame(params))
    return np.array(t.values), t.value_resolution


def _bilinear(vals: np.ndarray, h: float, x: np.ndarray, y: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    ax = np.abs(x) / h
    ay = np.abs(y) / h
    n = vals.shape[0] - 1
    inside = (ax < n) & (ay < n)
    i = np.minimum(ax.astype(int), n - 1)
    j = np.minimum(ay.astype(int), n - 1)
    u = np.clip(ax - i, 0.0, 1.0)
    w = np.clip(ay - j, 0.0, 1.0)
    v = ((1 - w) * ((1 - u) * vals[j, i] + u * vals[j, i + 1])
         + w * ((1 - u) * vals[j + 1, i] + u * vals[j + 1, i + 1]))
    v = np.where(np.isnan(v), np.inf, v)  # escape nodes: the evader wins there
    return np.where(inside, v, fallback)


class BestResponse(EvaderStrategy):
    """Max-min over ``headings`` evader headings x the pursuer's wheel commands, ``horizon`` [s] ahead.

    Options: ``horizon`` [s] (default 0.3), ``headings`` [-] (24), ``substeps`` [-] (3),
    ``accel_max`` [rad/s^2] and ``tau`` [s] of the pursuer's wheels (0: ideal), ``r`` [m] the
    wheel radius (1), ``replan`` [s] (0.05): a decision is held that long (a person decides
    at about 20 Hz; 0 decides at every step).
    """

    name = "best-response"
    games = ("capture",)

    def __init__(self, ctx, horizon: float = 0.3, headings: int = 24, substeps: int = 3,
                 accel_max: float = 0.0, tau: float = 0.0, r: float = 1.0, replan: float = 0.05) -> None:
        super().__init__(ctx)
        if ctx.capture_game is None:
            raise ParameterError("evader 'best-response' needs a capture game (controller.capture)")
        for name, v in (("horizon", horizon), ("accel_max", accel_max), ("tau", tau), ("r", r), ("replan", replan)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"{name}={v!r}: must be finite and >= 0")
        if not horizon > 0.0 or not r > 0.0 or int(headings) < 4 or int(substeps) < 1:
            raise ParameterError("best-response: horizon > 0 [s], r > 0 [m], headings >= 4, substeps >= 1")
        p = ctx.capture_game.params
        self.vals, self.h = value_grid_for(p)
        self.l = p.l
        self.vp = ctx.vp_max
        self.b = ctx.b
        self.r = float(r)
        self.wmax = ctx.vp_max / self.r
        self.horizon = float(horizon)
        self.replan = float(replan)
        self.n_sub = int(substeps)
        self.accel = float(accel_max)
        self.tau = float(tau)
        self.psi = np.linspace(-math.pi, math.pi, int(headings), endpoint=False)
        c = np.array([-1.0, 0.0, 1.0]) * self.wmax
        cl, cr = np.meshgrid(c, c, indexing="ij")
        self.cmd = np.stack([cl.ravel(), cr.ravel()], axis=1)  # (9, 2) wheel commands [rad/s]
        from .evaders import CaptureOptimal
        self._opt = CaptureOptimal(ctx)  # its heading is one more candidate (the ideal game's answer)
        self._cand = np.empty(len(self.psi) + 1)

    def reset(self):
        super().reset()
        self._opt.reset()
        self._next = -math.inf
        self._v = (0.0, 0.0)

    def _wheels(self, w0: float, c: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Wheel speed [rad/s] at times ``t`` [s] from ``w0`` towards commands ``c`` (lag, then rate bound)."""
        d = c[:, None] - w0
        if self.tau > 0.0:
            w = w0 + d * (1.0 - np.exp(-t[None, :] / self.tau))
        else:
            w = np.broadcast_to(c[:, None], (len(c), len(t))).copy()
        if self.accel > 0.0:
            lim = self.accel * t[None, :]
            w = w0 + np.clip(w - w0, -lim, lim)
        return w

    def _pursuer_paths(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pursuer poses at the sub-step ends for every command: arrays of shape (9, n_sub)."""
        n = self.n_sub
        h = self.horizon / n
        t = h * np.arange(1, n + 1)
        r = self.r
        # present wheel speeds from the observed (v, omega)
        wl0 = (obs.v - obs.omega * self.b) / r
        wr0 = (obs.v + obs.omega * self.b) / r
        wl = self._wheels(wl0, self.cmd[:, 0], t)
        wr = self._wheels(wr0, self.cmd[:, 1], t)
        v = 0.5 * r * (wl + wr)
        om = r * (wr - wl) / (2.0 * self.b)
        th = obs.thp + np.cumsum(om * h, axis=1)
        thm = th - 0.5 * om * h
        x = obs.xp + np.cumsum(v * h * np.cos(thm), axis=1)
        y = obs.yp + np.cumsum(v * h * np.sin(thm), axis=1)
        return x, y, th

    def velocity(self, obs):
        if obs.t < self._next:
            return self._v
        self._next = obs.t + self.replan
        self._v = self._decide(obs)
        return self._v

    def _decide(self, obs):
        px, py, pth = self._pursuer_paths(obs)  # (9, n)
        n = self.n_sub
        t = (self.horizon / n) * np.arange(1, n + 1)
        ve = self.ctx.ve_max
        psi = self._cand
        psi[:-1] = self.psi
        psi[-1] = self._opt.heading(obs)
        ex = obs.xe + ve * np.cos(psi)[:, None] * t[None, :]  # (H, n)
        ey = obs.ye + ve * np.sin(psi)[:, None] * t[None, :]
        dx = ex[:, None, :] - px[None, :, :]  # (H, 9, n)
        dy = ey[:, None, :] - py[None, :, :]
        caught = (dx * dx + dy * dy <= self.l * self.l).any(axis=2)
        s = np.sin(pth[None, :, -1])
        c = np.cos(pth[None, :, -1])
        x = dx[:, :, -1] * s - dy[:, :, -1] * c  # reduced space at the horizon (thesis eq. 6.2)
        y = dx[:, :, -1] * c + dy[:, :, -1] * s
        rho = np.hypot(x, y)
        fallback = (rho - self.l) / max(self.vp - ve, 1e-9) + math.pi * self.b / self.vp
        v = _bilinear(self.vals, self.h, x, y, fallback)
        v = np.where(caught, 0.0, v)
        worst = v.min(axis=1)
        if not np.isfinite(worst).any() and not (worst == np.inf).any():
            self.mode = "flee"
            return self._at(_flee_heading(obs))
        k = int(np.argmax(worst))
        self.mode = "best-response"
        return self._at(float(psi[k]))
