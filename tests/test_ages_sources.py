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
