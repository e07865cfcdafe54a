"""Who may send a ``mavlink`` target: the source-address allow-list and MAVLink 2 signing, sent by pymavlink's
own encoder and signer (the vendor's implementation, not ours), every refusal counted by reason."""
import os
import socket
import time

import pytest

from ddr_pursuit.bridge.mavlink.dialect import mavutil  # MAVLink 2 before any other pymavlink import
from ddr_pursuit.bridge.target.mavlink import MavlinkTargetSource
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime import RunOptions
from ddr_pursuit.runtime.options import TargetOptions

LAT0, LON0 = 47.3977, 8.5456
S = 1_000_000_000
KEY = bytes(range(7, 39))


class Box:
    def __init__(self):
        self.puts = []

    def put(self, a, b, c, t_ns):
        self.puts.append((a, b, c, t_ns))


def _src(**kw):
    return MavlinkTargetSource("udpin:127.0.0.1:0", target_sysid=2, origin=(LAT0, LON0), ve_max=1.0, **kw)


def _gpi_bytes(t_ms, key=None, sysid=2):
    """One GLOBAL_POSITION_INT at the origin, packed (and signed with ``key``) by pymavlink."""
    mav = mavutil.mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 0
        mav.signing.timestamp = int((time.time() - 1_420_070_400) * 1e5) + t_ms  # now, in MAVLink's 10 us units
    msg = mav.global_position_int_encode(t_ms, int(LAT0 * 1e7), int(LON0 * 1e7), 0, 0, 0, 0, 0, 0)
    return msg.pack(mav)


def _send_from(src, data, host="127.0.0.1"):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        s.sendto(data, ("127.0.0.1", src.link.local_port))


def _drain(src, box, until):
    end = time.monotonic() + 5.0
    while not until() and time.monotonic() < end:
        src.publish(box, S)
        time.sleep(0.001)


def test_a_datagram_from_an_address_not_allowed_is_refused_and_counted():
    src = _src(allow="127.0.0.2")
    box = Box()
    try:
        _send_from(src, _gpi_bytes(1000), host="127.0.0.1")  # not the allowed address
        _drain(src, box, lambda: src.rejections.counts)
        assert box.puts == [] and src.counters()["rejected"] == {"source_not_allowed": 1}
        _send_from(src, _gpi_bytes(1100), host="127.0.0.2")
        _drain(src, box, lambda: box.puts)
        assert len(box.puts) == 1 and src.counters()["allow"] == "127.0.0.2"
    finally:
        src.close()


def test_loopback_is_the_default_allow_list():
    assert TargetOptions().mavlink_allow == "127.0.0.0/8"
    src = _src()
    try:
        assert src.allow.allows("127.0.0.1") and not src.allow.allows("192.168.1.5")
    finally:
        src.close()


def test_with_a_key_unsigned_and_wrongly_signed_positions_are_refused_by_reason():
    src = _src(key=KEY)
    box = Box()
    try:
        _send_from(src, _gpi_bytes(1000))                                  # unsigned
        _send_from(src, _gpi_bytes(1100, key=bytes(range(32))))            # another key
        _drain(src, box, lambda: sum(src.rejected().values()) >= 2)
        assert box.puts == []
        _send_from(src, _gpi_bytes(1200, key=KEY))                         # ours
        _drain(src, box, lambda: box.puts)
        c = src.counters()
        assert len(box.puts) == 1 and c["signed"] is True
        assert c["rejected"] == {"bad_tag": 1, "unsigned": 1}, c["rejected"]
    finally:
        src.close()


def test_without_a_key_an_unsigned_position_is_taken_and_the_summary_says_unsigned():
    src = _src()
    box = Box()
    try:
        _send_from(src, _gpi_bytes(1000))
        _drain(src, box, lambda: box.puts)
        assert len(box.puts) == 1 and src.counters()["signed"] is False
    finally:
        src.close()


@pytest.mark.parametrize("key", [bytes(32), b"short"])
def test_an_all_zero_or_short_key_is_refused(key):
    with pytest.raises(ParameterError, match="32 bytes, not all zero"):
        _src(key=key)


def test_an_all_zero_key_file_is_one_line_naming_the_source(tmp_path):
    from ddr_pursuit.runtime.targets import make_target
    from ddr_pursuit.sim import scenarios
    p = tmp_path / "k"
    p.write_bytes(b"00" * 32 + b"\n")
    os.chmod(p, 0o600)
    opts = RunOptions(transport="plant", target=TargetOptions(source="mavlink", mavlink_key_file=str(p)))
    with pytest.raises(ParameterError, match="target mavlink: key file .*all zeros"):
        make_target(opts, scenarios.get("capture-default"), {})


def test_a_bad_allow_list_is_a_parameter_error():
    with pytest.raises(ParameterError, match="target.mavlink_allow = .the tracker.: .the tracker. is not an IPv4"):
        _src(allow="the tracker")


def test_every_interface_with_a_loopback_allow_list_says_so(caplog):
    import logging
    caplog.set_level(logging.WARNING, logger="ddr_pursuit.inputs")
    MavlinkTargetSource("udpin:0.0.0.0:0", target_sysid=2, origin=(LAT0, LON0), ve_max=1.0).close()
    assert any("mavlink_allow" in r.getMessage() for r in caplog.records)
    caplog.clear()
    _src().close()
    assert not caplog.records
