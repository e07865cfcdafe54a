"""Chapter 3 from a start the evader wins stays lost, and the real-wheel check says so (issue 21 item 4).

(The band game's turn reserve in chapter 3, kept where the start is won, was measured and taken back:
over the MAVLink loop's one-tick round trip it lost fig3.8 at 0.3 s instead of 1.25 s; docs/benchmarks.md.)
"""
import math

import pytest

from ddr_pursuit.controller.track import TrackingGame
from ddr_pursuit.controller.track_check import real_wheel_refusal
from ddr_pursuit.sim import runner, scenarios


@pytest.mark.parametrize("name", ["fig3.9", "fig3.11"])
def test_where_the_evader_wins_the_ideal_game_stays_lost(name):
    assert runner.run(scenarios.get(name)).outcome == "lost"  # the thesis: the evader wins


def test_the_checks_reason_says_when_the_start_loses_even_the_ideal_game():
    sc = scenarios.get("fig3.11")
    xp, yp, th = sc.pursuer_pose
    why = real_wheel_refusal(TrackingGame(sc.params), th, math.atan2(yp - sc.evader_xy[1], xp - sc.evader_xy[0]),
                             tau=0.05)
    assert "loses even the ideal game (the evader wins, Theorem 3.8: a speed margin of -2.9 %)" in why, why
    assert "wins the ideal game" not in why
