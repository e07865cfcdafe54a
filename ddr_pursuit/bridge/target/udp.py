"""The ``udp`` target source: target positions from a perception process in JSON datagrams.

Datagram (UTF-8 JSON object, one per UDP datagram, at most :data:`MAX_BYTES`)::

    {"v": 1, "t": 1765812345.120, "frame": "base_link", "range": 2.40, "bearing": 0.35}
    {"v": 1, "t": 1765812345.120, "frame": "odom", "x": 3.10, "y": -0.80}

``v`` the format version (:data:`VERSION`); ``t`` when the target was seen, in
seconds of the sender's ``time.time()`` (the same machine, or NTP-synchronised);
either ``range`` [m] and ``bearing`` [rad] in the robot's frame ``base_link``
(x ahead, y left, bearing counter-clockwise from ahead: REP 103), or ``x``, ``y``
[m] in the named world frame (the robot's odometry frame). An optional ``seq``
integer is ignored (for the sender's own logs).

Every datagram is checked before use (:func:`decode`: version, fields, finite
numbers, a non-negative range); a stamp older than the timeout or from the
future is stale; a position that moved faster than the evader can move is a jump
(the admission every source shares, :class:`bridge.target.gate.TargetGate`: in the
world frame; a range/bearing datagram placed there with the robot's pose also
gets the robot's own speed and turn rate x the range, for the timing mismatch of
pose and target); each rejection is counted by kind. Nothing here raises on
a received datagram.
"""
from __future__ import annotations

import json
import math
import socket
import time

from ddr_pursuit.bridge.target.gate import TargetGate

__all__ = ["VERSION", "MAX_BYTES", "BASE_FRAME", "DatagramError", "Target", "decode", "encode", "UdpTargetSource",
           "send_target"]

VERSION = 1
#: largest datagram taken [bytes] (a target is about 80)
MAX_BYTES = 512
#: the robot's own frame name
BASE_FRAME = "base_link"
#: datagrams taken per poll (more wait in the socket buffer; the newest accepted one wins)
_DRAIN = 64


class DatagramError(ValueError):
    """A datagram that is not a target of this format; the message names the field and the rule."""


class Target(tuple):
    """A decoded datagram: ``(t [s], frame, a, b, polar)``; polar: a, b are range [m], bearing [rad]."""

    __slots__ = ()

    def __new__(cls, t: float, frame: str, a: float, b: float, polar: bool):
        return super().__new__(cls, (t, frame, a, b, polar))


def _number(obj: dict, name: str) -> float:
    v = obj.get(name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise DatagramError(f"{name}={v!r}: must be a finite number")
    return float(v)


def decode(data: bytes) -> Target:
    """One datagram -> :class:`Target`; DatagramError (a ValueError) for anything else."""
    if len(data) > MAX_BYTES:
        raise DatagramError(f"{len(data)} bytes: at most {MAX_BYTES}")
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise DatagramError("not a UTF-8 JSON object") from None
    if not isinstance(obj, dict):
        raise DatagramError("not a JSON object")
    if obj.get("v") != VERSION or isinstance(obj.get("v"), bool):
        raise DatagramError(f"v={obj.get('v')!r}: must be {VERSION}")
    t = _number(obj, "t")
    frame = obj.get("frame")
    if not isinstance(frame, str) or not frame:
        raise DatagramError(f"frame={frame!r}: must be a frame name")
    polar = "range" in obj or "bearing" in obj
    if polar == ("x" in obj or "y" in obj):
        raise DatagramError("give either range and bearing, or x and y")
    if polar:
        if frame != BASE_FRAME:
            raise DatagramError(f"frame={frame!r}: range/bearing are in {BASE_FRAME!r}")
        rng = _number(obj, "range")
        if rng < 0.0:
            raise DatagramError(f"range={rng!r}: must be >= 0")
        return Target(t, frame, rng, _number(obj, "bearing"), True)
    return Target(t, frame, _number(obj, "x"), _number(obj, "y"), False)


def encode(t: float, *, range_m: float | None = None, bearing: float | None = None, x: float | None = None,
           y: float | None = None, frame: str | None = None, seq: int | None = None) -> bytes:
    """A datagram: range/bearing [m, rad] in the robot frame, or x/y [m] in ``frame`` seen at ``t`` [s]."""
    obj: dict = {"v": VERSION, "t": float(t)}
    if range_m is not None:
        obj.update(frame=BASE_FRAME, range=float(range_m), bearing=float(bearing))
    else:
        obj.update(frame=frame or "odom", x=float(x), y=float(y))
    if seq is not None:
        obj["seq"] = int(seq)
    return json.dumps(obj, separators=(",", ":")).encode()


def send_target(sock: socket.socket, address, **fields) -> None:
    """Send one datagram (:func:`encode` keywords; ``t`` defaults to now) to ``address`` (host, port)."""
    fields.setdefault("t", time.time())
    sock.sendto(encode(**fields), address)


class UdpTargetSource:
    """Target positions from datagrams on ``host``:``port`` into the controller's evader box.

    ``ve_max`` [m/s], ``vp_max`` [m/s], ``omega_max`` [rad/s], ``timeout_s`` [s], ``gate_margin`` [-]
    and ``slack_m`` [m] are the shared admission's (:class:`bridge.target.gate.TargetGate`: timeout,
    placement, jump gate); x/y datagrams must name ``world_frame``. ``wall`` [s] and ``mono_ns``
    [ns] are the clocks (injected by tests). The robot's pose for range/bearing datagrams is the
    controller's (bound by :meth:`bind`). OSError if the port cannot be bound.
    """

    def __init__(self, host: str, port: int, *, ve_max: float, vp_max: float = 0.0, omega_max: float = 0.0,
                 timeout_s: float = 0.5, gate_margin: float = 1.5, slack_m: float = 0.1, world_frame: str = "odom",
                 wall=time.time, mono_ns=time.monotonic_ns) -> None:
        self.gate = TargetGate(ve_max=ve_max, vp_max=vp_max, omega_max=omega_max, timeout_s=timeout_s,
                               gate_margin=gate_margin, slack_m=slack_m)
        self.world_frame = str(world_frame)
        self.wall, self.mono_ns = wall, mono_ns
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, int(port)))
            self.sock.setblocking(False)
        except BaseException:
            self.sock.close()
            raise
        self.address = self.sock.getsockname()
        self.last_ns: int | None = None
        self.x = self.y = math.nan
        self.received = self.malformed = self.wrong_frame = 0

    def bind(self, pose) -> None:
        """``pose()`` -> (x [m], y [m], theta [rad]) of the robot, NaN when unknown."""
        self.gate.bind(pose)

    @property
    def xy(self) -> tuple[float, float]:
        """The last accepted target in the world frame (x [m], y [m]); NaN before the first."""
        return self.x, self.y

    def poll(self, now_ns: int):
        """Take the waiting datagrams; the newest accepted as (x [m], y [m], stamp [ns, ``now_ns``'s clock]) or None."""
        gate, got = self.gate, False
        for _ in range(_DRAIN):
            try:
                data = self.sock.recv(MAX_BYTES + 1)
            except OSError:  # BlockingIOError: nothing waits; anything else: nothing to read now
                break
            self.received += 1
            try:
                t, frame, a, b, polar = decode(data)
            except DatagramError:
                self.malformed += 1
                continue
            if not polar and frame != self.world_frame:
                self.wrong_frame += 1
                continue
            # the sender's wall-clock stamp -> the loop's clock through the age it has now
            stamp_ns = now_ns - int(round((self.wall() - t) * 1e9))
            if gate.admit(now_ns, stamp_ns, a, b, polar):
                got = True
        if not got:
            return None
        self.x, self.y, self.last_ns = gate.x, gate.y, gate.stamp_ns
        return gate.x, gate.y, gate.stamp_ns

    def publish(self, box, now_ns: int) -> None:
        """Put the newest accepted target (stamped with its own time) into ``box``."""
        if self.poll(now_ns) is not None:
            box.put(self.x, self.y, 0.0, self.last_ns)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """A real target decides for itself (the simulated evader's hook)."""

    def counters(self) -> dict:
        """Datagrams [-]: received, malformed, wrong_frame, and the admission's (accepted, stale, no_pose, jumps ...)."""
        return {"received": self.received, "malformed": self.malformed, "wrong_frame": self.wrong_frame,
                **self.gate.counters()}

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self.sock.close()
