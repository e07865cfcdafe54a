"""Wheel commands -> Guided setpoint, and MAVLink 2 framing checked by pymavlink's own decoder."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as independent  # another generated module: an independent decoder

from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.setpoint import TYPE_MASK_VEL_YAWRATE, TYPE_MASK_YAWRATE, SetpointWriter, wheels_to_body
from ddr_pursuit.controller.params import RobotParams

ROBOT = RobotParams(vp_max=1.0, b=0.25, r=0.1)


def test_straight_ahead_is_forward_speed_without_yaw_rate():
    vx, yr, mask = wheels_to_body(5.0, 5.0, ROBOT)          # 5 rad/s * 0.1 m = 0.5 m/s
    assert (vx, yr, mask) == (pytest.approx(0.5), 0.0, TYPE_MASK_VEL_YAWRATE)


def test_ccw_turn_is_negative_ned_yaw_rate():
    # right wheel faster -> CCW (omega > 0) -> NED yaw rate (clockwise-positive) < 0
    vx, yr, mask = wheels_to_body(2.0, 4.0, ROBOT)
    omega = 0.1 * (4.0 - 2.0) / (2 * 0.25)
    assert vx == pytest.approx(0.3)
    assert yr == pytest.approx(-omega)
    assert mask == TYPE_MASK_VEL_YAWRATE


def test_rotate_in_place_uses_yaw_rate_only_mask():
    vx, yr, mask = wheels_to_body(3.0, -3.0, ROBOT)          # CW pivot
    assert mask == TYPE_MASK_YAWRATE and vx == 0.0
    assert yr == pytest.approx(0.1 * 6.0 / 0.5)               # clockwise -> positive


def test_all_zero_input_is_the_stop_setpoint():
    assert wheels_to_body(0.0, 0.0, ROBOT) == (0.0, 0.0, TYPE_MASK_VEL_YAWRATE)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_wheel_command_becomes_stop(bad):
    assert wheels_to_body(bad, 1.0, ROBOT) == (0.0, 0.0, TYPE_MASK_VEL_YAWRATE)


def test_saturation_keeps_curvature():
    vx, yr, _ = wheels_to_body(100.0, 50.0, ROBOT)          # far beyond vp_max / r = 10 rad/s
    assert vx == pytest.approx(0.75)                         # u = (1.0, 0.5) after one common factor
    assert yr == pytest.approx(0.5 / 0.5)                    # omega = (0.5 - 1.0)/0.5 = -1 -> +1


@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
@settings(max_examples=200, deadline=None)
def test_setpoint_always_finite_and_in_range(wl, wr):
    vx, yr, mask = wheels_to_body(wl, wr, ROBOT)
    assert math.isfinite(vx) and math.isfinite(yr)
    assert abs(vx) <= ROBOT.vp_max + 1e-12
    assert abs(yr) <= ROBOT.omega_max + 1e-12
    assert mask in (TYPE_MASK_VEL_YAWRATE, TYPE_MASK_YAWRATE)


def _independent_parser(key=None):
    p = independent.MAVLink(None)
    p.robust_parsing = False   # any framing error raises here
    if key is not None:
        p.signing.secret_key = key
    return p


def test_outgoing_setpoint_bytes_decode_with_pymavlink():
    enc = new_parser(src_system=1, src_component=191)
    w = SetpointWriter(ROBOT, target_system=1, target_component=1)
    buf = w.fill(2.0, 4.0, 12345).pack(enc)
    assert buf[0] == 0xFD                                    # MAVLink 2 magic
    msgs = _independent_parser().parse_buffer(buf)
    assert len(msgs) == 1
    m = msgs[0]
    assert m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 191)
    assert (m.target_system, m.target_component) == (1, 1)
    assert m.coordinate_frame == mavlink.MAV_FRAME_BODY_NED == 8
    assert m.type_mask == 0x05E7
    assert m.time_boot_ms == 12345
    assert m.vx == pytest.approx(0.3, rel=1e-6)
    assert m.yaw_rate == pytest.approx(-0.4, rel=1e-6)
    assert not m.get_signed()


def test_signed_setpoint_verifies_with_independent_decoder_and_fails_with_wrong_key():
    key = bytes(range(32))
    enc = new_parser(src_system=1, src_component=191)
    enc.signing.secret_key = key
    enc.signing.sign_outgoing = True
    enc.signing.link_id = 3
    enc.signing.timestamp = 1000
    w = SetpointWriter(ROBOT, target_system=1)
    buf = w.fill(1.0, 1.0, 1).pack(enc)
    assert buf[2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert len(buf) == 10 + buf[1] + 2 + 13                  # header + payload + crc + signature
    good = _independent_parser(key).parse_buffer(buf)
    assert good[0].get_signed() and good[0].get_link_id() == 3
    with pytest.raises(independent.MAVError):
        _independent_parser(bytes(32)).parse_buffer(buf)      # wrong key, no callback: rejected


def test_writer_refills_one_preallocated_message():
    w = SetpointWriter(ROBOT, target_system=1)
    m1 = w.fill(1.0, 2.0, 0)
    m2 = w.fill_stop(1)
    assert m1 is m2 and m2.vx == 0.0 and m2.yaw_rate == 0.0
