"""Value function (time to capture) of chapter 6: closed forms, continuity, optimal play,
saddle-point checks against deviating players, symmetries, and an independent numeric
cross-check (max over straight-line escapes)."""
import math
import random

import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.capture.primary import switch_time, ts_point
from ddr_pursuit.controller.capture.rotation import rotation_escape_value
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import CONTROL_SIGNS

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
G = CaptureGame(P)
G2 = CaptureGame(CaptureParams(1.3, 0.4, 0.6, 1.1))


def f(p, x, y, code, v2, ve=None):
    """Eq. 6.4, forward time; ``code`` a bang-bang control, ``v2`` the evader heading [rad]."""
    su1, su2 = CONTROL_SIGNS[code]
    u1, u2 = su1 * p.vp_max, su2 * p.vp_max
    w = (u2 - u1) / (2 * p.b)
    v = (u1 + u2) / 2
    ve = p.ve_max if ve is None else ve
    return w * y + ve * math.sin(v2), -w * x - v + ve * math.cos(v2)


def play(g, x, y, dt=3e-3, t_max=30.0, pursuer=None, evader=None):
    """Integrate eq. 6.4 (explicit Euler, controls held over a step) until capture; return (t, path)."""
    p = g.params
    t, path = 0.0, [(0.0, x, y)]
    while x * x + y * y > p.l * p.l and t < t_max:
        if pursuer is None and evader is None:
            c, h = g.optimal(x, y)
        else:
            c = (pursuer or g.control)(x, y)
            h = (evader or g.evader_heading)(x, y)
        dx, dy = f(p, x, y, c, h)
        x, y, t = x + dt * dx, y + dt * dy, t + dt
        path.append((t, x, y))
    return t, path


@pytest.mark.parametrize("g", [G, G2])
@pytest.mark.parametrize("frac", [0.0, 0.3, 0.7, 1.0])
def test_value_on_positive_y_axis_up_to_y_c_is_exact(g, frac):
    p = g.params
    d = p.l + frac * (p.y_c - p.l) + 1e-9
    assert g.value(0.0, d) == pytest.approx((d - p.l) / (p.vp_max - p.ve_max), rel=1e-9)
    assert g.value(0.0, -d) == pytest.approx((d - p.l) / (p.vp_max - p.ve_max), rel=1e-9)


@pytest.mark.parametrize("g", [G, G2])
@pytest.mark.parametrize("d_over_yc", [1.1, 1.5, 3.0, 20.0])
def test_value_on_the_singular_us_beyond_y_c(g, d_over_yc):
    """Beyond y_c: l/Ve + int dy / (Vp - Ve sqrt(1 + b^2/y^2)) (finding; the thesis's
    (d - l)/(Vp - Ve) is too small). Reference: Simpson's rule with 20 000 panels."""
    p = g.params
    d = d_over_yc * p.y_c
    n = 20000
    h = (d - p.y_c) / n
    fy = [1.0 / (p.vp_max - p.ve_max * math.sqrt(1 + (p.b / (p.y_c + k * h)) ** 2)) for k in range(n + 1)]
    ref = p.l / p.ve_max + h / 3 * (fy[0] + fy[-1] + 4 * sum(fy[1:-1:2]) + 2 * sum(fy[2:-1:2]))
    assert g.value(0.0, d) == pytest.approx(ref, rel=1e-9)
    assert g.value(0.0, d) > (d - p.l) / (p.vp_max - p.ve_max)


def test_sideways_evader_on_the_us_beats_the_thesis_value():
    """From (0, 3): the evader runs at atan(b/y) off the axis; the DDR (exact law with the
    US band) needs 4.17 s, not the thesis's (3 - 1)/(1 - 0.5) = 4 s; our value says 4.1747 s."""
    g = CaptureGame(P, us_band=0.002)
    t, _ = play(g, 0.0, 3.0, dt=1e-3, evader=lambda x, y: math.atan2(P.b, y) if y > P.y_c else 0.0)
    assert t == pytest.approx(4.1747, abs=0.02)
    assert t > 4.1
    assert g.value(0.0, 3.0) == pytest.approx(4.1747, abs=1e-4)


@pytest.mark.parametrize("g", [G, G2])
def test_value_is_continuous_across_the_ts(g):
    p = g.params
    for k in range(1, 10):
        s = p.s_c + (p.S - p.s_c) * k / 10
        x, y = ts_point(p, s)
        eps = 1e-5
        # step along the line's retro direction: just before / just after the switch
        dx, dy = -p.ve_max * math.sin(s), p.vp_max - p.ve_max * math.cos(s)
        a = g.classify(x - eps * dx, y - eps * dy)
        b = g.classify(x + eps * dx, y + eps * dy)
        assert a.region == "I" and b.region in ("II", "III")
        assert a.time_to_capture == pytest.approx(switch_time(p, s), abs=1e-4)
        assert abs(a.time_to_capture - b.time_to_capture) < 1e-3, (s, a, b)


@pytest.mark.parametrize("g", [G, G2])
def test_value_is_continuous_across_the_region_two_three_boundary(g):
    p = g.params
    rng = random.Random(3)
    grid = [(rng.uniform(0.05, 2.5 * p.l), rng.uniform(0.05, 2.5 * p.l)) for _ in range(300)]
    pairs = 0
    for x, y in grid:
        if x * x + y * y <= 1.05 * p.l ** 2:
            continue
        a = g.classify(x, y)
        for dx, dy in ((1e-4, 0), (0, 1e-4)):
            b = g.classify(x + dx, y + dy)
            if {a.region, b.region} == {"II", "III"}:
                pairs += 1
            if a.region != "I" and b.region != "I":
                assert abs(a.time_to_capture - b.time_to_capture) < 2e-3, (x, y, a, b)


@pytest.mark.parametrize("g,start", [(G, (0.5, 1.5)), (G, (1.2, 1.2)), (G, (1.08, 0.27)), (G, (-1.5, -0.7)),
                                     (G, (0.2, 3.0)), (G2, (1.0, 1.5)), (G2, (-0.8, 2.5))])
def test_time_to_go_plus_elapsed_is_constant_along_optimal_play(g, start):
    v0 = g.value(*start)
    t, path = play(g, *start)
    assert t == pytest.approx(v0, rel=0.01)
    for tk, x, y in path[:: max(1, len(path) // 40)]:
        if x * x + y * y > g.params.l ** 2:
            assert g.value(x, y) + tk == pytest.approx(v0, rel=0.01), (tk, x, y)


def test_optimal_play_from_the_dispersal_surface():
    g = CaptureGame(P, seed=7)
    v0 = g.value(1.2, 0.0)
    t, _ = play(g, 1.2, 0.0)
    assert t == pytest.approx(v0, rel=0.01)
    assert v0 == pytest.approx(3.9107, abs=1e-3)


@pytest.mark.parametrize("start", [(0.5, 1.5), (1.2, 1.2), (1.08, 0.27), (2.0, -1.0)])
def test_deviating_evader_is_caught_no_later(start):
    """Saddle point, pursuer side: the optimal DDR against other evader strategies."""
    v0 = G.value(*start)
    rng = random.Random(11)
    strategies = [lambda x, y, c=c: c for c in (0.0, 1.0, 2.0, 3.0, -1.5)]
    strategies.append(lambda x, y: math.atan2(x, y))  # run radially away
    strategies.append(lambda x, y: rng.uniform(-math.pi, math.pi))
    for ev in strategies:
        t, _ = play(G, *start, evader=ev)
        assert t <= v0 * 1.01 + 0.01


@pytest.mark.parametrize("start", [(0.5, 1.5), (1.2, 1.2), (1.08, 0.27)])
def test_deviating_pursuer_catches_no_earlier(start):
    """Saddle point, evader side: the optimal evader against other DDR feedback rules."""
    v0 = G.value(*start)
    base = G.control

    def late(x, y):  # keeps rotating a little beyond the TS
        c = base(x, y)
        return base(x * 1.15, y) if c in (0, 1) else c

    def early(x, y):  # goes straight once region I is close
        return base(x * 0.85, y)

    def straight(x, y):
        return 0 if y > 0 else 1
    for pu in (late, early, straight):
        t, _ = play(G, *start, pursuer=pu, t_max=3 * v0)
        assert t >= v0 * 0.99 - 0.01


def test_dynamics_have_the_two_mirror_symmetries():
    # x -> -x with CW<->CCW, v2 -> -v2 ; y -> -y with FWD<->BWD, CW<->CCW, v2 -> pi - v2
    mx, my = (0, 1, 3, 2), (1, 0, 3, 2)
    rng = random.Random(5)
    for _ in range(200):
        x, y, v2, c = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-4, 4), rng.randrange(4)
        fx, fy = f(P, x, y, c, v2)
        gx, gy = f(P, -x, y, mx[c], -v2)
        assert (gx, gy) == pytest.approx((-fx, fy))
        hx, hy = f(P, x, -y, my[c], math.pi - v2)
        assert (hx, hy) == pytest.approx((fx, -fy))


@pytest.mark.parametrize("g", [G, G2])
def test_value_symmetric_under_quadrant_mirrors(g):
    rng = random.Random(9)
    for _ in range(100):
        x, y = rng.uniform(0.01, 4), rng.uniform(0.01, 4)
        if x * x + y * y <= g.params.l ** 2:
            continue
        v = g.value(x, y)
        assert g.value(-x, y) == v and g.value(x, -y) == v and g.value(-x, -y) == v
        c = g.control(x, y)
        assert g.control(-x, y) == (0, 1, 3, 2)[c] and g.control(x, -y) == (1, 0, 3, 2)[c]


@pytest.mark.parametrize("g,pt", [(G, (1.2, 1.2)), (G, (0.3, 1.9)), (G, (0.81, 0.63)), (G, (0.72, 0.99)),
                                  (G, (2.5, 0.5)), (CaptureGame(CaptureParams(1, 0.7, 1, 1)), (0.51, 0.91)),
                                  (G2, (1.2, 0.8))])
def test_value_matches_independent_straight_escape_maximum(g, pt):
    """Independent check: max over constant evader headings of the capture time against
    the partition's pursuer (rotation_escape_value) equals the characteristic value."""
    v_num, psi = rotation_escape_value(g.params, *pt)
    v = g.value(*pt)
    assert v_num == pytest.approx(v, abs=0.02 + 0.005 * v)
    # the evader's optimal heading (6.13) achieves that maximum (the maximum is flat in psi)
    import numpy as np

    from ddr_pursuit.controller.capture.rotation import _times
    t_grid = np.arange(0.0, 3 * v + 5, 0.004 * g.params.b / g.params.vp_max)
    t_ours = float(_times(g.params, pt[0], pt[1], np.array([g.evader_heading(*pt)]), t_grid)[0])
    assert t_ours == pytest.approx(v_num, abs=0.01 + 0.002 * v)


def test_thesis_region_three_value_is_beaten_by_a_straight_escape():
    """Finding: the thesis's tributary (radial evader, eq. 6.57-6.67) gives 2.965 s at
    (1.2, 1.2); a straight-line evader, then the singular US, forces 3.107 s."""
    p = P
    r, phi = math.hypot(1.2, 1.2), math.atan2(1.2, 1.2)
    sigma = p.b * phi / p.vp_max
    thesis = (r + p.ve_max * sigma - p.l) / (p.vp_max - p.ve_max) + sigma
    assert thesis == pytest.approx(2.9649, abs=1e-3)
    # evader: one realistic-space heading (v2 = theta_p - psi_e, 6.2) until the US, then straight away
    x, y, t, theta, dt = 1.2, 1.2, 0.0, 0.0, 1e-3
    psi_e = -G.evader_heading(1.2, 1.2)
    on_us = False
    while x * x + y * y > p.l ** 2:
        c = G.control(x, y)
        on_us = on_us or x <= 0.0
        v2 = 0.0 if on_us else theta - psi_e
        dx, dy = f(p, x, y, c, v2)
        theta += dt * (CONTROL_SIGNS[c][1] - CONTROL_SIGNS[c][0]) * p.vp_max / (2 * p.b)
        x, y, t = x + dt * dx, y + dt * dy, t + dt
    assert t > thesis + 0.1
    assert t == pytest.approx(G.value(1.2, 1.2), rel=0.01)
    assert G.value(1.2, 1.2) == pytest.approx(3.1073, abs=1e-3)
