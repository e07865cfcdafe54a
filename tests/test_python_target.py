"""The ``python`` target source: the feed's checks, the loop's side (timeout, gate, frames, no allocation), runs."""
import math
import os
import subprocess
import sys
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.target.feed import FeedError, PythonTargetSource, TargetFeed, check_sample
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime import RunOptions
from ddr_pursuit.runtime.background import STOPPED, run_in_background
from ddr_pursuit.runtime.options import TargetOptions

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
S = 1_000_000_000


class Box:
    def __init__(self):
        self.puts = []

    def put(self, a, b, c, t_ns):
        self.puts.append((a, b, c, t_ns))


def _source(feed, **kw):
    args = dict(ve_max=1.0, vp_max=1.0, omega_max=4.0, timeout_s=0.5, gate_margin=1.5, slack_m=0.05)
    args.update(kw)
    return PythonTargetSource(feed, **args)


# -- the checks of a put ------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    ((math.nan, 0.0, "world", 0), "x=nan"),
    ((0.0, math.inf, "world", 0), "y=inf"),
    ((True, 0.0, "world", 0), "x=True"),
    (("1", 0.0, "world", 0), "x='1'"),
    ((None, 0.0, "robot", 0), "x=None"),
    ((-0.1, 0.0, "polar", 0), "range_m=-0.1"),
    ((1.0, math.nan, "polar", 0), "bearing_rad=nan"),
    ((1.0, 0.0, "map", 0), "frame='map'"),
    ((1.0, 0.0, "world", 1.5), "stamp_ns=1.5"),
    ((1.0, 0.0, "world", True), "stamp_ns=True"),
])
def test_a_put_that_is_not_a_target_names_the_argument(args, words):
    with pytest.raises(FeedError) as e:
        check_sample(*args)
    assert words in str(e.value) and isinstance(e.value, ValueError)


def test_put_refuses_the_internal_polar_frame_and_keeps_the_slot():
    feed = TargetFeed(clock_ns=lambda: 7)
    feed.put(1.0, 2.0)
    with pytest.raises(FeedError, match="frame='polar'"):
        feed.put(1.0, 2.0, frame="polar")
    with pytest.raises(FeedError):
        feed.put_range_bearing(-1.0, 0.0)
    assert feed.slot == (7, 1.0, 2.0, False) and feed.puts == 1


@settings(deadline=None)
@given(st.one_of(st.floats(), st.integers(-10**6, 10**6), st.booleans(), st.none(), st.text(max_size=3)),
       st.one_of(st.floats(), st.integers(-10**6, 10**6), st.booleans(), st.none()),
       st.sampled_from(["world", "robot", "polar", "odom", ""]),
       st.one_of(st.integers(-2**63, 2**63), st.floats(), st.booleans()))
def test_check_sample_raises_nothing_but_feed_error(a, b, frame, stamp):
    try:
        t, x, y, polar = check_sample(a, b, frame, stamp)
    except FeedError:
        return
    assert math.isfinite(x) and math.isfinite(y) and isinstance(t, int)
    assert polar == (frame != "world") and (not polar or x >= 0.0)


@settings(deadline=None)
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
def test_a_robot_frame_put_is_the_same_point_as_range_and_bearing(x, y):
    _, rng, brg, polar = check_sample(x, y, "robot", 0)
    assert polar and rng >= 0.0
    assert rng * math.cos(brg) == pytest.approx(x, abs=1e-9 * (1 + rng))
    assert rng * math.sin(brg) == pytest.approx(y, abs=1e-9 * (1 + rng))


# -- the loop's side ----------------------------------------------------------------------------------------
def test_a_put_is_taken_once_with_its_own_stamp():
    feed, box = TargetFeed(), Box()
    src = _source(feed)
    feed.put(2.0, 1.0, stamp_ns=S - 100_000_000)
    src.publish(box, S)
    src.publish(box, S + 10_000_000)  # nothing new: nothing put
    assert box.puts == [(2.0, 1.0, 0.0, S - 100_000_000)] and src.xy == (2.0, 1.0)
    c = src.counters()
    assert c["put"] == 1 and c["taken"] == 1 and c["accepted"] == 1 and c["overwritten"] == 0


def test_what_was_put_before_the_run_is_not_its_target_and_overwrites_are_counted():
    feed, box = TargetFeed(), Box()
    feed.put(9.0, 9.0, stamp_ns=S)
    src = _source(feed)
    src.publish(box, S)
    assert box.puts == []
    for k in range(3):  # three puts between two ticks: only the newest is taken
        feed.put(0.01 * k, 0.0, stamp_ns=S + k)
    src.publish(box, S + 10)
    c = src.counters()
    assert [p[0] for p in box.puts] == [0.02] and c["put"] == 3 and c["taken"] == 1 and c["overwritten"] == 2


def test_timeout_old_and_future_stamps_are_stale():
    feed, box = TargetFeed(), Box()
    src = _source(feed, timeout_s=0.5)
    for stamp in (S - 600_000_000, S + 600_000_000, S - 400_000_000):
        feed.put(0.0, 0.0, stamp_ns=stamp)
        src.publish(box, S)
    c = src.counters()
    assert c["stale"] == 2 and c["accepted"] == 1 and len(box.puts) == 1


def test_the_gate_rejects_and_counts_a_jump_faster_than_the_evader():
    feed, box = TargetFeed(), Box()
    src = _source(feed)
    # 0.1 s apart: reach = 1.5 x 1 m/s x 0.1 s + 0.05 m = 0.2 m
    for k, x in enumerate((0.0, 0.19, 1.0)):
        feed.put(x, 0.0, stamp_ns=S + k * 100_000_000)
        src.publish(box, S + k * 100_000_000)
    c = src.counters()
    assert c["accepted"] == 2 and c["jumps"] == 1 and [p[0] for p in box.puts] == [0.0, 0.19]


def test_robot_frame_puts_are_placed_with_the_pose_or_counted_without_one():
    feed, box = TargetFeed(), Box()
    src = _source(feed)
    pose = [(math.nan,) * 3]
    src.bind(lambda: pose[0])
    feed.put(2.0, 0.0, frame="robot", stamp_ns=S)
    src.publish(box, S)
    assert box.puts == [] and src.counters()["no_pose"] == 1
    pose[0] = (1.0, 2.0, math.pi / 2)  # at (1, 2) heading +y
    feed.put_range_bearing(2.0, math.pi / 2, stamp_ns=S + 1)  # 2 m to its left: -x
    src.publish(box, S + 1)
    (x, y, _, _), = box.puts
    assert (x, y) == pytest.approx((-1.0, 2.0))


def test_an_unchanged_slot_is_one_identity_test_not_a_new_admission():
    feed, box = TargetFeed(), Box()
    src = _source(feed)
    feed.put(1.0, 1.0, stamp_ns=S)
    src.publish(box, S)

    class NoGate:
        def admit(self, *a):
            raise AssertionError("an unchanged slot was admitted again")
    src.gate = NoGate()
    for k in range(1000):
        src.publish(box, S + k)
    assert len(box.puts) == 1 and src.taken == 1


def test_a_writer_thread_never_shows_the_loop_half_a_sample():
    feed, box = TargetFeed(), Box()
    src = _source(feed, timeout_s=60.0)
    stop = threading.Event()

    def writer():
        k = 0
        while not stop.is_set():
            k += 1
            x = k * 1e-6  # slow enough for the gate at one step per ns
            feed.put(x, 2.0 * x, stamp_ns=S + k)
    th = threading.Thread(target=writer)
    th.start()
    try:
        end = time.monotonic() + 5.0
        while len(box.puts) < 50 and time.monotonic() < end:
            src.publish(box, S + 10**9)
    finally:
        stop.set()
        th.join()
    assert len(box.puts) >= 50 and src.counters()["jumps"] == 0
    assert all(y == 2.0 * x and x == (t - S) * 1e-6 for x, y, _, t in box.puts)


def test_a_feed_must_be_a_target_feed():
    with pytest.raises(TypeError):
        _source(object())
    with pytest.raises(ParameterError, match="feed="):
        run_in_background(RunOptions(transport="plant"), feed=None)


# -- whole runs ---------------------------------------------------------------------------------------------
def test_a_lockstep_run_or_another_transport_is_refused():
    with pytest.raises(ParameterError, match="lockstep"):
        run_in_background(RunOptions(transport="plant", lockstep=True), TargetFeed())
    with pytest.raises(ParameterError, match="transport='ros2'"):
        run_in_background(RunOptions(transport="ros2"), TargetFeed())


def test_a_python_target_from_the_registry_without_a_feed_is_a_one_line_error():
    from ddr_pursuit.runtime.targets import make_target
    from ddr_pursuit.sim import scenarios
    with pytest.raises(ParameterError, match="run_in_background"):
        make_target(RunOptions(transport="plant", target=TargetOptions(source="python")),
                    scenarios.get("capture-default"), {})


@pytest.mark.timeout(60)
def test_a_silent_feed_stops_the_robot_and_a_jump_is_counted_in_the_summary():
    feed = TargetFeed()
    opts = RunOptions(transport="plant", seconds=2.0, target=TargetOptions(timeout_s=0.3))
    with run_in_background(opts, feed) as run:
        assert run.wait_open(20.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:
            feed.put(30.0, 2.0)
            time.sleep(0.01)
        feed.put(60.0, 2.0)  # 30 m in 10 ms: a jump, never followed
        out = run.wait(30.0)  # to its end: leaving the block would stop it
    s, r = out.summary, out.result
    assert s["target"]["jumps"] == 1 and s["target"]["accepted"] > 10
    assert s["controller"]["stale_ticks"] > 50 and s["outcome"] != "captured"
    t, wl, wr = r.col("t"), r.col("wl"), r.col("wr")
    late = t > 0.5 + 0.3 + 0.1
    assert late.sum() > 50 and (wl[late] == 0.0).all() and (wr[late] == 0.0).all()
    assert (abs(wl[t < 0.4]) > 0).any()  # it was moving before


@pytest.mark.timeout(60)
def test_stop_ends_a_run_early_with_its_stop_on_the_wire():
    feed = TargetFeed()
    with run_in_background(RunOptions(transport="plant", seconds=60.0), feed) as run:
        assert run.wait_open(20.0)
        for _ in range(30):
            feed.put(30.0, 2.0)
            time.sleep(0.01)
    s = run.outcome.summary
    assert s["end"] == STOPPED and s["exit_status"] == 0 and s["ticks"] < 60 * 100
    assert run.wait(0) is run.outcome and not run.running


@pytest.mark.timeout(60)
def test_an_exception_in_the_users_code_stops_the_run_and_propagates():
    feed = TargetFeed()
    with pytest.raises(ZeroDivisionError):
        with run_in_background(RunOptions(transport="plant", seconds=60.0), feed) as run:
            run.wait_open(20.0)
            _ = 1 / 0  # the user's code raises
    assert not run.running and run.outcome.summary["end"] == STOPPED


@pytest.mark.timeout(60)
def test_the_python_target_example_chases_to_capture():
    env = dict(os.environ, PYTHONPATH="")
    p = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "python_target.py"), "--seconds", "8",
                        "--robot-frame"], env=env, cwd="/", capture_output=True, text=True, timeout=50)
    assert p.returncode == 0, p.stderr
    assert "outcome=captured" in p.stdout and "jumps=0" in p.stdout, p.stdout


def test_the_cli_names_the_python_api_for_target_python():
    p = subprocess.run([os.path.join(ROOT, "tools", "ddr-pursuit"), "run", "--transport", "plant", "--target",
                        "python"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "run_in_background" in p.stderr, (p.returncode, p.stderr)


def test_run_options_holding_a_feed_can_be_turned_into_a_dict():
    import dataclasses
    feed = TargetFeed()
    d = dataclasses.asdict(RunOptions(target=TargetOptions(source="python", feed=feed)))
    assert d["target"]["feed"] is feed  # a live feed is never copied (it holds a lock)


@pytest.mark.timeout(60)
def test_a_can_robot_chases_a_python_target_seen_in_its_own_frame():
    """Robot-frame puts from the controller's own pose (a camera on the robot), over the emulated CAN drives."""
    from ddr_pursuit.runtime import CanOptions
    feed = TargetFeed()
    opts = RunOptions(transport="can", scenario="capture-default", seconds=10.0, sil=True,
                      can=CanOptions(bus=f"virtual:py-{os.getpid()}"))
    with run_in_background(opts, feed) as run:
        assert run.wait_open(30.0)
        t0 = time.monotonic()
        while run.running:
            xe, ye = -2.0 + 0.2 * (time.monotonic() - t0), -3.0  # behind-right of the robot, walking
            xp, yp, th = run.pose()
            if math.isfinite(th):
                dx, dy = xe - xp, ye - yp
                feed.put(dx * math.cos(th) + dy * math.sin(th), -dx * math.sin(th) + dy * math.cos(th), frame="robot")
            time.sleep(0.02)
    s = run.outcome.summary
    assert s["outcome"] == "captured" and s["exit_status"] == 0, s
    assert s["target"]["accepted"] > 20 and s["target"]["jumps"] <= s["target"]["accepted"] // 20


@pytest.mark.timeout(60)
def test_sigterm_in_the_users_program_stops_the_background_run_first():
    import signal
    env = dict(os.environ, PYTHONPATH=ROOT)
    p = subprocess.Popen([sys.executable, os.path.join(ROOT, "tests", "python_target_sigterm.py")], env=env,
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "open"
        time.sleep(0.2)
        p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 128 + signal.SIGTERM and f"terminated end={STOPPED}" in out, (p.returncode, out)
