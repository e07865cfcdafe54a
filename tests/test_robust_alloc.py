"""Allocation-free steady state of the robust capture law configured for a real robot.

Same measurement as tests/test_loop_alloc.py (its ``_run``), with the prediction ring, the
wheel model (lag and acceleration bound) and the evader filter all in use.
"""
import gc
from array import array

import pytest
from rigs import SilHarness, StepClock, default_params
from test_loop_alloc import PERIOD, _run, _warm_up

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable, robust
from ddr_pursuit.controller.capture.robust import RobustCapturePolicy
from ddr_pursuit.controller.status import MODE_TRACK

W = 30_000  # ticks per window


def _windows(h, out, codes) -> None:
    """Three consecutive windows of ``W`` ticks: each within one block, at most one over the three."""
    stats0 = [s["collections"] for s in gc.get_stats()]
    total = 0
    for _ in range(3):
        _run(h, W + 1, out, codes)
        grown = out[3] - out[0]
        assert -1 <= grown <= 1, f"{grown} blocks allocated over {W} ticks"
        total += grown
    assert total <= 1, f"{total} blocks gained over {3 * W} ticks"
    assert [s["collections"] for s in gc.get_stats()] == stats0
REALISTIC = {"policy": "robust", "delay": 0.05, "noise": 0.02, "accel_max": 10.0, "tau": 0.05, "period": 0.001}


@pytest.mark.parametrize("opts", [REALISTIC, {"policy": "robust"}], ids=["realistic-robot", "ideal-robot"])
def test_robust_capture_steady_state_allocates_nothing(opts):
    params = default_params()
    table = CapturePolicyTable.build(CaptureGame(params["capture"]), resolution=0.01)
    gc.collect()
    clock = StepClock(step=PERIOD // 2)
    h = SilHarness("capture", PERIOD, params=params, clock=clock, capture_table=table,
                   controller_kw={"capture_options": opts})
    assert isinstance(h.controller.policies[2], RobustCapturePolicy)
    out = array("q", [0] * 6)
    codes = array("q", [0] * 102)
    _warm_up(h, out, codes)  # (past the law's one-time judgement of the robot: see there)
    stats0 = [s["collections"] for s in gc.get_stats()]
    # Three consecutive windows. With the wheel model (lag, acceleration bound) in use, the
    # float free list's level at the two sampling instants differs by one block now and then
    # (measured over three 100 000-tick windows: +1, 0, -1): that is not growth, a leak adds up
    # (one block a window: 3). So: every window within one block, and at most one over the three.
    total = 0
    for _ in range(3):
        _run(h, W + 1, out, codes)
        grown = out[3] - out[0]
        assert -1 <= grown <= 1, f"{grown} blocks allocated over {W} ticks"
        total += grown
    assert total <= 1, f"{total} blocks gained over {3 * W} ticks"
    assert [s["collections"] for s in gc.get_stats()] == stats0
    c = h.controller
    assert c.faults == 0 and h.captures >= 1  # real work: it caught the respawning evader
    h.close()


def test_robust_capture_with_the_exact_law_handover_at_a_fast_evader_allocates_nothing(monkeypatch):
    # Ve/Vp = 0.7: the US layer and region I's apex are played by the exact law on the predicted
    # state (called every tick); the respawning evader makes the harness go through both laws.
    # (the axis-only handover forced below reverses the wheels about 3 times a second on this respawning
    # evader, past the not-ideal latch of 2.5: the latch at its old 5 keeps both laws in play, which is
    # what this test measures; the latch itself is tested in test_robust_capture.py)
    monkeypatch.setattr(robust, "REV_LATCH", 5.0)
    params = default_params(ve_max=0.7)
    table = CapturePolicyTable.build(CaptureGame(params["capture"]), resolution=0.01)
    gc.collect()
    h = SilHarness("capture", PERIOD, params=params, clock=StepClock(step=PERIOD // 2), capture_table=table,
                   controller_kw={"capture_options": {"policy": "robust", "period": 0.001}})
    pol = h.controller.policies[2]
    assert isinstance(pol, RobustCapturePolicy) and pol._handover and pol._exact_everywhere
    # the axis-only handover (the ideal robot's mode at Ve/Vp <= 0.5 and 100 Hz), here at 0.7 so that
    # both laws and the switches between them run inside the measured windows
    pol._exact_everywhere = False
    out = array("q", [0] * 6)
    codes = array("q", [0] * 102)
    _run(h, 5000, out, codes)
    n0 = pol.handovers
    _windows(h, out, codes)
    assert pol.handovers > n0  # both laws played inside the measured windows
    assert h.controller.faults == 0 and h.captures >= 1
    h.close()


def test_track_fallback_band_hold_allocates_nothing():
    # the chapter-3 law's graceful degradation (TrackPolicy.band -> band_hold_unicycle), forced
    # on by a band far below the harness's distance error
    params = default_params()
    gc.collect()
    h = SilHarness("track", PERIOD, params=params, clock=StepClock(step=PERIOD // 2))
    pol = h.controller.policies[MODE_TRACK]
    pol.band = 1e-9
    out = array("q", [0] * 6)
    codes = array("q", [0] * 102)
    _run(h, 5000, out, codes)
    assert pol._chase  # the fallback is what runs
    _windows(h, out, codes)
    assert pol._chase and h.controller.faults == 0
    h.close()
