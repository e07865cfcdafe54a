"""Lookup-table policy: save/load, parameter check, agreement with the exact classifier."""
import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.capture.primary import primary_point, switch_time, ts_point
from ddr_pursuit.controller.capture.table import region1_radius
from ddr_pursuit.controller.errors import ParameterError, TableError, TableMismatchError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import BACKWARD, CCW, CW, FORWARD, STOP

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
G = CaptureGame(P)
T = CapturePolicyTable.build(G, resolution=0.01)


def surface_distance(p, x, y):
    """Distance [m] from (|x|, |y|) to the region-I boundary (TS, barrier, s_c line, circle) and the axes."""
    ax, ay = abs(x), abs(y)
    pts = [ts_point(p, p.s_c + (p.S - p.s_c) * k / 400) for k in range(401)]
    tb = min(switch_time(p, p.S), p.l / p.ve_max)
    pts += [primary_point(p, p.S, tb * k / 200) for k in range(201)]
    pts += [primary_point(p, p.s_c, p.l / p.ve_max * k / 200) for k in range(201)]
    d = min(math.hypot(ax - px, ay - py) for px, py in pts)
    return min(d, ax, ay, math.hypot(ax, ay) - p.l)


def test_save_load_round_trip(tmp_path):
    path = tmp_path / "capture.npz"
    T.save(path)
    t2 = CapturePolicyTable.load(path, P)
    assert (t2.n, t2.resolution, t2.half_width) == (T.n, T.resolution, T.half_width)
    rng = random.Random(2)
    for _ in range(2000):
        x, y = rng.uniform(-3, 3), rng.uniform(-3, 3)
        if y != 0.0:
            assert t2.control(x, y) == T.control(x, y)


@pytest.mark.parametrize("other", [CaptureParams(1.0, 0.51, 1.0, 1.0), CaptureParams(1.0, 0.5, 1.0, 1.2),
                                   CaptureParams(1.0, 0.5, 0.9, 1.0), CaptureParams(1.0, 0.5, 1.0, 1.0, r=0.1)])
def test_load_with_other_params_raises(tmp_path, other):
    path = tmp_path / "capture.npz"
    T.save(path)
    with pytest.raises(TableMismatchError):
        CapturePolicyTable.load(path, other)


def test_load_of_a_foreign_file_raises(tmp_path):
    path = tmp_path / "junk.npz"
    np.savez(path, cells=np.zeros((3, 3)))
    with pytest.raises(TableError):
        CapturePolicyTable.load(path, P)
    assert issubclass(TableMismatchError, TableError) and issubclass(TableError, ValueError)


def test_build_refuses_a_table_that_misses_region_one():
    with pytest.raises(ParameterError):
        CapturePolicyTable.build(G, half_width=0.9 * region1_radius(P))
    with pytest.raises(ParameterError):
        CapturePolicyTable.build(G, resolution=float("nan"))


def test_non_finite_input_gives_stop_and_never_raises():
    for bad in (float("nan"), float("inf"), -float("inf")):
        assert T.control(bad, 1.0) == STOP
        assert T.control(1.0, bad) == STOP
        assert T.control(bad, bad) == STOP


def test_far_away_fallback_turns_towards_the_evader():
    big = 1e6
    assert T.control(big, big) == CW and T.control(-big, big) == CCW
    assert T.control(big, -big) == CCW and T.control(-big, -big) == CW
    assert T.control(0.0, big) == FORWARD and T.control(0.0, -big) == BACKWARD
    for x, y in ((big, big), (-big, big), (big, -big), (-big, -big), (50.0, 3.0), (2.0, 40.0)):
        assert T.control(x, y) == G.control(x, y)


@settings(max_examples=150, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4))
def test_table_agrees_with_exact_classifier_away_from_surfaces(x, y):
    if x * x + y * y <= P.l ** 2 * 1.0001 or y == 0.0:
        return
    if surface_distance(P, x, y) <= 3 * T.resolution:
        return
    assert T.control(x, y) == G.control(x, y)


def test_disagreement_rate_on_random_states_is_small_and_only_near_surfaces():
    rng = random.Random(4)
    n, bad, far = 3000, 0, 0
    for _ in range(n):
        x, y = rng.uniform(-3, 3), rng.uniform(-3, 3)
        if x * x + y * y <= P.l ** 2:
            continue
        if T.control(x, y) != G.control(x, y):
            bad += 1
            if surface_distance(P, x, y) > 2 * T.resolution:
                far += 1
    print(f"table/exact disagreement: {bad}/{n} random states in [-3, 3]^2, {far} farther than 2 cells from a surface")
    assert far == 0
    assert bad / n < 0.01


def test_lookup_allocates_nothing_that_survives():
    import tracemalloc
    xs = [(0.3 + 0.001 * k, 1.7 - 0.0005 * k) for k in range(500)]
    for x, y in xs:
        T.control(x, y)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for x, y in xs:
        T.control(x, y)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0
                and "table.py" in str(s.traceback))
    assert grown == 0


@pytest.mark.parametrize("start", [(1.2, 1.2), (0.5, 1.5), (-2.0, -1.0), (0.3, 3.0)])
def test_table_driven_pursuer_at_100_hz_captures_the_optimal_evader_in_the_value_time(start):
    """Closed loop as the controller runs it: table lookup every 10 ms, controls held."""
    from ddr_pursuit.controller.wheels import CONTROL_SIGNS
    dt = 0.01
    t_tab = CapturePolicyTable.build(G, us_band=P.vp_max * dt / P.b)
    x, y = start
    v0, t = G.value(x, y), 0.0
    while x * x + y * y > P.l ** 2 and t < 3 * v0:
        su1, su2 = CONTROL_SIGNS[t_tab.control(x, y)]
        h = G.evader_heading(x, y)
        w = (su2 - su1) * P.vp_max / (2 * P.b)
        v = (su1 + su2) * P.vp_max / 2
        for _ in range(10):  # plant integrated finer than the control period
            x, y = (x + dt / 10 * (w * y + P.ve_max * math.sin(h)),
                    y + dt / 10 * (-w * x - v + P.ve_max * math.cos(h)))
        t += dt
    assert t == pytest.approx(v0, rel=0.02, abs=2 * dt)
