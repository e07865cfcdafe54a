"""Evader strategies, registered by name.

A strategy maps an :class:`~sim.evader.Observation` to a velocity ``(vx, vy)``
[m/s] in the world frame; the evader body clips it to ``ve_max``. Strategies
that need a game read it from the :class:`EvaderContext` built once by the
runner (configure time), never construct it on the hot path. ``mode`` is a
short label the runner records whenever it changes (e.g. ``T1/T2/T3``).

Names: ``straight``, ``sinusoidal``, ``random``, ``flee``, ``greedy``,
``track-optimal`` (thesis ch. 3, u1* = Ve, u2* = K), ``capture-optimal``
(ch. 6, from ``CaptureGame.evader_heading``), ``escape`` (sec. 6.8, T1-T3),
``deviate`` (Fig. 6.17), ``still``, ``lookahead`` (argmax of the value a short time ahead, the
robot's wheels held), ``minimax`` (max-min over the robot's reachable wheel commands a short time
ahead), ``juke`` (zig-zag across the robot's heading line at close range), ``jitter`` (flee with a
random direction error), ``best-response`` (:mod:`sim.best_response`: max-min
over the pursuer's wheel commands on the game's value). A user's own strategy:
``path/to/file.py:ClassName`` (:mod:`sim.user_evader`).
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime.scenario import EVADERS

from .evader import Observation, reduced_heading_to_world
from .plant import arc_step  # exact prediction of the pursuer's arc (Greedy)

__all__ = ["EvaderContext", "EvaderStrategy", "EVADERS", "make_evader", "evader_names"]


@dataclass
class EvaderContext:
    """What a strategy may know besides the observation.

    ``ve_max``/``vp_max`` [m/s], ``b`` [m], ``l`` [m] (capture distance or tracking
    distance), ``seed`` [-], and the configured game objects (``capture_game``:
    ``controller.capture.CaptureGame``; ``track_game``: ``controller.track.TrackingGame``).
    """

    ve_max: float
    vp_max: float
    b: float
    l: float
    seed: int = 0
    capture_game: Any = None
    track_game: Any = None


class EvaderStrategy:
    """Base class: override :meth:`velocity`; :meth:`reset` is called before each run."""

    name = "?"
    mode = ""
    #: the games (``Scenario.game``) it can play, None: any; a robot file naming it for another is refused
    #: at configure time (``runtime.robotfile``), not when the run starts
    games: tuple[str, ...] | None = None

    def __init__(self, ctx: EvaderContext) -> None:
        self.ctx = ctx

    def reset(self) -> None:
        self.mode = ""

    def velocity(self, obs: Observation) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _at(self, heading: float, speed: float | None = None) -> tuple[float, float]:
        s = self.ctx.ve_max if speed is None else speed
        return s * math.cos(heading), s * math.sin(heading)


def _flee_heading(obs: Observation) -> float:
    """World heading directly away from the pursuer [rad]."""
    return math.atan2(obs.ye - obs.yp, obs.xe - obs.xp)


def _motion_class(obs: Observation, vp: float, b: float) -> int:
    """0..3 for the bang-bang motions (forward, backward, cw, ccw), 4 for anything else."""
    v, w = obs.v, obs.omega * b
    tol = 1e-6 * vp
    if abs(w) < tol and abs(v) > vp - tol:
        return 0 if v > 0 else 1
    if abs(v) < tol and abs(w) > vp - tol:
        return 2 if w < 0 else 3
    return 4


class Still(EvaderStrategy):
    name = "still"

    def velocity(self, obs):
        return 0.0, 0.0


class Straight(EvaderStrategy):
    """Constant world heading ``heading`` [rad] at full speed (Figs. 3.5, 3.6)."""

    name = "straight"

    def __init__(self, ctx, heading: float = 0.0) -> None:
        super().__init__(ctx)
        self.heading = float(heading)

    def velocity(self, obs):
        return self._at(self.heading)


class Sinusoidal(EvaderStrategy):
    """Heading ``heading + amplitude sin(2 pi t / period)`` [rad] at full speed (Fig. 3.7)."""

    name = "sinusoidal"

    def __init__(self, ctx, heading: float = 0.0, amplitude: float = math.pi / 3, period: float = 4.0) -> None:
        super().__init__(ctx)
        if not period > 0:
            raise ParameterError(f"period={period!r}: must be > 0 [s]")
        self.heading, self.amplitude, self.period = float(heading), float(amplitude), float(period)

    def velocity(self, obs):
        return self._at(self.heading + self.amplitude * math.sin(2.0 * math.pi * obs.t / self.period))


class RandomWalk(EvaderStrategy):
    """Seeded random heading and speed, held for ``hold`` [s] (Figs. 3.12-3.13)."""

    name = "random"

    def __init__(self, ctx, hold: float = 0.5, min_speed_ratio: float = 0.5) -> None:
        super().__init__(ctx)
        if not hold > 0:
            raise ParameterError(f"hold={hold!r}: must be > 0 [s]")
        self.hold, self.min_speed_ratio = float(hold), float(min_speed_ratio)
        self.reset()

    def reset(self):
        super().reset()
        self._rng = random.Random(self.ctx.seed)
        self._next = -math.inf
        self._v = (0.0, 0.0)

    def velocity(self, obs):
        if obs.t >= self._next:
            self._next = obs.t + self.hold
            h = self._rng.uniform(-math.pi, math.pi)
            s = self.ctx.ve_max * self._rng.uniform(self.min_speed_ratio, 1.0)
            self._v = self._at(h, s)
        return self._v


class Flee(EvaderStrategy):
    """Directly away from the pursuer's current position at full speed (Fig. 4.3)."""

    name = "flee"

    def velocity(self, obs):
        return self._at(_flee_heading(obs))


class Greedy(EvaderStrategy):
    """Maximise the distance ``horizon`` [s] ahead, predicting the pursuer's current (v, omega).

    With ``horizon = 0`` this is :class:`Flee` (the rate of distance only depends on the
    evader's velocity through its radial component).
    """

    name = "greedy"

    def __init__(self, ctx, horizon: float = 0.5) -> None:
        super().__init__(ctx)
        self.horizon = float(horizon)

    def velocity(self, obs):
        px, py, _ = arc_step(obs.xp, obs.yp, obs.thp, obs.v, obs.omega, self.horizon)
        return self._at(math.atan2(obs.ye - py, obs.xe - px))


class TrackOptimal(EvaderStrategy):
    """Chapter 3 optimal evader: ``u1* = Ve``, ``u2* = K(theta, phi)`` via ``TrackingGame.evader_control``."""

    name = "track-optimal"
    games = ("track", "band")

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        if ctx.track_game is None:
            raise ParameterError("evader 'track-optimal' needs a tracking game (controller.track)")

    def velocity(self, obs):
        speed, heading = self.ctx.track_game.evader_control(obs.thp, obs.rod_angle)
        return self._at(heading, speed)


class CaptureOptimal(EvaderStrategy):
    """Chapter 6 optimal evader: straight-line motions from the value function (Lemmas 6.7/6.13).

    Uses ``CaptureGame.evader_heading(x, y)`` (reduced frame, from +y toward +x);
    where the game gives no finite heading (on/inside the circle) it flees.
    ``replan`` [s]: longest time a heading is kept while the pursuer's motion class holds.
    """

    name = "capture-optimal"
    games = ("capture",)

    def __init__(self, ctx, replan: float = 0.1) -> None:
        super().__init__(ctx)
        if ctx.capture_game is None:
            raise ParameterError("evader 'capture-optimal' needs a capture game (controller.capture)")
        self.replan = float(replan)
        self.reset()

    def reset(self):
        self.mode = ""
        self._next = -math.inf
        self._vw = (math.nan, math.nan)
        self._psi = 0.0

    def heading(self, obs: Observation) -> float:
        """World heading [rad]. Optimal play is a straight line in the realistic space
        (Lemmas 6.7, 6.13), so the game (0.1-0.2 ms a query, far more near the y-axis in
        earlier versions) is asked again only when the pursuer's motion class (forward / backward / cw / ccw /
        other) changes or every ``replan`` [s]."""
        vw = _motion_class(obs, self.ctx.vp_max, self.ctx.b)
        if obs.t < self._next and vw == self._vw:
            return self._psi
        self._vw = vw
        self._next = obs.t + self.replan
        self._psi = self._solve(obs)
        return self._psi

    def _solve(self, obs: Observation) -> float:
        x, y = obs.reduced
        try:
            # On the DS the pursuer's observed rotation decides the branch (best reply).
            v2 = float(self.ctx.capture_game.evader_heading(x, y, self._vw if self._vw in (2, 3) else None))
        except ValueError:  # StateError: inside the capture circle
            v2 = math.nan
        if not math.isfinite(v2):
            self.mode = "flee"
            return _flee_heading(obs)
        self.mode = "optimal"
        return reduced_heading_to_world(obs.thp, v2)

    def velocity(self, obs):
        return self._at(self.heading(obs))


def _value_at(game, xp: float, yp: float, thp: float, xe: float, ye: float) -> float:
    """The capture game's value [s] of the world state (inf where the evader escapes, 0 inside the circle)."""
    from ddr_pursuit.controller.frames import to_reduced
    x, y = to_reduced(xp, yp, thp, xe, ye)
    try:
        v = float(game.value(x, y))
    except ValueError:  # StateError: inside the capture circle
        return 0.0
    return v if v == v else math.inf


class _Replanned(EvaderStrategy):
    """A heading chosen every ``replan`` [s] by :meth:`_solve` (world [rad]) and held in between."""

    def __init__(self, ctx, replan: float = 0.1) -> None:
        super().__init__(ctx)
        if not replan > 0:
            raise ParameterError(f"replan={replan!r}: must be > 0 [s]")
        self.replan = float(replan)
        self.reset()

    def reset(self):
        super().reset()
        self._next = -math.inf
        self._psi = 0.0

    def velocity(self, obs):
        if obs.t >= self._next:
            self._next = obs.t + self.replan
            self._psi = self._solve(obs)
        return self._at(self._psi)


class LookAhead(_Replanned):
    """Looks ``horizon`` [s] ahead on the capture game's value: the heading (of ``n`` [-]) whose end
    point has the largest value with the robot's current wheels held (its ``v``, ``omega``)."""

    name = "lookahead"
    games = ("capture",)  # it reads the capture game's value

    def __init__(self, ctx, horizon: float = 0.3, n: int = 16, replan: float = 0.1) -> None:
        if ctx.capture_game is None:
            raise ParameterError("evader 'lookahead' needs a capture game (controller.capture)")
        self.horizon, self.n = float(horizon), int(n)
        super().__init__(ctx, replan)

    def _solve(self, obs):
        T, ve, game = self.horizon, self.ctx.ve_max, self.ctx.capture_game
        px, py, pth = arc_step(obs.xp, obs.yp, obs.thp, obs.v, obs.omega, T)
        best, psi = -1.0, _flee_heading(obs)
        for k in range(self.n):
            h = 2.0 * math.pi * k / self.n
            v = _value_at(game, px, py, pth, obs.xe + ve * T * math.cos(h), obs.ye + ve * T * math.sin(h))
            if v > best:
                best, psi = v, h
        self.mode = "lookahead"
        return psi


class Minimax(_Replanned):
    """Max over ``n`` [-] headings of the min over the robot's reachable wheel commands of the value
    ``horizon`` [s] ahead. Reachable: the corners of the wheel-speed box the robot can reach from its
    current wheels with acceleration ``accel_max`` [rad/s^2] (0: the whole box) in the horizon, held."""

    name = "minimax"
    games = ("capture",)  # it reads the capture game's value

    def __init__(self, ctx, horizon: float = 0.3, n: int = 12, accel_max: float = 0.0, replan: float = 0.1) -> None:
        if ctx.capture_game is None:
            raise ParameterError("evader 'minimax' needs a capture game (controller.capture)")
        self.horizon, self.n, self.accel_max = float(horizon), int(n), float(accel_max)
        super().__init__(ctx, replan)

    def _replies(self, obs):
        vp, b, T = self.ctx.vp_max, self.ctx.b, self.horizon
        ul, ur = obs.v - obs.omega * b, obs.v + obs.omega * b  # rim speeds [m/s] (r cancels)
        d = self.accel_max * T * 0.5 if self.accel_max > 0.0 else 2.0 * vp  # mean rim change over T [m/s], r = 1
        out = []
        for sl in (-1.0, 1.0):
            for sr in (-1.0, 1.0):
                a = max(-vp, min(vp, ul + sl * d))
                c = max(-vp, min(vp, ur + sr * d))
                out.append((0.5 * (a + c), (c - a) / (2.0 * b)))
        out.append((obs.v, obs.omega))
        return out

    def _solve(self, obs):
        T, ve, game = self.horizon, self.ctx.ve_max, self.ctx.capture_game
        ends = [arc_step(obs.xp, obs.yp, obs.thp, v, w, T) for v, w in self._replies(obs)]
        best, psi = -1.0, _flee_heading(obs)
        for k in range(self.n):
            h = 2.0 * math.pi * k / self.n
            ex, ey = obs.xe + ve * T * math.cos(h), obs.ye + ve * T * math.sin(h)
            v = min(_value_at(game, px, py, pth, ex, ey) for px, py, pth in ends)
            if v > best:
                best, psi = v, h
        self.mode = "minimax"
        return psi


class Juke(EvaderStrategy):
    """Flees until the robot is within ``near`` [x l] of it, then runs across the robot's heading
    line (half across it, towards the other side, half away from the robot) and back again once
    it is ``swing`` [x l] past it: a zig-zag across the line the robot drives along."""

    name = "juke"

    def __init__(self, ctx, near: float = 2.0, swing: float = 0.3) -> None:
        super().__init__(ctx)
        self.near, self.swing = float(near), float(swing)
        self.reset()

    def reset(self):
        super().reset()
        self._dir = 0.0

    def velocity(self, obs):
        from ddr_pursuit.controller.frames import to_reduced
        x, y = to_reduced(obs.xp, obs.yp, obs.thp, obs.xe, obs.ye)
        l = self.ctx.l
        if math.hypot(x, y) > self.near * l:
            self.mode, self._dir = "flee", 0.0
            return self._at(_flee_heading(obs))
        if self._dir == 0.0 or x * self._dir > self.swing * l:
            self._dir = -1.0 if x > 0.0 else 1.0  # towards (and past) the heading line
        self.mode = "juke"
        # half across the line (reduced +x is the robot's right: world thp - pi/2), half away from the
        # robot: straight across would run into the circle from a start beside it
        cross = obs.thp - 0.5 * math.pi * self._dir
        away = _flee_heading(obs)
        return self._at(math.atan2(math.sin(cross) + math.sin(away), math.cos(cross) + math.cos(away)))


class Jitter(EvaderStrategy):
    """Flees with a random error on the direction: ``N(0, sigma)`` [rad], seeded, drawn every ``hold`` [s]."""

    name = "jitter"

    def __init__(self, ctx, sigma: float = 0.6, hold: float = 0.2) -> None:
        super().__init__(ctx)
        if not hold > 0:
            raise ParameterError(f"hold={hold!r}: must be > 0 [s]")
        self.sigma, self.hold = float(sigma), float(hold)
        self.reset()

    def reset(self):
        super().reset()
        self._rng = random.Random(self.ctx.seed)
        self._next = -math.inf
        self._err = 0.0

    def velocity(self, obs):
        if obs.t >= self._next:
            self._next = obs.t + self.hold
            self._err = self._rng.gauss(0.0, self.sigma)
        return self._at(_flee_heading(obs) + self._err)


class Escape(EvaderStrategy):
    """Section 6.8 escape when the barrier splits the space (Figs. 6.10-6.12).

    T1: run directly away while the pursuer closes in along its heading.
    T2: at distance ``y_c' = l' / rho_v`` [m] in front, turn to the reduced heading
    ``+-S`` (``S = acos rho_v``): while the pursuer drives straight, the relative path
    is then a straight line that touches the circle of radius ``l'`` tangentially at
    the usable-part boundary (derivation in docs/notes/sim.md). ``l' = l (1 + margin)``
    keeps the discretised path off the capture circle.
    T3: from the tangency point (polar angle ``S``, or distance ``l'``) run directly away
    while the pursuer re-aligns; back to T1 when the evader is in front again.
    """

    name = "escape"

    def __init__(self, ctx, margin: float = 0.03, front_deg: float = 3.0) -> None:
        super().__init__(ctx)
        rho = ctx.ve_max / ctx.vp_max
        self.S = math.acos(rho)
        self.l_aim = ctx.l * (1.0 + margin)
        self.y_switch = self.l_aim / rho
        self.front = math.radians(front_deg)
        self.reset()

    def reset(self):
        self.mode = "T1"
        self._side = 1.0

    def velocity(self, obs):
        x, y = obs.reduced
        r = math.hypot(x, y)
        s = math.atan2(x, y)  # polar angle from the pursuer's heading
        if self.mode in ("T1", "T3"):
            if abs(s) <= self.front and y > 0.0 and r <= self.y_switch:
                self.mode = "T2"
                self._side = 1.0 if x >= 0.0 else -1.0
            elif self.mode == "T3" and abs(s) <= self.front:
                self.mode = "T1"
        elif self.mode == "T2" and (abs(s) >= self.S or r <= self.l_aim * 1.002):
            # reached the tangency point (the usable-part boundary s = S) of the aimed circle
            self.mode = "T3"
        if self.mode == "T2":
            return self._at(reduced_heading_to_world(obs.thp, self._side * self.S))
        return self._at(_flee_heading(obs))


class Deviate(EvaderStrategy):
    """Fig. 6.17: optimal until the pursuer stops rotating and drives straight (or ``after`` [s]),
    then perpendicular to the pursuer's heading, on the side away from its line of motion."""

    name = "deviate"
    games = ("capture",)  # optimal (capture-optimal) until it deviates

    def __init__(self, ctx, after: float | None = None) -> None:
        super().__init__(ctx)
        self._opt = CaptureOptimal(ctx)
        self.after = after
        self.reset()

    def reset(self):
        self.mode = "optimal"
        self._rotated = False
        self._side = 0.0

    def velocity(self, obs):
        if self.mode == "optimal":
            rot = abs(obs.omega) * self.ctx.b > 1e-6 and abs(obs.v) < 1e-6
            self._rotated = self._rotated or rot
            straight = abs(obs.v) > 1e-6 and abs(obs.omega) < 1e-6
            trigger = (obs.t >= self.after) if self.after is not None else (self._rotated and straight)
            if not trigger:
                return self._at(self._opt.heading(obs))
            x, _ = obs.reduced
            self._side = 1.0 if x >= 0.0 else -1.0
            self.mode = "perpendicular"
        return self._at(reduced_heading_to_world(obs.thp, self._side * 0.5 * math.pi))


def evader_names() -> list[str]:
    """The registered strategies' names (:data:`ddr_pursuit.runtime.scenario.EVADERS`), sorted."""
    return sorted(EVADERS)


def make_evader(name: str, ctx: EvaderContext, **options) -> EvaderStrategy:
    """Build strategy ``name`` for ``ctx``; ``path/file.py:ClassName`` loads a user's own class
    (:mod:`sim.user_evader`); unknown names/options raise ParameterError."""
    from .user_evader import is_user_spec, load_user_evader
    if is_user_spec(name):
        cls = load_user_evader(name)
    else:
        try:
            cls = EVADERS[name]
        except ParameterError:
            raise ParameterError(f"evader={name!r}: unknown (one of: {', '.join(evader_names())}, "
                                 "or path/to/file.py:ClassName)") from None
    try:
        strat = cls(ctx, **options)
        strat.reset()
    except TypeError as e:
        raise ParameterError(f"evader {name!r}: bad options {options!r} ({e})") from None
    return strat


def evader_context(scenario, games: dict, seed: int, ve_true: float | None = None) -> EvaderContext:
    """What an evader strategy may know of the game: speeds [m/s] (its own ``ve_true`` when it differs from
    the ``ve_max`` the pursuer assumes), b [m], the game's length [m], games."""
    prm = scenario.params
    ell = getattr(prm, "l", None) or getattr(prm, "L", None) or math.hypot(
        scenario.pursuer_pose[0] - scenario.evader_xy[0], scenario.pursuer_pose[1] - scenario.evader_xy[1])
    return EvaderContext(prm.ve_max if ve_true is None else float(ve_true), prm.vp_max, prm.b, ell, seed=seed,
                         capture_game=games.get("capture"), track_game=games.get("track"))

