"""Closed-loop play in the reduced space (tools.hji.play)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ddr_pursuit.controller.params import CaptureParams
from tools.hji.motions import ddr_motions
from tools.hji.play import NumericEvader, NumericPursuer, play
from tools.hji.refine import solve_capture

KW = dict(vp=1.0, ve=0.5, b=1.0, l=1.0)


def test_straight_chase_on_the_axis_takes_distance_over_speed_difference():
    t, path = play(lambda x, y: (1.0, 1.0), lambda x, y: 0.0, 0.0, 3.0, **KW)
    assert t == pytest.approx((3.0 - 1.0) / (1.0 - 0.5), abs=0.01)
    assert np.allclose(path[:, 0], 0.0)


def test_rotation_in_place_keeps_the_distance():
    t, path = play(lambda x, y: (1.0, -1.0), lambda x, y: 0.0, 2.0, 0.0, vp=1.0, ve=0.0, b=1.0, l=1.0,
                   t_max=3.0)
    assert math.isinf(t)
    assert np.allclose(np.hypot(path[:, 0], path[:, 1]), 2.0, atol=1e-9)
    # Turning clockwise, towards the evader on its right, brings the evader towards the heading (+y).
    assert path[10, 1] > 0.0


def test_rims_are_clipped_and_leaving_the_domain_is_nan():
    t, _ = play(lambda x, y: (-50.0, -50.0), lambda x, y: 0.0, 0.0, 1.5, **KW, r_max=3.0)
    assert math.isnan(t)  # backward at (clipped) full speed: the evader recedes ahead


@pytest.fixture(scope="module")
def coarse():
    return solve_capture(CaptureParams(1.0, 0.5, 1.0, 1.0), h=0.1, R=5.0)


def test_numerical_pursuer_captures_a_fleeing_evader_in_the_thesis_time(coarse):
    mo, wh = ddr_motions(1.0, 1.0)
    t, _ = play(NumericPursuer(coarse, mo, wh, 0.5), lambda x, y: math.atan2(x, y), 0.0, 3.0, **KW,
                period=0.02)
    assert t == pytest.approx(4.0, abs=0.1)


def test_numerical_evader_outlasts_the_straight_runner_against_the_same_pursuer(coarse):
    mo, wh = ddr_motions(1.0, 1.0)
    pursuer = NumericPursuer(coarse, mo, wh, 0.5)
    t_run, _ = play(pursuer, lambda x, y: math.atan2(x, y), 1.5, 1.5, **KW, period=0.02)
    t_opt, _ = play(pursuer, NumericEvader(coarse, mo, 0.5), 1.5, 1.5, **KW, period=0.02)
    assert t_opt >= t_run - 0.05
