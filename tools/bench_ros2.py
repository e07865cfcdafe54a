"""Benchmark of the ROS 2 path (numbers for docs/notes/ros2.md and docs/benchmarks.md; not a test).

    CYCLONEDDS_URI=file:///path/loopback.xml .venv/bin/python -m tools.bench_ros2 [--seconds 10] [--hz 50] [--json]

Prints, with the machine:

* one-way latency [us] of a 52-byte ``geometry_msgs/PointStamped`` from this process to a
  child process over Cyclone DDS (reliable, ``default`` QoS), and side by side in the same
  run of the same 52 bytes as one plain UDP datagram on 127.0.0.1 (the floor any
  transport on loopback pays: Python's socket calls and the kernel). Both stamped with
  ``time.time_ns()`` at the send call and read by the same polling loop (0.2 ms sleep)
  in the child: median, p99, max, and the ratio of the medians.
* the controller side's cost per tick [us]: :class:`bridge.ros2.cmd_vel.CmdVelOutput.send`
  (one Twist written) and :class:`bridge.ros2.target.TargetSource.poll` with one new
  target and odometry sample waiting, median of ``--calls``.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time

from tools.bench_loop import machine


def _child(domain: int, port: int, seconds: float) -> int:
    """The receiving side: DDS reader and UDP socket, polled together; prints the latencies."""
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    from ddr_pursuit.bridge.ros2.types import PointStamped
    node = Ros2Node(domain)
    rd = node.reader("/bench", PointStamped)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.setblocking(False)
    dds, udp = [], []
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for s in rd.take(16):
            if getattr(s, "sample_info", None) and s.sample_info.valid_data:
                now = time.time_ns()
                dds.append((now - (s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec)) / 1e3)
        try:
            while True:
                data = sock.recv(64)
                udp.append((time.time_ns() - int.from_bytes(data[:8], "little")) / 1e3)
        except BlockingIOError:
            pass
        time.sleep(0.0002)
    sys.stdout.write(json.dumps({"dds_us": dds, "udp_us": udp}) + "\n")
    node.close()
    return 0


def _stats(xs: list[float]) -> dict:
    xs = sorted(xs)
    if not xs:
        return {"n": 0}
    return {"n": len(xs), "median": round(statistics.median(xs), 1), "p99": round(xs[int(0.99 * (len(xs) - 1))], 1),
            "max": round(xs[-1], 1)}


def latency(domain: int, seconds: float, hz: float) -> dict:
    """Publish at ``hz`` for ``seconds`` to a child; its latency statistics per transport."""
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    from ddr_pursuit.bridge.ros2.types import Header, Point, PointStamped, Time
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    child = subprocess.Popen([sys.executable, "-m", "tools.bench_ros2", "--child", str(domain), str(port),
                              repr(seconds + 3.0)], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    node = Ros2Node(domain)
    wr = node.writer("/bench", PointStamped)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    deadline = time.monotonic() + 5.0
    while not wr.get_publication_matched_status().current_count and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)  # discovery settles
    msg = PointStamped(Header(Time(0, 0), "base_link"), Point(1.0, 2.0, 0.0))
    pad = bytes(44)
    period, k, t0 = 1.0 / hz, 0, time.monotonic()
    while time.monotonic() - t0 < seconds:
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
        wr.write(msg)
        udp.sendto(time.time_ns().to_bytes(8, "little") + pad, ("127.0.0.1", port))
        k += 1
        time.sleep(max(0.0, t0 + k * period - time.monotonic()))
    out, _ = child.communicate(timeout=seconds + 30)
    node.close()
    got = json.loads(out.strip().splitlines()[-1])
    d, u = _stats(got["dds_us"]), _stats(got["udp_us"])
    return {"sent": k, "dds": d, "udp": u,
            "ratio_median_dds_over_udp": round(d["median"] / u["median"], 2) if d["n"] and u["n"] else None}


def tick_cost(domain: int, calls: int) -> dict:
    """Median cost [us] of one cmd_vel send and one target poll with a sample waiting."""
    from ddr_pursuit.bridge.ros2.cmd_vel import CmdVelOutput
    from ddr_pursuit.bridge.ros2.gate import JumpGate
    from ddr_pursuit.bridge.ros2.node import Ros2Node
    from ddr_pursuit.bridge.ros2.stamp import StampClock
    from ddr_pursuit.bridge.ros2.target import TargetSource
    from ddr_pursuit.bridge.ros2.types import Header, Odometry, Point, PointStamped, Time
    from ddr_pursuit.controller.boxes import LatestBox

    class Boxes:
        pose_box, evader_box = LatestBox(), LatestBox()
    with Ros2Node(domain) as ours, Ros2Node(domain) as theirs:
        out = CmdVelOutput(ours, "/bench_cmd_vel", r=0.1, b=0.25, vp_max=1.0)
        src = TargetSource(ours, target_topic="/bench_target", odom_topic="/bench_odom",
                           gate=JumpGate(1e9, slack=1e9), clock=StampClock(0), timeout_s=1.0)
        src.bind(Boxes)
        tw, ow = theirs.writer("/bench_target", PointStamped), theirs.writer("/bench_odom", Odometry)
        time.sleep(1.0)
        send, poll = [], []
        for i in range(calls):
            t = time.perf_counter_ns()
            out.send(1.0 + i * 1e-6, 2.0)
            send.append((time.perf_counter_ns() - t) / 1e3)
            stamp = Time(1, i + 1)
            ow.write(Odometry(Header(stamp, "odom"), "base_link"))
            tw.write(PointStamped(Header(stamp, "odom"), Point(1.0, 0.0, 0.0)))
            time.sleep(0.002)  # delivered before the poll
            t = time.perf_counter_ns()
            src.poll(10**9)
            poll.append((time.perf_counter_ns() - t) / 1e3)
        assert src.counts["targets_in"] > 0.9 * calls
    return {"calls": calls, "cmd_vel_send_us": _stats(send), "target_poll_us": _stats(poll)}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return _child(int(argv[1]), int(argv[2]), float(argv[3]))
    ap = argparse.ArgumentParser(prog="python -m tools.bench_ros2", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--hz", type=float, default=50.0)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--domain", type=int, default=os.getpid() % 200 + 1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from ddr_pursuit.runtime.progress import timed
    with timed(a.seconds, "DDS latency", quiet=a.json):  # a bar on a terminal's stderr only
        lat = latency(a.domain, a.seconds, a.hz)
    res = {"machine": machine(), "cyclonedds_uri": os.environ.get("CYCLONEDDS_URI"),
           "latency": lat, "tick_cost": tick_cost(a.domain, a.calls)}
    print(json.dumps(res) if a.json else json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
