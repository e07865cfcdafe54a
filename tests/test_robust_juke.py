"""The robust capture law against evaders that cross its heading line, and a first turn seen late.

Lockstep simulated time only (tools.bench_robust.play, the policy stepped on stamps), never wall-clock.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.capture import robust as _rb
from ddr_pursuit.controller.capture.robust import build_capture_policy
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.runtime.games import capture_table
from tools import bench_robust as br

B = CaptureParams(1.0, 0.5, 0.25, 0.5)
_MS = 1_000_000


def test_a_juke_across_the_heading_line_in_the_apex_is_corrected_on_an_arc():
    # B told nothing, the juke evader from (0, 2.1) l: below y_c it runs across the heading line inside
    # region I's apex; the exact law's in-place corrections there reversed a wheel 4 times in 0.92 s
    r, ratio = br.play((B.vp_max, B.ve_max, B.b, B.l), (0.0, 2.1 * B.l), br.ROWS["ideal"], "robust-none",
                       evader="juke", seed=9)
    assert r.outcome == "captured" and ratio < 1.0
    assert br.reversals(r.col("wl"), r.col("wr"), B.vp_max) == 0
    assert _rb.APEX_ARC


def _policy(opts=None):
    t = capture_table(B)
    return build_capture_policy(t, B, lambda x, y: math.hypot(x, y), {"policy": "robust", "monitor": False,
                                                                     **(opts or {})})


def _first_turn(pol, lag_ticks, ticks):
    """``ticks`` steps at 100 Hz on an ideal unicycle (B: b = 0.25, r = 1), the evader still at (1, 3) [m] to
    its left, the whole observation ``lag_ticks`` periods late; per step (model turn [rad], ideal?, delay [s])."""
    x = y = th = 0.0
    hist, out = [], []
    for k in range(ticks):
        hist.append((x, y, th))
        xo, yo, tho = hist[max(0, len(hist) - 1 - lag_ticks)]
        pol.step(xo, yo, tho, 1.0, 3.0, math.nan, math.nan, k * 10 * _MS)
        out.append((abs(pol._st_m), pol._ideal_ok, pol._delay))
        v = 0.5 * (pol.left + pol.right)
        w = (pol.right - pol.left) / (2.0 * B.b)
        x += v * math.cos(th + 0.005 * w) * 0.01
        y += v * math.sin(th + 0.005 * w) * 0.01
        th += w * 0.01
    return out


def test_a_first_turn_not_seen_after_its_dead_time_says_the_robot_is_not_ideal_before_the_share_test():
    # 50 ms nobody declared on ideal wheels: they beat the default 6 rad/s^2 model, so by START_TURN the
    # late heading showed its share; the dead time says it while the model has turned START_DEAD
    steps = _first_turn(_policy(), 5, 20)
    early = [s for s in steps if _rb.START_DEAD <= s[0] < _rb.START_TURN]
    assert early and all(not ok and d == _rb.START_AGE for _, ok, d in early)
    # a heading seen one or two periods late shows the turn by then: still the ideal robot, no age assumed
    for lag in (0, 1, 2):
        steps = _first_turn(_policy(), lag, 20)
        assert steps[-1][0] >= _rb.START_TURN and all(ok and d == 0.0 for _, ok, d in steps)
