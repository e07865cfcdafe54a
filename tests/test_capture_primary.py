"""Chapter 6 closed forms checked against the retro-time ODEs (6.19, 6.27) with the
bang-bang controls of 6.12-6.13 integrated numerically (RK4)."""
import math

import pytest

from ddr_pursuit.controller.capture.algorithm1 import algorithm1_region, r_barrier, ts_quartic
from ddr_pursuit.controller.capture.arcs import (
    arc_point,
    tributary_point,
    us_closing_speed,
    us_gradient_angle,
    us_value,
)
from ddr_pursuit.controller.capture.primary import (
    barrier_end,
    barrier_splits,
    lambda_up,
    primary_inverse,
    primary_point,
    switch_time,
    ts_point,
    usable_backward,
    usable_forward,
)
from ddr_pursuit.controller.capture.quadrant1 import in_region1
from ddr_pursuit.controller.params import CaptureParams

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
P2 = CaptureParams(1.3, 0.4, 0.6, 1.1)  # b != l, Vp != 1 catches factor slips


def retro_rhs(p, st, controls=None):
    """Retro-time state+adjoint ODE (6.27 + 6.19), controls from the switching functions 6.12."""
    x, y, vx, vy = st
    b = p.b
    A = -y * vx / b + x * vy / b - vy
    B = y * vx / b - x * vy / b - vy
    u1 = -math.copysign(p.vp_max, A) if controls is None else controls[0]
    u2 = -math.copysign(p.vp_max, B) if controls is None else controls[1]
    w = (u2 - u1) / (2 * b)
    v = (u1 + u2) / 2
    rho = math.hypot(vx, vy)
    sv, cv = vx / rho, vy / rho  # evader 6.13
    return (-w * y - p.ve_max * sv, w * x + v - p.ve_max * cv, -w * vy, w * vx), (u1, u2), B


def rk4(p, st, h, controls):
    k1, _, _ = retro_rhs(p, st, controls)
    k2, _, _ = retro_rhs(p, [s + h / 2 * k for s, k in zip(st, k1)], controls)
    k3, _, _ = retro_rhs(p, [s + h / 2 * k for s, k in zip(st, k2)], controls)
    k4, _, _ = retro_rhs(p, [s + h * k for s, k in zip(st, k3)], controls)
    return [s + h / 6 * (a + 2 * b_ + 2 * c + d) for s, a, b_, c, d in zip(st, k1, k2, k3, k4)]


def integrate_from_up(p, s, tau_end, h=1e-4):
    """Retro-integrate from the UP point at angle s; return states and the first switch time."""
    lam = lambda_up(p, s)
    st = [p.l * math.sin(s), p.l * math.cos(s), lam * math.sin(s), lam * math.cos(s)]
    _, ctl0, _ = retro_rhs(p, st)
    n = max(1, math.ceil(tau_end / h))
    h = tau_end / n
    switch = None
    for k in range(n):
        _, ctl, _ = retro_rhs(p, st)
        if ctl != ctl0 and switch is None:
            switch = k * h
        st = rk4(p, st, h, ctl)  # controls frozen over a step (bang-bang)
    return st, ctl0, switch


# --- Lemma 6.1: usable part ------------------------------------------------------------
@pytest.mark.parametrize("p", [P, P2])
def test_usable_part_is_where_forward_or_backward_translation_closes_in(p):
    for k in range(720):
        s = 2 * math.pi * k / 720
        # radial speed of the evader relative to the DDR at capture: Ve - (+-Vp) cos s
        fwd = p.ve_max - p.vp_max * math.cos(s) < 0
        bwd = p.ve_max + p.vp_max * math.cos(s) < 0
        assert usable_forward(p, s) == fwd
        assert usable_backward(p, s) == bwd
    assert math.isclose(math.cos(p.S), p.rho_v)


# --- Lemma 6.16, 6.21 ------------------------------------------------------------------
@pytest.mark.parametrize("p", [P, P2])
def test_lines_reaching_y_axis_arrive_at_y_c(p):
    assert math.isclose(p.y_c, p.l / p.rho_v)
    for s in (0.05, 0.2, p.s_c * 0.999):
        x, y = primary_point(p, s, p.l / p.ve_max)
        assert abs(x) < 1e-12 and math.isclose(y, p.y_c)


@pytest.mark.parametrize("p", [P, P2])
def test_s_c_is_last_line_reaching_y_axis(p):
    assert math.isclose(p.s_c, math.atan(p.rho_v * p.rho_d))
    assert math.isclose(switch_time(p, p.s_c), p.l / p.ve_max)  # tau_s(s_c) = tau_c
    assert switch_time(p, p.s_c * 0.99) > p.l / p.ve_max > switch_time(p, p.s_c * 1.01)


# --- 6.26, 6.30: primary solution and switch time vs the ODE -----------------------------
@pytest.mark.parametrize("p", [P, P2])
@pytest.mark.parametrize("frac", [0.3, 0.6, 0.95])
def test_switch_time_is_b_over_vp_cot_s_not_tan_s(p, frac):
    s = p.s_c + frac * (p.S - p.s_c)
    tau_s = switch_time(p, s)
    st, ctl0, switch = integrate_from_up(p, s, tau_s * 1.2 + 0.01)
    assert ctl0 == (p.vp_max, p.vp_max)  # forward translation at capture
    assert switch == pytest.approx(tau_s, abs=2e-4)
    assert tau_s == pytest.approx(p.b / p.vp_max / math.tan(s))
    assert abs(p.b / p.vp_max * math.tan(s) - tau_s) > 0.05  # the printed "tan s" is wrong


@pytest.mark.parametrize("p", [P, P2])
def test_primary_solution_matches_ode_and_inverts(p):
    s = 0.5 * (p.s_c + p.S)
    tau = 0.8 * switch_time(p, s)
    st, _, _ = integrate_from_up(p, s, tau)
    x, y = primary_point(p, s, tau)
    assert st[0] == pytest.approx(x, abs=1e-7) and st[1] == pytest.approx(y, abs=1e-7)
    s2, tau2 = primary_inverse(p, x, y)
    assert s2 == pytest.approx(s) and tau2 == pytest.approx(tau)


# --- 6.43: rotation arcs after the switch ------------------------------------------------
@pytest.mark.parametrize("p", [P, P2])
def test_rotation_arc_matches_ode(p):
    s = 0.4 * p.s_c + 0.6 * p.S
    tau_s = switch_time(p, s)
    lam = lambda_up(p, s)
    x0, y0 = ts_point(p, s)
    st = [x0, y0, lam * math.sin(s), lam * math.cos(s)]
    cw = (p.vp_max, -p.vp_max)
    sigma = 0.7 * p.b / p.vp_max
    for _ in range(700):
        st = rk4(p, st, sigma / 700, cw)
    x, y = arc_point(p, s, tau_s, sigma)
    assert st[0] == pytest.approx(x, abs=1e-8) and st[1] == pytest.approx(y, abs=1e-8)
    # the CW pair stays optimal along the arc (6.12): B > 0 > A
    _, ctl, _ = retro_rhs(p, st)
    assert ctl == cw


@pytest.mark.parametrize("p", [P, P2])
def test_corrected_tributary_matches_ode_and_satisfies_h_zero(p):
    y0 = 1.3 * p.y_c
    b0 = us_gradient_angle(p, y0)
    vy = 1 / us_closing_speed(p, y0)  # dV/dy along the singular US
    vx = vy * math.tan(b0)
    # singular arc: switching function B = y Vx/b - x Vy/b - Vy vanishes on the US ...
    assert y0 * vx / p.b - vy == pytest.approx(0.0, abs=1e-12)
    # ... and H (6.10) with the CW pair and the evader's best heading is zero
    H = vx * (-p.vp_max / p.b) * y0 + p.ve_max * math.hypot(vx, vy) + 1
    assert H == pytest.approx(0.0, abs=1e-12)
    assert us_value(p, y0 * 1.001) - us_value(p, y0) == pytest.approx(vy * y0 * 0.001, rel=1e-3)
    st = [0.0, y0, vx, vy]
    sigma = 0.9 * p.b / p.vp_max
    for _ in range(900):
        st = rk4(p, st, sigma / 900, (p.vp_max, -p.vp_max))
    x, y = tributary_point(p, y0, sigma)
    assert st[0] == pytest.approx(x, abs=1e-8) and st[1] == pytest.approx(y, abs=1e-8)


# --- TS, barrier -----------------------------------------------------------------------------
@pytest.mark.parametrize("p", [P, P2])
def test_ts_satisfies_6_72_and_quartic_6_75(p):
    for k in range(1, 10):
        s = p.s_c + (p.S - p.s_c) * k / 10
        x, y = ts_point(p, s)
        assert math.tan(s) == pytest.approx((x + p.b) / y)
        r, phi = math.hypot(x, y), math.atan2(x, y)
        assert ts_quartic(p, r, phi) == pytest.approx(0.0, abs=1e-9)
        assert ts_quartic(p, 1.02 * r, phi) > 0 > ts_quartic(p, 0.98 * r, phi)


@pytest.mark.parametrize("p", [P, P2])
def test_barrier_polar_form_6_81(p):
    tau_end = switch_time(p, p.S)
    for k in range(1, 10):
        x, y = primary_point(p, p.S, tau_end * k / 10)
        assert r_barrier(p, math.atan2(x, y)) == pytest.approx(math.hypot(x, y))
        # printed 6.79 ("6.7.7"): tau = (l sin S - y)/(Ve sin S - Vp) -- a slip; from 6.77:
        tau = (y - p.l * math.cos(p.S)) / (p.vp_max - p.ve_max * math.cos(p.S))
        assert tau == pytest.approx(tau_end * k / 10)


def test_barrier_splits_space_at_0_787_not_at_0_5():
    assert barrier_splits(CaptureParams(1, 0.787, 1, 1))
    assert not barrier_splits(CaptureParams(1, 0.5, 1, 1))
    # Lemma 6.17 in the thesis's form rho_v >= |tan S| / rho_d
    p = CaptureParams(1, 0.787, 1, 1)
    assert p.rho_v >= abs(math.tan(p.S)) / p.rho_d
    x, y = barrier_end(p)
    assert abs(x) < 1e-12 and y == pytest.approx(p.y_c)


@pytest.mark.parametrize("ve,b,l", [(0.5, 1, 1), (0.3, 1, 1), (0.5, 0.5, 1.5), (0.6, 0.3, 1)])
def test_algorithm1_agrees_with_characteristics_on_region_one(ve, b, l):
    import random
    p = CaptureParams(1, ve, b, l)
    rng = random.Random(1)
    for _ in range(3000):
        x, y = rng.uniform(0, 3 * l), rng.uniform(0, 1.2 * p.y_c)
        if math.hypot(x, y) <= l:
            continue
        assert (algorithm1_region(p, x, y) == "I") == (in_region1(p, x, y) is not None), (x, y)


def test_algorithm1_misclassifies_when_thesis_tributary_cuts_region_one():
    # Finding: at Ve = 0.7 the thesis's r_III(phi) dips below region I near the circle,
    # and Algorithm 1 (III tested first) calls region-I states region III.
    p = CaptureParams(1, 0.7, 1, 1)
    assert in_region1(p, 0.609, 0.794) is not None
    assert algorithm1_region(p, 0.609, 0.794) == "III"


@pytest.mark.parametrize("ve,b,l", [(0.5, 1, 1), (0.3, 1, 1), (0.7, 1, 1), (0.787, 1, 1), (0.5, 0.5, 1.5),
                                    (0.9, 0.2, 1), (0.85, 1, 1), (0.6, 0.3, 1)])
def test_first_tributary_is_the_ts_arc_and_splitting_is_where_the_us_stops_closing(ve, b, l):
    """Two identities of the corrected US (findings): its gradient at y_c points along s_c,
    and the barrier splits the space exactly when the US closing speed at y_c is <= 0."""
    p = CaptureParams(1.0, ve, b, l)
    assert us_gradient_angle(p, p.y_c) == pytest.approx(p.s_c, abs=1e-14)
    assert barrier_splits(p) == (us_closing_speed(p, p.y_c) <= 0.0)
