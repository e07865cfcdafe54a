"""Closed loop against the SIL plant (lockstep clock): each mode does its job through the loop.

The controller sees only stamped positions; the evader velocity it needs in
track and band comes from its own alpha-beta estimator.
"""
from __future__ import annotations

import math

import pytest
from rigs import SilHarness, StepClock, default_params

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.loop import REASON_OK

PERIOD = 1_000_000  # [ns]


@pytest.fixture(scope="module")
def params():
    return default_params()


def _run(h, n, every=None):
    dists = []
    for _ in range(n):
        h.read_inputs()
        h.compute(h.clock())
        h.write_outputs()
        x, y, _ = h.plant.pose
        dists.append(math.hypot(h.evader.x - x, h.evader.y - y))
    return dists


def test_track_keeps_the_distance_with_the_estimated_velocity(params):
    h = SilHarness("track", PERIOD, params=params, clock=StepClock(step=PERIOD // 2))
    d = _run(h, 20_000)  # 20 s; the evader circles at 0.4 m/s
    L = params["track"].L
    assert max(abs(v - L) for v in d[2000:]) < 0.02
    c = h.controller
    assert c.reason == REASON_OK and c.code == 1  # M <= 0: the pursuer wins from here
    assert c.estimator.vx == pytest.approx(h.evader.vx, abs=0.01)
    assert c.estimator.vy == pytest.approx(h.evader.vy, abs=0.01)


def test_band_reaches_and_holds_the_goal_distance(params):
    h = SilHarness("band", PERIOD, params=params, clock=StepClock(step=PERIOD // 2))
    d = _run(h, 20_000)
    band = params["band"]
    goal, eps = 0.5 * (band.L_min + band.L_max), 0.25 * (band.L_max - band.L_min)  # BandStrategy defaults
    assert abs(d[-1] - goal) <= eps + 0.01
    assert all(band.L_min - 0.05 <= v <= band.L_max + 0.05 for v in d)
    assert h.controller.code == 2  # controller.band.PHASES index of "hold"


def test_capture_captures_again_and_again(params):
    table = CapturePolicyTable.build(CaptureGame(params["capture"]), resolution=0.01)
    h = SilHarness("capture", PERIOD, params=params, clock=StepClock(step=PERIOD // 2), capture_table=table)
    _run(h, 30_000)  # 30 s; the evader is put back 3 m away after each capture
    assert h.captures >= 4
    assert h.controller.faults == 0
