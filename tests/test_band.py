"""Chapter 4 (bounded variable distance): Lemma 4.1, L_o*, T*, and the Theorem 4.3 state machine."""
from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.band import ALIGN, HOLD, MOVE, PHASES, BandGame, BandStrategy
from ddr_pursuit.controller.errors import ParameterError, StateError
from ddr_pursuit.controller.params import BandParams, TrackParams
from ddr_pursuit.controller.track import TrackingGame, align_error

D = math.radians


def bgame(vp=1.0, ve=0.5, b=1.0, lo=1.0, hi=4.0):
    return BandGame(BandParams(vp, ve, b, lo, hi))


def bisect_delta_star(g: BandGame, L: float) -> float:
    lo, hi = 0.0, math.pi / 2
    if g.M(L, 0.0) >= 0.0:
        return 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g.M(L, mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


# -- closed forms --------------------------------------------------------------------------

def test_M_band_equals_the_chapter_3_margin_for_every_delta():
    g = bgame(ve=0.4, b=0.3)
    for L in (0.3, 0.8, 2.0):
        t = TrackingGame(TrackParams(1.0, 0.4, 0.3, L))
        for dd in range(-180, 181, 15):
            assert g.M(L, D(dd)) == pytest.approx(t.M(D(dd) + 0.7, 0.7), abs=1e-12)


def test_M_band_on_0_to_90_is_4_7_as_printed():
    g = bgame(ve=0.5, b=1.0)
    for L in (1.0, 2.0):
        for dd in (0, 20, 40, 89):
            d = D(dd)
            printed = 0.5 * math.sqrt(1 + 2 / L * math.sin(d) + (1 / L) ** 2) - math.cos(d)
            assert g.M(L, d) == pytest.approx(printed, abs=1e-12)


@pytest.mark.parametrize("ve,b", [(0.5, 1.0), (0.3, 0.25), (0.8, 0.5), (0.1, 2.0)])
def test_L_o_star_formula_B3_B4_and_lemma_4_1_part_1(ve, b):
    g = bgame(ve=ve, b=b, lo=b, hi=10 * b)
    rho = ve
    L0 = g.L_o_star(clamped=False)
    assert L0 == pytest.approx(ve * b / math.sqrt((1 - ve) * (1 + ve)))  # (B.3), vp = 1
    assert L0 == pytest.approx(rho * b / math.sqrt(1 - rho ** 2))          # (B.4)
    assert g.M(L0, 0.0) == pytest.approx(0.0, abs=1e-12)                   # (B.2)
    assert g.delta_star(L0) == pytest.approx(0.0, abs=1e-7)
    assert g.delta_star(0.5 * L0) == 0.0 and g.M(0.5 * L0, 0.0) > 0.0      # no pursuer region left of L_o*
    assert g.L_o_star() == max(L0, b)                                      # Remark 4.2 clamp


def test_remark_4_2_clamp_in_the_fig_4_2_scenario():
    g = bgame(vp=1.0, ve=0.5, b=1.0)
    assert g.L_o_star(clamped=False) == pytest.approx(0.5774, abs=1e-4) and g.L_o_star() == 1.0


@pytest.mark.parametrize("ve,b", [(0.5, 1.0), (0.3, 0.25), (0.8, 0.5)])
def test_delta_star_closed_form_matches_bisection_and_lemma_4_1_parts_2_to_4(ve, b):
    g = bgame(ve=ve, b=b, lo=b, hi=10 * b)
    L0 = g.L_o_star(clamped=False)
    Ls = [L0 * (1 + 0.05 * k) ** 2 for k in range(1, 60)]
    ds = [g.delta_star(L) for L in Ls]
    for L, d in zip(Ls, ds):
        assert d == pytest.approx(bisect_delta_star(g, L), abs=1e-9)
        assert g.M(L, d) == pytest.approx(0.0, abs=1e-9)
        assert d < math.acos(ve) <= math.pi / 2                            # part 4
    assert all(b2 > a for a, b2 in zip(ds, ds[1:]))                        # part 2: strictly increasing
    assert g.delta_star(1e9 * b) == pytest.approx(math.acos(ve), abs=1e-6)  # part 3: limit acos(rho)


def test_T_star_and_T_hat_fig_4_2_values():
    g = bgame()
    eps = 0.2
    assert g.L_B_star(eps) == pytest.approx(1.2)
    d = g.delta_star(1.2)
    assert g.T_star(eps) == pytest.approx(min(eps / 2, 1.2 * math.sin(d) / 0.5)) == pytest.approx(0.1)
    assert g.T_hat(2.0, 1.25, eps) == pytest.approx(0.1)
    assert g.T_hat(1.3, 1.25, eps) == pytest.approx(0.025)
    assert not g.guaranteed(1.25, eps) and g.guaranteed(1.5, eps)  # the thesis's own run is outside (L_G > L_o* + 2 eps)
    small = bgame(ve=0.9, b=1.0)  # second term of (4.8) binds when the evader is fast
    lb = small.L_B_star(0.05)
    assert small.T_star(0.05) == pytest.approx(min(0.025, lb * math.sin(small.delta_star(lb)) / 0.9))


def test_move_bounds_of_B9_B10_hold_for_a_worst_case_evader():
    """One move of T_hat from delta = 0: L' in [L - (Vp+Ve) T, L - (Vp-Ve) T], delta' < delta*(L')."""
    g = bgame()
    eps, L, LG = 0.2, 2.0, 1.25
    T = g.T_hat(L, LG, eps)
    for psi_rel in [k * math.pi / 12 for k in range(24)]:
        # pursuer at (L, 0) heading 0 (delta = 0), moving towards the evader at the origin
        xp, yp = L - 1.0 * T, 0.0
        xe, ye = 0.5 * T * math.cos(psi_rel), 0.5 * T * math.sin(psi_rel)
        L2 = math.hypot(xp - xe, yp - ye)
        d2 = abs(math.atan2(yp - ye, xp - xe))
        assert L - 1.5 * T - 1e-12 <= L2 <= L - 0.5 * T + 1e-12
        assert d2 < g.delta_star(L2) and g.M(L2, d2) < 0.0


def test_invalid_band_queries_and_params():
    g = bgame()
    for bad in (math.nan, 0.0, -1.0, math.inf):
        with pytest.raises(StateError):
            g.M(bad, 0.1)
    with pytest.raises(StateError):
        g.M(1.0, math.nan)
    with pytest.raises(ParameterError, match="eps"):
        g.T_star(0.0)
    with pytest.raises(ParameterError, match="L_min"):
        BandParams(1.0, 0.5, 1.0, 0.5, 2.0)
    with pytest.raises(ParameterError, match="L_max"):
        BandParams(1.0, 0.5, 1.0, 2.0, 1.5)
    with pytest.raises(ParameterError, match="ve_max"):
        BandParams(1.0, 1.0, 1.0, 1.0, 2.0)
    with pytest.raises(ParameterError, match="L_goal"):
        BandStrategy(BandParams(1.0, 0.5, 1.0, 1.0, 2.0), L_goal=3.0, eps=0.1)
    with pytest.raises(ParameterError, match="L_o"):
        BandStrategy(BandParams(1.0, 0.5, 1.0, 1.0, 2.0), L_goal=1.1, eps=0.2)
    with pytest.raises(ParameterError, match="L_max"):
        BandStrategy(BandParams(1.0, 0.5, 1.0, 1.5, 1.5))
    with pytest.raises(ParameterError, match="align_tol"):
        BandStrategy(BandParams(1.0, 0.5, 1.0, 1.0, 2.0), align_tol=0.0)


@settings(max_examples=150, deadline=None)
@given(st.floats(0.05, 0.95), st.floats(0.05, 2.0), st.floats(1.0, 30.0), st.floats(-math.pi, math.pi))
def test_pursuer_controls_iff_M_negative_iff_below_delta_star(rho, b, k, delta):
    g = BandGame(BandParams(1.0, rho, b, b, 40 * b))
    L = k * b
    m = g.M(L, delta)
    assert math.isfinite(m) and g.pursuer_controls(L, delta) == (m < 0.0)
    e = abs(align_error(delta))  # symmetry of Fig. 4.1: only the angle to the rod matters
    ds = g.delta_star(L)
    if abs(e - ds) > 1e-9 and ds > 0.0:
        assert g.pursuer_controls(L, delta) == (e < ds)
    assert 0.0 <= ds < math.acos(rho)


# -- the state machine ------------------------------------------------------------------------

def run_band(strategy: BandStrategy, L0, theta0, phi0, T, dt=1e-3, evader="away", seed=0, b=1.0, ve=0.5):
    """Forward-Euler plant; returns (phase sequence, L samples, final delta [rad])."""
    rng = random.Random(seed)
    xe, ye = 1.0, 0.0
    xp, yp, th = xe + L0 * math.cos(phi0), ye + L0 * math.sin(phi0), theta0
    phases, Ls = [], []
    heading = 0.0
    phi = phi0
    for k in range(int(T / dt)):
        dx, dy = xp - xe, yp - ye
        L, phi = math.hypot(dx, dy), math.atan2(dy, dx)
        if evader == "away":
            vx, vy = -ve * dx / L, -ve * dy / L
        else:
            if k % 300 == 0:
                heading = rng.uniform(-math.pi, math.pi)
            vx, vy = ve * math.cos(heading), ve * math.sin(heading)
        left, right = strategy.step(L, th, phi, vx, vy, dt)
        assert math.isfinite(left) and math.isfinite(right)
        assert abs(left) <= strategy.vp + 1e-12 and abs(right) <= strategy.vp + 1e-12
        if not phases or phases[-1] != strategy.phase:
            phases.append(strategy.phase)
        Ls.append(L)
        v, w = 0.5 * (left + right), (right - left) / (2.0 * b)
        xp += v * math.cos(th) * dt
        yp += v * math.sin(th) * dt
        th += w * dt
        xe += vx * dt
        ye += vy * dt
    return phases, Ls, th - phi


def test_fig_4_2_to_4_4_reduce_L_from_2_at_40_deg_towards_1_25():
    p = BandParams(1.0, 0.5, 1.0, 1.05, 2.0)
    s = BandStrategy(p, L_goal=1.25, eps=0.2)
    assert s.game.pursuer_controls(2.0, D(40))
    phases, Ls, delta = run_band(s, 2.0, D(40), 0.0, T=20.0)
    assert phases[0] == ALIGN and phases[1] == MOVE and phases[-1] == HOLD
    body = phases[:-1]
    assert body == [ALIGN, MOVE] * (len(body) // 2)  # align -> move -> align ... strictly alternating
    assert s.n_moves >= 5
    k_move = next(i for i, _ in enumerate(Ls) if abs(Ls[i] - 2.0) > 1e-3)
    assert max(abs(x - 2.0) for x in Ls[:k_move]) < 1e-3  # Fig. 4.4: L constant while aligning
    assert all(b2 <= a + 1e-4 for a, b2 in zip(Ls, Ls[1:]))  # then L only decreases
    assert 1.25 - 0.2 <= Ls[-1] <= 1.25 + 0.2
    assert abs(align_error(delta)) < 0.02  # Fig. 4.2 ends at delta = 0


def test_increase_L_uses_the_corrected_move_sign():
    p = BandParams(1.0, 0.5, 1.0, 1.05, 3.0)
    s = BandStrategy(p, L_goal=2.5, eps=0.1)
    phases, Ls, _ = run_band(s, 1.5, D(10), 0.0, T=20.0, evader="random", seed=3)
    assert phases[-1] == HOLD and abs(Ls[-1] - 2.5) <= 0.1 + 1e-3
    # right after the first alignment the printed V = sgn(L - L_G) Vp would shrink L; we grow it
    s2 = BandStrategy(p, L_goal=2.5, eps=0.1)
    left, right = s2.step(1.5, 0.0, 0.0, 0.0, 0.0, 0.01)
    assert s2.phase == MOVE and left == right == 1.0
    s3 = BandStrategy(p, L_goal=2.5, eps=0.1)
    left, right = s3.step(1.5, math.pi, 0.0, 0.0, 0.0, 0.01)  # facing the evader: back off
    assert s3.phase == MOVE and left == right == -1.0


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("evader", ["away", "random"])
def test_band_keeping_holds_L_within_L_min_L_max(seed, evader):
    p = BandParams(1.0, 0.5, 1.0, 1.6, 2.4)
    s = BandStrategy(p)  # goal 2.0, eps 0.2
    rng = random.Random(seed)
    L0 = rng.uniform(1.65, 2.35)
    d0 = rng.uniform(-0.8, 0.8) * s.game.delta_star(L0)
    phases, Ls, _ = run_band(s, L0, d0 + 0.3, 0.3, T=12.0, evader=evader, seed=seed)
    assert all(p.L_min - 1e-3 <= x <= p.L_max + 1e-3 for x in Ls)
    assert HOLD in phases and abs(Ls[-1] - 2.0) <= 0.2 + 1e-3


def test_hold_reenters_align_when_the_distance_leaves_the_tolerance():
    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.6, 2.4))
    s.step(2.0, 0.0, 0.0, 0.0, 0.0, 0.01)
    assert s.phase == HOLD
    s.step(2.3, 0.3, 0.0, 0.0, 0.0, 0.01)
    assert s.phase == ALIGN
    assert s.phase in PHASES


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_step_non_finite_input_or_negative_dt_gives_zero_and_keeps_state(bad):
    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.6, 2.4))
    s.step(2.3, 0.0, 0.0, 0.0, 0.0, 0.01)
    phase, t = s.phase, s.t_phase
    for args in ((bad, 0.0, 0.0, 0.0, 0.0, 0.01), (2.3, bad, 0.0, 0.0, 0.0, 0.01),
                 (2.3, 0.0, 0.0, bad, 0.0, 0.01), (2.3, 0.0, 0.0, 0.0, 0.0, bad),
                 (2.3, 0.0, 0.0, 0.0, 0.0, -0.01), (0.0, 0.0, 0.0, 0.0, 0.0, 0.01)):
        assert s.step(*args) == (0.0, 0.0)
    assert (s.phase, s.t_phase) == (phase, t)


def test_zero_dt_does_not_advance_the_move():
    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.6, 2.4))
    s.step(2.3, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert s.phase == MOVE
    for _ in range(100):
        assert s.step(2.3, 0.0, 0.0, 0.0, 0.0, 0.0) == (-1.0, -1.0)
    assert s.phase == MOVE and s.t_phase == 0.0


@settings(max_examples=150, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-10, 10), st.floats(-10, 10), st.floats(-5, 5), st.floats(-5, 5),
       st.floats(0.0, 1.0))
def test_step_outputs_are_always_finite_and_within_vp_max(L, theta, phi, vx, vy, dt):
    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.6, 2.4))
    for _ in range(3):
        left, right = s.step(L, theta, phi, vx, vy, dt)
        assert math.isfinite(left) and math.isfinite(right) and abs(left) <= 1.0 and abs(right) <= 1.0


@pytest.mark.parametrize("ve,b", [(0.5, 0.3), (0.8, 1.0), (0.2, 0.1)])
def test_L_o_star_is_where_the_chapter_3_best_ratio_equals_Ve_over_Vp(ve, b):
    # ties chapter 3 to chapter 4: constant-distance tracking is possible from some state iff L > L_o*
    L0 = bgame(ve=ve, b=b, lo=b, hi=10 * b).L_o_star(clamped=False)
    if L0 >= b:
        assert TrackingGame(TrackParams(1.0, ve, b, L0)).best_ratio() == pytest.approx(ve)
        assert TrackingGame(TrackParams(1.0, ve, b, L0 * 1.01)).pursuer_wins(0.0, 0.0)
        assert not TrackingGame(TrackParams(1.0, ve, b, L0 * 0.99)).pursuer_wins(0.0, 0.0)
    else:
        assert TrackingGame(TrackParams(1.0, ve, b, b)).pursuer_wins(0.0, 0.0)


def test_step_keeps_no_memory_between_calls():
    import tracemalloc

    s = BandStrategy(BandParams(1.0, 0.5, 1.0, 1.6, 2.4))
    t = TrackingGame(TrackParams(1.0, 0.4, 0.5, 1.0))
    args = [(2.3, 0.7, 0.1, 0.2, -0.1, 0.001), (2.3, 0.0, 0.0, 0.2, -0.1, 0.001), (2.0, 0.3, 0.0, 0.0, 0.0, 0.01)]
    for a in args * 100:
        s.step(*a)
        t.wheel_speeds(*a[1:5])
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for a in args * 3000:
            s.step(*a)
            t.wheel_speeds(*a[1:5])
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 2048  # bytes: temporaries only, nothing accumulates per call


def test_smaller_hold_tol_keeps_cycling_to_the_goal():
    p = BandParams(1.0, 0.5, 1.0, 1.05, 2.0)
    s = BandStrategy(p, L_goal=1.25, eps=0.2, hold_tol=0.01)
    phases, Ls, _ = run_band(s, 2.0, D(40), 0.0, T=30.0)
    assert phases[-1] == HOLD and abs(Ls[-1] - 1.25) <= 0.01 + 1e-3
    assert min(Ls) >= 1.25 - 1e-3  # a fleeing evader: the moves never overshoot the goal
    with pytest.raises(ParameterError, match="hold_tol"):
        BandStrategy(p, L_goal=1.25, eps=0.2, hold_tol=0.3)
