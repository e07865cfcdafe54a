"""Chapter-3 tracking degrades to holding a band on imperfect wheels instead of losing the evader."""
import math
from functools import partialmethod

import numpy as np
import pytest

from ddr_pursuit.controller import policies
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.track import band_hold_unicycle
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.plant import PlantConfig


def _dev(accel=0.0, tau=0.0, name="fig3.8"):
    sc = scenarios.get(name).with_(track_tol=1e6)  # never "lost": measure how far the distance goes
    p = sc.params
    r = runner.run(sc, plant_config=PlantConfig.ideal(p.vp_max, p.b, p.r, tau=tau, accel_max=accel))
    return np.abs(r.col("d") - p.L) / p.L


@pytest.mark.parametrize("accel, tau", [(4.0, 0.0), (0.0, 0.05)])
def test_imperfect_wheels_hold_the_thin_margin_within_the_tolerance(accel, tau):
    # fig3.8 wins by 3 %: the drift correction no longer takes the turn the margin needs (issue 21)
    dev = _dev(accel, tau)
    assert dev.max() < 0.1  # measured 0.051 / 0.022 L (0.74 / 0.71 L when the correction came first)
    assert dev[-200:].max() < 0.02  # the last 2 s at L


def test_slow_wheels_on_a_thinner_margin_hold_a_band_and_come_back_to_L():
    dev = _dev(4.0, name="fig3.10")  # 2 % margin, L = 0.5 m
    assert 0.1 < dev.max() < 1.0  # measured 0.48 L at the worst, then back
    assert dev[-200:].max() < 0.02


def test_without_the_fallback_the_same_run_loses_the_evader(monkeypatch):
    monkeypatch.setattr(policies.TrackPolicy, "__init__", partialmethod(policies.TrackPolicy.__init__, band=0.0))
    assert _dev(4.0, name="fig3.10")[-1] > 3.0  # measured 19 L: the robot stood still across the rod


def test_ideal_robot_never_leaves_the_thesis_law():
    assert _dev().max() < 0.01  # the band (0.1 L) is never reached: the exact law throughout


def test_band_hold_turns_first_then_closes_along_the_rod():
    # heading across the rod (delta = 90 deg): turn in place, no speed
    u3, u4 = band_hold_unicycle(math.pi / 2, 0.0, 0.0, 0.0, 2.0, 1.0, 1.0, 5.0, 1.0, 0.1)
    assert u3 == 0.0 and abs(u4) == pytest.approx(1.0)
    # on the rod, heading away from the evader (delta = 0), too far: drive backwards towards it
    u3, u4 = band_hold_unicycle(0.0, 0.0, 0.0, 0.0, 2.0, 1.0, 1.0, 5.0, 1.0, 0.1)
    assert u3 == pytest.approx(-1.0) and u4 == 0.0
    # too close: open the distance
    u3, _ = band_hold_unicycle(0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 5.0, 1.0, 0.1)
    assert u3 > 0.0
    # never beyond the wheel bound (3.28), non-finite input stops
    for th in np.linspace(-3, 3, 25):
        u3, u4 = band_hold_unicycle(th, 0.3, 0.4, -0.2, 3.0, 1.0, 0.5, 5.0, 1.0, 0.1)
        assert abs(u3) + abs(u4) * 0.5 <= 1.0 + 1e-12
    assert band_hold_unicycle(math.nan, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 5.0, 1.0, 0.1) == (0.0, 0.0)


@pytest.mark.parametrize("band", [-0.1, 1.5, math.nan])
def test_bad_band_is_a_parameter_error(band):
    from ddr_pursuit.controller.params import TrackParams
    from ddr_pursuit.controller.track import TrackingGame
    p = TrackParams(1.0, 0.41, 1.0, 1.0)
    with pytest.raises(ParameterError, match="band"):
        policies.TrackPolicy(TrackingGame(p), p, band=band)
