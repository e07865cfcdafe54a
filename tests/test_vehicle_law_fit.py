"""At connect the capture law is rebuilt for the vehicle's wheel model (runtime.mavlink.fit_law_to_vehicle).

The limits are the stock ones ArduPilot Rover SITL reports (hil_tests/test_sitl_limits.py drives the same
against the firmware); the bridge is a stand-in that only counts the link being kept alive meanwhile.
"""
import math

import pytest

from ddr_pursuit.bridge.mavlink.limits import VehicleLimits
from ddr_pursuit.bridge.mavlink.setpoint import SetpointWriter
from ddr_pursuit.controller.session import TransportError
from ddr_pursuit.runtime.games import build_controller, games_for
from ddr_pursuit.runtime.mavlink import fit_law_to_vehicle
from ddr_pursuit.runtime.robotfile import loads

STOCK = {"SCHED_LOOP_RATE": 50.0, "WP_SPEED": 3.0, "CRUISE_SPEED": 3.0, "ATC_STR_RAT_MAX": 120.0,
         "ATC_STR_ACC_MAX": 120.0, "ATC_ACCEL_MAX": 1.0, "ATC_DECEL_MAX": 0.0}


def scenario(track_width=0.38, extra=""):
    """A Rover robot file: Vp = 19.5 x 0.1 = 1.95 m/s, the given track, target 0.5 m/s, capture at 1 m."""
    return loads(f"""[robot]
wheel_radius = 0.1
track_width = {track_width}
max_motor_speed = 19.5
{extra}
[game]
mode = "capture"
evader_speed = 0.5
capture_radius = 1.0
[output]
transport = "mavlink"
""", source="rover.toml").scenario()


class Bridge:
    def __init__(self, robot, **params):
        self.limits = VehicleLimits(1, 1)
        for k, v in dict(STOCK, **params).items():
            self.limits.on_param(k, v)
        self.robot = robot
        self.setpoint = SetpointWriter(robot, 1, 1, limits=self.limits)
        self.pumped = 0

    def receive(self, now_ns):
        self.pumped += 1

    def housekeeping(self, now_ns):
        pass


class Transport:
    seed = 0

    def __init__(self, sc, **params):
        self.bridge = Bridge(sc.params.robot, **params)

    def fault(self, now_ns):
        return None


def fit(sc, **params):
    games = games_for(sc)
    c = build_controller(sc, games)
    t = Transport(sc, **params)
    return c, t, games, fit_law_to_vehicle(t, c, sc, games)


def test_a_capped_turn_rate_rebuilds_the_law_for_the_wider_track_the_vehicle_has():
    sc = scenario()
    c, t, games, out = fit(sc)
    b = 1.95 / math.radians(120.0)                                  # Vp / ATC_STR_RAT_MAX = 0.931 m
    assert out["rebuilt"] and out["b"] == pytest.approx(b) and out["file_b"] == pytest.approx(0.19)
    assert c.params.b == pytest.approx(b) and c.params.vp_max == pytest.approx(1.95)
    assert games["capture"].params.b == pytest.approx(b)            # the summary's regions: the same game
    assert t.bridge.robot.b == pytest.approx(b) and t.bridge.setpoint.robot.b == pytest.approx(b)
    assert t.bridge.pumped >= 1                                     # the link read while the table was built
    # the law's pivot is now the vehicle's: full opposite wheels -> 2.09 rad/s, nothing clipped
    w = c.wheel_rate_max
    for k in range(200):                                            # 2 s at 100 Hz: past the turn-accel slew
        m = t.bridge.setpoint.fill(-w, w, 10 * k)
    assert -m.yaw_rate == pytest.approx(math.radians(120.0)) and t.bridge.setpoint.clipped["turn_rate"] == 0
    assert out["vehicle_accel_max"] == pytest.approx(10.0) and out["accel_source"] == "undeclared"


def test_a_file_inside_the_vehicles_limits_is_left_as_it_is_and_a_declared_accel_is_reported():
    sc = scenario(track_width=2 * 1.95 / math.radians(120.0), extra="max_wheel_accel = 12.0")
    c, t, games, out = fit(sc)
    assert not out["rebuilt"] and out["why"] == [] and c.params.b == sc.params.b
    assert out["accel_max"] == 12.0 and out["accel_source"] == "robot file"


@pytest.mark.parametrize("params, words", [
    ({"WP_SPEED": 0.4}, "WP_SPEED = 0.4 m/s is not above the target's 0.5 m/s"),
    ({"ATC_STR_RAT_MAX": 60.0}, "set ATC_STR_RAT_MAX >= 112 deg/s"),   # b' = 1.86 m > the 1 m capture circle
])
def test_a_game_the_vehicle_cannot_play_is_refused_with_the_value_to_set(params, words):
    with pytest.raises(TransportError, match=words):
        fit(scenario(), **params)


def test_a_link_that_fails_while_the_table_is_rebuilt_ends_the_connect():
    class Dead(Transport):
        def fault(self, now_ns):
            return "the simulated autopilot exited with status 1"

    sc = scenario()
    games = games_for(sc)
    with pytest.raises(TransportError, match="the link failed while the capture table was rebuilt"):
        fit_law_to_vehicle(Dead(sc), build_controller(sc, games), sc, games)
