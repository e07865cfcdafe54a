"""Each source's measured observation age with a known injected delay (simulated clocks, never wall time)."""
from __future__ import annotations

import socket
import time

import pytest

from ddr_pursuit.bridge.target.udp import UdpTargetSource, encode

MS = 1_000_000


class Clock:
    """A clock the test sets [s]."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class Box:
    def __init__(self):
        self.puts = []

    def put(self, a, b, c, t_ns):
        self.puts.append((a, b, c, t_ns))


@pytest.fixture
def udp():
    clock = Clock()
    src = UdpTargetSource("127.0.0.1", 0, ve_max=1.0, timeout_s=0.5, wall=clock)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield src, tx, clock
    tx.close()
    src.close()


def _publish_one(src, box, now_ns):
    """Publish until the next datagram has arrived over loopback (no fixed sleep: bounded polling)."""
    want = src.received + 1
    end = time.monotonic() + 5.0
    while src.received < want and time.monotonic() < end:
        src.publish(box, now_ns)
        time.sleep(0.0005)


def test_udp_datagrams_stamped_50_ms_behind_measure_50_ms(udp):
    src, tx, clock = udp
    box = Box()
    now_ns = 5 * 10**9
    for i in range(40):
        clock.t = 1000.0 + 0.02 * i  # our wall clock at arrival [s]
        jitter = 0.004 * (i % 3)  # 0, 4, 8 ms more on the way
        tx.sendto(encode(clock.t - 0.05 - jitter, x=0.01 * i, y=0.0), src.address)
        _publish_one(src, box, now_ns + i * 20 * MS)
        # the controller's stamp is the capture time on the loop's clock: arrival minus the true age
        assert box.puts[-1][3] == now_ns + i * 20 * MS - round((0.05 + jitter) * 1e9)
    s = src.ages.summary()
    assert s["mode"] == "shared" and s["n"] == 40
    assert s["median_s"] == pytest.approx(0.054, abs=1e-6)
    assert s["p95_s"] == pytest.approx(0.058, abs=1e-6)
    assert src.counters()["ages"]["n"] == 40
    assert src.ages.words().startswith("age 54 ms median, 58 ms p95")


# -- ROS 2 header stamps (the source's logic on samples handed in: no DDS) ------------------------------------
def test_ros2_targets_and_odometry_stamped_50_ms_behind_measure_50_ms():
    from test_ros2_stamps import _Node, _odometry, _point, _source
    node = _Node()
    src, ctl = _source(node)
    t0 = 1000 * 10**9
    for k in range(30):
        now = t0 + k * 20 * MS
        node.readers["/odom"].queue.append(_odometry(0.0, 0.0, now - 30 * MS))
        node.readers["/target"].queue.append(_point("odom", 2.0, 0.0, now - 50 * MS))
        src.poll(now)
    c = src.counters()
    assert c["ages"]["median_s"] == pytest.approx(0.05) and c["ages"]["n"] == 30
    assert c["odometry_ages"]["p95_s"] == pytest.approx(0.03)
    assert ctl.evader_box.puts[-1][3] == t0 + 29 * 20 * MS - 50 * MS  # stamped at capture, on the loop clock


def test_ros2_unstamped_samples_have_no_measured_age():
    from test_ros2_stamps import _Node, _point, _source
    node = _Node()
    src, ctl = _source(node, odom=None)
    node.readers["/target"].queue.append(_point("base_link", 2.0, 0.0, 0))  # ROS's "no stamp"
    src.poll(1000 * 10**9)
    assert len(ctl.evader_box.puts) == 1 and src.counters()["ages"]["n"] == 0


# -- MAVLink: time_boot_ms with TIMESYNC for the offset --------------------------------------------------------
class _Autopilot:
    """ArduPilot's side in simulated time: its boot clock is ours minus ``boot_ns``; it answers a TIMESYNC
    request with tc1 = its time [ns] when it handles it, ``half_rtt_ns`` after we sent it."""

    def __init__(self, boot_ns):
        self.boot_ns = boot_ns

    def pkt(self, msg):
        from ddr_pursuit.bridge.mavlink.dialect import new_parser
        return msg.pack(new_parser(1, 1))

    def answer(self, req, now_ns):
        from ddr_pursuit.bridge.mavlink.dialect import mavlink
        return self.pkt(mavlink.MAVLink_timesync_message(now_ns - self.boot_ns, req.ts1))

    def pose(self, sent_ns):
        from ddr_pursuit.bridge.mavlink.dialect import mavlink
        ms = (sent_ns - self.boot_ns) // MS
        return (self.pkt(mavlink.MAVLink_local_position_ned_message(ms, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0)),
                self.pkt(mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)))


def _synced_inputs(boot_ns, t0, half_rtt_ns=MS):
    from ddr_pursuit.bridge.mavlink.inputs import InputState
    s = InputState(1, 2)
    ap = _Autopilot(boot_ns)
    now = t0
    for _ in range(8):  # the fast requests until KEEP answers
        req = s.timesync.due(now)
        assert req is not None
        s.feed(ap.answer(req, now + half_rtt_ns), now + 2 * half_rtt_ns)
        now += s.timesync.fast_ns
    return s, ap, now


def test_mavlink_timesync_measures_the_autopilot_clock_offset():
    boot = 123_456_789_000
    s, _, _ = _synced_inputs(boot, 10**12, half_rtt_ns=3 * MS)
    c = s.timesync.counters()
    assert c["answers"] == 8 and c["refused"] == {}
    assert s.timesync.offset_ns == boot and s.timesync.rtt_ns == 6 * MS


def test_mavlink_timesync_intersects_asymmetric_round_trips():
    """As on Rover SITL: the request waits for the autopilot's loop (1 to 19 ms), the answer is read at once
    (0.5 to 3 ms): the midpoint of one round trip is off by about half the wait, the intersection is not."""
    from ddr_pursuit.bridge.mavlink.inputs import InputState
    boot = 3 * 10**9
    s, ap, now = InputState(1, 2), _Autopilot(boot), 10**12
    for k in range(8):
        req = s.timesync.due(now)
        handled = now + (1 + (7 * k) % 19) * MS  # the autopilot reads its clock here
        s.feed(ap.answer(req, handled), handled + (MS // 2) * (1 + k % 6))
        now += s.timesync.fast_ns
    ts = s.timesync
    assert abs(ts.offset_ns - boot) <= MS and ts.width_ns == MS + MS // 2
    assert ts.rtt_ns == MS + MS // 2  # the shortest round trip: 1 ms there, 0.5 ms back
    for data in ap.pose(now):  # sent now, arrives 2 ms later: placed 2 ms +- 1 ms old
        s.feed(data, now + 2 * MS)
    assert now - MS <= s.pose_ns <= now + MS


def test_mavlink_pose_sent_50_ms_before_arrival_is_stamped_at_its_capture():
    boot = 7_000_000_000
    s, ap, now = _synced_inputs(boot, 10**12)
    for k in range(50):
        sent = now + k * 20 * MS
        for data in ap.pose(sent):
            s.feed(data, sent + 50 * MS)
        assert s.pose_ns == sent  # the capture time on our clock, not the arrival
    a = s.pose_ages.summary()
    assert a["mode"] == "synced" and a["median_s"] == pytest.approx(0.05, abs=1e-3)
    assert a["p95_s"] == pytest.approx(0.05, abs=1e-3) and a["width_s"] == pytest.approx(0.002)


def test_mavlink_without_timesync_keeps_arrival_stamps_and_reports_the_jitter():
    from ddr_pursuit.bridge.mavlink.inputs import InputState
    s = InputState(1, 2)
    ap = _Autopilot(5 * 10**9)
    for k in range(20):
        sent = 10**12 + k * 20 * MS
        for data in ap.pose(sent):
            s.feed(data, sent + (50 + 10 * (k % 2)) * MS)
        assert s.pose_ns == sent + (50 + 10 * (k % 2)) * MS
    a = s.pose_ages.summary()
    assert a["mode"] == "free" and a["p95_s"] == pytest.approx(0.01, abs=1e-3)


def test_mavlink_timesync_refuses_foreign_and_stale_answers_and_a_reboot_resyncs():
    from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
    boot = 9 * 10**9
    s, ap, now = _synced_inputs(boot, 10**12)
    other = mavlink.MAVLink_timesync_message(5, 1234).pack(new_parser(1, 1))
    s.feed(other, now)  # no request of ours has ts1 = 1234
    s.feed(mavlink.MAVLink_timesync_message(5, 1234).pack(new_parser(7, 1)), now)  # another system
    s.feed(mavlink.MAVLink_timesync_message(0, 99).pack(new_parser(1, 1)), now)  # the autopilot's own request
    c = s.timesync.counters()
    assert c["refused"] == {"unexpected_ts1": 1, "other_component": 1} and c["requests_ignored"] == 1
    for data in ap.pose(now):
        s.feed(data, now + 30 * MS)
    assert s.pose_ns == now
    # the autopilot reboots: its clock restarts near zero, far behind the last stamp
    ap.boot_ns = now + 10 * 10**9
    later = ap.boot_ns + 2 * 10**9
    for data in ap.pose(later):
        s.feed(data, later + 30 * MS)
    assert s.pose_ages.resets == 1 and s.pose_ages.mode == "free" and s.timesync.offset_ns is None
    assert s.pose_ns == later + 30 * MS  # unsynced again: the arrival
