"""Property tests (hypothesis) for the chapter-3 classifiers and the tracking command."""
from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.params import TrackParams
from ddr_pursuit.controller.track import TrackingGame, align_error, g_max, g_value, optimal_heading, s_sign

angle = st.floats(-10.0, 10.0, allow_nan=False)
anyfloat = st.floats(allow_nan=True, allow_infinity=True)
speed = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def games(draw):
    vp = draw(st.floats(0.1, 5.0))
    ve = vp * draw(st.floats(0.01, 0.99))
    b = draw(st.floats(0.05, 2.0))
    L = b * draw(st.floats(1.0, 20.0))
    return TrackingGame(TrackParams(vp, ve, b, L))


@settings(max_examples=200, deadline=None)
@given(games(), angle, angle)
def test_pursuer_wins_iff_M_nonpositive_iff_ratio_below_critical(g, theta, phi):
    m = g.M(theta, phi)
    assert math.isfinite(m)
    assert g.pursuer_wins(theta, phi) == (m <= 0.0)
    rc = g.critical_ratio(theta, phi)
    assert 0.0 <= rc <= g.best_ratio() + 1e-12
    if abs(g.rho - rc) > 1e-9:  # away from the manifold the two tests agree
        assert g.pursuer_wins(theta, phi) == (g.rho < rc)


@settings(max_examples=200, deadline=None)
@given(games(), angle, angle)
def test_M_grows_as_the_wheels_turn_away_from_the_rod(g, theta, phi):
    # the monotonicity behind Theorem 3.8: M depends on |align_error| only and increases with it
    e = abs(align_error(theta - phi))
    e2 = min(math.pi / 2, e + 0.05)
    assert g.M(phi + e2, phi) >= g.M(phi + e, phi) - 1e-12
    assert abs(g.M(theta, phi) - g.M(phi + e, phi)) < 1e-9


@settings(max_examples=200, deadline=None)
@given(games(), angle, angle, anyfloat, anyfloat)
def test_wheel_speeds_always_finite_and_within_vp_max(g, theta, phi, vx, vy):
    left, right = g.wheel_speeds(theta, phi, vx, vy)
    assert math.isfinite(left) and math.isfinite(right)
    assert abs(left) <= g.vp * (1 + 1e-12) and abs(right) <= g.vp * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(games(), anyfloat, anyfloat, anyfloat, anyfloat)
def test_any_input_gives_finite_commands_never_an_exception(g, theta, phi, vx, vy):
    for out in (g.wheel_speeds(theta, phi, vx, vy), g.pursuer_control(theta, phi, vx, vy),
                g.evader_control(theta, phi)):
        assert all(math.isfinite(x) for x in out)


@settings(max_examples=200, deadline=None)
@given(games(), angle, angle, st.floats(0.0, 2 * math.pi))
def test_K_beats_every_other_heading_and_speed_in_g(g, theta, phi, u2):
    K = optimal_heading(theta, phi, g.gamma)
    assert g_value(theta, phi, u2, g.gamma) <= g_value(theta, phi, K, g.gamma) + 1e-12
    assert abs(g_value(theta, phi, K, g.gamma) - g_max(theta - phi, g.gamma)) < 1e-9


@settings(max_examples=200, deadline=None)
@given(games(), angle, angle, st.floats(0.0, 1.0), st.floats(-math.pi, math.pi))
def test_when_the_pursuer_wins_no_evader_turns_the_rod_faster_than_its_budget(g, theta, phi, k, u2):
    # Lemma 3.1 / Remark 3.10: M <= 0 means |phi_dot| <= max|theta_dot| for every evader control
    if not g.pursuer_wins(theta, phi) or abs(math.cos(theta - phi)) < 1e-6:
        return
    u1 = k * g.ve
    vx, vy = u1 * math.cos(u2), u1 * math.sin(u2)
    u3, u4 = g.pursuer_control(theta, phi, vx, vy)
    assert abs(u3) <= g.vp + 1e-12
    c = math.cos(theta - phi)
    assert abs(u3 - u1 * math.cos(u2 - phi) / c) < 1e-9  # distance kept exactly (3.23)
    pd = u1 * math.sin(theta - u2) / (g.L * c)
    budget = (g.vp - abs(u3)) / g.b
    assert abs(pd) <= budget + 1e-9
    # the heading never turns further from the rod: d|err|/dt <= 0
    err = align_error(theta - phi)
    assert (u4 - pd) * err <= 1e-9


@settings(max_examples=100, deadline=None)
@given(angle, angle)
def test_s_sign_turns_the_wheels_towards_the_rod(theta, phi):
    s = s_sign(theta, phi)
    err = align_error(theta - phi)
    if abs(abs(err) - math.pi / 2) > 1e-6 and abs(err) > 1e-6:
        assert s == -math.copysign(1.0, err)


def test_angles_whose_difference_overflows_still_give_a_heading():
    # found by the property test above: theta - phi = inf for two finite angles
    from ddr_pursuit.controller.track import optimal_heading

    h = optimal_heading(1.7976931348623157e308, -9.9792015476736e291, 1.0)
    assert math.isfinite(h) and -math.pi < h <= math.pi
