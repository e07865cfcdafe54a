"""The ``udp`` target source: the datagram decoder, the source over 127.0.0.1 (timeout, gate, frames), and runs."""
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.target.udp import MAX_BYTES, DatagramError, UdpTargetSource, decode, encode, send_target
from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.options import TargetOptions

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Box:
    def __init__(self):
        self.puts = []

    def put(self, a, b, c, t_ns):
        self.puts.append((a, b, c, t_ns))


class Clock:
    """The sender's wall clock [s] as the source sees it, set by the test."""

    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


@pytest.fixture
def rig():
    clock = Clock()
    src = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, vp_max=1.0, omega_max=4.0, timeout_s=0.5, gate_margin=1.5,
                          slack_m=0.05, wall=clock)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield src, tx, clock
    tx.close()
    src.close()


def _drain(src, box, now_ns, expect_received):
    """Publish until ``expect_received`` datagrams have arrived over loopback (no fixed sleep)."""
    end = time.monotonic() + 5.0
    while src.received < expect_received and time.monotonic() < end:
        src.publish(box, now_ns)
        time.sleep(0.001)


# -- the decoder --------------------------------------------------------------------------------------------
def test_both_forms_round_trip():
    assert decode(encode(5.0, range_m=2.0, bearing=0.5, seq=3)) == (5.0, "base_link", 2.0, 0.5, True)
    assert decode(encode(5.0, x=1.0, y=-2.0, frame="map")) == (5.0, "map", 1.0, -2.0, False)


@pytest.mark.parametrize("obj, reason, words", [
    ({"v": 2, "t": 1, "frame": "odom", "x": 0, "y": 0}, "bad_version", "v=2"),
    ({"v": True, "t": 1, "frame": "odom", "x": 0, "y": 0}, "bad_version", "v=True"),
    ({"v": 1, "frame": "odom", "x": 0, "y": 0}, "missing_field", "t: missing"),
    ({"v": 1, "t": "now", "frame": "odom", "x": 0, "y": 0}, "bad_type", "t='now'"),
    ({"v": 1, "t": None, "frame": "odom", "x": 0, "y": 0}, "bad_type", "t=None"),
    ({"v": 1, "t": 1, "x": 0, "y": 0}, "missing_field", "frame: missing"),
    ({"v": 1, "t": 1, "frame": "", "x": 0, "y": 0}, "bad_type", "frame=''"),
    ({"v": 1, "t": 1, "frame": "odom\n", "x": 0, "y": 0}, "bad_type", "frame="),
    ({"v": 1, "t": 1, "frame": "odom", "x": 0}, "missing_field", "y: missing"),
    ({"v": 1, "t": 1, "frame": "base_link", "range": -1, "bearing": 0}, "out_of_range", "range=-1"),
    ({"v": 1, "t": 1, "frame": "base_link", "range": 1, "bearing": 7}, "out_of_range", "bearing=7"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 1e6, "y": 0}, "out_of_range", "x=1000000.0"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 10**400, "y": 0}, "out_of_range", "x=1111"[:2]),
    ({"v": 1, "t": 10**400, "frame": "odom", "x": 0, "y": 0}, "non_finite", "too large"),
    ({"v": 1, "t": 1, "frame": "odom", "range": 1, "bearing": 0}, "wrong_frame", "are in 'base_link'"),
    ({"v": 1, "t": 1, "frame": "base_link", "range": 1, "bearing": 0, "x": 0, "y": 0}, "bad_form", "either"),
    ({"v": 1, "t": 1, "frame": "odom"}, "missing_field", "either"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 0, "y": 0, "rnage": 2}, "unknown_field", "'rnage'"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 0, "y": 0, "seq": -1}, "out_of_range", "seq=-1"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 0, "y": 0, "seq": 1.5}, "bad_type", "seq=1.5"),
    ({"v": 1, "t": 1, "frame": "odom", "x": 0, "y": 0, "tag": 5}, "bad_type", "tag=5"),
    ([1, 2], "not_json", "not an object"),
])
def test_malformed_datagrams_name_the_field_and_the_reason(obj, reason, words):
    with pytest.raises(DatagramError) as e:
        decode(json.dumps(obj).encode())
    assert words in str(e.value) and e.value.reason == reason, (e.value.reason, str(e.value))


@pytest.mark.parametrize("data", [b"", b"\xff\xfe", b"{", b"NaN", b'{"v": 1, "t": NaN}', b"x" * (MAX_BYTES + 1),
                                  b'{"v":1,"t":Infinity,"frame":"odom","x":0,"y":0}'])
def test_garbage_is_a_datagram_error(data):
    with pytest.raises(DatagramError):
        decode(data)


@settings(deadline=None, derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.binary(max_size=600))
def test_decode_never_raises_anything_else_on_bytes(data):
    try:
        t = decode(data)
    except DatagramError:
        return
    assert all(math.isfinite(v) for v in (t[0], t[2], t[3]))


@settings(deadline=None, derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.dictionaries(st.sampled_from(["v", "t", "frame", "range", "bearing", "x", "y", "seq"]),
                       st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(), st.text(max_size=5))))
def test_decode_never_raises_anything_else_on_json(obj):
    try:
        t = decode(json.dumps(obj).encode())
    except DatagramError:
        return
    assert obj["v"] == 1 and all(math.isfinite(v) for v in (t[0], t[2], t[3]))


@settings(deadline=None, derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.floats(0, 2e9), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
def test_decode_inverts_encode(t, x, y):
    assert decode(encode(t, x=x, y=y)) == (t, "odom", x, y, False)


# -- the source over loopback -------------------------------------------------------------------------------
def test_a_world_target_is_put_with_its_own_stamp(rig):
    src, tx, clock = rig
    box = Box()
    send_target(tx, src.address, t=clock.t - 0.1, x=2.0, y=1.0, frame="odom")  # seen 100 ms ago
    _drain(src, box, 5_000_000_000, 1)
    assert box.puts == [(2.0, 1.0, 0.0, 5_000_000_000 - 100_000_000)]
    assert src.xy == (2.0, 1.0) and src.counters()["accepted"] == 1


def test_a_range_bearing_target_is_placed_with_the_robot_pose(rig):
    src, tx, clock = rig
    src.bind(lambda: (1.0, 2.0, math.pi / 2))  # at (1, 2) heading +y
    box = Box()
    send_target(tx, src.address, t=clock.t, range_m=2.0, bearing=math.pi / 2)  # 2 m to its left: -x
    _drain(src, box, 10**9, 1)
    (x, y, _, _), = box.puts
    assert (x, y) == pytest.approx((-1.0, 2.0))


def test_range_bearing_without_a_pose_is_counted_not_used(rig):
    src, tx, clock = rig
    src.bind(lambda: (math.nan, math.nan, math.nan))
    box = Box()
    send_target(tx, src.address, t=clock.t, range_m=2.0, bearing=0.0)
    _drain(src, box, 10**9, 1)
    assert box.puts == [] and src.counters()["no_pose"] == 1


def test_timeout_old_and_future_stamps_are_stale(rig):
    src, tx, clock = rig
    box = Box()
    send_target(tx, src.address, t=clock.t - 0.6, x=0.0, y=0.0)   # older than the 0.5 s timeout
    send_target(tx, src.address, t=clock.t + 0.6, x=0.0, y=0.0)   # from another clock's future
    send_target(tx, src.address, t=clock.t - 0.4, x=0.0, y=0.0)   # within it
    _drain(src, box, 10**9, 3)
    c = src.counters()
    assert c["stale"] == 2 and c["accepted"] == 1 and len(box.puts) == 1


def test_the_gate_rejects_and_counts_a_jump_faster_than_the_evader(rig):
    src, tx, clock = rig
    box = Box()
    send_target(tx, src.address, t=clock.t - 0.2, x=0.0, y=0.0)
    # 0.1 s later: reach = 1.5 x 1 m/s x 0.1 s + 0.05 m = 0.2 m
    send_target(tx, src.address, t=clock.t - 0.1, x=0.19, y=0.0)  # plausible
    send_target(tx, src.address, t=clock.t, x=1.0, y=0.0)         # 0.81 m in 0.1 s: a jump
    _drain(src, box, 10**9, 3)
    c = src.counters()
    assert c["accepted"] == 2 and c["jumps"] == 1
    assert src.xy == (0.19, 0.0) and [p[0] for p in box.puts] == [0.19]  # the newest accepted of the batch


def test_in_the_robot_frame_the_robots_own_turning_is_not_a_jump(rig):
    src, tx, clock = rig
    src.bind(lambda: (0.0, 0.0, 0.0))
    box = Box()
    send_target(tx, src.address, t=clock.t - 0.10, range_m=3.0, bearing=0.0)
    # the robot turned 0.1 rad in 50 ms: the target moved 0.3 m (reach 1.5 x (1 + 1 + 4 x 3) x 0.05 + 0.05 m)
    send_target(tx, src.address, t=clock.t - 0.05, range_m=3.0, bearing=-0.1)
    send_target(tx, src.address, t=clock.t, range_m=8.0, bearing=-0.1)  # 5 m in 50 ms: a jump
    _drain(src, box, 10**9, 3)
    c = src.counters()
    assert c["accepted"] == 2 and c["jumps"] == 1


def test_another_world_frame_and_garbage_are_counted(rig):
    src, tx, clock = rig
    box = Box()
    send_target(tx, src.address, t=clock.t, x=0.0, y=0.0, frame="map")
    tx.sendto(b"hello", src.address)
    _drain(src, box, 10**9, 2)
    c = src.counters()
    assert c["wrong_frame"] == 1 and c["malformed"] == 1 and box.puts == []


def test_a_port_in_use_is_a_one_line_parameter_error():
    from ddr_pursuit.controller.errors import ParameterError
    from ddr_pursuit.runtime.targets import make_target
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        opts = RunOptions(transport="plant", target=TargetOptions(source="udp", port=port))
        from ddr_pursuit.sim import scenarios
        with pytest.raises(ParameterError, match=f"127.0.0.1:{port}: cannot listen"):
            make_target(opts, scenarios.get("capture-default"), {})


# -- whole runs: a perception process feeds the target --------------------------------------------------------
def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sender(port, stop, *, until=None, x0=3.0):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        t0 = time.time()
        while not stop.is_set() and (until is None or time.time() - t0 < until):
            send_target(s, ("127.0.0.1", port), x=x0 + 0.2 * (time.time() - t0), y=2.0, frame="odom")
            time.sleep(0.02)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("transport", ["plant", "can"])
def test_a_run_chases_a_udp_target_to_capture(transport):
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_sender, args=(port, stop), daemon=True)
    th.start()
    try:
        from ddr_pursuit.runtime import CanOptions
        out = run(RunOptions(transport=transport, scenario="capture-default", seconds=10.0, sil=True,
                             can=CanOptions(bus=f"virtual:udp-{port}"), target=TargetOptions(source="udp", port=port)))
    finally:
        stop.set()
        th.join()
    s = out.summary
    assert s["outcome"] == "captured" and s["exit_status"] == 0, s
    assert s["target"]["accepted"] > 20 and s["target"]["jumps"] == 0
    assert s["final_distance"] <= 0.5 + 0.05


@pytest.mark.timeout(60)
def test_a_silent_perception_process_stops_the_robot():
    port, stop = _free_port(), threading.Event()
    # the target is sent for 0.5 s, far away, then never again: the robot must stop
    th = threading.Thread(target=_sender, args=(port, stop), kwargs={"until": 0.5, "x0": 30.0}, daemon=True)
    th.start()
    out = run(RunOptions(transport="plant", scenario="capture-default", seconds=2.0,
                         target=TargetOptions(source="udp", port=port, timeout_s=0.3)))
    stop.set()
    th.join()
    r = out.result
    assert out.summary["controller"]["stale_ticks"] > 50
    assert out.summary["outcome"] != "captured"
    t, wl, wr = r.col("t"), r.col("wl"), r.col("wr")
    late = t > 0.5 + 0.3 + 0.1
    assert late.sum() > 50 and (wl[late] == 0.0).all() and (wr[late] == 0.0).all()
    assert (abs(wl[t < 0.4]) > 0).any()  # it was moving before


@pytest.mark.timeout(60)
def test_the_perception_example_drives_a_run():
    port = _free_port()
    env = dict(os.environ, PYTHONPATH="")
    child = subprocess.Popen([sys.executable, os.path.join(ROOT, "examples", "perception_udp.py"), "--demo",
                              "--port", str(port), "--seconds", "6"], env=env)
    try:
        out = run(RunOptions(transport="plant", scenario="capture-default", seconds=6.0,
                             target=TargetOptions(source="udp", port=port)))
    finally:
        child.wait(timeout=20)
    assert out.summary["target"]["accepted"] > 20 and out.summary["outcome"] == "captured", out.summary


@pytest.mark.timeout(60)
def test_a_can_robot_chases_a_target_seen_in_its_own_frame():
    """A camera-like sender: range and bearing from the robot's true pose (the emulated drives' plant)."""
    from ddr_pursuit.runtime import CanOptions
    port, stop = _free_port(), threading.Event()
    threads = []

    def camera(tr):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            t0 = time.time()
            while not stop.is_set():
                xe, ye = -2.0 + 0.2 * (time.time() - t0), -3.0  # behind-right of the robot, walking
                xp, yp, th = tr.bench.pose()
                send_target(s, ("127.0.0.1", port), range_m=math.hypot(xe - xp, ye - yp),
                            bearing=math.atan2(ye - yp, xe - xp) - th)
                time.sleep(0.02)

    def on_open(tr, session):
        threads.append(threading.Thread(target=camera, args=(tr,), daemon=True))
        threads[0].start()
    try:
        out = run(RunOptions(transport="can", scenario="capture-default", seconds=10.0, sil=True,
                             can=CanOptions(bus=f"virtual:rb-{port}"), target=TargetOptions(source="udp", port=port)),
                  on_open=on_open)
    finally:
        stop.set()
        for th in threads:
            th.join()
    s = out.summary
    assert s["outcome"] == "captured", s
    # the sender's pose read and its stamp are apart by its thread's scheduling on 2 loaded cores: a rare jump
    # is that, not the data (a gate without the robot's motion for range/bearing rejects about one in seven)
    assert s["target"]["accepted"] > 20 and s["target"]["jumps"] <= s["target"]["accepted"] // 20


@pytest.mark.timeout(60)
@pytest.mark.parametrize("transport", ["plant", "can"])
def test_a_run_whose_target_never_came_still_plots_and_exits_with_the_runs_status(transport, tmp_path, capsys):
    """No datagram: the evader's rows are NaN (no valid input). The plot used to crash in pcolormesh
    after the summary (exit 2); it is drawn without the target and the status is the run's."""
    pytest.importorskip("matplotlib")
    from ddr_pursuit.runtime.cli import main
    port, png = _free_port(), tmp_path / "udp.png"
    rc = main(["run", "--transport", transport, "--sil", "--sim-time", "--target", "udp", "--udp-port", str(port),
               "--can", f"virtual:noplot-{port}", "--seconds", "0.3", "--plot", str(png), "--json"])
    s = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert s["target"]["received"] == 0 and s["final_distance"] is None  # no target: no distance
    assert rc == s["exit_status"] == 0 and png.stat().st_size > 0
