"""Both players' play in the escape region (the barrier splits the space) and the US layer.

Closed-loop runs use tools/best_response.simulate (exact pursuer flow per step) with the
library's loop pursuer (CapturePolicy) and the library's evader (CaptureGame.evader_heading).
"""
import math

import numpy as np
import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.capture.layer import (
    BAND_MAX,
    GAIN_PERIODS,
    LAYER_PERIODS,
    OFFSET_PERIODS,
    singular_turn,
    us_band_for,
)
from ddr_pursuit.controller.capture.quadrant1 import escape_heading
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from tools import best_response as br


def _play(p, x0, y0, dt, evader=None, t_max=40.0, source="exact"):
    g = CaptureGame(p)
    ev = evader if evader is not None else br.library_evader(p, g, period=dt)
    return br.simulate(p, x0, y0, br.library_pursuer(p, dt, g, source=source), ev, h=dt, t_max=t_max)


@pytest.mark.parametrize("dt", [0.005, 0.02])
def test_optimal_evader_escapes_at_ve_0_787_from_0_3(dt):
    p = CaptureParams(1.0, 0.787, 1.0, 1.0)
    assert CaptureGame(p).classify(0.0, 3.0).region == "escape"
    play = _play(p, 0.0, 3.0, dt)
    assert play.time == math.inf
    # the pursuer holds it at the distance where the singular closing speed vanishes, y* > y_c
    y_star = p.b * p.rho_v / math.sqrt(1.0 - p.rho_v ** 2)
    assert play.final_r == pytest.approx(y_star, abs=2e-3) and y_star > p.y_c


def test_optimal_evader_is_caught_at_ve_0_5_from_0_3():
    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    play = _play(p, 0.0, 3.0, 0.02)
    assert play.time == pytest.approx(CaptureGame(p).value(0.0, 3.0), rel=0.01)


def test_the_former_radial_escape_is_caught_by_the_library_pursuer():
    """The heading the game used to return in the escape region (radially away) loses."""
    p = CaptureParams(1.0, 0.787, 1.0, 1.0)
    play = _play(p, 0.0, 3.0, 0.01, evader=lambda t, x, y, th: math.atan2(x, y) - th)
    assert play.time < 20.0


@pytest.mark.parametrize("ve, b", [(0.787, 1.0), (0.8, 1.0), (0.9, 1.0), (0.95, 0.5)])
def test_barrier_keeping_heading_makes_the_capture_set_boundary_semipermeable(ve, b):
    """On the front edge of the capture set (the tangent from (0, y_c) to the circle) no pursuer
    control of the wheel box decreases the margin against the escape heading."""
    p = CaptureParams(1.0, ve, b, 1.0)
    g = CaptureGame(p)
    assert g.barrier_splits_space
    uu = np.linspace(-p.vp_max, p.vp_max, 41)
    u1, u2 = np.meshgrid(uu, uu)
    v, w = 0.5 * (u1 + u2), (u2 - u1) / (2 * p.b)
    n = (math.sin(p.S), math.cos(p.S))
    for f in np.linspace(0.0, 1.0, 11):  # from the BUP to the apex (0, y_c)
        x, y = (1 - f) * p.l * n[0], (1 - f) * p.l * n[1] + f * p.y_c
        assert n[0] * x + n[1] * y == pytest.approx(p.l)  # on the tangent
        a = escape_heading(p, math.atan2(x, y))
        mdot = n[0] * (w * y + p.ve_max * math.sin(a)) + n[1] * (-w * x - v + p.ve_max * math.cos(a))
        assert mdot.min() >= -1e-12
        # the classifier: capture just inside, escape just outside
        assert g.classify(x - 1e-3 * n[0], y - 1e-3 * n[1]).region in ("I", "captured")
        assert g.classify(x + 1e-3 * n[0], y + 1e-3 * n[1]).region == "escape"


def test_below_the_threshold_the_same_heading_is_not_enough():
    """Can fail: without a splitting barrier the apex is crossed (the margin decreases)."""
    p = CaptureParams(1.0, 0.75, 1.0, 1.0)
    a = escape_heading(p, 0.0)
    n = (math.sin(p.S), math.cos(p.S))
    apex = (0.0, p.l / math.cos(p.S))
    # pursuer rotating at full rate: w = -Vp/b
    mdot = n[0] * (-p.vp_max / p.b * apex[1] + p.ve_max * math.sin(a)) + n[1] * p.ve_max * math.cos(a)
    assert mdot < 0.0


def test_us_band_grows_with_the_loop_period_and_is_validated():
    p = CaptureParams(1.0, 0.9, 0.5, 1.0)
    assert us_band_for(p, 0.01) == pytest.approx(LAYER_PERIODS * 0.01 / 0.5)
    assert us_band_for(p, 0.002) == pytest.approx(us_band_for(p, 0.01) / 5)
    assert us_band_for(p, 10.0) == BAND_MAX
    for bad in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ParameterError):
            us_band_for(p, bad)


def test_singular_turn_feeds_the_evader_forward_and_clamps():
    # the evader pushes right at 0.3 m/s at y = 2: the hold turns at -0.15 rad/s, plus the pull
    # towards the set point OFFSET_PERIODS dt 0.3 m on the evader's side (the axis is crossed never)
    x_set = OFFSET_PERIODS * 0.01 * 0.3
    assert 0.0 < x_set < 1e-4
    assert singular_turn(2.0, 0.0, 2.0, 0.3, 0.01) == pytest.approx(-(0.3 - x_set / (GAIN_PERIODS * 0.01)) / 2.0)
    assert singular_turn(2.0, x_set, 2.0, 0.3, 0.01) == pytest.approx(-0.15)  # at the set point: the pure hold
    assert singular_turn(2.0, 0.0, 2.0, math.nan, 0.01) == 0.0  # unknown velocity: feedback only
    assert singular_turn(2.0, 0.01, 2.0, 0.0, 0.01) == pytest.approx(-0.01 / (GAIN_PERIODS * 0.01) / 2.0)
    assert singular_turn(2.0, 0.0, 2.0, 50.0, 0.01) == -2.0
    # behind: mirrored (the set point is still on the side the evader moves x to)
    assert singular_turn(2.0, 0.0, -2.0, 0.3, 0.01) == pytest.approx((0.3 - x_set / (GAIN_PERIODS * 0.01)) / 2.0)


def _capture_everywhere(ve: float, b: float) -> bool:
    return not CaptureGame(CaptureParams(1.0, ve, b, 1.0)).barrier_splits_space


# sets where the barrier splits the space have no value beyond it (test_optimal_evader_escapes...)
_SETS = [(ve, b) for ve in (0.5, 0.7, 0.9, 0.95) for b in (0.25, 0.5, 1.0) if _capture_everywhere(ve, b)]


@pytest.mark.parametrize("ve, b", _SETS)
@pytest.mark.parametrize("dt", [0.02, 0.005])
def test_self_play_within_one_percent_of_the_value_across_ratios(ve, b, dt):
    p = CaptureParams(1.0, ve, b, 1.0)
    g = CaptureGame(p)
    for x0, y0 in ((0.0, p.y_c + 0.3), (0.25, p.y_c + 0.3), (0.3, -(p.y_c + 0.3))):
        v = g.value(x0, y0)
        play = br.simulate(p, x0, y0, br.library_pursuer(p, dt, g), br.library_evader(p, g, period=dt), h=dt,
                           t_max=2.0 * v + 5.0)
        assert play.time == pytest.approx(v, rel=0.01), (x0, y0)


def test_without_the_singular_layer_the_chattering_costs_more_than_one_percent():
    """Can fail: the FORWARD / rotate approximation at 100 Hz, Ve = 0.9 (the issue's +15 %)."""
    p = CaptureParams(1.0, 0.9, 0.5, 1.0)
    g = CaptureGame(p)
    play = br.simulate(p, 0.0, 1.45, br.library_pursuer(p, 0.01, g, singular_layer=False),
                       br.library_evader(p, g, period=0.01), h=0.01, t_max=60.0)
    assert play.time > 1.05 * g.value(0.0, 1.45)
