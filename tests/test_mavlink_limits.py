"""The vehicle's limits (PARAM_REQUEST_READ), the setpoint clip to them, and stream requests at what is granted.

Pure objects on a simulated clock (no socket). The ArduPilot facts they encode are checked against the real
firmware in hil_tests/test_sitl_rover.py: 100 Hz refused at a 50 Hz loop, 40 Hz granted, stock
ATC_STR_RAT_MAX 120 deg/s, ATC_ACCEL_MAX 1 m/s^2, ATC_DECEL_MAX 0 (= the accel limit).
"""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.dialect import mavlink
from ddr_pursuit.bridge.mavlink.limits import FAILSAFE, PARAMS, VehicleLimits, law_model
from ddr_pursuit.bridge.mavlink.setpoint import SetpointWriter
from ddr_pursuit.bridge.mavlink.streams import StreamRequests
from ddr_pursuit.controller.params import RobotParams
from ddr_pursuit.runtime.bringup.mavlink_steps import limit_warnings

S = 1_000_000_000
STOCK = {"SCHED_LOOP_RATE": 50.0, "WP_SPEED": 3.0, "CRUISE_SPEED": 3.0, "ATC_STR_RAT_MAX": 120.0,
         "ATC_STR_ACC_MAX": 120.0, "ATC_ACCEL_MAX": 1.0, "ATC_DECEL_MAX": 0.0}
LPN, ATT, GPI = 32, 30, 33
DENIED, ACCEPTED = mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_ACCEPTED


def stock():
    lim = VehicleLimits(1, 1)
    for k, v in STOCK.items():
        lim.on_param(k, v)
    return lim


# -- limits --------------------------------------------------------------------------------------------
def test_limits_are_asked_in_four_rounds_at_most_and_read_in_si_units():
    lim = VehicleLimits(1, 1)
    sent = []
    for k in range(0, 10 * 100):                      # 10 s at 100 Hz, an autopilot that never answers
        m = lim.due(k * S // 100)
        if m is not None:
            sent.append(m.param_id)
    # the failsafe parameters once (bringup's advice), never waited for
    assert len(sent) == 4 * len(PARAMS) + len(FAILSAFE) and sent.count("FS_GCS_ENABLE") == 1
    assert not lim.settled(4 * S) and lim.settled(5 * S)
    assert lim.missing == list(PARAMS) and lim.turn_rate_max is None   # nothing assumed
    lim = stock()
    assert lim.complete and lim.due(0).param_id == "FS_GCS_ENABLE"      # complete: only the failsafe is asked
    assert lim.turn_rate_max == pytest.approx(math.radians(120.0)) and lim.speed_max == 3.0
    assert lim.decel_max == lim.accel_max == 1.0                         # ATC_DECEL_MAX 0: the accel limit
    assert lim.loop_hz == 50.0
    lim.on_param("ATC_ACCEL_MAX", math.nan)                              # a non-finite answer is not taken
    assert lim.accel_max == 1.0


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1, max_size=60),
       st.integers(5, 50))
def test_no_setpoint_exceeds_what_the_vehicle_would_clip(wheels, dt_ms):
    lim = stock()
    w = SetpointWriter(RobotParams(vp_max=3.0, b=0.19, r=0.065), 1, 1, limits=lim)
    last_v = last_r = 0.0
    for k, (wl, wr) in enumerate(wheels):
        m = w.fill(wl, wr, k * dt_ms)
        dt = 0.0 if k == 0 else dt_ms * 1e-3
        assert math.isfinite(m.vx) and math.isfinite(m.yaw_rate)
        assert abs(m.vx) <= 3.0 and abs(m.yaw_rate) <= math.radians(120.0) + 1e-12
        assert abs(m.vx - last_v) <= 1.0 * dt + 1e-9                     # ATC_ACCEL_MAX = ATC_DECEL_MAX = 1
        assert abs(m.yaw_rate - last_r) <= math.radians(120.0) * dt + 1e-9
        last_v, last_r = m.vx, m.yaw_rate
    stop = w.fill_stop(len(wheels) * dt_ms)
    assert stop.vx == 0.0 and stop.yaw_rate == 0.0                       # the stop is never slewed


def test_a_pivot_is_clipped_to_the_turn_rate_and_counted():
    w = SetpointWriter(RobotParams(vp_max=1.95, b=0.19, r=0.065), 1, 1, limits=stock())
    for k in range(200):                                                 # 2 s of a full pivot at 100 Hz
        m = w.fill(-30.0, 30.0, k * 10)
    assert m.type_mask == 0x05FF and m.yaw_rate == pytest.approx(-math.radians(120.0))  # not 10.3 rad/s
    assert w.clipped["turn_rate"] == 200 and w.clipped["turn_accel"] > 0


def test_limit_warnings_name_the_value_to_set():
    warn = " ".join(limit_warnings(stock(), vp=1.95, b=0.19, rate_hz=100.0, r=0.065))
    assert "ATC_STR_RAT_MAX 120 deg/s caps the pivot at 2.09 rad/s of the 10.26 the law plans" in warn
    assert "set ATC_STR_RAT_MAX = 589" in warn and "track_width = 1.862" in warn
    assert "as robot.max_wheel_accel that is 15.4 rad/s^2" in warn       # 1 m/s^2 / 0.065 m, not told
    assert "ATC_ACCEL_MAX = 1 m/s^2" in warn and "ATC_DECEL_MAX = 0 (= ATC_ACCEL_MAX)" in warn
    assert "SCHED_LOOP_RATE = 125" in warn
    assert limit_warnings(stock(), vp=0.4, b=0.2, rate_hz=40.0) == []  # a robot file inside every limit


def test_the_law_model_is_the_vehicles_wheel_model_in_the_laws_units():
    """ATC_STR_RAT_MAX 120 deg/s on a Vp 1.95 m/s, b 0.19 m file: b' = Vp / 2.094 rad/s = 0.931 m; WP_SPEED 3
    is above Vp; the wheel bound min(1 m/s^2 / r, 2.094 rad/s^2 x b' / r) = 1 / 0.1 = 10 rad/s^2."""
    m = law_model(stock(), vp=1.95, b=0.19, r=0.1)
    assert m.vp == 1.95 and m.b == pytest.approx(1.95 / math.radians(120.0)) and m.changes(1.95, 0.19)
    assert m.accel_max == pytest.approx(10.0) and "track_width = 1.862" in m.why[0]
    lim = stock()
    lim.on_param("WP_SPEED", 1.0)                       # below the file's Vp: the speed falls, the track with it
    lim.on_param("ATC_STR_ACC_MAX", 30.0)               # the turn acceleration binds: 0.5236 x 0.4775 / 0.1
    m = law_model(lim, vp=1.95, b=0.19, r=0.1)
    assert m.vp == 1.0 and m.b == pytest.approx(1.0 / math.radians(120.0))
    assert m.accel_max == pytest.approx(math.radians(30.0) * m.b / 0.1) and "WP_SPEED = 1 m/s" in m.why[0]
    inside = law_model(stock(), vp=1.5, b=1.5 / math.radians(120.0), r=0.05)   # the example: already the vehicle's
    assert not inside.changes(1.5, 1.5 / math.radians(120.0)) and inside.why == ()
    assert law_model(VehicleLimits(1, 1), vp=2.0, b=0.2, r=0.1) == type(inside)(2.0, 0.2, None, ())  # none read


def test_bringup_names_the_gcs_failsafe_that_stops_the_rover_after_a_sigkill():
    lim = stock()
    assert not any("FS_GCS" in w for w in limit_warnings(lim, vp=0.4, b=0.2, rate_hz=40.0))  # not read: silent
    for k, v in (("FS_GCS_ENABLE", 0.0), ("FS_GCS_TIMEOUT", 5.0), ("FS_TIMEOUT", 1.5), ("FS_ACTION", 2.0)):
        lim.on_param(k, v)
    warn = " ".join(limit_warnings(lim, vp=0.4, b=0.2, rate_hz=40.0, sysid=7))
    assert "FS_GCS_ENABLE = 0" in warn and "set FS_GCS_ENABLE = 1, FS_GCS_TIMEOUT = 1.5, FS_TIMEOUT = 0.5" in warn
    assert "MAV_GCS_SYSID (SYSID_MYGCS before 4.7) = 7" in warn
    lim.on_param("FS_GCS_ENABLE", 1.0)                  # on, but 5 + 1.5 s: slower than Guided's own 3 s
    assert "FS_GCS_TIMEOUT = 5 s + FS_TIMEOUT = 1.5 s" in " ".join(limit_warnings(lim, vp=0.4, b=0.2, rate_hz=40.0))
    lim.on_param("FS_GCS_TIMEOUT", 1.0)
    lim.on_param("FS_TIMEOUT", 0.5)
    assert limit_warnings(lim, vp=0.4, b=0.2, rate_hz=40.0) == []


# -- streams ---------------------------------------------------------------------------------------------------
def run_streams(req, seconds, answer, arrive, dt=S // 100):
    """Step ``req`` for ``seconds`` [s]: ``answer(msg) -> result or None`` (ACK), ``arrive(system, msg_id, rate)``
    messages per tick at the rate granted; returns the requests sent."""
    granted, sent = {}, []
    for k in range(int(seconds * S / dt)):
        now = k * dt
        m = req.due(now)
        if m is not None:
            sent.append(m)
            r = answer(m)
            if r is not None:
                req.on_ack(m.target_system, m.command, r)
                if r == ACCEPTED:
                    granted[(m.target_system, int(m.param1))] = 1e6 / m.param2
        for (sysid, mid), hz in list(granted.items()) + [((s, i), h) for (s, i), h in arrive.items()]:
            if k % max(1, round(100 / hz)) == 0:
                req.note(sysid, mid)
    return sent


def ardupilot(loop_hz=50.0):
    """ArduPilot's answer to SET_MESSAGE_INTERVAL from system 1; system 2 (a follow target) never answers."""
    def answer(m):
        if m.target_system != 1:
            return None
        return DENIED if 1e6 / m.param2 > 0.8 * loop_hz + 1e-9 else ACCEPTED
    return answer


def test_a_refused_rate_falls_back_to_the_granted_one_with_few_requests():
    req = StreamRequests([(1, 1, LPN), (1, 1, ATT), (2, 1, GPI)], 100.0)
    sent = run_streams(req, 10.0, ardupilot(), {(2, GPI): 20.0})
    by = {(s.system, s.msg_id): s for s in req.streams}
    for key in ((1, LPN), (1, ATT)):
        s = by[key]
        assert s.refusals == 1 and s.rate_hz == 40.0 and s.requests == 2 and s.verified
    ev = by[(2, GPI)]
    assert ev.result == -1 and ev.verified and ev.requests == 1           # no ACK: its arrivals verify it
    assert len(sent) == 5 and req.verified                                # 10 s: five requests in all, then none


def test_a_known_loop_rate_avoids_the_refusal():
    req = StreamRequests([(1, 1, LPN), (1, 1, ATT)], 100.0)
    req.set_loop_rate(50.0)
    run_streams(req, 5.0, ardupilot(), {})
    assert all(s.refusals == 0 and s.rate_hz == 40.0 and s.requests == 1 for s in req.streams) and req.verified


def test_an_autopilot_that_refuses_everything_is_not_stormed():
    req = StreamRequests([(1, 1, LPN), (1, 1, ATT)], 100.0)
    sent = run_streams(req, 120.0, lambda m: DENIED, {})
    assert not req.verified and len(sent) <= 2 * 6                        # bounded: max_requests per stream
    assert all(s.rate_hz >= req.floor_hz for s in req.streams)
    assert "refused" in " ".join(req.problems())


def test_a_silent_autopilot_is_asked_twice_and_reported():
    req = StreamRequests([(1, 1, LPN)], 40.0)
    sent = run_streams(req, 60.0, lambda m: None, {(1, LPN): 1.0})      # stock 1 Hz, no ACK
    assert len(sent) == 2 and not req.verified
    assert "not acknowledged" in " ".join(req.problems())


def test_a_rate_reset_by_a_ground_station_is_asked_again_with_backoff():
    req = StreamRequests([(1, 1, LPN)], 40.0)
    arrive = {}
    granted = run_streams(req, 4.0, ardupilot(), arrive)
    assert req.verified and len(granted) == 1
    # REQUEST_DATA_STREAM elsewhere: 4 Hz from now on, the autopilot still accepts (and then keeps 4 Hz)
    n = 0
    for k in range(400, 400 + 60 * 100):
        m = req.due(k * S // 100)
        if m is not None:
            n += 1
            req.on_ack(1, m.command, ACCEPTED)
        if k % 25 == 0:
            req.note(1, LPN)
    assert 1 <= n <= 5 and not req.verified                                # re-asked, then given up: no storm


def test_bringup_against_a_stock_rover_warns_with_the_values_to_set():
    """The simulated Rover with its stock limits (the ones SITL reports): bringup reads them back, passes, and
    names each that costs capture time; its streams pass after the refusal of 100 Hz."""
    from ddr_pursuit.runtime.bringup.checks import PASS
    from ddr_pursuit.runtime.bringup.session import run_bringup
    from ddr_pursuit.runtime.robotfile import loads

    text = open("examples/ardupilot-rover.toml").read().replace("connect_timeout = 30.0", "connect_timeout = 5.0")
    said = []
    checks = {c.name: c for c in run_bringup(loads(text, source="rover.toml"), sil=True, say=said.append,
                                             sim_args=["--stock-limits"])["checks"]}
    lim = checks["limits"]
    assert lim.verdict == PASS and "ATC_STR_RAT_MAX 120" in lim.measured
    assert "ATC_ACCEL_MAX = 1 m/s^2" in lim.hint and "set ATC_DECEL_MAX = 3" in lim.hint
    assert "ATC_STR_RAT_MAX" not in lim.hint                  # the example's wheel model is the vehicle's
    assert any(s.startswith("warning: ATC_ACCEL_MAX") for s in said)
    assert checks["streams"].verdict == PASS     # granted after the refusal (the SIL sends 40 Hz as every 2nd tick)
