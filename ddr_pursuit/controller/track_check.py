"""Chapter 3 on real wheels: the configure-time check that plays a start on the declared robot.

:func:`real_wheel_refusal` says, before anything moves, whether a robot with the declared delay [s], wheel
acceleration bound [rad/s^2], lag [s] and target noise [m] can hold the tracking distance within
:data:`REAL_WHEEL_TOL` of L, and why not. It plays the start a few simulated seconds with the product's own
:class:`controller.policies.TrackPolicy` and :class:`controller.estimator.AlphaBetaEstimator`
(:func:`real_wheel_play`), so it lives apart from the game itself (:mod:`controller.track`), which the
policies import.
"""
from __future__ import annotations

import math
import random

from .estimator import AlphaBetaEstimator
from .policies import TrackPolicy
from .track import TrackingGame

__all__ = ["REAL_WHEEL_TOL", "CHECK_SHARE", "CHECK_SEEDS", "real_wheel_refusal", "real_wheel_play",
           "play_duration", "response_time", "turn_period"]


#: the tolerance [-] of L a real robot holds the distance within (issue 21: "say +-10 %"): what the configure-time
#: check judges and what a run on declared real wheels is judged by (the ideal figures keep their 5 %)
REAL_WHEEL_TOL = 0.1
#: share of the tolerance a configure-time play may use: the rest is left for what it does not see (other
#: noise draws over a long run, an evader that is not the game's optimal one, a declared value a little off)
CHECK_SHARE = 0.75
#: seeds of the noisy plays (the worst counts): a thin margin under noise is a lottery, and the young
#: estimator's first second differs from draw to draw (measured: 0.04-0.10 L on one start), one draw is not enough
CHECK_SEEDS = tuple(range(11, 19))


def response_time(game: TrackingGame, delay: float, accel_max: float, tau: float, r: float) -> float:
    """How long [s] the declared wheels take to answer: ``delay + tau + (Vp / r) / accel_max``."""
    return delay + tau + ((game.vp / r) / accel_max if accel_max > 0.0 else 0.0)


def play_duration(game: TrackingGame, delay: float, accel_max: float, tau: float, r: float) -> float:
    """How long [s] a configure-time play lasts: long enough to turn onto the rod, settle and meet turns.

    6 s plus five quarter turns at the full rate ``Vp / b`` plus four of the turning evader's legs
    (:func:`turn_period`); at most 60 s.
    """
    t = 6.0 + 5.0 * (0.5 * math.pi) * game.b / game.vp + 4.0 * turn_period(game, delay, accel_max, tau, r)
    return min(t, 60.0)


def turn_period(game: TrackingGame, delay: float, accel_max: float, tau: float, r: float) -> float:
    """How often [s] the check's second evader turns around: twice the wheels' response time, at least 1 s."""
    return max(1.0, 2.0 * response_time(game, delay, accel_max, tau, r))


def real_wheel_refusal(game: TrackingGame, theta: float, phi: float, *, delay: float = 0.0,
                       accel_max: float = 0.0, tau: float = 0.0, noise: float = 0.0, tol: float = REAL_WHEEL_TOL,
                       r: float | None = None, period: float = 0.01, estimator_alpha: float = 1.0,
                       estimator_beta: float | None = None) -> str:
    """Why a real robot cannot hold the distance within ``+-tol L`` from this start, or ``""``.

    The thesis's game is won when ``Ve/Vp <= rho_c`` (Remark 3.11) with wheels that answer at once. On
    real wheels the start decides: the robot begins at rest, late and with slow wheels, and a thin margin
    lets the evader push the rod to where no speed keeps it; and an evader that turns around asks the wheels
    for twice its speed at once. So the check plays the start on the declared wheels
    (:func:`real_wheel_play`: the product's own policy and estimator) against the game's optimal evader and
    against the same evader turning around every :func:`turn_period` (``K + pi`` is as good for it in the
    ideal game), noisy plays with eight seeds, and refuses when the distance leaves ``CHECK_SHARE`` of the
    band against the first or the band itself against the second;
    the reason names the play's worst error and which declared imperfection alone already loses it. The
    target position noise must also stay under half the band (the measured distance alone leaves it).
    ``theta``, ``phi`` [rad]: the start's heading and rod angle; ``delay`` [s], ``accel_max`` [rad/s^2]
    (0: unlimited), ``tau`` [s], ``noise`` [m], ``r`` [m] (wheel radius, default the game's), ``period``
    [s] (the loop's), the estimator's gains [-].
    """
    L = game.L
    band = tol * L
    if noise > 0.5 * band:
        return (f"the target position noise ({noise:g} m) is more than half the tolerance "
                f"(+-{100 * tol:g} % of L = {band:g} m): the measured distance alone leaves the band")
    r = game.params.r if r is None else r
    # the same question twice (a robot file's load, then the run's build) is played once
    key = (game.params, game.align_gain, theta, phi, delay, accel_max, tau, noise, tol, r, period, estimator_alpha,
           estimator_beta)
    if key not in _REFUSALS:
        if len(_REFUSALS) >= 64:
            _REFUSALS.clear()
        _REFUSALS[key] = _refusal(game, theta, phi, delay, accel_max, tau, noise, tol, r, period,
                                  estimator_alpha, estimator_beta)
    return _REFUSALS[key]


_REFUSALS: dict[tuple, str] = {}


def _refusal(game: TrackingGame, theta: float, phi: float, delay: float, accel_max: float, tau: float,
             noise: float, tol: float, r: float, period: float, estimator_alpha: float,
             estimator_beta: float | None) -> str:
    """:func:`real_wheel_refusal`'s plays and its reason (same arguments and units), uncached."""
    imp = {"delay": delay, "tau": tau, "accel_max": accel_max, "noise": noise}
    ratio, worst, limit, when, who = _worst_play(game, theta, phi, imp, r, period, estimator_alpha,
                                                 estimator_beta, tol)
    if ratio <= 1.0:
        return ""
    alone = []
    for k, v in imp.items():
        if v > 0.0 and any(x > 0.0 for n, x in imp.items() if n != k):
            one = {n: (x if n == k else 0.0) for n, x in imp.items()}
            r1, w1 = _worst_play(game, theta, phi, one, r, period, estimator_alpha, estimator_beta, tol)[:2]
            if r1 > 1.0:
                alone.append(f"{_IMP_WORDS[k].format(v * _IMP_SCALE[k])} alone: {100 * w1:.0f} %")
    rc = game.critical_ratio(theta, phi)
    margin = 1.0 - game.rho / rc if rc > 0.0 else -math.inf
    what = ", ".join(_IMP_WORDS[k].format(v * _IMP_SCALE[k]) for k, v in imp.items() if v > 0.0) or "none"
    share = "the tolerance" if limit >= tol else f"the check's share of the +-{100 * tol:g} % tolerance"
    ideal = (f"the start wins the ideal game by a speed margin of {100 * margin:.1f} %" if margin >= 0.0 else
             f"the start loses even the ideal game (the evader wins, Theorem 3.8: a speed margin of "
             f"{100 * margin:.1f} %)")
    return (f"a configure-time play of this start against {who} on the declared robot ({what}) leaves the "
            f"distance by {100 * worst:.0f} % of L at t = {when:.2f} s, more than {100 * limit:g} % ({share}): "
            f"{ideal} (Ve/Vp = {game.rho:.4g} against the critical {rc:.4g})"
            + (f"; {'; '.join(alone)}" if alone else "") + f": the distance cannot be held within +-{100 * tol:g} % of L")


_IMP_WORDS = {"delay": "delay {:.4g} ms", "tau": "lag {:.4g} ms", "accel_max": "acceleration bound {:g} rad/s^2",
              "noise": "target noise {:.4g} cm"}
_IMP_SCALE = {"delay": 1000.0, "tau": 1000.0, "accel_max": 1.0, "noise": 100.0}  # [s] -> [ms], [m] -> [cm]


def _worst_play(game: TrackingGame, theta: float, phi: float, imp: dict, r: float, period: float,
                alpha: float, beta: float | None, tol: float) -> tuple[float, float, float, float, str]:
    """The worst of the plays :func:`real_wheel_refusal` asks for: ``(error / its limit [-], error
    |d - L| / L [-], its limit [-], when [s], against whom)``; it stops at the first play past its limit.

    The optimal evader may use ``CHECK_SHARE`` of the tolerance ``tol`` [-]; the same evader turning
    around, already the pessimistic case the check can name, the whole tolerance.
    """
    dur = play_duration(game, imp["delay"], imp["accel_max"], imp["tau"], r)
    turn = turn_period(game, imp["delay"], imp["accel_max"], imp["tau"], r)
    worst = (0.0, 0.0, 0.0, 0.0, "")
    for every, who, limit in ((0.0, "the game's optimal evader", CHECK_SHARE * tol),
                              (turn, f"the optimal evader turning around every {turn:.3g} s", tol)):
        for seed in (CHECK_SEEDS if imp["noise"] > 0.0 else CHECK_SEEDS[:1]):
            dev, when = real_wheel_play(game, theta, phi, r=r, period=period, duration=dur, estimator_alpha=alpha,
                                        estimator_beta=beta, seed=seed, stop_at=limit, turn_every=every, **imp)
            if dev / limit > worst[0]:
                worst = (dev / limit, dev, limit, when, who)
            if worst[0] > 1.0:
                return worst
    return worst


def _wheel_substeps(w: list, cmd: tuple, n: int, h: float, decay: float, dmax: float) -> tuple[float, float]:
    """Advance the rim speeds ``w`` [m/s] towards ``cmd`` over ``n`` sub-steps of ``h`` [s] (lag ``decay``
    per sub-step, at most ``dmax`` [m/s] change per sub-step); the mean rim speeds over the period [m/s]."""
    s0 = s1 = 0.0
    for _ in range(n):
        for i in (0, 1):
            new = cmd[i] + (w[i] - cmd[i]) * decay
            d = new - w[i]
            if d > dmax:
                new = w[i] + dmax
            elif d < -dmax:
                new = w[i] - dmax
            w[i] = new
        s0 += w[0]
        s1 += w[1]
    return s0 / n, s1 / n


def real_wheel_play(game: TrackingGame, theta: float, phi: float, *, delay: float = 0.0, accel_max: float = 0.0,
                    tau: float = 0.0, noise: float = 0.0, r: float | None = None, period: float = 0.01,
                    duration: float = 8.0, estimator_alpha: float = 1.0, estimator_beta: float | None = None,
                    seed: int = 1, stop_at: float = math.inf, turn_every: float = 0.0) -> tuple[float, float]:
    """``(largest |d - L| / L [-], when [s])`` of a short play of this start on the declared real wheels.

    What the run does, in small: the product's own tracking policy
    (:class:`controller.policies.TrackPolicy`, with its band fallback) and velocity estimator
    (:class:`controller.estimator.AlphaBetaEstimator`, gains ``estimator_alpha``, ``estimator_beta``) at
    the loop ``period`` [s], against the game's optimal evader (3.45-3.46: ``Ve`` along ``K(theta, phi)``,
    the worst case of the ideal game; with ``turn_every`` [s] > 0 it turns around, ``K + pi``, every other
    such leg) for ``duration`` [s]. The whole observation arrives ``delay`` [s]
    late (whole periods), the evader position with Gaussian noise of ``noise`` [m] (seeded: ``seed``); the
    wheels start at rest, follow their commands with the first-order lag ``tau`` [s] and change by at
    most ``accel_max`` [rad/s^2] (0: unlimited), wheel radius ``r`` [m] (default the game's). ``theta``,
    ``phi`` [rad]: the start's heading and rod angle. Stops early once the error passes ``stop_at`` [-].
    """
    b, L = game.b, game.L
    r = game.params.r if r is None else r
    pol = TrackPolicy(game, game.params)
    est = AlphaBetaEstimator(estimator_alpha, estimator_beta)
    rng = random.Random(seed)
    n_sub = 10
    h = period / n_sub
    decay = math.exp(-h / tau) if tau > 0.0 else 0.0
    dmax = accel_max * r * h if accel_max > 0.0 else math.inf  # rim [m/s] per sub-step
    lag = max(0, int(round(delay / period)))
    xe = ye = 0.0
    xp, yp, th = L * math.cos(phi), L * math.sin(phi), theta
    seen = [(xp, yp, th, xe, ye)] * (lag + 1)  # the ring of observations, the start prefilled
    w = [0.0, 0.0]
    worst = when = 0.0
    period_ns = int(round(period * 1e9))
    for k in range(int(round(duration / period))):
        seen[k % (lag + 1)] = (xp, yp, th, xe, ye)
        oxp, oyp, oth, oxe, oye = seen[(k + 1) % (lag + 1)]  # taken lag periods ago
        if noise > 0.0:
            oxe += rng.gauss(0.0, noise)
            oye += rng.gauss(0.0, noise)
        est.update(oxe, oye, k * period_ns)
        cmd = (0.0, 0.0)
        if est.n >= 2:
            pol.step(oxp, oyp, oth, oxe, oye, est.vx, est.vy, k * period_ns)
            cmd = (pol.left * r, pol.right * r)
        speed, heading = game.evader_control(th, math.atan2(yp - ye, xp - xe))
        if turn_every > 0.0 and int(k * period / turn_every) % 2:
            heading += math.pi  # K + pi: as good for the ideal game (g is even in u2 - pi), the worst for late wheels
        ul, ur = _wheel_substeps(w, cmd, n_sub, h, decay, dmax)
        v, om = 0.5 * (ul + ur), (ur - ul) / (2.0 * b)
        mid = th + 0.5 * om * period  # midpoint heading: second order, like the plant's arcs
        xp += v * math.cos(mid) * period
        yp += v * math.sin(mid) * period
        th += om * period
        xe += speed * math.cos(heading) * period
        ye += speed * math.sin(heading) * period
        dev = abs(math.hypot(xp - xe, yp - ye) - L) / L
        if dev > worst:
            worst, when = dev, (k + 1) * period
            if worst > stop_at:
                break
    return worst, when
