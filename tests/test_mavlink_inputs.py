"""Received messages -> loop inputs (frames, stamps, evader sources) and the never-raise decoder."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.frames import ned_to_global
from ddr_pursuit.bridge.mavlink.inputs import NEVER, InputState

AP, EV = 1, 2
ORIGIN = (-353632620, 1491652370)


def pkt(msg, sysid=AP):
    return msg.pack(new_parser(sysid, 1))


def lpn(t, n, e, sysid=AP):
    return pkt(mavlink.MAVLink_local_position_ned_message(t, n, e, 0.0, 0.0, 0.0, 0.0), sysid)


def att(t, yaw):
    return pkt(mavlink.MAVLink_attitude_message(t, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))


def hb(sysid=AP, type_=mavlink.MAV_TYPE_GROUND_ROVER, mode=15):
    return pkt(mavlink.MAVLink_heartbeat_message(type_, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, mode, 4, 3), sysid)


def test_pose_from_local_position_and_attitude_in_controller_frame():
    s = InputState(AP, EV)
    s.feed(lpn(10, 3.0, 4.0), 100)
    assert s.pose_ns == NEVER                      # attitude still missing
    s.feed(att(10, math.pi / 2), 150)              # facing east
    assert (s.x, s.y) == (4.0, 3.0)
    assert s.theta == pytest.approx(0.0, abs=1e-6)   # float32 on the wire
    assert s.pose_ns == 100                        # the older of the two stamps


def test_pose_from_odometry_quaternion():
    s = InputState(AP, EV)
    yaw = math.pi                                  # facing south -> theta = -pi/2
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    nan9 = [math.nan] * 21
    m = mavlink.MAVLink_odometry_message(5000, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                         1.0, -2.0, 0.0, q, 0, 0, 0, 0, 0, 0, nan9, nan9, 0, 0, 0)
    s.feed(pkt(m), 9)
    assert (s.x, s.y) == (-2.0, 1.0)
    assert s.theta == pytest.approx(-math.pi / 2, abs=1e-6)
    assert s.pose_ns == 9


def test_evader_from_local_position_of_the_target_system_only():
    s = InputState(AP, EV)
    s.feed(lpn(1, 5.0, 6.0, sysid=3), 1)          # someone else: ignored
    assert s.ev_ns == NEVER
    s.feed(lpn(1, 5.0, 6.0, sysid=EV), 2)
    assert (s.ex, s.ey, s.ev_ns) == (6.0, 5.0, 2)


def test_evader_from_global_position_needs_the_origin():
    s = InputState(AP, EV)
    lat, lon = ned_to_global(10.0, -20.0, *ORIGIN)
    g = mavlink.MAVLink_global_position_int_message(1, lat, lon, 0, 0, 0, 0, 0, 0)
    s.feed(pkt(g, EV), 1)
    assert s.ev_ns == NEVER                        # no origin yet
    s.feed(pkt(mavlink.MAVLink_gps_global_origin_message(ORIGIN[0], ORIGIN[1], 0, 0)), 2)
    g.time_boot_ms = 2
    s.feed(pkt(g, EV), 3)
    assert s.ex == pytest.approx(-20.0, abs=0.02) and s.ey == pytest.approx(10.0, abs=0.02)


def test_origin_derived_from_own_global_and_local_position():
    s = InputState(AP, EV)
    s.feed(lpn(1, 100.0, 50.0), 1)
    lat, lon = ned_to_global(100.0, 50.0, *ORIGIN)
    s.feed(pkt(mavlink.MAVLink_global_position_int_message(1, lat, lon, 0, 0, 0, 0, 0, 0)), 1)
    assert s.lat0 == pytest.approx(ORIGIN[0], abs=2) and s.lon0 == pytest.approx(ORIGIN[1], abs=2)


def test_follow_target_requires_position_capability_bit():
    s = InputState(AP, EV)
    s.feed(pkt(mavlink.MAVLink_gps_global_origin_message(ORIGIN[0], ORIGIN[1], 0, 0)), 0)
    lat, lon = ned_to_global(1.0, 2.0, *ORIGIN)
    ft = mavlink.MAVLink_follow_target_message(1000, 0, lat, lon, 0.0, [0.0] * 3, [0.0] * 3,
                                               [1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3, 0)
    s.feed(pkt(ft, EV), 5)
    assert s.ev_ns == NEVER
    ft.est_capabilities = 1
    ft.timestamp = 1001
    s.feed(pkt(ft, EV), 6)
    assert s.ev_ns == 6 and s.ex == pytest.approx(2.0, abs=0.02)


def test_duplicate_or_reordered_sample_does_not_refresh_the_stamp():
    s = InputState(AP, EV)
    s.feed(lpn(500, 1.0, 1.0), 10)
    s.feed(lpn(500, 9.0, 9.0), 20)                 # same sender time: duplicate
    s.feed(lpn(400, 9.0, 9.0), 30)                 # older: reordered
    assert s.pos_ns == 10 and s.x == 1.0 and s.stats.stale_dropped == 2
    s.feed(lpn(100_000, 2.0, 2.0), 40)
    s.feed(lpn(3, 7.0, 7.0), 40 + 2_000_000_000)   # far back after 2 s of silence: the autopilot rebooted
    assert s.pos_ns == 40 + 2_000_000_000 and s.x == 7.0


def test_autopilot_heartbeat_tracked_but_not_gcs_or_other_systems():
    s = InputState(AP, EV)
    s.feed(hb(type_=mavlink.MAV_TYPE_GCS), 1)
    s.feed(hb(sysid=9), 2)
    assert s.hb_ns == NEVER
    s.feed(hb(mode=15), 3)
    assert s.hb_ns == 3 and s.custom_mode == 15 and s.stats.heartbeats_in == 1


def test_non_finite_position_is_ignored():
    s = InputState(AP, EV)
    s.feed(lpn(1, math.nan, 1.0), 1)
    assert s.pos_ns == NEVER


def test_garbage_and_crc_errors_are_counted_and_the_stream_recovers():
    s = InputState(AP, EV)
    good = lpn(7, 1.0, 2.0)
    bad_crc = bytearray(lpn(6, 5.0, 5.0))
    bad_crc[-1] ^= 0xFF
    s.feed(b"\x00\x13garbage\xfe\x01" + bytes(bad_crc) + good, 99)
    assert s.stats.bad_data >= 2 and s.stats.crc_errors >= 1
    assert s.pos_ns == 99 and s.x == 2.0


@given(st.lists(st.binary(max_size=300), max_size=8))
@settings(max_examples=200, deadline=None)
def test_arbitrary_bytes_never_raise(chunks):
    s = InputState(AP, EV)
    u = InputState(AP, EV)                            # the same bytes as UDP datagrams
    for i, c in enumerate(chunks):
        s.feed(c, i)
        u.feed(c, i, datagram=True)
    s.feed(hb() + lpn(1, 1.0, 2.0), 100)
    assert all(math.isnan(v) or math.isfinite(v) for v in (s.x, s.y, s.theta, s.ex, s.ey))
    u.feed(hb() + lpn(1, 1.0, 2.0), 100, datagram=True)  # and a valid datagram still gets through afterwards
    assert (u.x, u.y, u.pos_ns, u.hb_ns) == (2.0, 1.0, 100, 100)


@given(st.binary(min_size=1, max_size=64), st.integers(0, 40))
@settings(max_examples=100, deadline=None)
def test_valid_packet_with_corrupted_bytes_never_raises(noise, at):
    s = InputState(AP, EV)
    raw = bytearray(hb() + lpn(1, 1.0, 2.0) + att(1, 0.3))
    raw[at:at + len(noise)] = noise
    s.feed(bytes(raw), 1)
    assert all(math.isnan(v) or math.isfinite(v) for v in (s.x, s.y, s.theta))


def test_datagram_ending_in_a_partial_header_does_not_swallow_the_next_one():
    # A junk datagram ending in b"\xfd" + a length byte makes pymavlink wait for that many
    # bytes; on UDP each datagram holds whole packets, so the remainder is dropped instead.
    good = lpn(8, 1.0, 2.0)
    s = InputState(AP, EV)
    s.feed(b"junk\xfd\xf0\x00", 1, datagram=True)
    s.feed(good, 2, datagram=True)
    assert s.pos_ns == 2 and s.stats.bad_data >= 1
    stream = InputState(AP, EV)                    # the same bytes as a byte stream (TCP, serial)
    stream.feed(b"junk\xfd\xf0\x00", 1)
    stream.feed(good, 2)
    assert stream.pos_ns == NEVER                  # swallowed: why datagram framing matters


@given(st.lists(st.binary(max_size=200), max_size=6))
@settings(max_examples=100, deadline=None)
def test_any_junk_datagram_never_costs_the_following_valid_datagram(junk):
    s = InputState(AP, EV)
    for i, j in enumerate(junk):
        s.feed(j, i, datagram=True)
    s.feed(lpn(10**6, 1.0, 2.0), 99, datagram=True)
    assert s.pos_ns == 99 and s.x == 2.0


def test_a_peripherals_heartbeat_on_the_autopilots_sysid_does_not_keep_the_link_alive():
    # A camera / OSD / companion component on the vehicle's system id sends HEARTBEAT with
    # MAV_AUTOPILOT_INVALID: it must neither count as the autopilot being alive nor overwrite its mode.
    from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
    from ddr_pursuit.bridge.mavlink.inputs import NEVER, InputState

    enc = new_parser(1, 100)
    cam = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    ap = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           1, 15, 4, 3)
    s = InputState(1, 2)
    s.feed(cam.pack(enc), 10)
    assert s.hb_ns == NEVER and s.custom_mode == -1
    s.feed(ap.pack(new_parser(1, 1)), 20)
    s.feed(cam.pack(enc), 30)
    assert (s.hb_ns, s.custom_mode, s.autopilot) == (20, 15, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)


def test_an_evader_global_position_without_a_fix_is_not_a_position():
    # lat = lon = 0 is what a GPS without a fix reports (the rover's own one is already ignored):
    # projected about the origin it would put the evader thousands of km away.
    from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
    from ddr_pursuit.bridge.mavlink.inputs import NEVER, InputState

    s = InputState(1, 2)
    s.feed(mavlink.MAVLink_gps_global_origin_message(-353632620, 1491652370, 0, 0).pack(new_parser(1, 1)), 1)
    s.feed(mavlink.MAVLink_global_position_int_message(5, 0, 0, 0, 0, 0, 0, 0, 0).pack(new_parser(2, 1)), 2)
    assert s.ev_ns == NEVER
    ft = mavlink.MAVLink_follow_target_message(6, 1, 0, 0, 0.0, [0.0] * 3, [0.0] * 3, [1.0, 0, 0, 0],
                                               [0.0] * 3, [0.0] * 3, 0)
    s.feed(ft.pack(new_parser(2, 1)), 3)
    assert s.ev_ns == NEVER and math.isnan(s.ex)
