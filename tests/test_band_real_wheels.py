"""Chapter 4 on real wheels (issue 21): the band game keeps part of the wheel bound for turning onto the
rod, so an evader faster than assumed on late, slow wheels no longer holds the robot off the rod."""
import math

import pytest

from ddr_pursuit.controller.band import ALIGN, BandStrategy
from ddr_pursuit.controller.params import BandParams
from ddr_pursuit.controller.track import TURN_RESERVE, tracking_unicycle
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.plant import PlantConfig
from ddr_pursuit.sim.sensing import Sensing


def test_the_align_phase_turns_where_the_hold_alone_cannot_follow_the_rod():
    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.0, 2.0), L_goal=1.25, eps=0.2)
    th, phi, L = math.radians(40.0), 0.0, 2.0  # fig4.2's start: 40 deg off the rod, evader at the origin
    vx, vy = -0.55, 0.3  # fleeing faster than the game assumes, with a sideways part that turns the rod
    hold = vx / math.cos(th)  # (3.23) [m/s]
    rod_rate = abs((hold * math.sin(th) - vy) / L)  # [rad/s]
    assert rod_rate * 1.0 > 1.0 - abs(hold)  # b |phi_dot| beyond what the hold leaves: the rod runs away
    # the chapter-3 law holds the distance and turns with what is left: slower than the rod
    u3, u4 = tracking_unicycle(th, phi, vx, vy, L, 1.0, 1.0, s.align_gain, L, s.dist_gain)
    assert u3 == pytest.approx(hold) and abs(u4) == pytest.approx(1.0 - abs(hold))
    # the band game's align phase keeps the reserve for turning: faster than the rod, onto it
    u1, u2 = s.step(L, th, phi, vx, vy, 0.01)
    assert s.phase == ALIGN
    assert abs(u2 - u1) / 2.0 == pytest.approx(TURN_RESERVE) and TURN_RESERVE > rod_rate
    assert abs(u1 + u2) / 2.0 == pytest.approx(1.0 - TURN_RESERVE)


def test_fig4_2_with_every_imperfection_and_a_faster_evader_is_tracked():
    sc = scenarios.get("fig4.2")
    p = sc.params
    r = runner.run(sc, dt=0.01, plant_config=PlantConfig.ideal(p.vp_max, p.b, p.r, tau=0.05, accel_max=4.0),
                   sensing=Sensing(0.05, 0.05, 0.01, seed=3), ve_true=1.2 * p.ve_max)
    assert r.outcome == "tracked"  # measured d = 1.38 m at 20 s (lost at 12.3 m before)
    assert abs(r.col("d")[-1] - sc.goal_L) <= sc.eps
