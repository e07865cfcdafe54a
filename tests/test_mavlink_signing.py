"""Signing policy: what must be signed, counting rejections, and the key file rules."""
import os

import pytest

from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.inputs import InputState
from ddr_pursuit.bridge.mavlink.signing import COMMAND_MSG_IDS, SigningPolicy, is_command_msg, load_key
from ddr_pursuit.controller.errors import ParameterError

KEY = bytes(range(1, 33))


@pytest.mark.parametrize("name", ["COMMAND_LONG", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED",
                                  "SET_POSITION_TARGET_GLOBAL_INT", "SET_MODE", "PARAM_SET", "PARAM_EXT_SET",
                                  "SET_ATTITUDE_TARGET", "MISSION_ITEM_INT", "SETUP_SIGNING",
                                  "RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL", "SET_GPS_GLOBAL_ORIGIN"])
def test_command_type_messages_need_a_signature(name):
    assert is_command_msg(getattr(mavlink, "MAVLINK_MSG_ID_" + name))


@pytest.mark.parametrize("name", ["HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT",
                                  "FOLLOW_TARGET", "ODOMETRY", "STATUSTEXT", "NAMED_VALUE_FLOAT",
                                  "COMMAND_ACK", "PARAM_VALUE", "RADIO_STATUS", "MISSION_ITEM_REACHED"])
def test_telemetry_may_arrive_unsigned(name):
    assert not is_command_msg(getattr(mavlink, "MAVLINK_MSG_ID_" + name))


def _signed_receiver(require_signed_inputs=True):
    rx = new_parser()
    pol = SigningPolicy(require_signed_inputs)
    rx.signing.secret_key = KEY
    rx.signing.allow_unsigned_callback = pol
    return rx, pol


def _sender(key=None, sysid=1):
    tx = new_parser(sysid, 1)
    if key is not None:
        tx.signing.secret_key = key
        tx.signing.sign_outgoing = True
        tx.signing.timestamp = 10_000
    return tx


def _cmd():
    return mavlink.MAVLink_command_long_message(1, 191, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)


def test_unsigned_and_wrongly_signed_commands_are_rejected_and_counted():
    rx, pol = _signed_receiver()
    st = InputState(1, 2, parser=rx, policy=pol)
    unsigned = _cmd().pack(_sender())
    forged = _cmd().pack(_sender(key=bytes(32)))
    good = _cmd().pack(_sender(key=KEY, sysid=3))
    for _ in range(5):
        st.feed(unsigned, 0)
    for _ in range(4):
        st.feed(forged, 0)
    assert st.stats.rejected_unsigned == 9
    assert st.stats.msgs_in == 0 and st.stats.bad_data == 0   # rejections are not "bad data"
    st.feed(good, 0)
    assert st.stats.msgs_in == 1 and st.stats.rejected_unsigned == 9


def test_unsigned_pose_is_refused_by_default_and_other_telemetry_passes():
    rx, pol = _signed_receiver()
    st = InputState(1, 2, parser=rx, policy=pol)
    st.feed(mavlink.MAVLink_local_position_ned_message(5, 1.0, 2.0, 0, 0, 0, 0).pack(_sender()), 7)
    assert st.pos_ns < 0 and st.stats.rejected_inputs == 1 and st.stats.msgs_in == 0
    st.feed(mavlink.MAVLink_statustext_message(6, b"hello").pack(_sender()), 8)
    assert st.stats.accepted_unsigned == 1 and st.stats.msgs_in == 1


def test_unsigned_pose_passes_only_when_the_link_allows_unsigned_inputs():
    rx, pol = _signed_receiver(require_signed_inputs=False)
    st = InputState(1, 2, parser=rx, policy=pol)
    st.feed(mavlink.MAVLink_local_position_ned_message(5, 1.0, 2.0, 0, 0, 0, 0).pack(_sender()), 7)
    assert st.stats.accepted_unsigned == 1 and st.pos_ns == 7 and st.x == 2.0


def test_require_signed_inputs_ignores_unsigned_pose_heartbeat_and_origin():
    # the decoder's own gate (behind a policy that lets unsigned inputs through)
    rx, pol = _signed_receiver(require_signed_inputs=False)
    st = InputState(1, 2, parser=rx, policy=pol, require_signed_inputs=True)
    st.feed(mavlink.MAVLink_local_position_ned_message(5, 1.0, 2.0, 0, 0, 0, 0).pack(_sender()), 7)
    st.feed(mavlink.MAVLink_heartbeat_message(10, 3, 1, 15, 4, 3).pack(_sender()), 7)
    st.feed(mavlink.MAVLink_gps_global_origin_message(1, 2, 0, 0).pack(_sender()), 7)
    assert st.pos_ns < 0 and st.hb_ns < 0 and st.lat0 is None and st.stats.unsigned_inputs_ignored == 3
    st.feed(mavlink.MAVLink_local_position_ned_message(6, 1.0, 2.0, 0, 0, 0, 0).pack(_sender(KEY)), 8)
    assert st.pos_ns == 8


def test_replayed_signed_packet_is_dropped():
    # pymavlink keeps a timestamp per (link, system, component): a replay is "old"
    rx, pol = _signed_receiver()
    st = InputState(1, 2, parser=rx, policy=pol)
    pkt = _cmd().pack(_sender(KEY))
    st.feed(pkt, 0)
    st.feed(pkt, 0)
    assert st.stats.msgs_in == 1 and st.stats.rejected_unsigned == 1


def _write(tmp_path, data, mode=0o600):
    p = tmp_path / "key"
    p.write_bytes(data)
    os.chmod(p, mode)
    return str(p)


def test_load_key_raw_and_hex(tmp_path):
    assert load_key(_write(tmp_path, KEY)) == KEY
    assert load_key(_write(tmp_path, KEY.hex().encode() + b"\n")) == KEY


@pytest.mark.parametrize("data", [b"short", bytes(33), b"zz" * 32])
def test_load_key_rejects_malformed_files(tmp_path, data):
    with pytest.raises(ParameterError):
        load_key(_write(tmp_path, data))


def test_load_key_rejects_group_readable_and_missing(tmp_path):
    with pytest.raises(ParameterError, match="chmod 600"):
        load_key(_write(tmp_path, KEY, 0o644))
    with pytest.raises(ParameterError):
        load_key(str(tmp_path / "nope"))


@pytest.mark.parametrize("data", [bytes(32), b"00" * 32, b"00" * 32 + b"\n", b"00" * 32 + b"\r\n"])
def test_load_key_refuses_an_all_zero_key(tmp_path, data):
    """Issue 23 item 4: the all-zero key is MAVLink tools' "no key": anyone signs with it."""
    with pytest.raises(ParameterError, match=r"signing key file .*: the key is all zeros, which is no secret"):
        load_key(_write(tmp_path, data))
    one_bit = bytes(31) + b"\x01"  # the check is "all zero", not "mostly zero"
    assert load_key(_write(tmp_path, one_bit)) == one_bit


def test_the_link_refuses_an_all_zero_key():
    from ddr_pursuit.bridge.mavlink.link import MavlinkLink
    with pytest.raises(ParameterError, match="signing key: the key is all zeros"):
        MavlinkLink("udpin:127.0.0.1:0", key=bytes(32))


def test_run_with_an_all_zero_key_file_is_one_line_exit_2(tmp_path, capsys):
    from ddr_pursuit.runtime.cli import main
    path = _write(tmp_path, b"00" * 32 + b"\n")
    # refused before any socket is opened: no autopilot is needed for the run to end at once
    rc = main(["run", "--mavlink", "udpin:127.0.0.1:0", "--signing-key-file", path, "--connect-timeout", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"signing key file {path!r}: the key is all zeros" in err and "head -c 32 /dev/urandom" in err


def test_command_set_is_not_empty_and_stable():
    assert 40 <= len(COMMAND_MSG_IDS) <= 120


def _stream_test(harden):
    from ddr_pursuit.bridge.mavlink.signing import harden_signing
    rx, pol = _signed_receiver()
    if harden:
        harden_signing(rx)
    st = InputState(1, 2, parser=rx, policy=pol)
    genuine = _sender(KEY)
    forger = _sender(bytes(32))
    forger.signing.timestamp = 2 ** 47          # far future, wrong key, same (link, sys, comp) stream
    st.feed(_cmd().pack(genuine), 0)
    st.feed(_cmd().pack(forger), 0)
    for _ in range(3):
        st.feed(_cmd().pack(genuine), 0)
    return st.stats


def test_forged_future_timestamp_does_not_lock_out_the_genuine_stream():
    s = _stream_test(harden=True)
    assert s.msgs_in == 4 and s.rejected_unsigned == 1


def test_plain_pymavlink_is_locked_out_by_one_forged_packet():
    # the finding behind harden_signing (pymavlink 2.4.50); fails once upstream is fixed
    s = _stream_test(harden=False)
    assert s.msgs_in == 1 and s.rejected_unsigned == 4


def test_hardened_check_still_rejects_replays_and_accepts_in_order():
    from ddr_pursuit.bridge.mavlink.signing import harden_signing
    rx, pol = _signed_receiver()
    harden_signing(rx)
    st = InputState(1, 2, parser=rx, policy=pol)
    tx = _sender(KEY)
    a, b = _cmd().pack(tx), _cmd().pack(tx)
    st.feed(a, 0)
    st.feed(b, 0)
    st.feed(a, 0)                                # replay
    assert st.stats.msgs_in == 2 and st.stats.rejected_unsigned == 1
