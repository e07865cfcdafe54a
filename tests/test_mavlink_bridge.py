"""The bridge cycle over real UDP loopback against a scripted autopilot, with injected time.

The peer plays the autopilot (system 1) and the evader (system 2); the bridge's clock
is the test's ``now`` [ns], so timeouts are exact and nothing depends on wall time.
"""
import math
import select
import time

import pytest
from pymavlink.dialects.v20 import common as independent

from ddr_pursuit.bridge.mavlink.bridge import HALT_NO_HEARTBEAT, HALT_NO_POSE, HALT_NONE, HALT_NOT_GUIDED, MavlinkBridge
from ddr_pursuit.bridge.mavlink.dialect import mavlink, mavutil
from ddr_pursuit.bridge.mavlink.link import MavlinkLink
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import TrackParams

PRM = TrackParams(vp_max=1.0, ve_max=0.3, b=0.25, L=1.0)
MS = 1_000_000
KEY = bytes(range(7, 39))


class Peer:
    """Scripted autopilot + evader on one UDP socket, decoding with an independent parser."""

    def __init__(self, port, key=None):
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        self.ev = mavlink.MAVLink(self.conn, srcSystem=2, srcComponent=1)
        self.rx = independent.MAVLink(None)
        self.rx.robust_parsing = True
        if key is not None:
            for m in (self.conn.mav, self.ev):
                # a real signing clock (10 us since 2015): a new stream from the past is refused
                m.signing.secret_key, m.signing.sign_outgoing = key, True
                m.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            self.rx.signing.secret_key = key
        self.got = []
        self.mode = 15
        self.origin = True  # an EKF origin (Rover drops setpoints without one; so does the bridge)
        self.t_ms = 0

    def send_state(self, hb=True, pose=True, evader=True, xe=0.0, ye=0.0):
        self.t_ms += 20
        m = self.conn.mav
        if hb:
            m.heartbeat_send(mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, self.mode, 4)
            if self.origin:
                m.gps_global_origin_send(-353632620, 1491652370, 0, self.t_ms * 1000)
        if pose:  # rover 1 m east of the evader, facing north (track start theta = pi/2, phi = 0)
            m.local_position_ned_send(self.t_ms, ye, xe + 1.0, 0, 0, 0, 0)
            m.attitude_send(self.t_ms, 0, 0, 0.0, 0, 0, 0)
        if evader:
            self.ev.local_position_ned_send(self.t_ms, ye, xe, 0, 0, 0, 0)

    def raw(self, data):
        self.conn.write(data)

    def drain(self):
        while True:
            d = self.conn.recv()
            if not d:
                return self.got
            for msg in self.rx.parse_buffer(d) or []:
                self.got.append(msg)

    def of(self, type_):
        return [m for m in self.drain() if m.get_type() == type_]

    def close(self):
        self.conn.close()


def wait_readable(link, timeout=0.5):
    select.select([link.conn.port], [], [], timeout)


@pytest.fixture
def rig():
    made = []

    def make(key=None, **kw):
        link = MavlinkLink("udpin:127.0.0.1:0", source_system=1, key=key)
        c = PursuitController(mode="track", track=PRM, input_timeout_s=10.0).configure()
        c.activate()
        kw.setdefault("evader_local", True)  # the scripted evader shares the rover's EKF origin
        b = MavlinkBridge(link, c, PRM.robot, target_system=1, evader_system=2, **kw)
        p = Peer(link.local_port, key=key)
        made.append((link, p))
        return b, p

    yield make
    for link, p in made:
        link.close()
        p.close()


def step(b, p, now, **kw):
    """The peer publishes, then the bridge runs one cycle at ``now`` [ns]."""
    p.send_state(**kw)
    wait_readable(b.link)
    b.tick(now)
    p.drain()  # keep the peer's socket buffer from overflowing (it would drop datagrams)


def setpoints(p):
    return p.of("SET_POSITION_TARGET_LOCAL_NED")


def run_until_moving(b, p, t0=0):
    now = t0
    for i in range(50):
        now = t0 + i * 20 * MS
        step(b, p, now, xe=0.01 * i)
    assert b.halt == HALT_NONE
    sp = setpoints(p)
    assert any(s.vx != 0.0 or s.yaw_rate != 0.0 for s in sp), "controller never produced motion"
    return now


def test_heartbeat_loss_stops_the_robot_and_says_so(rig):
    b, p = rig()
    now = run_until_moving(b, p)
    last_hb = now
    for i in range(1, 200):  # pose keeps coming, heartbeats do not
        now = last_hb + i * 20 * MS
        step(b, p, now, hb=False, xe=0.5 + 0.01 * i)
        if now - last_hb > 3_000 * MS:
            break
    assert b.halt == HALT_NO_HEARTBEAT
    texts = [m.text for m in p.of("STATUSTEXT")]
    assert "ddr: halt: autopilot heartbeat lost" in texts
    p.got.clear()
    for _ in range(5):
        now += 20 * MS
        step(b, p, now, hb=False)
    sp = setpoints(p)
    assert len(sp) == 5 and all(s.vx == 0.0 and s.yaw_rate == 0.0 for s in sp)
    hbs = [m for m in p.got if m.get_type() == "HEARTBEAT"]
    assert all(h.system_status == mavlink.MAV_STATE_CRITICAL for h in hbs)
    now += 20 * MS
    step(b, p, now)  # the autopilot is back
    assert b.halt == HALT_NONE and "ddr: resumed" in [m.text for m in p.of("STATUSTEXT")]


def test_heartbeat_timeout_is_exact(rig):
    b, p = rig(heartbeat_timeout_s=1.0)
    step(b, p, 0)
    for now in (500 * MS, 1000 * MS):
        step(b, p, now, hb=False)
        assert b.halt != HALT_NO_HEARTBEAT
    step(b, p, 1000 * MS + 1, hb=False)
    assert b.halt == HALT_NO_HEARTBEAT


def test_pose_loss_stops_the_robot(rig):
    b, p = rig(pose_timeout_s=0.5)
    now = run_until_moving(b, p)
    p.got.clear()
    for _ in range(1, 40):
        now += 20 * MS
        step(b, p, now, pose=False)
    assert b.halt == HALT_NO_POSE
    assert "ddr: halt: pose lost" in [m.text for m in p.of("STATUSTEXT")]
    assert setpoints(p)[-1].vx == 0.0 and setpoints(p)[-1].yaw_rate == 0.0


def test_not_in_guided_sends_only_stop_setpoints(rig):
    b, p = rig()
    p.mode = 4  # HOLD
    for i in range(30):
        step(b, p, i * 20 * MS, xe=0.02 * i)
    assert b.halt == HALT_NOT_GUIDED and b.autopilot_mode == "HOLD"
    assert all(s.vx == 0.0 and s.yaw_rate == 0.0 for s in setpoints(p))


def test_one_setpoint_per_tick_and_heartbeat_at_1_hz_as_onboard_controller(rig):
    b, p = rig()
    n = 250  # 5 s at 50 Hz
    for i in range(n):
        step(b, p, i * 20 * MS, xe=0.01 * i)
    p.drain()
    sp = [m for m in p.got if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    hbs = [m for m in p.got if m.get_type() == "HEARTBEAT"]
    assert len(sp) == n
    assert len(hbs) == 5                               # t = 0, 1, 2, 3, 4 s
    h = hbs[0]
    assert (h.type, h.autopilot) == (mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID)
    assert h.get_srcComponent() == mavlink.MAV_COMP_ID_ONBOARD_COMPUTER == 191
    assert all(s.coordinate_frame == 8 and s.type_mask in (0x05E7, 0x05FF) for s in sp)
    assert all(m.get_header().incompat_flags == 0 for m in sp)  # unsigned link: no signature flag


def test_telemetry_named_values_and_mode_text(rig):
    b, p = rig(telemetry_period_s=0.5)
    for i in range(60):
        step(b, p, i * 20 * MS, xe=0.01 * i)
    p.drain()
    names = {m.name for m in p.got if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert names == {"mode", "region", "t_capture", "M"}
    ms = [m.value for m in p.got if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "mode"]
    assert set(ms) == {0.0}                            # MODE_TRACK
    assert "ddr: mode track" in [m.text for m in p.got if m.get_type() == "STATUSTEXT"]


def test_garbage_between_valid_packets_neither_crashes_nor_stalls(rig):
    b, p = rig()
    junk = [b"\xfd\xff\x00", b"\x00" * 50, bytes(range(256)), b"\xfe\x09garbage", b"\xfd" * 7]
    for i in range(100):
        p.raw(junk[i % len(junk)])
        step(b, p, i * 20 * MS, xe=0.01 * i)
    assert b.stats.bad_data > 0
    assert len(setpoints(p)) == 100                    # one per tick, no tick lost
    assert b.halt == HALT_NONE and b.inputs.pose_ns > 0


def test_signed_link_rejects_unsigned_commands_and_signs_everything(rig):
    b, p = rig(key=KEY)
    rogue = mavutil.mavlink_connection(f"udpout:127.0.0.1:{b.link.local_port}", source_system=1,
                                       source_component=190)
    try:
        for i in range(20):
            rogue.mav.command_long_send(1, 191, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            rogue.mav.set_mode_send(1, 1, 4)
            rogue.mav.set_position_target_local_ned_send(0, 1, 191, 8, 0x05E7, 0, 0, 0, 9, 0, 0, 0, 0, 0, 0, 0)
            step(b, p, i * 20 * MS, xe=0.01 * i)
        for _ in range(5):  # settle: the last datagrams may still be in flight
            wait_readable(b.link, 0.05)
            b.receive(20 * 20 * MS)
    finally:
        rogue.close()
    # every rogue message refused: by the signing policy, or (once the autopilot's heartbeat locked the peer)
    # dropped unread as a datagram from another address
    assert b.stats.rejected_unsigned + b.stats.foreign_datagrams == 60 and b.stats.foreign_datagrams > 0
    sp = setpoints(p)
    assert len(sp) == 20 and all(m.get_signed() for m in sp)   # verified by the peer's own key check
    assert b.halt == HALT_NONE                                  # the signed peer's telemetry went through


def test_stop_edge_sends_a_zero_setpoint(rig):
    b, p = rig()
    now = run_until_moving(b, p)
    p.got.clear()
    b.stop(now + 20 * MS)
    last = setpoints(p)[-1]
    assert last.vx == 0.0 and last.yaw_rate == 0.0


def test_bad_configuration_is_a_parameter_error():
    link = MavlinkLink("udpin:127.0.0.1:0")
    try:
        c = PursuitController(mode="track", track=PRM).configure()
        with pytest.raises(ParameterError):
            MavlinkBridge(link, c, PRM.robot, target_system=1, evader_system=1)
        with pytest.raises(ParameterError):
            MavlinkBridge(link, c, PRM.robot, heartbeat_timeout_s=math.nan)
    finally:
        link.close()


@pytest.mark.parametrize("url", ["foo", "udpin:127.0.0.1", "http://x:1", "udpin:127.0.0.1:99999", ""])
def test_bad_url_is_rejected(url):
    with pytest.raises(ParameterError):
        MavlinkLink(url)
