"""The ``mavlink`` target source over 127.0.0.1, sent by pymavlink's own encoder: origin, frames, timeout, gate, runs."""
import math
import threading
import time

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.dialect import mavutil  # MAVLink 2 before any other pymavlink import

# isort: split
from pymavlink import mavextra  # the oracle: pymavlink's great-circle offset

from ddr_pursuit.bridge.target.mavlink import MavlinkTargetSource, check_origin, world_from_enu
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.options import TargetOptions

LAT0, LON0 = 47.3977, 8.5456
S = 1_000_000_000


class Box:
    def __init__(self):
        self.puts = []

    def put(self, a, b, c, t_ns):
        self.puts.append((a, b, c, t_ns))


def _e7(deg):
    return int(round(deg * 1e7))


@pytest.fixture
def rig():
    made = []

    def make(**kw):
        args = dict(target_sysid=2, origin=(LAT0, LON0), ve_max=1.0, timeout_s=0.5, gate_margin=1.5, slack_m=0.05)
        args.update(kw)
        src = MavlinkTargetSource("udpin:127.0.0.1:0", **args)
        tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=2,
                                        source_component=1)
        made.append((src, tx))
        return src, tx
    yield make
    for src, tx in made:
        tx.close()
        src.close()


def _drain(src, box, now_ns, msgs):
    """Publish until ``msgs`` messages have arrived over loopback (no fixed sleep)."""
    end = time.monotonic() + 5.0
    while src.link.stats.msgs_in < msgs and time.monotonic() < end:
        src.publish(box, now_ns)
        time.sleep(0.001)


def _gpi(tx, t_ms, lat, lon):
    tx.mav.global_position_int_send(t_ms, _e7(lat), _e7(lon), 0, 0, 0, 0, 0, 0)


# -- frames and the origin ----------------------------------------------------------------------------------
def test_world_from_enu_named_headings():
    assert world_from_enu(3.0, 4.0, 90.0) == pytest.approx((3.0, 4.0))    # +x east: the MAVLink plane frame
    assert world_from_enu(3.0, 4.0, 0.0) == pytest.approx((4.0, -3.0))    # +x north: east is to the right
    assert world_from_enu(3.0, 4.0, 180.0) == pytest.approx((-4.0, 3.0))  # +x south


def _angle_gap(a: float, b: float) -> float:
    """|a - b| modulo 2 pi [rad], in [0, pi]: pi and -pi are the same direction."""
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


@settings(deadline=None)
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-360.0, 360.0))
@example(-0.0, -1.0, 4e-159)  # CI failure (issue 23, item 12): atan2 gave pi on one side, -pi on the other
@example(0.0, -1.0, -0.0)  # the same branch cut from the other side: -pi here, +pi expected
def test_world_from_enu_is_a_rotation(e, n, h):
    x, y = world_from_enu(e, n, h)
    assert math.hypot(x, y) == pytest.approx(math.hypot(e, n), abs=1e-9)
    # +x is the heading: the point's compass bearing minus the heading is its angle from +x, clockwise
    if math.hypot(e, n) > 1e-3:
        cw = math.radians(math.degrees(math.atan2(e, n)) - h)
        assert _angle_gap(math.atan2(-y, x), cw) < 1e-6


@pytest.mark.parametrize("lat, lon, words", [(91.0, 0.0, "origin_lat=91.0"), (0.0, -180.5, "origin_lon=-180.5"),
                                             (math.nan, 0.0, "origin_lat=nan"), (True, 0.0, "origin_lat=True")])
def test_a_bad_origin_names_the_key(lat, lon, words):
    with pytest.raises(ParameterError, match=words):
        check_origin(lat, lon)


@settings(deadline=None)
@given(st.one_of(st.floats(), st.booleans(), st.integers(-1000, 1000)), st.one_of(st.floats(), st.integers(-200, 200)))
def test_check_origin_raises_nothing_but_parameter_error(lat, lon):
    try:
        got = check_origin(lat, lon)
    except ParameterError:
        return
    assert got is None or (abs(got[0]) <= 900_000_000 and abs(got[1]) <= 1_800_000_000)


def test_zero_zero_is_no_origin():
    assert check_origin(0.0, 0.0) is None and check_origin(LAT0, LON0) == (_e7(LAT0), _e7(LON0))


# -- the source over loopback ---------------------------------------------------------------------------------
def test_a_position_lands_where_pymavlinks_great_circle_puts_it(rig):
    src, tx = rig(heading_deg=30.0)
    box = Box()
    cases = [(0.0, 0.0), (10.0, 0.0), (0.0, -25.0), (120.0, 80.0), (-300.0, 410.0)]
    for k, (e, n) in enumerate(cases):
        lat, lon = mavextra.gps_offset(LAT0, LON0, e, n)
        _gpi(tx, 1000 + k, lat, lon)
        src.gate.jump.t_ns = None  # placement only here: no gate between far points
        _drain(src, box, S + k, k + 1)
        x, y, _, _ = box.puts[-1]
        want = world_from_enu(e, n, 30.0)
        tol = 0.03 + 1e-4 * math.hypot(e, n)  # 1e-7 deg quantisation, flat earth vs sphere
        assert math.hypot(x - want[0], y - want[1]) < tol, (e, n, x, y, want)
    assert len(box.puts) == len(cases) and src.counters()["origin"] == "robot file"


def test_follow_target_needs_its_position_valid_bit(rig):
    src, tx = rig()
    box = Box()
    lat, lon = mavextra.gps_offset(LAT0, LON0, 2.0, 1.0)
    zeros3, zeros4 = [0.0] * 3, [1.0, 0.0, 0.0, 0.0]
    tx.mav.follow_target_send(5000, 0, _e7(lat), _e7(lon), 0.0, zeros3, zeros3, zeros4, zeros3, zeros3, 0)
    _drain(src, box, S, 1)
    assert box.puts == []  # est_capabilities bit 0 clear: not a position (ArduPilot does the same)
    tx.mav.follow_target_send(5001, 1, _e7(lat), _e7(lon), 0.0, zeros3, zeros3, zeros4, zeros3, zeros3, 0)
    _drain(src, box, S, 2)
    (x, y, _, t), = box.puts
    assert (x, y) == pytest.approx((2.0, 1.0), abs=0.03) and t == S


def test_without_an_origin_nothing_is_placed_until_gps_global_origin(rig):
    src, tx = rig(origin=None, origin_sysid=1)
    box = Box()
    lat, lon = mavextra.gps_offset(LAT0, LON0, 0.0, 3.0)
    _gpi(tx, 1000, lat, lon)
    _drain(src, box, S, 1)
    assert box.puts == [] and src.counters()["origin"] == "none yet"
    other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=3, source_component=1)
    origin = mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=1, source_component=1)
    try:
        other.mav.gps_global_origin_send(_e7(LAT0 + 1.0), _e7(LON0), 0)  # not the origin's system: ignored
        origin.mav.gps_global_origin_send(_e7(LAT0), _e7(LON0), 0)
        _drain(src, box, S, 3)
        _gpi(tx, 1100, lat, lon)
        _drain(src, box, S + 1, 4)
    finally:
        other.close()
        origin.close()
    (x, y, _, _), = box.puts
    assert (x, y) == pytest.approx((0.0, 3.0), abs=0.03) and src.counters()["origin"] == "system 1"


def test_a_robot_file_origin_cannot_be_moved_by_a_message(rig):
    src, tx = rig()
    for sysid in (0, 1):
        c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=sysid,
                                       source_component=1)
        c.mav.gps_global_origin_send(_e7(LAT0 + 1.0), _e7(LON0), 0)
        c.close()
    box = Box()
    _drain(src, box, S, 2)
    assert (src.inputs.lat0, src.inputs.lon0) == (_e7(LAT0), _e7(LON0))


def test_the_gate_rejects_and_counts_a_jump_faster_than_the_evader(rig):
    src, tx = rig()
    box = Box()
    # 0.1 s apart on the receive clock: reach = 1.5 x 1 m/s x 0.1 s + 0.05 m = 0.2 m
    for k, north in enumerate((0.0, 0.15, 2.0)):
        _gpi(tx, 1000 + 100 * k, *mavextra.gps_offset(LAT0, LON0, 0.0, north))
        _drain(src, box, S + k * 100_000_000, k + 1)
    c = src.counters()
    assert c["accepted"] == 2 and c["jumps"] == 1 and len(box.puts) == 2


def test_other_systems_duplicates_and_garbage_are_not_targets(rig):
    src, tx = rig()
    box = Box()
    other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=9, source_component=1)
    try:
        _gpi(other, 1000, LAT0, LON0)                  # another vehicle
        _gpi(tx, 2000, LAT0, LON0)                     # the target
        _gpi(tx, 2000, LAT0 + 1e-5, LON0)              # the same sender time again: a duplicate
        sock = tx.port
        sock.sendto(b"\xfd\x09garbage-not-mavlink", ("127.0.0.1", src.link.local_port))
        _drain(src, box, S, 3)
        deadline = time.monotonic() + 5.0
        while src.link.stats.bad_data == 0 and time.monotonic() < deadline:
            src.publish(box, S)
            time.sleep(0.001)
    finally:
        other.close()
    c = src.counters()
    assert len(box.puts) == 1 and c["stale_dropped"] == 1 and c["bad_data"] >= 1


@settings(deadline=None, max_examples=40)
@given(st.binary(max_size=300))
def test_any_datagram_is_counted_never_raised(data):
    src = MavlinkTargetSource("udpin:127.0.0.1:0", target_sysid=2, origin=(LAT0, LON0), ve_max=1.0)
    try:
        with mavutil.mavlink_connection(f"udpout:127.0.0.1:{src.link.local_port}", source_system=2) as tx:
            tx.port.sendto(data or b"\x00", ("127.0.0.1", src.link.local_port))
            end = time.monotonic() + 2.0
            while src.link.stats.bytes_in == 0 and time.monotonic() < end:
                src.publish(Box(), S)
        assert src.link.stats.bytes_in == len(data or b"\x00")
    finally:
        src.close()


@pytest.mark.parametrize("kw, words", [(dict(target_sysid=1, origin_sysid=1), "must differ"),
                                       (dict(target_sysid=0), "target_sysid=0"),
                                       (dict(heading_deg=math.inf), "heading_deg=inf")])
def test_bad_ids_and_heading_are_parameter_errors(kw, words):
    with pytest.raises(ParameterError, match=words):
        MavlinkTargetSource("udpin:127.0.0.1:0", ve_max=1.0, **kw)


def test_a_bad_url_is_a_one_line_parameter_error_naming_the_url():
    from ddr_pursuit.runtime.targets import make_target
    from ddr_pursuit.sim import scenarios
    opts = RunOptions(transport="plant", target=TargetOptions(source="mavlink", mavlink_url="file:/etc/passwd"))
    with pytest.raises(ParameterError, match="target mavlink: url='file:/etc/passwd'"):
        make_target(opts, scenarios.get("capture-default"), {})


# -- whole runs: a tracker sends the target ------------------------------------------------------------------
def _free_port():
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tracker(port, stop, *, until=None, e0=3.0):
    """A target walking east at 0.2 m/s from (e0, 2) m about the origin, sent at 50 Hz."""
    tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=2, source_component=1)
    try:
        t0 = time.time()
        while not stop.is_set() and (until is None or time.time() - t0 < until):
            t = time.time() - t0
            _gpi(tx, int(1000 + t * 1000), *mavextra.gps_offset(LAT0, LON0, e0 + 0.2 * t, 2.0))
            time.sleep(0.02)
    finally:
        tx.close()


def _opts(port, seconds, transport="plant", **kw):
    from ddr_pursuit.runtime import CanOptions
    return RunOptions(transport=transport, scenario="capture-default", seconds=seconds, sil=True,
                      can=CanOptions(bus=f"virtual:mav-{port}"),
                      target=TargetOptions(source="mavlink", mavlink_url=f"udpin:127.0.0.1:{port}", origin_lat=LAT0,
                                           origin_lon=LON0, **kw))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("transport", ["plant", "can"])
def test_a_run_chases_a_mavlink_target_to_capture(transport):
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_tracker, args=(port, stop), daemon=True)
    try:
        out = run(_opts(port, 10.0, transport), on_open=lambda tr, session: th.start())
    finally:
        stop.set()
        if th.ident is not None:  # started by on_open
            th.join()
    s = out.summary
    assert s["outcome"] == "captured" and s["exit_status"] == 0, s
    assert s["target"]["accepted"] > 20 and s["target"]["jumps"] == 0 and s["target"]["origin"] == "robot file"


@pytest.mark.timeout(60)
def test_a_silent_tracker_stops_the_robot():
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_tracker, args=(port, stop), kwargs={"until": 0.5, "e0": 30.0}, daemon=True)
    # the tracker's 0.5 s start when the session does (not before the policy table is built, which a loaded
    # machine makes last longer than that: the robot then never saw a target); the loop's game time can only
    # lag the wall clock, so at game time 0.9 s the last target is older than the 0.3 s timeout on any machine
    try:
        out = run(_opts(port, 2.0, timeout_s=0.3), on_open=lambda tr, session: th.start())
    finally:
        stop.set()
        if th.ident is not None:  # started by on_open
            th.join()
    r = out.result
    assert out.summary["controller"]["stale_ticks"] > 50 and out.summary["outcome"] != "captured"
    t, wl, wr = r.col("t"), r.col("wl"), r.col("wr")
    late = t > 0.5 + 0.3 + 0.1
    assert late.sum() > 50 and (wl[late] == 0.0).all() and (wr[late] == 0.0).all()
    assert (abs(wl[t < 0.4]) > 0).any()  # it was moving before


# -- the robot file and the command line ----------------------------------------------------------------------
def _options(argv):
    import argparse

    from ddr_pursuit.runtime.commands import run as run_cmd
    p = argparse.ArgumentParser()
    run_cmd.add_arguments(p)
    return run_cmd.options(p.parse_args(argv))


def test_the_robot_file_keys_reach_the_target_options_and_the_flag_wins(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text('[output]\ntransport = "plant"\n[target]\nsource = "mavlink"\nmavlink_url = "udpin:0.0.0.0:14570"\n'
                 'mavlink_sysid = 7\norigin_lat = 47.5\norigin_lon = -8.25\norigin_heading = 45.0\n'
                 'origin_sysid = 3\ntimeout = 0.4\n')
    t = _options(["--config", str(f)]).target
    assert (t.source, t.mavlink_url, t.mavlink_sysid, t.origin_lat, t.origin_lon, t.origin_heading_deg,
            t.origin_sysid, t.timeout_s) == ("mavlink", "udpin:0.0.0.0:14570", 7, 47.5, -8.25, 45.0, 3, 0.4)
    t = _options(["--config", str(f), "--target-mavlink", "udpin:127.0.0.1:14571"]).target
    assert t.mavlink_url == "udpin:127.0.0.1:14571" and t.mavlink_sysid == 7


@pytest.mark.parametrize("text, words", [
    ('[output]\ntransport = "ros2"\n[target]\nsource = "mavlink"\n', "target.source = 'mavlink': only with"),
    ('[output]\ntransport = "plant"\n[target]\nsource = "mavlink"\nmavlink_url = "file:x"\n',
     "target.mavlink_url = 'file:x'"),
    ('[output]\ntransport = "plant"\n[target]\nsource = "mavlink"\nmavlink_sysid = 1\n',
     "target.origin_sysid = 1: must differ"),
    ('[target]\norigin_lat = 95.0\n', "target.origin_lat = 95.0"),
    ('[target]\nsource = "gps"\n', "target.source = 'gps'"),
])
def test_robot_file_rules_of_the_mavlink_target(text, words):
    from ddr_pursuit.runtime.robotfile.load import loads
    from ddr_pursuit.runtime.robotfile.schema import RobotFileError
    with pytest.raises(RobotFileError) as e:
        loads(text)
    assert words in str(e.value)


def test_the_target_choices_are_the_registry():
    from ddr_pursuit.runtime.robotfile.schema import key
    from ddr_pursuit.runtime.targets import TARGETS
    assert key("target.source").choices == tuple(TARGETS) == ("sim", "udp", "mavlink", "python")
    import argparse

    from ddr_pursuit.runtime.commands import run as run_cmd
    p = argparse.ArgumentParser()
    run_cmd.add_arguments(p)
    choices = next(a.choices for a in p._actions if a.dest == "target")
    assert tuple(choices) == tuple(TARGETS)
