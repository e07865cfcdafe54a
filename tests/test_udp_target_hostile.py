"""The ``udp`` target source against hostile datagrams: nothing ends a run, every refusal is counted by reason
(summary, status line, debug log), and the one admission path holds for any bytes (a derandomised property)."""
import json
import logging
import math
import socket
import threading
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.target.gate import FIELD_M
from ddr_pursuit.bridge.target.udp import MAX_BYTES, UdpTargetSource, encode, send_target
from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.options import TargetOptions
from ddr_pursuit.runtime.targets import input_status

#: fixed examples, no fresh seed per CI run: a property here must never flake
FIXED = settings(derandomize=True, deadline=None, max_examples=300, database=None,
                 suppress_health_check=[HealthCheck.too_slow])
LOCAL = ("127.0.0.1", 40000)
NOW = 10**12
WALL = 1000.0


@pytest.fixture
def src():
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, vp_max=1.0, omega_max=4.0, timeout_s=0.5, slack_m=0.05,
                        wall=lambda: WALL)
    s.bind(lambda: (0.0, 0.0, 0.0))
    yield s
    s.close()


def _raw(**fields) -> bytes:
    return json.dumps({"v": 1, "frame": "odom", **fields}).encode()


# -- the datagrams of issue 23 item 1 -----------------------------------------------------------------------
@pytest.mark.parametrize("data, reason", [
    (_raw(t=1e300, x=0.0, y=0.0), "future_stamp"),
    (_raw(t=-1e300, x=0.0, y=0.0), "stale"),
    (_raw(t=1.7976931348623157e308, x=0.0, y=0.0), "future_stamp"),
    (_raw(t=WALL, x=10**400, y=0.0), "out_of_range"),
    (_raw(t=WALL, x=0.0, y=-(10**400)), "out_of_range"),
    (_raw(t=10**400, x=0.0, y=0.0), "non_finite"),
    (_raw(t=-(10**300), x=0.0, y=0.0), "stale"),
    (_raw(t=-(10**400), x=0.0, y=0.0), "non_finite"),
    (b'{"v":1,"t":1000,"frame":"base_link","range":' + b"9" * 400 + b',"bearing":0}', "out_of_range"),
    (b'{"v":1,"t":1000,"frame":"odom","x":1e400,"y":0}', "non_finite"),
    (b'{"v":1,"t":1000,"frame":"odom","x":NaN,"y":0}', "non_finite"),
    (b"[" * 250 + b"]" * 250, "not_json"),
    (b"\xff" * 10, "not_json"),
    (b"x" * (MAX_BYTES + 1), "too_big"),
])
def test_a_hostile_datagram_is_a_counted_refusal_not_an_exception(src, data, reason):
    assert not src.admit(data, LOCAL, NOW)
    c = src.counters()
    assert c["rejected"] == {reason: 1} and c["accepted"] == 0
    assert src.admit(encode(WALL, x=1.0, y=2.0), LOCAL, NOW)  # and the next genuine one is taken


def test_a_far_future_datagram_does_not_lock_out_the_genuine_ones(src):
    """One datagram stamped a day ahead: refused, so it never becomes the reference later ones must beat."""
    assert not src.admit(encode(WALL + 86400.0, x=0.0, y=0.0), LOCAL, NOW)
    oks = [src.admit(encode(WALL + 0.01 * i, x=0.01 * i, y=0.0), LOCAL, NOW + i * 10_000_000) for i in range(1, 6)]
    assert all(oks) and src.counters()["rejected"] == {"future_stamp": 1}


def test_positions_beyond_the_field_are_out_of_range_through_the_gate_too():
    """A robot-frame target placed beyond the field by a pose far out: the gate refuses it, the decoder took it."""
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, wall=lambda: WALL)
    try:
        s.bind(lambda: (FIELD_M, 0.0, 0.0))
        assert not s.admit(encode(WALL, range_m=10.0, bearing=0.0), LOCAL, NOW)
        assert s.counters()["rejected"] == {"out_of_range": 1} and s.counters()["out_of_range"] == 1
    finally:
        s.close()


# -- properties: no bytes raise, every datagram is accepted or counted once -----------------------------------
def _check_one(src, data, addr=LOCAL):
    before = sum(src.rejections.counts.values()) + src.gate.jump.accepted
    ok = src.admit(data, addr, NOW)
    after = sum(src.rejections.counts.values()) + src.gate.jump.accepted
    assert after == before + 1  # exactly one outcome per datagram
    if ok:
        assert math.isfinite(src.gate.x) and math.isfinite(src.gate.y)
        assert abs(src.gate.x) <= FIELD_M and abs(src.gate.y) <= FIELD_M


@FIXED
@given(st.binary(max_size=MAX_BYTES + 64))
def test_no_bytes_raise_from_the_admission(data):
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, wall=lambda: WALL)
    try:
        s.bind(lambda: (0.0, 0.0, 0.0))
        _check_one(s, data)
    finally:
        s.close()


_HOSTILE_NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(), st.integers(min_value=10**300, max_value=10**450),
    st.integers(max_value=-(10**300), min_value=-(10**450)), st.just(WALL), st.none(), st.booleans(),
    st.text(max_size=4), st.lists(st.integers(), max_size=2))
_FIELDS = st.fixed_dictionaries({"v": st.one_of(st.just(1), _HOSTILE_NUMBER), "t": _HOSTILE_NUMBER},
                                optional={"frame": st.sampled_from(["odom", "base_link", "", "map", 3]),
                                          "x": _HOSTILE_NUMBER, "y": _HOSTILE_NUMBER, "range": _HOSTILE_NUMBER,
                                          "bearing": _HOSTILE_NUMBER, "seq": _HOSTILE_NUMBER, "tag": _HOSTILE_NUMBER,
                                          "extra": st.integers()})


@FIXED
@given(_FIELDS, st.sampled_from([LOCAL, ("10.1.2.3", 5), ("::1", 5, 0, 0), None, ()]))
def test_no_json_object_raises_from_the_admission(obj, addr):
    data = json.dumps(obj).encode()  # Python's json writes NaN/Infinity and integers of any size
    s = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, wall=lambda: WALL)
    try:
        s.bind(lambda: (0.0, 0.0, 0.0))
        _check_one(s, data, addr)
    finally:
        s.close()


# -- reasons in the debug log, the summary and the status line ----------------------------------------------
def test_the_first_refusals_are_logged_at_debug_with_their_reason_and_field(src, caplog):
    caplog.set_level(logging.DEBUG, logger="ddr_pursuit.inputs")
    src.admit(_raw(t=WALL, x="3", y=0), LOCAL, NOW)
    src.admit(b"nope", LOCAL, NOW)
    for _ in range(30):
        src.admit(_raw(t=WALL - 5.0, x=0, y=0), LOCAL, NOW)
    src.admit(_raw(t=WALL, x=0, y=0, rnage=1), LOCAL, NOW)  # a new reason after many: still logged
    lines = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.inputs"]
    assert lines[0] == "target udp: refused (bad_type): from ('127.0.0.1', 40000): x='3': must be a finite number"
    assert lines[1].startswith("target udp: refused (not_json)")
    assert "refused (stale): age 5 s, the timeout is 0.5 s" in lines[2]
    assert len(lines) == 10 + 1 and "refused (unknown_field)" in lines[-1] and "'rnage'" in lines[-1]
    assert src.counters()["rejected"] == {"stale": 30, "bad_type": 1, "not_json": 1, "unknown_field": 1}


def test_the_status_words_name_the_reasons(src):
    class Transport:
        evader = src

    for _ in range(3):
        src.admit(b"{", LOCAL, NOW)
    src.admit(encode(WALL, x=0.0, y=0.0), LOCAL, NOW)
    src.admit(encode(WALL, x=0.0, y=0.0), ("10.0.0.9", 1), NOW)
    assert input_status(Transport)() == " target ok=1 refused=4 (not_json=3 source_not_allowed=1)"
    assert input_status(object()) is None  # a simulated evader refuses nothing: the line says nothing


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _hostile_sender(port, stop):
    """A genuine target walking, and between its datagrams the datagrams that ended runs before."""
    bad = [_raw(t=1e300, x=0.0, y=0.0), _raw(t=-1e300, x=0.0, y=0.0), _raw(t=time.time(), x=10**400, y=0.0),
           b"garbage"]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        t0, i = time.time(), 0
        while not stop.is_set():
            send_target(s, ("127.0.0.1", port), x=3.0 + 0.2 * (time.time() - t0), y=2.0, frame="odom")
            s.sendto(bad[i % len(bad)], ("127.0.0.1", port))
            i += 1
            time.sleep(0.02)


@pytest.mark.timeout(60)
def test_a_run_under_hostile_datagrams_ends_as_the_game_does_and_reports_every_reason(caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_hostile_sender, args=(port, stop), daemon=True)
    th.start()
    try:
        out = run(RunOptions(transport="plant", scenario="capture-default", seconds=10.0,
                             target=TargetOptions(source="udp", port=port)))
    finally:
        stop.set()
        th.join()
    s = out.summary
    assert s["exit_status"] == 0 and s["outcome"] == "captured", s  # not "exception OverflowError"
    rej = s["target"]["rejected"]
    assert {"future_stamp", "stale", "out_of_range", "not_json"} <= set(rej) and s["target"]["accepted"] > 20, rej
    from ddr_pursuit.runtime.report import text
    line = next(ln for ln in text(s).splitlines() if ln.startswith("  target:"))
    assert f"{rej['future_stamp']} future_stamp" in line and f"{rej['not_json']} not_json" in line, line
    lines = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.status"]
    assert lines and all(" target ok=" in ln and " refused=" in ln for ln in lines), lines
    assert any("future_stamp=" in ln for ln in lines), lines
