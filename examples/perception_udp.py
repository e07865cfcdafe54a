#!/usr/bin/env python3
"""Feed ddr-pursuit target positions from your perception code over UDP (copy this file; standard library only).

ddr-pursuit listens with ``[target] source = "udp"`` (or ``run --target udp``) on
``udp_host:udp_port`` (default 127.0.0.1:47800). Send one datagram per detection:

* in the robot's frame, when your detector sees the target from the robot
  (a camera, a lidar): ``send_range_bearing(range_m, bearing_rad)`` -- bearing
  counter-clockwise from straight ahead (x forward, y left: REP 103);
* in the robot's odometry frame ("odom": where the robot powered up, x ahead,
  y left), when you track the target in world coordinates: ``send_xy(x, y)``.

Stamp each datagram with the time the target was SEEN (``time.time()`` of the
camera frame), not the time you send it: the controller uses the age. Stop
sending when you lose the target; after ``[target] timeout`` the robot stops.

If the robot file names a key (``[target] udp_key_file``), give the sender the
same file (``--key-file``, or ``TargetSender(key=load_key(path))``): every
datagram then ends with its HMAC-SHA256 tag, and the robot refuses any datagram
without it. The robot also takes datagrams only from the addresses of
``[target] udp_allow`` (this machine by default).

Run ``python3 perception_udp.py --demo`` to send a target walking past the robot
at 0.4 m/s (a bench test of the whole path).
"""
import argparse
import hashlib
import hmac
import json
import math
import socket
import time

VERSION = 1


def load_key(path):
    """The 32-byte shared key in ``path``: 64 hex digits (one line) or 32 raw bytes, as the robot reads it."""
    with open(path, "rb") as f:
        data = f.read(67)
    text = data.strip()
    if len(text) == 64:
        return bytes.fromhex(text.decode("ascii"))
    if len(data) == 32:
        return data
    raise ValueError(f"{path}: need 64 hex digits or 32 raw bytes")


def sign(key, body):
    """``body`` (JSON ending in ``}``) with ``,"tag":"<HMAC-SHA256 of body, hex>"`` as its last member."""
    tag = hmac.new(key, body, hashlib.sha256).hexdigest()
    return body[:-1] + b',"tag":"' + tag.encode("ascii") + b'"}'


class TargetSender:
    """One UDP socket to ddr-pursuit at ``host``:``port``."""

    def __init__(self, host="127.0.0.1", port=47800, key=None):
        self.address = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.seq = 0
        self.key = key  # 32 bytes: sign every datagram; None: unsigned

    def _send(self, fields, seen_at):
        self.seq += 1
        msg = {"v": VERSION, "t": time.time() if seen_at is None else seen_at, "seq": self.seq, **fields}
        body = json.dumps(msg, separators=(",", ":")).encode()
        self.sock.sendto(sign(self.key, body) if self.key is not None else body, self.address)

    def send_range_bearing(self, range_m, bearing_rad, seen_at=None):
        """Target at ``range_m`` [m], ``bearing_rad`` [rad] (CCW from ahead) from the robot, seen at ``seen_at`` [s]."""
        self._send({"frame": "base_link", "range": float(range_m), "bearing": float(bearing_rad)}, seen_at)

    def send_xy(self, x, y, frame="odom", seen_at=None):
        """Target at ``x``, ``y`` [m] in the robot's odometry frame, seen at ``seen_at`` [s]."""
        self._send({"frame": frame, "x": float(x), "y": float(y)}, seen_at)

    def close(self):
        self.sock.close()


def demo(sender, seconds, rate_hz=20.0, speed=0.4):
    """A target walking along y = 2 m at ``speed`` [m/s] in the odom frame, for ``seconds`` [s]."""
    t0 = time.time()
    while time.time() - t0 < seconds:
        t = time.time() - t0
        sender.send_xy(-2.0 + speed * t, 2.0)
        time.sleep(1.0 / rate_hz)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=47800)
    ap.add_argument("--demo", action="store_true", help="send a walking target")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--key-file", help="the robot's [target] udp_key_file: sign every datagram")
    a = ap.parse_args()
    s = TargetSender(a.host, a.port, key=load_key(a.key_file) if a.key_file else None)
    try:
        if a.demo:
            demo(s, a.seconds)
        else:
            # replace this with your detector's loop
            while True:
                s.send_range_bearing(2.0, math.radians(30.0))
                time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        s.close()
