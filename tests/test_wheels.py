"""controller.wheels: mapping, saturation, rotate in place, zero input, NaN -> zero."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.wheels import (
    BACKWARD,
    CCW,
    CONTROL_NAMES,
    CONTROL_SIGNS,
    CW,
    FORWARD,
    STOP,
    rims_to_unicycle,
    rims_to_wheel_rates,
    saturate_rims,
    unicycle_to_rims,
    wheel_rates_to_rims,
)


def test_zero_input_gives_zero_rims():
    assert unicycle_to_rims(0.0, 0.0, 0.3) == (0.0, 0.0)
    assert saturate_rims(0.0, 0.0, 1.0) == (0.0, 0.0)


def test_rotate_in_place_has_opposite_rims_and_no_translation():
    left, right = unicycle_to_rims(0.0, 2.0, 0.5)  # ccw at 2 rad/s
    assert (left, right) == (-1.0, 1.0)
    assert rims_to_unicycle(left, right, 0.5) == (0.0, 2.0)


def test_straight_line_has_equal_rims():
    assert unicycle_to_rims(0.7, 0.0, 0.5) == (0.7, 0.7)


@pytest.mark.parametrize("u1,u2,expect", [
    (2.0, 1.0, (1.0, 0.5)), (-3.0, 1.5, (-1.0, 0.5)), (0.5, -4.0, (0.125, -1.0)), (0.3, 0.9, (0.3, 0.9)),
])
def test_saturation_scales_both_rims_by_one_factor_keeping_curvature(u1, u2, expect):
    out = saturate_rims(u1, u2, 1.0)
    assert out == pytest.approx(expect)
    v0, w0 = rims_to_unicycle(u1, u2, 1.0)
    v1, w1 = rims_to_unicycle(*out, 1.0)
    assert v0 * w1 == pytest.approx(v1 * w0)  # same path curvature


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rim_gives_zero_command(bad):
    assert saturate_rims(bad, 0.5, 1.0) == (0.0, 0.0)
    assert saturate_rims(0.5, bad, 1.0) == (0.0, 0.0)


def test_control_codes_match_lemma_6_3_directions():
    assert CONTROL_NAMES[FORWARD] == "forward" and CONTROL_NAMES[STOP] == "stop"
    assert rims_to_unicycle(*CONTROL_SIGNS[FORWARD], 1.0) == (1.0, 0.0)
    assert rims_to_unicycle(*CONTROL_SIGNS[BACKWARD], 1.0) == (-1.0, 0.0)
    assert rims_to_unicycle(*CONTROL_SIGNS[CW], 1.0)[1] < 0.0
    assert rims_to_unicycle(*CONTROL_SIGNS[CCW], 1.0)[1] > 0.0
    assert CONTROL_SIGNS[STOP] == (0.0, 0.0)


def test_wheel_rate_conversion_round_trip():
    assert rims_to_wheel_rates(0.5, -0.2, 0.1) == pytest.approx((5.0, -2.0))
    assert wheel_rates_to_rims(5.0, -2.0, 0.1) == pytest.approx((0.5, -0.2))


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True),
       st.floats(1e-3, 1e3))
def test_saturated_rims_always_finite_and_bounded(u1, u2, umax):
    a, b = saturate_rims(u1, u2, umax)
    assert math.isfinite(a) and math.isfinite(b)
    assert abs(a) <= umax * (1 + 1e-12) and abs(b) <= umax * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(1e-2, 10.0))
def test_unicycle_rims_round_trip(v, w, b):
    back = rims_to_unicycle(*unicycle_to_rims(v, w, b), b)
    assert back[0] == pytest.approx(v, abs=1e-9 * (1 + abs(w) * b)) and back[1] == pytest.approx(w, rel=1e-9, abs=1e-9 * (1 + abs(v) / b))
