"""Pursuers for the lockstep runner: the game-theoretic policies and the baselines.

A pursuer maps an :class:`~sim.evader.Observation` to left/right **wheel** angular
speed commands [rad/s] (what the motor drivers get), always finite and within
``+-vp_max / r``. ``mode`` is a short label recorded by the runner when it changes
(for the capture game: the bang-bang control name).

Names: ``optimal`` (the game of the scenario: capture, track or band),
``pure-pursuit`` and ``rotate-then-go`` (baselines), ``track-straight``
(Fig. 3.5: ``u3 = u3*``, ``u4 = 0``).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.wheels import CONTROL_NAMES, saturate_rims

from .evader import Observation, wrap

__all__ = ["Pursuer", "PURSUERS", "BASELINES", "make_pursuer", "pursuer_names",
           "CapturePursuer", "TrackPursuer", "LoopPursuer", "BandPursuer", "PurePursuit", "RotateThenGo", "TrackStraight"]


class Pursuer:
    """Base class: override :meth:`rims`, which returns rim speeds (u1, u2) [m/s]."""

    name = "?"
    mode = ""

    def __init__(self, vp_max: float, b: float, r: float = 1.0) -> None:
        self.vp, self.b, self.r = float(vp_max), float(b), float(r)

    def reset(self) -> None:
        self.mode = ""

    def rims(self, obs: Observation) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def command(self, obs: Observation) -> tuple[float, float]:
        """Left/right wheel speeds [rad/s]: finite, within the bound, curvature kept on saturation."""
        u1, u2 = self.rims(obs)
        u1, u2 = saturate_rims(u1, u2, self.vp)
        return u1 / self.r, u2 / self.r


class CapturePursuer(Pursuer):
    """Chapter 6 optimal pursuer without the loop: ``controller.policies.CapturePolicy``
    (bang-bang code from ``policy``, plus its sampled-data boundary layer on the US) fed
    the true state at the lockstep instant.

    ``policy`` is anything with ``control(x, y) -> int`` (``CapturePolicyTable`` or the
    exact ``CaptureGame``); ``params`` the game's ``CaptureParams``.
    """

    name = "optimal"

    def __init__(self, vp_max, b, r=1.0, *, policy: Any, params: Any = None) -> None:
        super().__init__(vp_max, b, r)
        if policy is None:
            raise ParameterError("pursuer 'optimal' (capture) needs controller.capture")
        from ddr_pursuit.controller.policies import CapturePolicy
        self.policy = policy
        self._p = CapturePolicy(policy, params if params is not None else policy.params)

    def reset(self):
        super().reset()
        self._p.reset()

    def command(self, obs):
        p = self._p
        p.step(obs.xp, obs.yp, obs.thp, obs.xe, obs.ye, obs.evx, obs.evy, int(round(obs.t * 1e9)))
        code = p.code
        self.mode = CONTROL_NAMES[code] if 0 <= code < len(CONTROL_NAMES) else "captured"
        return p.left, p.right


class TrackPursuer(Pursuer):
    """Chapter 3 optimal pursuer ``(u3*, u4*)`` (``controller.track.tracking_unicycle``).

    Fed the measured distance and pulled back to the game's ``L`` with ``dist_gain``
    [1/s]: the lockstep discretisation drifts the rod length by O(dt) otherwise.
    """

    name = "optimal"

    def __init__(self, vp_max, b, r=1.0, *, game: Any, dist_gain: float = 2.0) -> None:
        super().__init__(vp_max, b, r)
        if game is None:
            raise ParameterError("pursuer 'optimal' (track) needs controller.track")
        from ddr_pursuit.controller.track import align_error, tracking_unicycle
        self._f, self._align = tracking_unicycle, align_error
        self.game = game
        self.dist_gain = float(dist_gain)

    def rims(self, obs):
        g = self.game
        u3, u4 = self._f(obs.thp, obs.rod_angle, obs.evx, obs.evy, obs.distance, g.vp, g.b, g.align_gain,
                         g.L, self.dist_gain)
        # label by the heading error, not the sign of u4 (it flickers in the boundary layer)
        e = self._align(obs.thp - obs.rod_angle)
        self.mode = "on-rod" if abs(e) < 0.01 else ("cw" if e > 0.0 else "ccw")
        return u3 - u4 * self.b, u3 + u4 * self.b


class BandPursuer(Pursuer):
    """Chapter 4 pursuer: Theorem 4.3 as ``controller.band.BandStrategy`` (align / move / hold)."""

    name = "optimal"

    def __init__(self, vp_max, b, r=1.0, *, strategy: Any, dt: float) -> None:
        super().__init__(vp_max, b, r)
        if strategy is None:
            raise ParameterError("pursuer 'optimal' (band) needs controller.band")
        self.strategy = strategy
        self.dt = float(dt)
        self._first = True

    def reset(self):
        super().reset()
        self.strategy.reset()
        self._first = True

    def rims(self, obs):
        dt = 0.0 if self._first else self.dt  # time since the previous call [s]
        self._first = False
        u1, u2 = self.strategy.step(obs.distance, obs.thp, obs.rod_angle, obs.evx, obs.evy, dt)
        self.mode = self.strategy.phase
        return u1, u2


class LoopPursuer(Pursuer):
    """The game-theoretic pursuer *through* ``controller.loop.PursuitController`` (SIL proper).

    Each lockstep instant publishes the plant pose and the evader position into the
    controller's boxes stamped with the simulated ``now_ns`` [ns], runs
    ``read_inputs(); update(now_ns)`` and returns its ``wheel_cmd`` [rad/s]. The
    controller estimates the evader velocity itself (track, band), so this includes
    the estimator lag a real robot has. ``mode`` is the controller's code name;
    ``ttc`` the controller's time to capture [s] (NaN when unknown).
    """

    name = "optimal"

    def __init__(self, vp_max, b, r=1.0, *, controller: Any, labels: tuple = ()) -> None:
        super().__init__(vp_max, b, r)
        self.ctl = controller
        self.labels = tuple(labels)
        self.ttc = math.nan

    def reset(self):
        from ddr_pursuit.controller.loop import ACTIVE
        if self.ctl.state == ACTIVE:
            self.ctl.deactivate()
        self.ctl.activate()
        self.mode = ""
        self.ttc = math.nan

    def command(self, obs):
        c = self.ctl
        t_ns = int(round(obs.t * 1e9))
        c.pose_box.put(obs.xp, obs.yp, obs.thp, t_ns)
        c.evader_box.put(obs.xe, obs.ye, 0.0, t_ns)
        c.read_inputs()
        c.update(t_ns)
        code = c.code
        self.mode = self.labels[code] if 0 <= code < len(self.labels) else c.reason_name
        self.ttc = c.ttc
        w = c.wheel_cmd
        left, right = w[0], w[1]
        c.after_update()  # (the command is out: the law's measurements of this tick)
        return left, right


class PurePursuit(Pursuer):
    """Follow-me / rover pure pursuit: ``omega = k e`` (``e`` = bearing error [rad]),
    ``v = vp_max max(cos e, 0)``; rims saturated with a common factor (curvature kept).

    ``k_heading`` [1/s] is the proportional heading gain. ``reverse=True``: the robot may
    drive backwards, aiming whichever end (front or back) is nearer in bearing (``e`` is
    then measured from that end and ``v = -vp_max cos e`` when it is the back), as a
    DDR that is symmetric front/back should.
    """

    name = "pure-pursuit"

    def __init__(self, vp_max, b, r=1.0, *, k_heading: float = 2.0, reverse: bool = False) -> None:
        super().__init__(vp_max, b, r)
        if not k_heading > 0:
            raise ParameterError(f"k_heading={k_heading!r}: must be > 0 [1/s]")
        self.k = float(k_heading)
        self.reverse = bool(reverse)

    def rims(self, obs):
        e = wrap(math.atan2(obs.ye - obs.yp, obs.xe - obs.xp) - obs.thp)
        back = self.reverse and abs(e) > 0.5 * math.pi
        if back:
            e = wrap(e - math.pi)
        c = math.cos(e)
        v = self.vp * c if c > 0.0 else 0.0
        w = self.k * e
        self.mode = "turn" if v == 0.0 else ("reverse" if back else "follow")
        if back:
            v = -v
        return v - w * self.b, v + w * self.b


class RotateThenGo(Pursuer):
    """Rotate in place at full rate toward the evader, then drive straight at full speed.

    Re-rotates when the bearing error exceeds ``go_tol_deg``; stops rotating below
    ``align_tol_deg`` (hysteresis so it does not chatter) [deg].
    """

    name = "rotate-then-go"

    def __init__(self, vp_max, b, r=1.0, *, align_tol_deg: float = 1.0, go_tol_deg: float = 5.0) -> None:
        super().__init__(vp_max, b, r)
        self.align, self.go = math.radians(align_tol_deg), math.radians(go_tol_deg)
        self.reset()

    def reset(self):
        self.mode = "rotate"

    def rims(self, obs):
        e = wrap(math.atan2(obs.ye - obs.yp, obs.xe - obs.xp) - obs.thp)
        if self.mode == "rotate" and abs(e) <= self.align:
            self.mode = "go"
        elif self.mode == "go" and abs(e) > self.go:
            self.mode = "rotate"
        if self.mode == "go":
            return self.vp, self.vp
        s = 1.0 if e > 0.0 else -1.0  # ccw for a target on the left
        return -s * self.vp, s * self.vp


class TrackStraight(Pursuer):
    """Fig. 3.5: keep the heading (``u4 = 0``) and drive the speed ``u3*`` of eq. 3.23 [m/s]
    that holds the distance, ``u3* = (v_e . rod) / cos(theta - phi)``; saturates (and loses)."""

    name = "track-straight"

    def rims(self, obs):
        phi = obs.rod_angle
        c = math.cos(obs.thp - phi)
        ve_rod = obs.evx * math.cos(phi) + obs.evy * math.sin(phi)
        u3 = ve_rod / c if abs(c) > 1e-9 else math.copysign(self.vp, ve_rod * c)
        u3 = max(-self.vp, min(self.vp, u3))
        self.mode = "straight"
        return u3, u3


#: baseline capture pursuers reported next to the optimal one in every capture scenario
BASELINES = ("pure-pursuit", "rotate-then-go")

PURSUERS: dict[str, Callable[..., Pursuer]] = {
    "pure-pursuit": PurePursuit, "rotate-then-go": RotateThenGo, "track-straight": TrackStraight,
}


def pursuer_names() -> list[str]:
    return ["optimal", *sorted(PURSUERS)]


def make_pursuer(name: str, vp_max: float, b: float, r: float = 1.0, **options) -> Pursuer:
    """Build a named non-game pursuer (``optimal`` is built by the runner from the game)."""
    try:
        cls = PURSUERS[name]
    except KeyError:
        raise ParameterError(f"pursuer={name!r}: unknown (one of: {', '.join(pursuer_names())})") from None
    try:
        return cls(vp_max, b, r, **options)
    except TypeError as e:
        raise ParameterError(f"pursuer {name!r}: bad options {options!r} ({e})") from None


def direct_pursuer(scenario, games: dict, options: dict, dt: float, seed: int) -> Pursuer:
    """The game's policy called directly with the true evader velocity (``sim --direct``): ``dt`` [s] the
    lockstep period, ``seed`` the capture table's coin."""
    prm = scenario.params
    if scenario.game == "capture":
        from ddr_pursuit.runtime.games import capture_table
        # the exact classifier is slow (up to 0.4 s a query near the y-axis): the table by default
        pol = games["capture"] if options.get("policy") == "game" else (options.get("policy") or capture_table(prm, seed))
        return CapturePursuer(prm.vp_max, prm.b, prm.r, policy=pol, params=prm)
    if scenario.game == "track":
        return TrackPursuer(prm.vp_max, prm.b, prm.r, game=games["track"])
    if scenario.game == "band":
        from ddr_pursuit.controller.band import BandStrategy
        strategy = BandStrategy(prm, L_goal=scenario.goal_L, eps=scenario.eps)
        return BandPursuer(prm.vp_max, prm.b, prm.r, strategy=strategy, dt=dt)
    raise ParameterError(f"game={scenario.game!r}: no direct pursuer")
