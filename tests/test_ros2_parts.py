"""The ROS 2 parts one by one: topic names, stamps, the jump gate, the Twist mapping, the status levels,
and the target source / cmd_vel / status over an in-process DDS domain."""
import math
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from needs import need

need("cyclonedds")

from ddr_pursuit.bridge.ros2 import types as T  # noqa: E402
from ddr_pursuit.bridge.ros2.cmd_vel import CmdVelOutput, wheels_to_twist  # noqa: E402
from ddr_pursuit.bridge.ros2.gate import JumpGate  # noqa: E402
from ddr_pursuit.bridge.ros2.qos import QOS_PROFILES, check_frame, check_topic, dds_topic, qos_profile  # noqa: E402
from ddr_pursuit.bridge.ros2.stamp import NS_PER_S, StampClock  # noqa: E402
from ddr_pursuit.bridge.ros2.status import level_of  # noqa: E402
from ddr_pursuit.controller.errors import ParameterError  # noqa: E402
from ddr_pursuit.controller.status import REASON_NAMES  # noqa: E402
from ddr_pursuit.controller.wheels import unicycle_to_rims  # noqa: E402
from ros2_rig import ros2_env  # noqa: E402,F401

S = NS_PER_S


# -- names -----------------------------------------------------------------------------
@pytest.mark.parametrize("name, wire", [("/cmd_vel", "rt/cmd_vel"), ("cmd_vel", "rt/cmd_vel"),
                                        ("/robot1/target", "rt/robot1/target")])
def test_ros2_topics_go_on_the_wire_with_the_rt_prefix(name, wire):
    assert dds_topic(name) == wire


@pytest.mark.parametrize("bad", ["", "/", "//a", "/a//b", "/a/", "~/x", "/9lives", "/a b", "/a__b", "/ä", 7, None])
def test_invalid_topic_names_are_refused(bad):
    with pytest.raises(ParameterError):
        check_topic(bad)


@settings(derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.from_regex(r"\A(/[A-Za-z][A-Za-z0-9]{0,8}){1,4}\Z"))
def test_any_valid_absolute_name_is_kept(name):
    assert check_topic(name) == name and dds_topic(name) == "rt" + name


@pytest.mark.parametrize("bad", ["", " base", "a b", "/odom x"])
def test_odd_frame_ids_are_refused(bad):
    with pytest.raises(ParameterError):
        check_frame(bad)


def test_qos_profiles_are_ros2s_and_unknown_ones_refused():
    assert QOS_PROFILES == {"default": (True, 10), "sensor_data": (False, 5)}
    text = repr(qos_profile("sensor_data"))
    assert "BestEffort" in text and "KeepLast(depth=5)" in text and "use_cdrv0_representation=True" in text
    assert "Reliable" in repr(qos_profile("default")) and "autodispose=False" in repr(qos_profile("default", writer=True))
    with pytest.raises(ParameterError):
        qos_profile("system_default")


# -- stamps ----------------------------------------------------------------------------
def test_a_header_stamp_maps_onto_the_loop_clock_by_one_offset():
    c = StampClock(wall=lambda: 1_700_000_000 * S, mono=lambda: 5 * S)
    assert c.to_loop(1_700_000_001, 250_000_000, receive_ns=123) == 6 * S + 250_000_000
    assert c.to_ros(6 * S + 250_000_000) == (1_700_000_001, 250_000_000)


@pytest.mark.parametrize("sec, nsec", [(0, 0), (5, S), (5, -1)])
def test_no_stamp_or_an_invalid_one_is_the_receive_time(sec, nsec):
    assert StampClock(0).to_loop(sec, nsec, receive_ns=42) == 42


def test_receive_stamps_ignore_the_header():
    assert StampClock(0, use_header=False).to_loop(99, 1, receive_ns=7) == 7


@settings(derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.integers(0, 2**62), st.integers(-2**40, 2**40))
def test_stamps_round_trip(loop_ns, offset):
    c = StampClock(offset)
    sec, nsec = c.to_ros(loop_ns)
    if -2**31 < sec < 2**31 - 1 and (sec, nsec) != (0, 0):
        assert c.to_loop(sec, nsec, receive_ns=-1) == loop_ns


def test_the_measured_offset_is_system_minus_monotonic_time():
    c = StampClock()
    # a clock mapping, not a duration: the offset between the two clocks, within half a second
    assert c.offset_ns == pytest.approx(time.time_ns() - time.monotonic_ns(), abs=0.5 * S)


# -- the jump gate ---------------------------------------------------------------------
def test_the_first_sample_is_the_reference():
    g = JumpGate(1.0)
    assert g.check(100.0, -3.0, 10 * S) and g.accepted == 1


def test_a_jump_faster_than_the_target_can_move_is_rejected_and_counted():
    g = JumpGate(1.0, slack=0.05)
    assert g.check(0.0, 0.0, 0)
    assert not g.check(2.0, 0.0, S // 10)       # 2 m in 0.1 s at 1 m/s
    assert g.jumps == 1 and (g.x, g.y) == (0.0, 0.0)
    assert not g.check(0.16, 0.0, S // 10)      # 0.1 m + 0.05 m of slack, not more
    assert g.check(0.14, 0.0, S // 10)
    assert g.accepted == 2 and g.jumps == 2


def test_a_robot_frame_sample_is_allowed_the_robots_own_motion():
    g = JumpGate(0.0, robot_speed=1.0, spin=2.0, slack=0.0)
    assert g.check(3.0, 0.0, 0, robot_range=3.0)
    assert g.check(3.0, 0.7, S // 10, robot_range=3.0)      # (1 m/s + 2 rad/s x 3 m) x 0.1 s = 0.7 m
    assert not g.check(3.0, 1.5, 2 * S // 10, robot_range=3.0)
    assert not g.check(3.0, 0.71, 2 * S // 10)              # the same in the world frame: the target's speed only
    assert g.jumps == 2


@pytest.mark.parametrize("t", [0, -1])
def test_a_duplicate_or_older_sample_cannot_refresh_the_stamp(t):
    g = JumpGate(1.0)
    g.check(0.0, 0.0, 0)
    assert not g.check(0.0, 0.0, t) and g.reordered == 1 and g.t_ns == 0


@pytest.mark.parametrize("x, y", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)])
def test_non_finite_targets_are_rejected(x, y):
    g = JumpGate(1.0)
    assert not g.check(x, y, 0) and g.nonfinite == 1 and g.t_ns is None


def test_after_a_stale_gap_the_next_sample_is_taken_as_a_new_reference():
    g = JumpGate(1.0, reset_s=0.5)
    g.check(0.0, 0.0, 0)
    assert not g.check(5.0, 0.0, S // 2)        # within reset_s: a jump
    assert g.check(5.0, 0.0, S // 2 + 1)        # after reset_s (the robot has stopped): reacquired
    assert g.reacquired == 1


@pytest.mark.parametrize("bad", [math.nan, -1.0, math.inf])
def test_gate_parameters_are_checked(bad):
    with pytest.raises(ValueError):
        JumpGate(bad)


@settings(derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.lists(st.tuples(st.floats(-math.pi, math.pi), st.integers(1, S // 5)), min_size=1, max_size=30),
       st.floats(0.1, 3.0))
def test_a_target_moving_at_its_top_speed_is_never_rejected(steps, speed):
    g, x, y, t = JumpGate(speed, slack=0.0, reset_s=1.0), 0.0, 0.0, 0
    assert g.check(x, y, t)
    for heading, dt in steps:
        t += dt
        x += 0.999 * speed * dt * 1e-9 * math.cos(heading)
        y += 0.999 * speed * dt * 1e-9 * math.sin(heading)
        assert g.check(x, y, t)
    assert g.jumps == 0


# -- the Twist -------------------------------------------------------------------------
@settings(derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.01, 1.0), st.floats(0.05, 1.0))
def test_the_twist_is_the_thesis_unicycle_of_the_wheel_rates(left, right, r, b):
    v, w = wheels_to_twist(left, right, r, b)
    u1, u2 = unicycle_to_rims(v, w, b)  # the inverse (6.1) gives the rims back
    assert u1 == pytest.approx(left * r, abs=1e-9) and u2 == pytest.approx(right * r, abs=1e-9)


def test_turning_ccw_is_a_positive_angular_z():
    assert wheels_to_twist(-1.0, 1.0, 0.1, 0.25) == pytest.approx((0.0, 0.4))


@pytest.mark.parametrize("reason, level", [("ok", 0), ("stale", 1), ("no_input", 1), ("exception", 2),
                                           ("bad_output", 2), ("clock", 2)])
def test_status_levels(reason, level):
    assert level_of(reason) == level


def test_every_controller_reason_has_a_level():
    assert {level_of(r) for r in REASON_NAMES} <= {0, 1, 2}


# -- over DDS in one process -----------------------------------------------------------
class _Boxes:
    def __init__(self):
        from ddr_pursuit.controller.boxes import LatestBox
        self.pose_box, self.evader_box = LatestBox(), LatestBox()

    @staticmethod
    def latest(box):
        from array import array
        v, t = array("d", (0.0,) * 3), array("q", (0,))
        return (tuple(v[:2]), t[0]) if box.take(v, t) == 1 else None


def _wait(cond, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def dds(ros2_env):
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    with Ros2Node(ros2_env.domain) as ours, Ros2Node(ros2_env.domain) as theirs:
        yield ours, theirs


def _source(node, odom="/odom"):
    from ddr_pursuit.bridge.ros2.target import TargetSource
    return TargetSource(node, odom_topic=odom, gate=JumpGate(1.0, slack=0.1), clock=StampClock(0),
                        timeout_s=0.5)


def _stamped(frame, x, y, t_ns):
    sec, nsec = divmod(t_ns, S)
    return T.PointStamped(T.Header(T.Time(sec, nsec), frame), T.Point(x, y, 0.0))


def _odometry(x, y, th, t_ns, frame="odom"):
    sec, nsec = divmod(t_ns, S)
    o = T.Odometry(T.Header(T.Time(sec, nsec), frame), "base_link")
    o.pose.pose = T.Pose(T.Point(x, y, 0.0), T.Quaternion(0.0, 0.0, math.sin(th / 2), math.cos(th / 2)))
    return o


def test_a_base_link_target_is_moved_into_the_odometry_frame(dds):
    ours, theirs = dds
    src, boxes = _source(ours), _Boxes()
    src.bind(boxes)
    odo, tgt = theirs.writer("/odom", T.Odometry), theirs.writer("/target", T.PointStamped)
    t0 = 10 * S
    assert _wait(lambda: odo.get_publication_matched_status().current_count and
                 tgt.get_publication_matched_status().current_count)
    odo.write(_odometry(1.0, 2.0, math.pi / 2, t0))
    assert _wait(lambda: (src.poll(t0), src.pose_ns)[1] is not None)
    tgt.write(_stamped("base_link", 3.0, 0.0, t0 + 1))      # 3 m ahead of a robot facing +y
    assert _wait(lambda: (src.poll(t0), src.target_ns)[1] is not None)
    (x, y), t = _Boxes.latest(boxes.evader_box)
    assert (x, y) == pytest.approx((1.0, 5.0)) and t == t0 + 1
    assert src.fresh(t0 + S // 4) and not src.fresh(t0 + S)  # 0.5 s timeout


def test_a_target_in_an_unknown_frame_or_jumping_is_rejected_and_counted(dds):
    ours, theirs = dds
    src, boxes = _source(ours), _Boxes()
    src.bind(boxes)
    odo, tgt = theirs.writer("/odom", T.Odometry), theirs.writer("/target", T.PointStamped)
    assert _wait(lambda: tgt.get_publication_matched_status().current_count and
                 odo.get_publication_matched_status().current_count)
    t0 = 10 * S
    odo.write(_odometry(0.0, 0.0, 0.0, t0))
    tgt.write(_stamped("map", 1.0, 0.0, t0))
    tgt.write(_stamped("odom", 1.0, 0.0, t0 + 1))
    tgt.write(_stamped("odom", 9.0, 0.0, t0 + S // 10))     # 8 m in 0.1 s
    assert _wait(lambda: (src.poll(t0), src.counts["targets_in"])[1] == 3)
    c = src.counters()
    assert c["wrong_frame"] == 1 and c["target_jumps"] == 1 and c["target_accepted"] == 1
    assert _Boxes.latest(boxes.evader_box)[0] == pytest.approx((1.0, 0.0))


def test_without_odometry_the_robot_is_the_origin_of_its_frame(dds):
    ours, theirs = dds
    src, boxes = _source(ours, odom=None), _Boxes()
    src.bind(boxes)
    tgt = theirs.writer("/target", T.PointStamped)
    assert _wait(lambda: tgt.get_publication_matched_status().current_count)
    tgt.write(_stamped("odom", 1.0, 0.0, 5 * S))            # a world frame needs odometry
    tgt.write(_stamped("base_link", 2.0, -1.0, 5 * S))
    assert _wait(lambda: (src.poll(5 * S), src.counts["targets_in"])[1] == 2)
    assert src.counts["wrong_frame"] == 1
    assert _Boxes.latest(boxes.pose_box)[0] == (0.0, 0.0) and _Boxes.latest(boxes.evader_box)[0] == (2.0, -1.0)


def test_cmd_vel_never_sends_a_non_finite_or_out_of_range_twist(dds):
    ours, theirs = dds
    out = CmdVelOutput(ours, "/cmd_vel", r=0.1, b=0.25, vp_max=1.0)
    rd = theirs.reader("/cmd_vel", T.Twist)
    assert _wait(lambda: out.writer.get_publication_matched_status().current_count)
    assert out.send(5.0, 5.0) == pytest.approx((0.5, 0.0))
    assert out.send(math.nan, 1.0) == (0.0, 0.0)
    assert out.send(1e6, 1e6) == (1.0, 0.0)                 # clipped to vp_max
    assert out.send(-1e6, 1e6) == (0.0, 4.0)                # clipped to vp_max / b
    assert out.stop()
    got = []
    assert _wait(lambda: (got.extend(rd.take(16)), len(got))[1] >= 5)
    assert [(m.linear.x, m.angular.z) for m in got] == [(0.5, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 4.0), (0.0, 0.0)]
    c = out.counters()
    assert c["nonfinite_zeroed"] == 1 and c["clipped"] == 2 and c["zero_twists_out"] == 2


def test_a_stamped_cmd_vel_is_a_twist_stamped_in_the_robots_frame_at_the_send_time(dds):
    ours, theirs = dds
    out = CmdVelOutput(ours, "/cmd_vel", r=0.1, b=0.25, vp_max=1.0, stamped=True, frame="base_footprint",
                       clock=StampClock(1_700_000_000 * S))
    rd = theirs.reader("/cmd_vel", T.TwistStamped)
    assert _wait(lambda: out.writer.get_publication_matched_status().current_count)
    out.send(5.0, 5.0, 2 * S + 5)
    assert out.stop(3 * S)
    got = []
    assert _wait(lambda: (got.extend(rd.take(16)), len(got))[1] >= 2)
    (a, b) = got
    assert a.header.frame_id == "base_footprint" and (a.header.stamp.sec, a.header.stamp.nanosec) == (1_700_000_002, 5)
    assert (a.twist.linear.x, a.twist.angular.z) == (0.5, 0.0)
    assert (b.twist.linear.x, b.twist.angular.z) == (0.0, 0.0) and b.header.stamp.sec == 1_700_000_003


def test_the_status_carries_mode_region_reason_and_distance(dds):
    from ddr_pursuit.bridge.ros2.status import StatusPublisher
    from ddr_pursuit.sim import scenarios
    from ddr_pursuit.runtime.games import build_controller
    ours, theirs = dds
    ctl = build_controller(scenarios.get("capture-default"))
    pub = StatusPublisher(ours, ctl.status, StampClock(0), extra=lambda: {"target_jumps": 3})
    rd = theirs.reader("/diagnostics", T.DiagnosticArray)
    assert _wait(lambda: pub.writer.get_publication_matched_status().current_count)
    assert pub.due(0)
    pub.publish(7 * S)
    assert not pub.due(7 * S + S // 2) and pub.due(8 * S)
    got = []
    assert _wait(lambda: (got.extend(rd.take(4)), len(got))[1] >= 1)
    msg = got[0]
    st_ = msg.status[0]
    kv = {k.key: k.value for k in st_.values}
    assert msg.header.stamp.sec == 7 and st_.name == "ddr_pursuit"
    assert set(kv) >= {"mode", "region", "reason", "distance", "time_to_capture", "target_jumps"}
    assert kv["mode"] == "capture" and kv["reason"] == "inactive" and st_.level == 1 and kv["target_jumps"] == "3"


class _RecordingBoxes:
    """Boxes that keep every put, to check what the decoder let through."""

    class _Box:
        def __init__(self):
            self.puts = []

        def put(self, a, b, c, t):
            self.puts.append((a, b, c, t))

    def __init__(self):
        self.pose_box, self.evader_box = self._Box(), self._Box()


_any_f = st.floats(allow_nan=True, allow_infinity=True)
_frames = st.sampled_from(["odom", "base_link", "map", "", "odom\x00"])
_stamps = st.builds(T.Time, st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


@pytest.mark.parametrize("odom", ["/odom", None], ids=["with-odometry", "robot-frame"])
def test_no_received_sample_raises_and_only_finite_plausible_values_reach_the_boxes(ros2_env, odom):
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    from hypothesis import settings
    with Ros2Node(ros2_env.domain) as node:
        src = _source(node, odom=odom)

        @settings(max_examples=200, deadline=None)
        @given(st.lists(st.tuples(st.booleans(), _frames, _stamps, _any_f, _any_f, _any_f, _any_f), max_size=12))
        def check(samples):
            boxes = _RecordingBoxes()
            src.bind(boxes)
            src.gate.t_ns, src.pose, src.pose_ns = None, (math.nan,) * 3, None
            for is_odom, frame, stamp, a, b, c, d in samples:
                if is_odom:
                    o = T.Odometry(T.Header(stamp, frame), "base_link")
                    o.pose.pose = T.Pose(T.Point(a, b, 0.0), T.Quaternion(0.0, 0.0, c, d))
                    src._on_odometry(o, 10 * S)
                else:
                    src._on_target(T.PointStamped(T.Header(stamp, frame), T.Point(a, b, c)), 10 * S)
            for box in (boxes.pose_box, boxes.evader_box):
                assert all(math.isfinite(v) for put in box.puts for v in put[:3])
            ts = [t for *_, t in boxes.evader_box.puts]
            assert ts == sorted(set(ts))  # never an older or repeated stamp
        check()


def test_the_transport_zeroes_stale_input_records_what_went_out_and_stops_once(ros2_env):
    from ddr_pursuit.sim import scenarios
    from ddr_pursuit.runtime.options import Ros2Options
    from ddr_pursuit.runtime.ros2 import Ros2Transport
    sc = scenarios.get("capture-default")                 # vp_max 1 m/s, r 1 m, b 0.25 m
    tr = Ros2Transport(Ros2Options(domain_id=ros2_env.domain), sc, sil=False, lockstep=False, seconds=1.0)
    try:
        now = 10 * S
        tr.send(now, 0.5, 0.5)
        assert tr.sent() == (0.0, 0.0) and tr.stale_ticks == 0    # nothing received yet: zero, not counted
        tr.source.target_ns = tr.source.pose_ns = now
        tr.send(now, 0.5, 0.5)
        assert tr.sent() == pytest.approx((0.5, 0.5))
        tr.send(now, 30.0, 30.0)
        assert tr.sent() == pytest.approx((1.0, 1.0))              # clipped to vp_max / r, recorded as sent
        tr.send(now + S, 0.5, 0.5)                                  # 1 s later: stale (timeout 0.5 s)
        assert tr.sent() == (0.0, 0.0) and tr.stale_ticks == 1
        zeros = tr.cmd.zeros
        tr.stop(now)
        tr.stop(now)
        assert tr.cmd.zeros == zeros + 1
    finally:
        tr.close()
        tr.close()
