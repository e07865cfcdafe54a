"""Chapter 3 keeps the band game's turn reserve only where the start is won (issue 21 item 4).

Slow wheels lose a won start by standing still across the rod; the reserve turns them back onto it. From
a start the evader wins (fig3.9, fig3.11) the reserve would hold what the thesis says is lost, so there
the thesis's law plays, and loses.
"""
import math

import numpy as np
import pytest

from ddr_pursuit.controller.params import TrackParams
from ddr_pursuit.controller.policies import TrackPolicy
from ddr_pursuit.controller.track import START_WINDOW, TURN_RESERVE, TrackingGame
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.plant import PlantConfig

MS = 10_000_000  # one 100 Hz period [ns]
#: evader at the origin, pursuer on the rod at L = 1 (phi = pi) heading 1.2 rad, the rod turning faster
#: than the wheels can follow at the hold speed (tests/test_track_real_wheels.py)
HARD = (-1.0, 0.0, 1.2, 0.0, 0.0, 0.9, 0.8)


def _policy(ve):
    p = TrackParams(1.0, ve, 1.0, 1.0)
    return TrackPolicy(TrackingGame(p), p)


def _start(pol, th, n, t0=0):
    """``n`` steps at the rod's start (evader at rest at the origin, pursuer at (-1, 0) heading ``th``)."""
    for k in range(n):
        pol.step(-1.0, 0.0, th, 0.0, 0.0, 0.0, 0.0, t0 + k * MS)
    return t0 + n * MS


def _speed(pol, t):
    pol.step(*HARD, t)
    return 0.5 * (pol.left + pol.right) * pol.r  # u3 [m/s]


WINDOW_STEPS = int(round(START_WINDOW * 1e9 / MS)) + 1


def test_a_won_start_keeps_the_reserve_a_lost_start_does_not():
    won, lost = _policy(0.41), _policy(0.9)  # aligned (theta = phi = pi): M = Ve sqrt(2) - Vp
    assert won._M(math.pi, math.pi) < 0.0 < lost._M(math.pi, math.pi)
    t = _start(won, math.pi, WINDOW_STEPS)
    assert abs(_speed(won, t)) == pytest.approx(1.0 - TURN_RESERVE)  # the rest of the bound turns
    t = _start(lost, math.pi, WINDOW_STEPS)
    assert abs(_speed(lost, t)) == pytest.approx(1.0)  # the thesis's law: full speed, no turn left


def test_the_start_is_the_mean_over_its_window_then_kept_until_a_reset():
    pol = _policy(0.41)
    # one step where the evader wins (delta = 90 deg: M = Ve g > 0), then a won window: the mean decides, on
    pol.step(-1.0, 0.0, 0.5 * math.pi, 0.0, 0.0, 0.0, 0.0, 0)
    assert pol._reserve == 0.0
    t = _start(pol, math.pi, WINDOW_STEPS, MS)
    assert pol._reserve == TURN_RESERVE
    # after the window a lost state no longer changes it
    for k in range(20):
        pol.step(-1.0, 0.0, 0.5 * math.pi, 0.0, 0.0, 0.0, 0.0, t + k * MS)
    assert pol._reserve == TURN_RESERVE
    pol.reset()  # a new start: decided again, here lost
    _start(pol, 0.5 * math.pi, WINDOW_STEPS)
    assert pol._reserve == 0.0


def test_a_game_without_M_never_keeps_the_reserve():
    class Rod:  # the rod only: L, vp, b, align_gain (no M)
        L, vp, b, align_gain = 1.0, 1.0, 1.0, 5.0
    p = TrackParams(1.0, 0.41, 1.0, 1.0)
    pol = TrackPolicy(Rod(), p)
    t = _start(pol, math.pi, WINDOW_STEPS)
    assert abs(_speed(pol, t)) == pytest.approx(1.0) and pol.code == 0


def _dev(name, accel=0.0, duration=60.0):
    sc = scenarios.get(name).with_(track_tol=1e6, duration=duration)
    p = sc.params
    r = runner.run(sc, plant_config=PlantConfig.ideal(p.vp_max, p.b, p.r, accel_max=accel))
    return float((np.abs(r.col("d") - p.L) / p.L).max())


def test_fig3_10_on_slow_wheels_told_nothing_holds_the_tolerance():
    assert _dev("fig3.10", 10.0) < 0.1  # measured 0.055 L over 60 s (0.43 L without the reserve)


@pytest.mark.parametrize("name", ["fig3.9", "fig3.11"])
def test_where_the_evader_wins_the_ideal_game_stays_lost(name):
    r = runner.run(scenarios.get(name))
    assert r.outcome == "lost"  # measured at 2.97 s and 0.62 s, as without the reserve
    assert _dev(name, duration=20.0) > 0.3  # measured 0.72 L and 0.37 L: the reserve did not hold it


def test_the_checks_reason_says_when_the_start_loses_even_the_ideal_game():
    from ddr_pursuit.controller.track import real_wheel_refusal
    sc = scenarios.get("fig3.11")
    xp, yp, th = sc.pursuer_pose
    why = real_wheel_refusal(TrackingGame(sc.params), th, math.atan2(yp - sc.evader_xy[1], xp - sc.evader_xy[0]),
                             tau=0.05)
    assert "loses even the ideal game (the evader wins, Theorem 3.8: a speed margin of -2.9 %)" in why, why
    assert "wins the ideal game" not in why
