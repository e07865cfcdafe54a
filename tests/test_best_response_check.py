"""The best-response verification (tools/best_response.py) against HJI and at fast evaders.

The library's value is a saddle point only if no evader does better against the library
pursuer and no pursuer does better against the library evader. The searches must also be
able to fail: from a naive start they climb to the value, and against a degraded player
they find the gap.
"""
import math

import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.params import CaptureParams
from tools import best_response as br


def _naive(p, x0, y0, budget, h=0.005):
    g = CaptureGame(p)
    v = g.value(x0, y0)
    seg = max(v / 12.0, 0.25)
    return v, br.naive_evader_search(p, x0, y0, int(v / seg) + 2, seg, budget=budget, game=g, h=h,
                                     t_max=3.0 * v + 5.0)


def test_reduced_heading_follows_a_world_fixed_direction():
    # pursuer turning on the spot by +theta (ccw): a fixed world direction's bearing grows by theta
    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    x, y = br._flow(0.0, 2.0, 0.0, 1.0, 0.3)  # rotate ccw by 0.3 rad: the point's bearing grows by 0.3
    assert math.atan2(x, y) == pytest.approx(0.3, abs=1e-12)
    assert br.reduced_heading(0.0, 0.3) == pytest.approx(0.3)
    assert p.b == 1.0


def test_naive_evader_search_matches_hji_where_both_converge():
    """Ve = 0.5, b = l = 1 at (0, 3): the HJI value of docs/theory-check.md converges (4.135 / 4.164 s
    at h = 0.05 / 0.025, Richardson 4.184); the naive evader search, which starts from the thesis's
    radial escape (4.000 s), must climb to it without the library evader."""
    from tools.hji.refine import solve_capture

    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    v, (t_radial, t_best, _) = _naive(p, 0.0, 3.0, budget=120)
    assert t_radial == pytest.approx(4.0, abs=0.01)  # the thesis's US value
    hji = float(solve_capture(p, 0.1, R=4.0).value(0.0, 3.0))
    assert 4.0 < hji < 4.2
    assert t_best == pytest.approx(4.164, abs=0.03)  # the finest HJI grid
    assert abs(t_best - v) < 0.01 and t_best > hji - 0.03


@pytest.mark.parametrize("params, start", [((1.0, 0.9, 0.5, 1.0), (0.0, 1.45)),
                                           ((1.0, 0.95, 0.25, 1.0), (0.0, 1.35))])
def test_value_and_controls_at_fast_evaders_survive_both_best_responses(params, start):
    """Ve/Vp = 0.9 and 0.95 (where HJI stalls): no evader beats the library pursuer, no pursuer beats
    the library evader by more than 0.5 % of V, and the naive evader climbs from radial to V."""
    p = CaptureParams(*params)
    g = CaptureGame(p)
    r = br.verify_point(p, *start, h=0.01, budget=24, game=g, naive=False)
    assert r.self_play == pytest.approx(r.V, rel=0.005)
    assert r.T_E <= r.V * 1.005
    assert r.T_P >= r.V * 0.995
    v, (t_radial, t_best, _) = _naive(p, *start, budget=240, h=0.01)
    assert t_radial < 0.7 * v  # running away radially is far from optimal here
    assert t_best >= 0.98 * v


def test_the_pursuer_search_beats_a_radially_fleeing_evader():
    """Can fail: the radial evader is not optimal, so the pursuer's search from the library's play
    must find a capture below V."""
    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    g = CaptureGame(p)

    def radial():
        return lambda t, x, y, th: math.atan2(x, y) - th
    base = br.simulate(p, 1.2, 1.2, br.library_pursuer(p, 0.005, g), radial(), seg=0.25)
    t, _, _ = br.pursuer_best_response(p, 1.2, 1.2, base, seg=0.25, budget=60, game=g, evader=radial)
    assert t < g.value(1.2, 1.2) - 0.1


def test_backing_up_at_the_hji_disagreement_point_loses_to_ccw():
    """(1, 0.5, 1, 1) at (0.7, -0.8): HJI says backward, the library ccw. Backing up for 0.1 s and
    then playing the library's pursuer lets the best-responding evader hold out longer than V."""
    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    g = CaptureGame(p)
    assert g.classify(0.7, -0.8).control_name == "ccw"
    v = g.value(0.7, -0.8)
    lp = br.library_pursuer(p, 0.002, g)

    def pursue(t, x, y, a):
        return (-1.0, -1.0) if t < 0.1 else lp(t, x, y, a)
    play = br.simulate(p, 0.7, -0.8, pursue, br.library_evader(p, g, period=0.002), h=0.002, t_max=10.0)
    assert play.time > v + 0.3


def test_check_best_response_command(capsys):
    import json

    from tools.cli import main  # the product CLI plus the workshop's check

    rc = main(["check", "best-response", "--ve", "0.5", "--b", "1", "--budget", "4", "--json"])
    rows = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(rows) == 5
    assert all(abs(r["self_play"] / r["V"] - 1) < 0.01 for r in rows)
    assert main(["check", "best-response", "--budget", "2"]) == 2
    # every start of a splitting set is an escape: nothing to verify is a failure, not a pass
    assert main(["check", "best-response", "--ve", "0.787", "--b", "1", "--budget", "4", "--json"]) == 1


def test_a_pursuer_that_beats_the_library_evader_is_answered_by_the_evader_s_reply():
    """(1, 0.7, 1, 1) on the US: an open-loop pursuer catches the library's evader below V (it does
    not keep clear of the value's jump at the circle's non-usable part, thesis-notes finding 22),
    but the evader's best reply to that same pursuer holds out beyond V: the value stands."""
    p = CaptureParams(1.0, 0.7, 1.0, 1.0)
    r = br.verify_point(p, 0.0, p.y_c + 0.3, budget=40, naive=False)
    assert r.T_E <= r.V * 1.005
    assert r.T_P < 0.97 * r.V
    assert r.T_PE > r.V and not r.pursuer_beats_value
