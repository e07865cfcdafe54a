"""Capture policy under quantised odometry and feedback latency: no chattering on the switching lines.

Reproduces the CAN finding (docs/notes/can.md) in-process: the runner's ``odometry=True``
feeds the loop a pose dead-reckoned from the plant's 4096-tick encoders and
``latency=n`` makes it ``n`` periods old (as feedback over a bus is). Before the
hysteresis in ``controller.policies.CapturePolicy`` these runs chattered on the
universal surface (e.g. 100 Hz, pose one period old: 399 switches, 14.4 s for a
6.55 s game) or never captured (latency 2: timeout after 40 s).
"""
import math

import pytest

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.policies import CapturePolicy
from ddr_pursuit.controller.wheels import BACKWARD, CCW, CW, FORWARD
from ddr_pursuit.sim import runner, scenarios

SC = scenarios.get("capture-default")


@pytest.mark.parametrize("dt", [0.01, 0.005])
def test_clean_plant_capture_time_is_the_game_value(dt):
    r = runner.run(SC, dt=dt)
    assert r.outcome == "captured"
    assert r.capture_time == pytest.approx(r.predicted_time, rel=0.01)
    assert r.switches <= 30


@pytest.mark.parametrize("dt", [0.01, 0.005])
@pytest.mark.parametrize("odometry", [False, True])
def test_pose_one_period_old_captures_without_chattering(dt, odometry):
    r = runner.run(SC, dt=dt, latency=1, odometry=odometry)
    assert r.outcome == "captured"
    assert r.switches <= 30  # before the fix: 399 / 13 (100 Hz), 827 / 141 (200 Hz)
    assert r.capture_time <= 1.07 * r.predicted_time


@pytest.mark.parametrize("dt", [0.01, 0.005])
def test_known_latency_sizes_the_band(dt):
    # two periods of latency: the default band (one period) is not enough, the documented one is
    opts = {"capture_options": {"policy": "exact", "latency": 2 * dt}}
    r = runner.run(SC, dt=dt, latency=2, odometry=True, pursuer_options=opts)
    assert r.outcome == "captured"
    assert r.switches <= 30  # without the option: 149 / 215 switches, 12.2 / 10.6 s
    assert r.capture_time <= 1.15 * r.predicted_time


#: capture time against the game's value [-] that no start phase reaches without chattering and every
#: chattering run exceeds: lockstep runs of this bench (time / value) without / with the watchdog probe,
#: which moves the start against the drives' 10 ms encoder grid: 100 Hz 1.016 / 1.015, 200 Hz 1.062 / 1.081
#: (1 / 21 switches); before the hysteresis fix the 200 Hz bench chattered, 131 switches and 1.28 (8.38 s)
CHATTER_FREE_TIME = 1.15


@pytest.mark.parametrize("probe", [False, True], ids=["no-probe", "probe"])
@pytest.mark.parametrize("hz", [100.0, 200.0])
def test_can_bench_with_plant_encoders_captures(hz, probe, run_rig):
    def encoders(tr, session):
        tr.bench.plant_encoders = True  # odometry from the plant's 4096-tick encoders

    # both start phases: the watchdog probe (~0.3 s) shifts the game's start against the encoder grid, a phase
    # sensitivity of the capture policy (0.12 s at 200 Hz here) that the bound must cover, not be tuned to
    s, _ = run_rig("can", rate_hz=hz, bus=f"virtual:integ-chatter-{int(hz)}-{probe}", at_tick=(1, encoders),
                   allow_no_drive_stop=not probe)
    assert s["outcome"] == "captured"
    assert s["switches"] <= 40  # before the fix (this bench): 16 / 131 switches, 6.60 / 8.38 s
    assert s["time"] <= CHATTER_FREE_TIME * s["predicted_time_to_capture"]


P = CaptureParams(1.0, 0.5, 0.25, 0.5)
T = CapturePolicyTable.build(CaptureGame(P), resolution=0.01)
DT_NS = 10_000_000  # 100 Hz: omega_max dt = 0.04 rad


def _at(pol, x, y, t_ns):
    """Step the policy with the evader at reduced (x, y) [m] (pursuer at the origin heading +y)."""
    # heading +y (theta = pi/2): reduced x = dx, reduced y = dy (eq. 6.2)
    pol.step(0.0, 0.0, math.pi / 2, x, y, 0.0, 0.0, t_ns)
    return pol.code


def test_hysteresis_holds_straight_only_against_a_reversal():
    y = -3.0
    e = 0.05  # beyond one cycle's wedge (0.04) but within two
    pol = CapturePolicy(T, P, singular_layer=False)  # the bang-bang adaptor's own hysteresis
    pol.reset()
    assert _at(pol, 0.5, y, 0) == CCW
    assert _at(pol, 0.03 * 3.0, y, DT_NS) == BACKWARD  # inside the wedge: straight at once
    # overshoot to the far side: the reversal (CW) is held off ...
    assert _at(pol, -e * 3.0, y, 2 * DT_NS) == BACKWARD
    # ... until the state is beyond the band
    assert _at(pol, -0.2 * 3.0, y, 3 * DT_NS) == CW
    # the same sense as the last rotation is not delayed (the evader pushing it off the line)
    pol.reset()
    assert _at(pol, 0.5, y, 0) == CCW
    assert _at(pol, 0.03 * 3.0, y, DT_NS) == BACKWARD
    assert _at(pol, e * 3.0, y, 2 * DT_NS) == CCW


def test_without_a_previous_rotation_nothing_is_held():
    pol = CapturePolicy(T, P, singular_layer=False)  # the bang-bang adaptor's own hysteresis
    pol.reset()
    assert _at(pol, 0.01, 3.0, 0) == FORWARD  # first step: the table's US wedge (0.01 rad)
    assert _at(pol, 0.15, 3.0, DT_NS) == CW


def test_resolution_options_are_validated():
    for kw in ({"position_resolution": -1.0}, {"heading_resolution": math.nan}, {"latency": math.inf},
               {"latency": 0.1}):  # omega_max = 4 rad/s: 0.4 rad > 0.25 rad
        with pytest.raises(ParameterError):
            CapturePolicy(T, P, **kw)
