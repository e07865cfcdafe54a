"""The issue-21 evaders (sim.evaders): look-ahead and minimax on the value, juke, flee jitter."""
import math

import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.runtime.scenario import EVADERS
from ddr_pursuit.sim.evader import Observation
from ddr_pursuit.sim.evaders import EvaderContext, make_evader

P = CaptureParams(1.0, 0.5, 1.0, 1.0)


def _ctx(game=True):
    return EvaderContext(P.ve_max, P.vp_max, P.b, P.l, seed=4, capture_game=CaptureGame(P) if game else None)


def _obs(xe, ye, t=0.0, v=0.0, omega=0.0):
    o = Observation()
    o.t, o.xe, o.ye, o.v, o.omega = t, xe, ye, v, omega
    return o


@pytest.mark.parametrize("name", ["lookahead", "minimax", "juke", "jitter"])
def test_registered_full_speed_and_repeatable(name):
    assert name in EVADERS.names()
    a, b = make_evader(name, _ctx()), make_evader(name, _ctx())
    for k in range(30):
        o = _obs(2.0 + 0.01 * k, 1.0, t=0.05 * k)
        va, vb = a.velocity(o), b.velocity(o)
        assert va == vb and math.hypot(*va) == pytest.approx(P.ve_max)


@pytest.mark.parametrize("name", ["lookahead", "minimax"])
def test_value_evaders_need_the_capture_game(name):
    with pytest.raises(ParameterError, match="capture game"):
        make_evader(name, _ctx(game=False))


def test_lookahead_picks_the_best_value_a_horizon_ahead():
    ev = make_evader("lookahead", _ctx())
    o = _obs(0.3, 2.5)  # robot at the origin facing +x, still
    vx, vy = ev.velocity(o)
    g = CaptureGame(P)
    T = 0.3
    # its choice is the best of its 16 headings a horizon ahead with the robot still (v = omega = 0)
    from ddr_pursuit.controller.frames import to_reduced
    vals = []
    for k in range(16):
        h = 2 * math.pi * k / 16
        vals.append(g.value(*to_reduced(0.0, 0.0, 0.0, 0.3 + 0.5 * T * math.cos(h), 2.5 + 0.5 * T * math.sin(h))))
    chosen = g.value(*to_reduced(0.0, 0.0, 0.0, 0.3 + vx * T, 2.5 + vy * T))
    assert chosen == pytest.approx(max(vals))


def test_juke_crosses_the_heading_line_at_close_range_and_flees_far_away():
    ev = make_evader("juke", _ctx())
    vx, vy = ev.velocity(_obs(5.0, 0.5))  # far: straight away from the robot
    assert vx > 0.49
    ev.reset()
    vx, vy = ev.velocity(_obs(1.5, 0.3))  # close, left of the heading line (+x): towards its right side
    assert vy < 0.0 and vx > 0.0
    vx, vy = ev.velocity(_obs(1.5, -0.4))  # 0.4 l past the line: back across
    assert vy > 0.0


def test_jitter_is_flee_plus_a_seeded_error_held_for_its_period():
    ev = make_evader("jitter", _ctx())
    h = [math.atan2(*reversed(ev.velocity(_obs(3.0, 0.0, t=0.01 * k)))) for k in range(40)]
    assert len(set(round(x, 12) for x in h[:20])) == 1  # held 0.2 s
    assert h[0] != h[25] and all(abs(x) < 3.0 for x in h)  # a new draw, around the flee direction (0)
