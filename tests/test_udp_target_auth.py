"""Who may send a UDP target: the allow-list (loopback by default), the HMAC tag, the key file, the host.

The tag is checked against Python's own ``hmac`` over the bytes the format names (an independent
computation, not our ``sign``); the allow-list against ``ipaddress``."""
import hashlib
import hmac
import ipaddress
import json
import logging
import os
import socket
import subprocess
import sys
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.target.auth import TAG_SUFFIX_LEN, AllowList, load_key, parse_allow, sign, verify
from ddr_pursuit.bridge.target.udp import UdpTargetSource, decode, encode
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.options import TargetOptions

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KEY = bytes(range(1, 33))
NOW, WALL = 10**12, 1000.0
FIXED = settings(derandomize=True, deadline=None, max_examples=200, database=None)


def _src(**kw):
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, wall=lambda: WALL, **kw)
    s.bind(lambda: (0.0, 0.0, 0.0))
    return s


def _key_file(tmp_path, data: bytes, mode=0o600):
    p = tmp_path / "target.key"
    p.write_bytes(data)
    os.chmod(p, mode)
    return str(p)


# -- the tag ------------------------------------------------------------------------------------------------
def test_the_tag_is_the_hmac_sha256_of_the_untagged_json_as_the_format_says():
    body = encode(WALL, x=1.0, y=2.0)
    signed = encode(WALL, x=1.0, y=2.0, key=KEY)
    want = hmac.new(KEY, body, hashlib.sha256).hexdigest()
    assert signed == body[:-1] + b',"tag":"' + want.encode() + b'"}' and len(signed) - len(body) + 1 == TAG_SUFFIX_LEN
    assert json.loads(signed)["tag"] == want and decode(signed)[2:4] == (1.0, 2.0)  # still one JSON object
    assert verify(KEY, signed) is None


@pytest.mark.parametrize("mangle, reason", [
    (lambda d: d.replace(b'"x":1.0', b'"x":1.5'), "bad_tag"),                     # the content changed
    (lambda d: d[:-4] + (b"0" if d[-4:-3] != b"0" else b"1") + d[-3:], "bad_tag"),  # one digit of the tag
    (lambda d: d[:-66] + d[-66:-2].upper() + d[-2:], "bad_tag"),                 # upper-case hex is not the format
    (lambda d: encode(WALL, x=1.0, y=2.0), "unsigned"),                          # no tag at all
    (lambda d: encode(WALL, x=1.0, y=2.0, key=bytes(31) + b"\x01"), "bad_tag"),  # another key
    (lambda d: d[:-1] + b' }', "unsigned"),                                      # the suffix is exact
    (lambda d: b"}", "unsigned"),
])
def test_a_wrong_or_missing_tag_is_refused_by_reason(mangle, reason):
    s = _src(key=KEY)
    try:
        data = mangle(encode(WALL, x=1.0, y=2.0, key=KEY))
        assert not s.admit(data, ("127.0.0.1", 9), NOW)
        assert s.counters()["rejected"] == {reason: 1} and s.counters()["authenticated"] is True
        assert s.admit(encode(WALL, x=1.0, y=2.0, key=KEY), ("127.0.0.1", 9), NOW)
    finally:
        s.close()


def test_a_replayed_signed_datagram_is_not_taken_twice():
    """Replayed 10 ms later, however the two clocks are read: the sender's own stamp did not advance."""
    s = _src(key=KEY)
    try:
        d = encode(WALL, x=1.0, y=2.0, key=KEY)
        assert s.admit(d, ("127.0.0.1", 9), NOW) and not s.admit(d, ("127.0.0.1", 9), NOW + 10**7)
        assert s.admit(encode(WALL + 0.01, x=1.0, y=2.0, key=KEY), ("127.0.0.1", 9), NOW + 10**7)
        assert s.counters()["rejected"] == {"reordered": 1} and s.counters()["reordered"] == 1
    finally:
        s.close()


def test_without_a_key_a_tag_is_taken_as_a_field():
    s = _src()
    try:
        assert s.admit(encode(WALL, x=1.0, y=2.0, key=KEY), ("127.0.0.1", 9), NOW)
    finally:
        s.close()


@FIXED
@given(st.binary(max_size=600))
def test_verify_never_raises_and_never_passes_foreign_bytes(data):
    assert verify(KEY, data) in ("unsigned", "bad_tag") or data == sign(KEY, data[:-TAG_SUFFIX_LEN] + b"}")


# -- the key file -------------------------------------------------------------------------------------------
def test_a_key_file_of_64_hex_digits_is_read(tmp_path):
    assert load_key(_key_file(tmp_path, KEY.hex().encode() + b"\n")) == KEY


@pytest.mark.parametrize("data, mode, words", [
    (bytes(32), 0o600, "all zeros"),
    (b"00" * 32 + b"\n", 0o600, "all zeros"),
    (KEY.hex().encode(), 0o644, "chmod 600"),
    (b"short", 0o600, "need 32 raw bytes"),
])
def test_a_bad_key_file_is_one_clear_error_without_the_key(tmp_path, data, mode, words):
    with pytest.raises(ParameterError, match=words) as e:
        load_key(_key_file(tmp_path, data, mode))
    assert KEY.hex() not in str(e.value)


def test_a_run_with_a_zero_key_file_refuses_to_start(tmp_path):
    with pytest.raises(ParameterError, match="target udp: key file .*all zeros"):
        run(RunOptions(transport="plant", seconds=1.0, target=TargetOptions(
            source="udp", port=0, udp_key_file=_key_file(tmp_path, bytes(32)))))


# -- the allow-list and the host ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, host, ok", [
    ("127.0.0.0/8", "127.0.0.1", True), ("127.0.0.0/8", "127.9.9.9", True), ("127.0.0.0/8", "10.0.0.1", False),
    ("192.168.1.20", "192.168.1.20", True), ("192.168.1.20", "192.168.1.21", False),
    ("10.0.0.0/24, 192.168.1.20", "10.0.0.255", True), ("10.0.0.0/24,192.168.1.20", "10.0.1.0", False),
    ("0.0.0.0/0", "8.8.8.8", True), ("127.0.0.0/8", "::1", False), ("127.0.0.0/8", "", False),
    ("127.0.0.0/8", None, False), ("127.0.0.0/8", "300.1.1.1", False),
])
def test_the_allow_list_matches_ipaddress(text, host, ok):
    assert AllowList(text).allows(host) is ok


@FIXED
@given(st.ip_addresses(v=4), st.ip_addresses(v=4), st.integers(0, 32))
def test_the_allow_list_agrees_with_ipaddress_on_any_network(addr, base, bits):
    net = ipaddress.IPv4Network(f"{base}/{bits}", strict=False)
    assert AllowList(str(net)).allows(str(addr)) is (addr in net)


@pytest.mark.parametrize("text", ["", " ", "localhost", "127.0.0.1/33", "1.2.3", "::1", "127.0.0.1,,", None, 5])
def test_a_bad_allow_list_names_the_key_and_the_item(text):
    with pytest.raises(ParameterError, match="^target.udp_allow = "):
        parse_allow(text, "target.udp_allow")
    with pytest.raises(ParameterError, match="^target.udp_allow = "):
        UdpTargetSource("127.0.0.1", 0, ve_max=1.0, allow=text)


def test_a_datagram_from_an_address_not_allowed_is_refused_before_it_is_read():
    s = _src(allow="192.168.1.20")
    try:
        assert not s.admit(b"garbage", ("127.0.0.1", 9), NOW)
        assert s.admit(encode(WALL, x=0.0, y=0.0), ("192.168.1.20", 9), NOW)
        assert s.counters()["rejected"] == {"source_not_allowed": 1}
    finally:
        s.close()


def test_loopback_is_the_default_and_another_machine_is_refused():
    assert TargetOptions().udp_allow == "127.0.0.0/8" and TargetOptions().host == "127.0.0.1"
    s = _src()
    try:
        assert not s.admit(encode(WALL, x=0.0, y=0.0), ("192.168.1.20", 9), NOW)
        assert s.counters()["rejected"] == {"source_not_allowed": 1} and s.counters()["allow"] == "127.0.0.0/8"
    finally:
        s.close()


@pytest.mark.parametrize("host", ["", "   ", "127.0.0.1\x00"])
def test_an_empty_host_is_refused_not_every_interface(host):
    with pytest.raises(ParameterError, match="0.0.0.0: every interface"):
        UdpTargetSource(host, 0, ve_max=1.0)


def test_every_interface_with_a_loopback_allow_list_says_so(caplog):
    caplog.set_level(logging.WARNING, logger="ddr_pursuit.inputs")
    s = UdpTargetSource("0.0.0.0", 0, ve_max=1.0)
    s.close()
    assert any("udp_allow" in r.getMessage() and "refused" in r.getMessage() for r in caplog.records)


def test_over_the_socket_the_senders_address_is_the_one_checked():
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, allow="127.0.0.2", wall=time.time)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(encode(time.time(), x=0.0, y=0.0), s.address)  # from 127.0.0.1: not the allowed 127.0.0.2
        end = time.monotonic() + 5.0
        while s.received < 1 and time.monotonic() < end:
            s.poll(time.monotonic_ns())
            time.sleep(0.001)
        assert s.counters()["rejected"] == {"source_not_allowed": 1}
    finally:
        tx.close()
        s.close()


# -- the example signs --------------------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_the_perception_example_signs_with_a_key_file_and_drives_a_run(tmp_path):
    key_file = _key_file(tmp_path, KEY.hex().encode() + b"\n")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = dict(os.environ, PYTHONPATH="")
    child = subprocess.Popen([sys.executable, os.path.join(ROOT, "examples", "perception_udp.py"), "--demo",
                              "--port", str(port), "--seconds", "6", "--key-file", key_file], env=env)
    try:
        out = run(RunOptions(transport="plant", scenario="capture-default", seconds=6.0,
                             target=TargetOptions(source="udp", port=port, udp_key_file=key_file)))
    finally:
        child.wait(timeout=20)
    t = out.summary["target"]
    assert t["accepted"] > 20 and t["authenticated"] and "unsigned" not in t["rejected"], t
    assert out.summary["outcome"] == "captured", out.summary


def test_the_robot_file_keys_reach_the_run_options():
    from ddr_pursuit.runtime.robotfile.load import loads
    from ddr_pursuit.runtime.robotfile.run_defaults import run_fields
    rf = loads('[target]\nsource = "udp"\nudp_host = "0.0.0.0"\nudp_allow = "192.168.1.0/24"\n'
               'udp_key_file = "/etc/ddr/target.key"\nmavlink_allow = "10.0.0.7"\nmavlink_key_file = "/etc/ddr/m.key"\n')
    t = run_fields(rf)["target"]
    assert (t.host, t.udp_allow, t.udp_key_file) == ("0.0.0.0", "192.168.1.0/24", "/etc/ddr/target.key")
    assert (t.mavlink_allow, t.mavlink_key_file) == ("10.0.0.7", "/etc/ddr/m.key")
    d = run_fields(loads('[target]\nsource = "udp"\n'))["target"]
    assert (d.udp_allow, d.udp_key_file, d.mavlink_allow) == ("127.0.0.0/8", "", "127.0.0.0/8")
