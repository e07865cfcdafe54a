"""A robot file's gear ratio and wheel directions reach the wheel-command path (CAN out, odometry in)."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.runtime import CanOptions, RunOptions, run
from ddr_pursuit.runtime.options import WheelMap
from ddr_pursuit.runtime.robotfile import loads

#: a small base: 4:1 belts, the right motor mirrored, Vp = 125 x 0.0825 / 4 = 2.58 m/s
ROBOT = """
[robot]
wheel_radius = 0.0825
track_width = 0.42
gear_ratio = 4.0
direction_right = -1
max_motor_speed = 125.0
[game]
evader_speed = 1.0
capture_radius = 0.6
seconds = 8.0
[target]
evader = "straight"
start_ahead = 3.0
start_left = 0.0
"""


@settings(deadline=None)
@given(st.floats(0.01, 1000.0), st.sampled_from((1, -1)), st.sampled_from((1, -1)),
       st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_to_motor_and_back(gear, dl, dr, left, right):
    m = WheelMap(gear, dl, dr)
    ml, mr = m.to_motor(left, right)
    assert ml == pytest.approx(left * gear * dl) and mr == pytest.approx(right * gear * dr)
    wl, wr = m.to_wheel(ml, mr)
    assert wl == pytest.approx(left, abs=1e-9) and wr == pytest.approx(right, abs=1e-9)


@pytest.mark.parametrize("bad", [dict(gear=0.0), dict(gear=math.inf), dict(gear=math.nan), dict(left=0),
                                 dict(right=2)])
def test_a_bad_map_is_refused(bad):
    with pytest.raises(ValueError):
        WheelMap(**bad)


def _run(rf, bus: str, plant_map: WheelMap | None = None):
    """The robot over virtual CAN with emulated ODrives, lockstep; every motor command sent is recorded."""
    opts = RunOptions(transport="can", scenario=rf.scenario(), lockstep=True, sil=True, wheels=rf.wheel_map,
                      can=CanOptions(bus=bus), seconds=rf["game.seconds"])
    sent = []

    def on_open(tr, session):
        send = tr.drive.send_wheel_rates

        def record(left, right):
            sent.append((left, right))
            return send(left, right)
        tr.drive.send_wheel_rates = record
        if plant_map is not None:  # the real robot differs from what the file says
            tr.bench.plant.wheels = plant_map
    out = run(opts, on_open=on_open)
    return out, sent


def test_a_mirrored_right_motor_drives_straight_and_captures():
    rf = loads(ROBOT)
    out, sent = _run(rf, "virtual:wheelmap-ok")
    s = out.summary
    assert s["outcome"] == "captured" and s["exit_status"] == 0, s
    assert s["odometry_error"] < 0.01  # the motor positions are read back through the same map
    moving = [(l, r) for l, r in sent if abs(l) > 1.0 and abs(r) > 1.0]
    # driving forward: equal wheel rates, so the two motors turn opposite ways at 4x the wheel rate
    assert any(l > 0 > r and l == pytest.approx(-r) for l, r in moving)
    assert max(abs(v) for lr in sent for v in lr) <= 125.0 + 1e-9  # the motor limit, not the wheel's
    assert max(abs(v) for lr in sent for v in lr) > rf.vp / 0.0825 + 1.0  # above the wheel limit: geared up


def test_a_wrong_direction_in_the_file_spins_the_robot_instead():
    # the file says both motors turn forward, the robot's right motor is mirrored: no capture
    rf = loads(ROBOT.replace("direction_right = -1", "direction_right = 1"))
    out, _ = _run(rf, "virtual:wheelmap-wrong", plant_map=WheelMap(4.0, 1, -1))
    assert out.summary["outcome"] != "captured"
    assert out.summary["odometry_error"] > 0.5  # the odometry believes it drove; it turned on the spot
