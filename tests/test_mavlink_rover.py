"""ArduPilot Rover as it is: stock 1 Hz streams, the EKF origin, Guided's type_mask reading, PX4 refused.

The bridge and the simulated Rover run in one process over UDP loopback, both on the
test's simulated clock (one tick = one physics period), so nothing depends on wall time.
Rover facts: Rover/GCS_Mavlink.cpp (SRn_POSITION / SRn_EXTRA1 default 1 Hz),
GCS_Common.cpp ``set_message_interval``, Rover/GCS_MAVLink_Rover.cpp
``handle_set_position_target_local_ned`` (notes in docs/notes/mavlink.md).
"""
import math
import select

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.bridge import (
    HALT_DISARMED,
    HALT_NO_ORIGIN,
    HALT_NO_POSE,
    HALT_NONE,
    HALT_NOT_ARDUPILOT,
    MavlinkBridge,
)
from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.inputs import InputState
from ddr_pursuit.bridge.mavlink.link import MavlinkLink
from ddr_pursuit.runtime.games import build_controller
from ddr_pursuit.runtime.mavlink import refuse_autopilot
from ddr_pursuit.sim.autopilot import WP_SPEED, SimAutopilot, rover_setpoint
from ddr_pursuit.sim.scenarios import get

DT_NS = 10_000_000  # 100 Hz: the simulated Rover's physics period and the loop's
LPN, ATT, GPI = 32, 30, 33


class Rig:
    """A bridge (controller activated) and a simulated Rover, stepped together."""

    def __init__(self, stream_rate_hz=100.0, bridge_kw=None, scenario="fig3.8", **sim_kw):
        self.sc = get(scenario)
        self.link = MavlinkLink("udpin:127.0.0.1:0", source_system=1)
        self.sim = SimAutopilot(f"udpout:127.0.0.1:{self.link.local_port}", self.sc, **sim_kw)
        self.controller = build_controller(self.sc)
        self.controller.activate()
        self.bridge = MavlinkBridge(self.link, self.controller, self.sc.params.robot, stream_rate_hz=stream_rate_hz,
                                    **(bridge_kw or {}))
        self.now = 0
        self.halts = []

    def run(self, seconds):
        sim, bridge = self.sim, self.bridge
        for _ in range(int(seconds * 1e9 / DT_NS)):
            sim.poll()
            if sim.started and not sim.ended:
                sim.step()
            sim.publish()
            sim.tick += 1
            select.select([self.link.conn.port], [], [], 0.002)
            bridge.tick(self.now)
            self.halts.append(bridge.halt)
            self.now += DT_NS
        return self

    def close(self):
        self.link.close()
        self.sim.close()


@pytest.fixture
def rig():
    made = []

    def make(**kw):
        r = Rig(**kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def test_stock_rate_rover_gets_its_streams_raised_and_then_drives(rig):
    # a capture start: the robot must drive the whole run (the chapter-3 start fig3.8, 3 % of speed margin,
    # is lost over this rig's one-tick round trip within 1.3 s, which ends the simulated game and the motion)
    r = rig(scenario="capture-default").run(0.5)
    assert r.sim.intervals[(1, LPN)] == 1 and r.sim.intervals[(1, ATT)] == 1   # 100 Hz now: every tick
    assert r.sim.intervals[(2, GPI)] == 1                                    # the evader's too
    assert r.sim.commands[mavlink.MAV_CMD_SET_MESSAGE_INTERVAL] == 3         # one request each, all ACCEPTED
    r.run(4.0)
    streams = r.bridge.streams
    assert streams.verified, streams.problems()
    assert all(abs(s.measured_hz - 100.0) < 5.0 for s in streams.streams)
    assert r.halts[-1] == HALT_NONE and r.sim.started
    assert r.sim.accepted > 300 and r.sim.ignored == 0
    assert math.hypot(*(a - b for a, b in zip(r.sim.plant.pose[:2], r.sc.pursuer_pose[:2]))) > 0.1  # it moved


def test_without_stream_requests_a_stock_rover_never_drives(rig):
    """The control: at 1 Hz the pose is older than the 0.5 s timeout most of the time."""
    r = rig(stream_rate_hz=0.0).run(3.0)
    assert r.bridge.streams is None
    assert HALT_NO_POSE in r.halts[-50:] and not r.sim.started


def test_request_data_stream_resets_the_rate_and_the_bridge_asks_again(rig):
    r = rig().run(3.0)
    assert r.bridge.streams.verified
    # a ground station on the same link asks for 4 Hz of everything (MAVProxy's default --streamrate)
    gcs = new_parser(255, 190)
    rds = mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_ALL, 4, 1)
    r.sim._handle(gcs.decode(bytearray(rds.pack(gcs))))
    assert r.sim.intervals[(1, LPN)] == 25
    r.run(2.5)
    low = r.bridge.streams.streams[0]
    assert low.requests >= 2                       # measured low, asked again ...
    r.run(2.5)
    assert r.sim.intervals[(1, LPN)] == 1 and r.bridge.streams.verified   # ... and got it back


def test_an_unanswered_request_is_reported(rig):
    r = rig()
    r.sim._command = lambda m: None                  # an autopilot that ignores COMMAND_LONG
    r.run(3.0)
    assert not r.bridge.streams.verified
    assert "not acknowledged" in " ".join(r.bridge.streams.problems())


def test_no_setpoint_is_taken_before_an_ekf_origin(rig):
    r = rig(origin=None).run(2.0)
    assert r.sim.accepted == 0 and r.sim.ignored_no_origin > 100      # Rover drops them, silently
    assert r.bridge.halt == HALT_NO_ORIGIN                            # and the bridge holds the stop
    assert r.sim.commands[mavlink.MAV_CMD_REQUEST_MESSAGE] >= 1       # asking for GPS_GLOBAL_ORIGIN
    gcs = new_parser(255, 190)
    o = mavlink.MAVLink_set_gps_global_origin_message(1, -353632620, 1491652370, 0, 0)
    r.sim._handle(gcs.decode(bytearray(o.pack(gcs))))
    r.run(3.0)
    assert r.bridge.halt == HALT_NONE and r.sim.accepted > 100 and r.sim.started


def test_the_bridge_halts_without_an_origin_even_with_a_pose():
    s = InputState(1, 2)
    b = MavlinkBridge.__new__(MavlinkBridge)
    b.inputs, b.hb_timeout_ns, b.pose_timeout_ns, b.require_guided = s, 10 ** 9, 10 ** 9, True
    b.require_armed = True
    s.hb_ns = s.pos_ns = s.att_ns = 0
    s.autopilot, s.custom_mode = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 15
    s.base_mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert b.halt_reason(1) == HALT_NO_ORIGIN
    s.lat0, s.lon0 = 1, 1
    assert b.halt_reason(1) == HALT_NONE
    s.base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED                  # disarmed: it follows nothing
    assert b.halt_reason(1) == HALT_DISARMED
    s.base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    s.autopilot = mavlink.MAV_AUTOPILOT_PX4
    assert b.halt_reason(1) == HALT_NOT_ARDUPILOT


def test_px4_is_refused_at_connect_with_the_reason():
    assert refuse_autopilot(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) is None
    why = refuse_autopilot(mavlink.MAV_AUTOPILOT_PX4)
    assert "PX4" in why and "heading" in why
    assert "only ArduPilot" in refuse_autopilot(mavlink.MAV_AUTOPILOT_GENERIC)


def test_the_evaders_local_position_is_not_used_by_default():
    """A second vehicle's LOCAL_POSITION_NED is relative to its own EKF origin (ArduPilot Follow ignores it)."""
    p = new_parser(2, 1)
    msg = mavlink.MAVLink_local_position_ned_message(10, 5.0, 6.0, 0, 0, 0, 0).pack(p)
    s = InputState(1, 2, evader_local=False)
    s.feed(msg, 1)
    assert s.ev_ns == -1 and s.evader_local_ignored == 1
    s = InputState(1, 2, evader_local=True)
    s.feed(msg, 1)
    assert (s.ex, s.ey) == (6.0, 5.0)


# -- Guided's reading of SET_POSITION_TARGET_LOCAL_NED (Rover/GCS_MAVLink_Rover.cpp) --------------
def _sp(mask, vx=0.0, vy=0.0, yaw=0.0, yaw_rate=0.0, frame=mavlink.MAV_FRAME_BODY_NED):
    return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, 0, 0, 0, vx, vy, 0,
                                                                 0, 0, 0, yaw, yaw_rate)


def test_rover_masks_named_cases():
    assert rover_setpoint(_sp(0x05E7, vx=-0.5, yaw_rate=0.3), 0.0) == (-0.5, 0.3, None)   # vel + rate: reverse ok
    assert rover_setpoint(_sp(0x05FF, yaw_rate=0.3), 0.0) == (0.0, 0.3, None)               # pivot
    v, r, h = rover_setpoint(_sp(0x0DE7, vx=-0.5, yaw_rate=0.3), 0.0)                       # heading from velocity:
    assert (v, r) == (0.5, 0.0) and h == pytest.approx(math.pi)                              # turns round, forward
    v, r, h = rover_setpoint(_sp(0x09E7, vx=0.5, yaw=1.0, yaw_rate=0.3), 0.2)               # vel + yaw: heading
    assert (v, r) == (0.5, 0.0) and h == pytest.approx(1.2)                                  # (+ yaw, body frame)
    assert rover_setpoint(_sp(0x01E7, vx=0.5, yaw=1.0, yaw_rate=0.3), 0.0) is None          # vel + yaw + rate: dropped
    assert rover_setpoint(_sp(0x0527, vx=0.5, yaw_rate=0.3), 0.0) is None                   # acceleration used
    assert rover_setpoint(_sp(0x05E4, vx=0.5), 0.0) is None                                 # position used
    assert rover_setpoint(_sp(0x05E7, vx=0.5, frame=mavlink.MAV_FRAME_GLOBAL), 0.0) is None  # frame
    assert rover_setpoint(_sp(0x05E7, vx=0.5, frame=mavlink.MAV_FRAME_LOCAL_OFFSET_NED), 0.0) is not None  # frame 7
    assert rover_setpoint(_sp(0x05E7, vx=5.0), 0.0)[0] == WP_SPEED                          # WP_SPEED clamp


@settings(max_examples=300, deadline=None)
@given(mask=st.integers(0, 0xFFFF), vx=st.floats(-10, 10), vy=st.floats(-10, 10), yaw=st.floats(-4, 4),
       rate=st.floats(-4, 4), frame=st.sampled_from([1, 7, 8, 9, 0, 6]))
def test_rover_setpoint_properties(mask, vx, vy, yaw, rate, frame):
    out = rover_setpoint(_sp(mask, vx, vy, yaw, rate, frame), 0.3)
    if out is None:
        return
    speed, yaw_rate, heading = out
    assert frame in (1, 7, 8, 9) and mask & 0x00C0                 # only ignored-acceleration, known frames
    assert abs(speed) <= WP_SPEED                                  # clamped
    assert heading is None or yaw_rate == 0.0                      # a heading command or a turn rate, not both
    if not mask & 0x0018 and mask & 0x0400 and mask & 0x0800:      # heading from velocity never reverses
        assert speed >= 0.0
    if not (mask & 0x0400) and not (mask & 0x0800):
        pytest.fail("velocity/yaw/yaw rate all used must be dropped")


def test_in_one_world_the_evader_is_read_at_float_precision_not_in_gps_steps(rig):
    """Issue 23 item 9: in the SIL (one world, one EKF origin) the bridge takes the evader's LOCAL_POSITION_NED,
    asked at the loop rate like the rest; GLOBAL_POSITION_INT's 1e-7 deg (1.1 cm) steps had let the controller
    judge a capture the simulated world missed by under a millimetre (1 of 6 loaded wall-clock runs)."""
    r = rig(bridge_kw={"evader_local": True}).run(2.0)
    assert (2, LPN) in {(s.system, s.msg_id) for s in r.bridge.streams.streams}
    assert r.sim.intervals[(2, LPN)] == 1                               # raised from the stock 1 Hz
    body = r.sim.body
    assert r.bridge.inputs.ex == pytest.approx(body.x, abs=0.02)         # the latest published, a tick old
    assert r.bridge.inputs.ex != round(r.bridge.inputs.ex, 2) or r.bridge.inputs.ey != round(r.bridge.inputs.ey, 2)


@pytest.mark.parametrize("sil", [True, False])
def test_a_sil_run_reads_the_evader_locally_a_real_one_does_not(sil):
    from ddr_pursuit.runtime.mavlink import MavlinkTransport
    from ddr_pursuit.runtime.options import MavlinkOptions
    t = MavlinkTransport(MavlinkOptions(url="udpin:127.0.0.1:0"), get("fig6.13"), sil=sil, lockstep=False,
                         rate_hz=100.0, seconds=1.0)
    try:
        assert t.evader_local is sil      # a real target's local position is about its own EKF origin
    finally:
        t.close()
