"""ROS 2 target and odometry stamps: one sample stamped a day ahead must not lock the robot out (issue 23 item 3);
every refusal counted by reason. The logic on samples handed in directly, then once over a real DDS domain."""
import math
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from needs import need

need("cyclonedds")

from ddr_pursuit.bridge.ros2 import types as T  # noqa: E402
from ddr_pursuit.bridge.ros2.gate import JumpGate  # noqa: E402
from ddr_pursuit.bridge.ros2.stamp import NS_PER_S, StampClock, age_reason  # noqa: E402
from ros2_rig import ros2_env  # noqa: E402,F401

S = NS_PER_S
DAY = 86_400 * S
FIXED = settings(derandomize=True, deadline=None, max_examples=200, database=None)


class _Reader:
    def __init__(self):
        self.queue = []

    def take(self, n):
        out, self.queue = self.queue[:n], self.queue[n:]
        return out


class _Node:
    """A node whose readers are queues the test fills (no DDS: the source's logic alone)."""

    def __init__(self):
        self.readers = {}

    def reader(self, topic, cls, qos):
        return self.readers.setdefault(topic, _Reader())


class _Box:
    def __init__(self):
        self.puts = []

    def put(self, *a):
        self.puts.append(a)


class _Controller:
    def __init__(self):
        self.pose_box, self.evader_box = _Box(), _Box()


def _source(node, odom="/odom"):
    from ddr_pursuit.bridge.ros2.target import TargetSource
    src = TargetSource(node, odom_topic=odom, gate=JumpGate(1.0, slack=0.1), clock=StampClock(0), timeout_s=0.5)
    ctl = _Controller()
    src.bind(ctl)
    return src, ctl


def _point(frame, x, y, t_ns):
    sec, nsec = divmod(t_ns, S)
    return T.PointStamped(T.Header(T.Time(sec, nsec), frame), T.Point(x, y, 0.0))


def _odometry(x, y, t_ns):
    sec, nsec = divmod(t_ns, S)
    o = T.Odometry(T.Header(T.Time(sec, nsec), "odom"), "base_link")
    o.pose.pose = T.Pose(T.Point(x, y, 0.0), T.Quaternion(0.0, 0.0, 0.0, 1.0))
    return o


def test_age_reason_both_ways_inclusive():
    assert age_reason(10 * S, 10 * S, S // 2) is None
    assert age_reason(10 * S - S // 2, 10 * S, S // 2) is None and age_reason(10 * S + S // 2, 10 * S, S // 2) is None
    assert age_reason(10 * S - S // 2 - 1, 10 * S, S // 2) == "stale"
    assert age_reason(10 * S + S // 2 + 1, 10 * S, S // 2) == "future_stamp"


def test_a_target_stamped_a_day_ahead_is_refused_and_the_genuine_ones_keep_coming():
    node = _Node()
    src, ctl = _source(node, odom=None)
    t0 = 1000 * S
    node.readers["/target"].queue.append(_point("base_link", 2.0, 0.0, t0 + DAY))
    src.poll(t0)
    for k in range(1, 11):  # the genuine tracker, every 10 ms
        t = t0 + k * 10_000_000
        node.readers["/target"].queue.append(_point("base_link", 2.0, 0.0, t))
        src.poll(t)
    c = src.counters()
    assert len(ctl.evader_box.puts) == 10 and src.fresh(t0 + 100_000_000)
    assert c["rejected"] == {"future_stamp": 1} and c["target_reordered"] == 0


def test_odometry_stamped_a_day_ahead_does_not_freeze_the_pose():
    node = _Node()
    src, ctl = _source(node)
    t0 = 1000 * S
    node.readers["/odom"].queue.append(_odometry(5.0, 5.0, t0 + DAY))
    src.poll(t0)
    node.readers["/odom"].queue.append(_odometry(1.0, 0.0, t0 + 10_000_000))
    src.poll(t0 + 10_000_000)
    assert src.pose == (1.0, 0.0, 0.0) and len(ctl.pose_box.puts) == 1
    assert src.counters()["odometry_rejected"] == {"future_stamp": 1}


def test_old_wrong_frame_and_jumping_targets_are_counted_by_reason(caplog):
    import logging
    caplog.set_level(logging.DEBUG, logger="ddr_pursuit.inputs")
    node = _Node()
    src, ctl = _source(node, odom=None)
    t0 = 1000 * S
    q = node.readers["/target"].queue
    q += [_point("base_link", 2.0, 0.0, t0 - 2 * S), _point("map", 2.0, 0.0, t0), _point("base_link", 2.0, 0.0, t0),
          _point("base_link", 9.0, 0.0, t0 + 1), _point("base_link", 2.0, 0.0, t0), _point("base_link", math.nan, 0, t0 + 2)]
    src.poll(t0)
    assert src.counters()["rejected"] == {"jump": 1, "non_finite": 1, "reordered": 1, "stale": 1, "wrong_frame": 1}
    lines = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.inputs"]
    assert lines[0].startswith("ros2 target: refused (stale): stamp 998.000000000: 2 s old")
    assert "refused (wrong_frame): frame_id 'map'" in lines[1]


@FIXED
@given(st.lists(st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, S - 1),
                          st.floats(allow_nan=True, allow_infinity=True)), max_size=20))
def test_no_stamp_locks_out_a_genuine_target_that_follows(samples):
    """Whatever came before, a genuine sample stamped now, 0.6 s after the last tick, is taken."""
    node = _Node()
    src, ctl = _source(node, odom=None)
    now = 1000 * S
    for sec, nsec, x in samples:
        node.readers["/target"].queue.append(T.PointStamped(T.Header(T.Time(sec, nsec), "base_link"),
                                                            T.Point(x, 0.0, 0.0)))
        src.poll(now)
    later = now + 6 * S // 10  # past the gate's reset: a new reference, not a jump
    node.readers["/target"].queue.append(_point("base_link", 1.0, 0.0, later))
    src.poll(later)
    assert src.target_ns == later and src.fresh(later)


@pytest.mark.timeout(60)
def test_over_dds_a_day_ahead_target_does_not_lock_the_robot_out(ros2_env):
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    with Ros2Node(ros2_env.domain) as ours, Ros2Node(ros2_env.domain) as theirs:
        src, ctl = _source(ours, odom=None)
        tgt = theirs.writer("/target", T.PointStamped)
        end = time.monotonic() + 5.0
        while not tgt.get_publication_matched_status().current_count and time.monotonic() < end:
            time.sleep(0.01)
        t0 = 1000 * S
        tgt.write(_point("base_link", 2.0, 0.0, t0 + DAY))
        end = time.monotonic() + 5.0
        while not src.counters()["rejected"] and time.monotonic() < end:
            src.poll(t0)
            time.sleep(0.005)
        tgt.write(_point("base_link", 2.0, 0.0, t0 + 1))
        end = time.monotonic() + 5.0
        while src.target_ns is None and time.monotonic() < end:
            src.poll(t0 + 1)
            time.sleep(0.005)
        assert src.target_ns == t0 + 1 and src.counters()["rejected"] == {"future_stamp": 1}
