"""Chapter 3 (tracking at constant distance): thesis numbers, closed forms checked numerically, edge cases."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from ddr_pursuit.controller.errors import ParameterError, StateError
from ddr_pursuit.controller.params import TrackParams
from ddr_pursuit.controller.track import (
    COS_EPS,
    TrackingGame,
    align_error,
    g_max,
    g_value,
    optimal_heading,
    phi_dot,
    psi,
    s_sign,
    tracking_unicycle,
    u3_star,
    wrap_angle,
)

D = math.radians


def game(ve=0.42, b=1.0, L=1.0, vp=1.0):
    return TrackingGame(TrackParams(vp, ve, b, L))


def simulate(g: TrackingGame, theta0, phi0, T, dt=1e-3, evader=None):
    """Forward-Euler plant in the realistic space; returns (max |L - L0| [m], final delta [rad])."""
    xe = ye = 0.0
    xp, yp, th = g.L * math.cos(phi0), g.L * math.sin(phi0), theta0
    worst = 0.0
    phi = phi0
    for k in range(int(T / dt)):
        dx, dy = xp - xe, yp - ye
        worst = max(worst, abs(math.hypot(dx, dy) - g.L))
        phi = math.atan2(dy, dx)
        if evader is None:
            u1, u2 = g.evader_control(th, phi)
        else:
            u1, u2 = evader(k * dt, th, phi)
        vx, vy = u1 * math.cos(u2), u1 * math.sin(u2)
        left, right = g.wheel_speeds(th, phi, vx, vy)
        v, w = 0.5 * (left + right), (right - left) / (2.0 * g.b)
        xp += v * math.cos(th) * dt
        yp += v * math.sin(th) * dt
        th += w * dt
        xe += vx * dt
        ye += vy * dt
    return worst, th - phi


# -- the thesis's own numbers ------------------------------------------------------------

def test_critical_ratio_fig_3_8_gamma_1():
    assert game(b=1.0, L=1.0).critical_ratio(D(40), D(180)) == pytest.approx(0.4226, abs=5e-5)


def test_critical_ratio_fig_3_10_b_025_L_05():
    assert game(b=0.25, L=0.5).critical_ratio(D(80), D(125)) == pytest.approx(0.5054, abs=5e-5)


def test_fig_3_8_3_9_ve_041_pursuer_wins_ve_043_evader_wins_in_simulation():
    lose = game(ve=0.43)
    win = game(ve=0.41)
    assert win.pursuer_wins(D(40), D(180)) and not lose.pursuer_wins(D(40), D(180))
    worst, delta = simulate(win, D(40), D(180), T=8.0)
    assert worst < 2e-3 and abs(align_error(delta)) < D(0.5)  # wheels end on the rod, L kept
    worst, delta = simulate(lose, D(40), D(180), T=8.0)
    assert abs(abs(align_error(delta)) - math.pi / 2) < D(1.0) and worst > 0.5  # rod perpendicular, L lost


def test_fig_3_10_3_11_both_sides_of_05054_in_simulation():
    for ve, wins in ((0.50, True), (0.51, False)):
        g = game(ve=ve, b=0.25, L=0.5)
        assert g.pursuer_wins(D(80), D(125)) is wins
        worst, delta = simulate(g, D(80), D(125), T=6.0)
        assert (worst < 2e-3) is wins


def test_remark_3_12_limits_g_sqrt2_aligned_and_2_perpendicular():
    assert g_max(0.0, 1.0) == pytest.approx(math.sqrt(2.0))
    assert g_max(math.pi, 1.0) == pytest.approx(math.sqrt(2.0))
    assert g_max(math.pi / 2, 1.0) == pytest.approx(2.0)
    assert g_max(-math.pi / 2, 1.0) == pytest.approx(2.0)
    g = game(ve=0.41)
    _, delta = simulate(g, D(40), D(180), T=8.0)  # pursuer wins: |cos| -> 1, g -> sqrt 2
    assert abs(math.cos(delta)) == pytest.approx(1.0, abs=1e-4)
    assert g_max(delta, 1.0) == pytest.approx(math.sqrt(2.0), abs=1e-3)


def test_critical_ratio_limits_and_minimal_capabilities():
    g = game(ve=0.3, b=0.5, L=1.0)
    assert g.critical_ratio(0.0, 0.0) == pytest.approx(g.best_ratio()) == pytest.approx(1 / math.sqrt(1.25))
    assert g.critical_ratio(math.pi / 2, 0.0) == pytest.approx(0.0, abs=1e-15)
    th, ph = D(30), D(-10)
    vp_min = g.min_pursuer_speed(th, ph)
    assert TrackingGame(TrackParams(vp_min * (1 + 1e-9), 0.3, 0.5, 1.0)).pursuer_wins(th, ph)
    assert not TrackingGame(TrackParams(vp_min * (1 - 1e-6), 0.3, 0.5, 1.0)).pursuer_wins(th, ph)
    ve_max = g.max_evader_speed(th, ph)
    assert game(ve=ve_max * (1 - 1e-9), b=0.5).pursuer_wins(th, ph)
    assert not game(ve=ve_max * (1 + 1e-6), b=0.5).pursuer_wins(th, ph)
    assert g.min_pursuer_speed(math.pi / 2, 0.0) == math.inf


# -- closed forms against brute force / integration --------------------------------------

HEADINGS = np.linspace(-math.pi, math.pi, 20001)
STATES = [(D(40), D(180)), (D(80), D(125)), (0.3, 0.1), (2.0, 0.1), (-2.0, 0.5), (1.0, 2.5), (3.0, 0.2), (0.7, 0.7)]


@pytest.mark.parametrize("theta,phi", STATES)
def test_alpha_beta_are_the_maxima_over_evader_headings(theta, phi):
    g = game(ve=0.4, b=0.3, L=0.8)
    d = theta - phi
    u3 = g.ve * np.cos(HEADINGS - phi) / np.cos(d)
    pd = g.ve * np.sin(theta - HEADINGS) / (g.L * np.cos(d))
    assert np.abs(u3).max() == pytest.approx(g.alpha(theta, phi), rel=1e-6)
    assert np.abs(pd).max() == pytest.approx(g.beta(theta, phi), rel=1e-6)


@pytest.mark.parametrize("theta,phi", STATES)
@pytest.mark.parametrize("gamma", [1.0, 0.5, 0.1])
def test_K_maximises_g_and_the_evader_rate_against_the_best_pursuer(theta, phi, gamma):
    K = optimal_heading(theta, phi, gamma)
    gv = np.abs(np.cos(phi - HEADINGS)) + gamma * np.abs(np.sin(theta - HEADINGS))
    assert g_value(theta, phi, K, gamma) == pytest.approx(gv.max(), abs=1e-7)
    assert g_max(theta - phi, gamma) == pytest.approx(gv.max(), abs=1e-7)
    # delta_dot = u4 - phi_dot with the pursuer's best reply u4 = s (Vp - |u3*|)/b; the
    # evader's best heading pushes delta towards +-pi/2 fastest. With b = gamma, L = 1:
    d = theta - phi
    if abs(math.sin(2 * d)) < 1e-9:
        return
    s = s_sign(theta, phi)
    u3 = np.cos(HEADINGS - phi) / math.cos(d)
    pd = np.sin(theta - HEADINGS) / math.cos(d)
    ddot = s * (2.0 - np.abs(u3)) / gamma - pd  # Vp = 2, Ve = 1, L = 1, b = gamma
    away = -s * ddot  # positive: delta moves away from the rod, towards perpendicular
    best = HEADINGS[int(np.argmax(away))]
    assert abs(wrap_angle(best - K)) < 1e-3
    assert math.copysign(1.0, phi_dot(theta, phi, 1.0, K, 1.0)) == s  # Corollary 3.4: DEDR = DPDR


@pytest.mark.parametrize("i", [1, 2, 3, 4])
def test_psi_i_maximise_their_sinusoid_and_psi4_is_psi1_plus_pi(i):
    theta, phi, gamma = 0.9, -0.4, 0.6
    sign_c, sign_s = {1: (1, 1), 2: (1, -1), 3: (-1, 1), 4: (-1, -1)}[i]
    gi = sign_c * np.cos(phi - HEADINGS) + sign_s * gamma * np.sin(theta - HEADINGS)
    assert abs(wrap_angle(HEADINGS[int(np.argmax(gi))] - psi(i, theta, phi, gamma))) < 1e-3
    assert wrap_angle(psi(4, theta, phi, gamma) - psi(1, theta, phi, gamma) - math.pi) == pytest.approx(0.0, abs=1e-12)
    assert wrap_angle(psi(3, theta, phi, gamma) - psi(2, theta, phi, gamma) - math.pi) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("theta,phi", STATES)
def test_u3_star_and_phi_dot_keep_the_rod_length_by_finite_differences(theta, phi):
    L, u1, u2, h = 0.8, 0.37, 1.1, 1e-6
    u3, pd = u3_star(theta, phi, u1, u2), phi_dot(theta, phi, u1, u2, L)
    e1 = (u1 * math.cos(u2) * h, u1 * math.sin(u2) * h)
    p0 = (L * math.cos(phi), L * math.sin(phi))
    p1 = (p0[0] + u3 * math.cos(theta) * h, p0[1] + u3 * math.sin(theta) * h)
    r = (p1[0] - e1[0], p1[1] - e1[1])
    assert math.hypot(*r) == pytest.approx(L, abs=1e-10)                  # (3.23) holds L
    assert wrap_angle(math.atan2(r[1], r[0]) - phi) / h == pytest.approx(pd, rel=1e-4)  # (3.24)


@pytest.mark.parametrize("theta,phi", STATES)
def test_M_rate_is_3_47_written_literally(theta, phi):
    g = game(ve=0.4, b=0.3, L=0.8)
    lit = abs(g.phi_dot_star(theta, phi)) - (g.vp - abs(g.u3_star_star(theta, phi))) / g.b
    assert g.M_rate(theta, phi) == pytest.approx(lit, rel=1e-9, abs=1e-12)
    assert math.copysign(1, g.M(theta, phi)) == math.copysign(1, lit)


def test_delta_dynamics_under_both_optimal_strategies_move_by_M_rate():
    g = game(ve=0.4, b=0.3, L=0.8)
    for theta, phi in STATES:
        if abs(math.sin(2 * (theta - phi))) < 1e-6 or abs(g.u3_star_star(theta, phi)) > g.vp:
            continue  # on a boundary, or no turn budget left (the evader has already won)
        ddot = g.u4_star_star(theta, phi) - g.phi_dot_star(theta, phi)
        # delta moves towards +-pi/2 (away from the rod) exactly when M > 0, at rate |M_rate|
        assert -s_sign(theta, phi) * ddot == pytest.approx(g.M_rate(theta, phi), rel=1e-9)


def test_pursuer_keeps_distance_against_a_random_evader_fig_3_12():
    rng = random.Random(4)
    heads = [rng.uniform(-math.pi, math.pi) for _ in range(40)]
    g = game(ve=0.3, b=0.5, L=1.0)
    assert g.pursuer_wins(D(20), D(0))
    worst, delta = simulate(g, D(20), D(0), T=8.0, evader=lambda t, th, ph: (0.3, heads[int(t / 0.2)]))
    assert worst < 2e-3 and abs(align_error(delta)) < D(1.0)


# -- named edge cases -------------------------------------------------------------------

@pytest.mark.parametrize("delta", [math.pi / 2, -math.pi / 2, 3 * math.pi / 2])
def test_det_A_zero_rotates_in_place_towards_the_rod_without_nan(delta):
    g = game()
    u3, u4 = g.pursuer_control(delta + 0.2, 0.2, 0.3, -0.1)
    assert u3 == 0.0 and abs(u4) == pytest.approx(g.vp / g.b)
    assert u4 == pytest.approx(-math.copysign(g.vp / g.b, align_error(delta)))
    left, right = g.wheel_speeds(delta + 0.2, 0.2, 0.3, -0.1)
    assert (left, right) == pytest.approx((g.vp, -g.vp)) or (left, right) == pytest.approx((-g.vp, g.vp))
    assert math.isfinite(g.M(delta, 0.0)) and g.M(delta, 0.0) > 0.0
    assert g.critical_ratio(delta, 0.0) == pytest.approx(0.0, abs=1e-15)
    assert not g.pursuer_wins(delta, 0.0)
    for f in (g.M_rate, g.u3_star_star, g.phi_dot_star):
        with pytest.raises(StateError):
            f(delta, 0.0)
    assert g.alpha(delta, 0.0) == math.inf


def test_det_A_just_off_zero_is_finite_and_saturated():
    g = game()
    d = math.pi / 2 - 10 * COS_EPS
    left, right = g.wheel_speeds(d, 0.0, 0.42, 0.0)
    assert all(math.isfinite(x) and abs(x) <= g.vp for x in (left, right))


def test_zero_evader_speed_aligned_pursuer_stands_still():
    g = game()
    assert g.wheel_speeds(0.0, 0.0, 0.0, 0.0) == (0.0, 0.0)
    assert g.wheel_speeds(math.pi, 0.0, 0.0, 0.0) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_zero_evader_speed_misaligned_pursuer_turns_in_place_towards_the_rod():
    g = game()
    u3, u4 = g.pursuer_control(0.5, 0.0, 0.0, 0.0)
    assert u3 == 0.0 and u4 < 0.0  # delta in (0, pi/2): clockwise, s = -1
    u3, u4 = g.pursuer_control(2.5, 0.0, 0.0, 0.0)
    assert u3 == 0.0 and u4 > 0.0


def test_far_from_the_rod_the_command_is_the_thesis_bang_bang_u4_star():
    g = game(ve=0.3, b=0.5, L=1.0)
    theta, phi = D(50), D(0)
    u1, u2 = g.evader_control(theta, phi)
    vx, vy = u1 * math.cos(u2), u1 * math.sin(u2)
    u3, u4 = g.pursuer_control(theta, phi, vx, vy)
    assert u3 == pytest.approx(g.u3_star_star(theta, phi))
    assert u4 == pytest.approx(g.u4_star_star(theta, phi)) == pytest.approx(g.u4_star(theta, phi, u3))


def test_wheel_speeds_saturate_when_the_evader_asks_too_much():
    g = game(ve=0.42, b=1.0, L=1.0)
    theta, phi = D(80), D(0)  # |cos| = 0.17: u3* = 0.42/0.17 > vp
    left, right = g.wheel_speeds(theta, phi, 0.42, 0.0)
    assert max(abs(left), abs(right)) == pytest.approx(g.vp)
    u3, u4 = g.pursuer_control(theta, phi, 0.42, 0.0)
    assert u3 == pytest.approx(g.vp) and u4 == 0.0  # (3.28): no turn budget left


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_zero_command(bad):
    g = game()
    for args in ((bad, 0.0, 0.1, 0.1), (0.0, bad, 0.1, 0.1), (0.0, 0.0, bad, 0.1), (0.0, 0.0, 0.1, bad)):
        assert g.wheel_speeds(*args) == (0.0, 0.0)
        assert g.pursuer_control(*args) == (0.0, 0.0)
    assert g.evader_control(bad, 0.0) == (0.0, 0.0)
    assert tracking_unicycle(0.1, 0.0, 0.1, 0.1, bad, 1.0, 1.0) == (0.0, 0.0)
    with pytest.raises(StateError):
        g.M(bad, 0.0)
    with pytest.raises(StateError):
        g.critical_ratio(0.0, bad)


def test_s_sign_quadrants_and_boundaries():
    assert [s_sign(D(a), 0.0) for a in (30, 120, 210, 300, -30, -120)] == [-1, 1, -1, 1, 1, -1]
    assert [s_sign(D(a), 0.0) for a in (0, 90, 180, 270)] == [0, 0, 0, 0]


@pytest.mark.parametrize("kwargs,field", [
    (dict(vp_max=1.0, ve_max=1.0, b=1.0, L=1.0), "ve_max"),
    (dict(vp_max=1.0, ve_max=0.5, b=1.0, L=0.5), "L"),
    (dict(vp_max=math.nan, ve_max=0.5, b=1.0, L=1.0), "vp_max"),
])
def test_invalid_track_params_raise_naming_the_field(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        TrackingGame(TrackParams(**kwargs))


def test_invalid_align_gain_and_params_type():
    with pytest.raises(ParameterError, match="align_gain"):
        TrackingGame(TrackParams(1.0, 0.5, 1.0, 1.0), align_gain=0.0)
    with pytest.raises(ParameterError, match="params"):
        TrackingGame((1.0, 0.5, 1.0, 1.0))


@pytest.mark.parametrize("theta,phi", STATES)
def test_3_16_speed_of_the_evader_is_the_quadratic_form_of_A(theta, phi):
    L, u3, pd = 0.8, 0.37, -0.6
    A = np.array([[math.cos(theta), L * math.sin(phi)], [math.sin(theta), -L * math.cos(phi)]])
    e = A @ np.array([u3, pd])                                            # (3.12)
    f = u3 ** 2 - 2 * u3 * pd * L * math.sin(theta - phi) + L ** 2 * pd ** 2  # (3.16)
    assert float(e @ e) == pytest.approx(f, rel=1e-12)
    assert np.linalg.det(A) == pytest.approx(-L * math.cos(theta - phi), abs=1e-12)  # (3.14)


def test_3_28_turn_budget_is_the_wheel_limit_by_brute_force():
    from ddr_pursuit.controller.track import omega_budget
    vp, b = 1.3, 0.4
    wr = np.linspace(-vp, vp, 200001)
    for u3 in (-1.2, -0.5, 0.0, 0.3, 1.0):
        wl = 2 * u3 - wr                                                  # (3.6) fixes the sum
        ok = np.abs(wl) <= vp
        u4 = (wr[ok] - wl[ok]) / (2 * b)                                  # (3.7)
        assert np.abs(u4).max() == pytest.approx(omega_budget(u3, vp, b), abs=1e-4)


def test_4_5_and_4_6_g_in_the_first_quadrant():
    b, L = 0.3, 0.8
    for dd in (5, 30, 60, 85):
        theta, phi = D(dd) + 0.4, 0.4
        K = optimal_heading(theta, phi, b / L)
        g45 = -math.cos(phi - K) - b / L * math.sin(theta - K)
        assert g45 == pytest.approx(g_value(theta, phi, K, b / L), abs=1e-12)
        assert g45 == pytest.approx(math.sqrt(1 + 2 * b / L * math.sin(theta - phi) + (b / L) ** 2), abs=1e-12)
