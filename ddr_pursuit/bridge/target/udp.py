"""The ``udp`` target source: target positions from a perception process in JSON datagrams.

Datagram (UTF-8 JSON object, one per UDP datagram, at most :data:`MAX_BYTES`)::

    {"v": 1, "t": 1765812345.120, "frame": "base_link", "range": 2.40, "bearing": 0.35}
    {"v": 1, "t": 1765812345.120, "frame": "odom", "x": 3.10, "y": -0.80}

``v`` the format version (:data:`VERSION`); ``t`` when the target was seen, in
seconds of the sender's ``time.time()`` (the same machine, or NTP-synchronised);
either ``range`` [m] and ``bearing`` [rad] in the robot's frame ``base_link``
(x ahead, y left, bearing counter-clockwise from ahead: REP 103), or ``x``, ``y``
[m] in the named world frame (the robot's odometry frame). An optional ``seq``
integer is ignored (for the sender's own logs); ``tag`` is the HMAC of a signed
datagram (:mod:`bridge.target.auth`). No other field is taken.

One place checks a datagram (:meth:`UdpTargetSource.admit`), in this order: the
sender's address against the allow-list (default: this machine only), the size,
the tag when a key is configured, every field (:func:`decode`: version, no
unknown field, types, finite numbers, a range in [0, 100 km], a bearing within
+-2 pi, coordinates within +-100 km, however large the JSON integer), the frame;
then the admission every source shares (:class:`bridge.target.gate.TargetGate`:
the age against the timeout both ways, in float seconds before it becomes a
stamp, the jump gate in the world frame; a range/bearing datagram placed there
with the robot's pose also gets the robot's own speed and turn rate x the
range, for the timing mismatch of pose and target). Every refusal is counted by
reason (:class:`bridge.target.reasons.Rejections`), the first few logged at
debug. Nothing here raises on a received datagram.

An accepted datagram is stamped with its own ``t`` (the target's capture time, on
the loop's clock), so the controller sees its true age; the ages are measured too
(``ages``, a :class:`controller.clock_offset.ClockOffset` on the shared clock: the
median and p95 in the status line, the record and ``bringup``, a sender whose
stamps run ahead of ours named a clock mismatch).
"""
from __future__ import annotations

import json
import logging
import math
import socket
import time

from ddr_pursuit.bridge.target.auth import LOOPBACK, AllowList, sign, verify
from ddr_pursuit.bridge.target.gate import FIELD_M, MAX_BEARING, TargetGate
from ddr_pursuit.bridge.target.reasons import Rejections
from ddr_pursuit.controller.clock_offset import ClockOffset
from ddr_pursuit.controller.errors import ParameterError

log = logging.getLogger("ddr_pursuit.inputs")

__all__ = ["VERSION", "MAX_BYTES", "BASE_FRAME", "FIELDS", "DatagramError", "Target", "decode", "encode",
           "UdpTargetSource", "send_target", "check_host"]

VERSION = 1
#: largest datagram taken [bytes] (a target is about 80)
MAX_BYTES = 512
#: the robot's own frame name
BASE_FRAME = "base_link"
#: datagrams taken per poll (more wait in the socket buffer; the newest accepted one wins)
_DRAIN = 64


class DatagramError(ValueError):
    """A datagram that is not a target of this format; ``reason`` (a :data:`bridge.target.reasons.REASONS`
    key) says what kind, the message names the field and the rule."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class Target(tuple):
    """A decoded datagram: ``(t [s], frame, a, b, polar)``; polar: a, b are range [m], bearing [rad]."""

    __slots__ = ()

    def __new__(cls, t: float, frame: str, a: float, b: float, polar: bool):
        return super().__new__(cls, (t, frame, a, b, polar))


#: the fields a datagram may have (anything else is refused: a typo must not pass as "no such field")
FIELDS = frozenset(("v", "t", "frame", "range", "bearing", "x", "y", "seq", "tag"))
#: the longest frame name taken [characters] (ROS frame ids are short)
_FRAME_MAX = 64
_SEQ_MAX = 2**63


def _number(obj: dict, name: str, lo: float | None = None, hi: float | None = None) -> float:
    """``obj[name]`` as a finite float within [lo, hi]; DatagramError (missing_field, bad_type, non_finite,
    out_of_range) otherwise. JSON integers have no size limit: compared before any float conversion."""
    if name not in obj:
        raise DatagramError("missing_field", f"{name}: missing")
    v = obj[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DatagramError("bad_type", f"{name}={_short(v)}: must be a finite number")
    if lo is not None and hi is not None and not lo <= v <= hi:  # exact for ints of any size; False for NaN
        if isinstance(v, float) and not math.isfinite(v):
            raise DatagramError("non_finite", f"{name}={v!r}: must be a finite number")
        raise DatagramError("out_of_range", f"{name}={_short(v)}: must be in [{lo:g}, {hi:g}]")
    try:
        f = float(v)
    except OverflowError:
        raise DatagramError("non_finite", f"{name}={_short(v)}: too large for a number") from None
    if not math.isfinite(f):
        raise DatagramError("non_finite", f"{name}={f!r}: must be a finite number")
    return f


def _short(v) -> str:
    """``repr(v)``, cut to 40 characters (a 400-digit integer in a debug line is noise)."""
    r = repr(v)
    return r if len(r) <= 40 else f"{r[:37]}..."


def _parse(data: bytes) -> dict:
    """The datagram's JSON object; DatagramError (too_big, not_json) otherwise."""
    if len(data) > MAX_BYTES:
        raise DatagramError("too_big", f"{len(data)} bytes: at most {MAX_BYTES}")
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise DatagramError("not_json", "not a UTF-8 JSON object") from None
    if not isinstance(obj, dict):
        raise DatagramError("not_json", f"a JSON {type(obj).__name__}, not an object")
    return obj


def _check_members(obj: dict) -> None:
    """Version, known fields, ``seq`` and ``tag``; DatagramError otherwise."""
    v = obj.get("v")
    if isinstance(v, bool) or not isinstance(v, int) or v != VERSION:
        raise DatagramError("bad_version", f"v={_short(v)}: must be {VERSION}")
    if not FIELDS.issuperset(obj):
        unknown = next(k for k in obj if k not in FIELDS)
        raise DatagramError("unknown_field", f"{_short(unknown)}: not a field (known: {', '.join(sorted(FIELDS))})")
    if "seq" in obj:
        seq = obj["seq"]
        if isinstance(seq, bool) or not isinstance(seq, int):
            raise DatagramError("bad_type", f"seq={_short(seq)}: must be an integer")
        if not 0 <= seq < _SEQ_MAX:
            raise DatagramError("out_of_range", f"seq={_short(seq)}: must be in [0, 2**63)")
    if "tag" in obj and not isinstance(obj["tag"], str):
        raise DatagramError("bad_type", f"tag={_short(obj['tag'])}: must be a string")


def decode(data: bytes) -> Target:
    """One datagram -> :class:`Target`; DatagramError (a ValueError, with its ``reason``) for anything else.

    Checks every field: the version, no unknown field, ``t`` a finite number, ``frame`` a name, exactly one
    position form, ``range`` in [0, FIELD_M] [m], ``bearing`` within +-MAX_BEARING [rad], ``x``/``y`` within
    +-FIELD_M [m], ``seq`` an integer in [0, 2**63), ``tag`` a string (verified before, by the source)."""
    obj = _parse(data)
    _check_members(obj)
    t = _number(obj, "t")
    frame = obj.get("frame")
    if frame is None:
        raise DatagramError("missing_field", "frame: missing")
    if not isinstance(frame, str) or not 0 < len(frame) <= _FRAME_MAX or not frame.isprintable():
        raise DatagramError("bad_type", f"frame={_short(frame)}: must be a frame name (1 to {_FRAME_MAX} characters)")
    polar = "range" in obj or "bearing" in obj
    world = "x" in obj or "y" in obj
    if polar and world:
        raise DatagramError("bad_form", "give either range and bearing, or x and y")
    if not (polar or world):
        raise DatagramError("missing_field", "give either range and bearing, or x and y")
    if polar:
        if frame != BASE_FRAME:
            raise DatagramError("wrong_frame", f"frame={frame!r}: range/bearing are in {BASE_FRAME!r}")
        rng = _number(obj, "range", 0.0, FIELD_M)
        return Target(t, frame, rng, _number(obj, "bearing", -MAX_BEARING, MAX_BEARING), True)
    return Target(t, frame, _number(obj, "x", -FIELD_M, FIELD_M), _number(obj, "y", -FIELD_M, FIELD_M), False)


def encode(t: float, *, range_m: float | None = None, bearing: float | None = None, x: float | None = None,
           y: float | None = None, frame: str | None = None, seq: int | None = None,
           key: bytes | None = None) -> bytes:
    """A datagram: range/bearing [m, rad] in the robot frame, or x/y [m] in ``frame`` seen at ``t`` [s];
    with ``key`` (32 bytes) signed (:func:`bridge.target.auth.sign`)."""
    obj: dict = {"v": VERSION, "t": float(t)}
    if range_m is not None:
        if bearing is None:
            raise TypeError("encode: range_m needs bearing")
        obj.update(frame=BASE_FRAME, range=float(range_m), bearing=float(bearing))
    else:
        if x is None or y is None:
            raise TypeError("encode: give range_m and bearing, or x and y")
        obj.update(frame=frame or "odom", x=float(x), y=float(y))
    if seq is not None:
        obj["seq"] = int(seq)
    data = json.dumps(obj, separators=(",", ":")).encode()
    return sign(key, data) if key is not None else data


def send_target(sock: socket.socket, address, **fields) -> None:
    """Send one datagram (:func:`encode` keywords; ``t`` defaults to now) to ``address`` (host, port)."""
    fields.setdefault("t", time.time())
    sock.sendto(encode(**fields), address)


def check_host(host) -> str:
    """The address to listen on; ParameterError for ``""`` (which would mean every interface, silently)."""
    if not isinstance(host, str) or not host.strip() or "\x00" in host:
        raise ParameterError(f"target udp host {host!r}: name an address (127.0.0.1: this machine only; "
                             f"0.0.0.0: every interface, said explicitly)")
    return host


class UdpTargetSource:
    """Target positions from datagrams on ``host``:``port`` into the controller's evader box.

    ``ve_max`` [m/s], ``vp_max`` [m/s], ``omega_max`` [rad/s], ``timeout_s`` [s], ``gate_margin`` [-]
    and ``slack_m`` [m] are the shared admission's (:class:`bridge.target.gate.TargetGate`: timeout,
    range, placement, jump gate); x/y datagrams must name ``world_frame``. ``allow`` the senders'
    allow-list (:func:`bridge.target.auth.parse_allow`; default this machine only); ``key`` 32 bytes:
    every datagram must carry its HMAC tag (None: no tag needed). ``wall`` [s] and ``mono_ns`` [ns] are
    the clocks (injected by tests). The robot's pose for range/bearing datagrams is the controller's
    (bound by :meth:`bind`). ParameterError for a bad host, allow-list or key; OSError if the port
    cannot be bound.
    """

    def __init__(self, host: str, port: int, *, ve_max: float, vp_max: float = 0.0, omega_max: float = 0.0,
                 timeout_s: float = 0.5, gate_margin: float = 1.5, slack_m: float = 0.1, world_frame: str = "odom",
                 allow: str = LOOPBACK, key: bytes | None = None, wall=time.time, mono_ns=time.monotonic_ns) -> None:
        host = check_host(host)
        self.allow = AllowList(allow, "target.udp_allow")
        if key is not None and (len(key) != 32 or not any(key)):
            raise ParameterError("target udp key: must be 32 bytes, not all zero")
        self.key = key
        self.rejections = Rejections("target udp")
        self.gate = TargetGate(ve_max=ve_max, vp_max=vp_max, omega_max=omega_max, timeout_s=timeout_s,
                               gate_margin=gate_margin, slack_m=slack_m, rejections=self.rejections)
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
        if self.address[0] != "127.0.0.1" and not self.address[0].startswith("127.") and self.allow.loopback_only:
            log.warning("target udp: listening on %s but the allow-list is %r: datagrams from other machines "
                        "are refused (set target.udp_allow to let them in)", self.address[0], self.allow.text)
        self.last_ns: int | None = None
        self.x = self.y = math.nan
        self.received = self.malformed = self.wrong_frame = 0
        self._last_t = -math.inf  # the sender's stamp [s] of the last accepted datagram
        # the sender's t is our wall clock (the same machine, or NTP): its age is measured, not estimated
        self.ages = ClockOffset("target udp", shared=True, max_age_ns=self.gate.timeout_ns,
                                tolerance_ns=self.gate.timeout_ns)

    def bind(self, pose) -> None:
        """``pose()`` -> (x [m], y [m], theta [rad]) of the robot, NaN when unknown."""
        self.gate.bind(pose)

    @property
    def xy(self) -> tuple[float, float]:
        """The last accepted target in the world frame (x [m], y [m]); NaN before the first."""
        return self.x, self.y

    def poll(self, now_ns: int):
        """Take the waiting datagrams; the newest accepted as (x [m], y [m], stamp [ns, ``now_ns``'s clock]) or None."""
        got = False
        for _ in range(_DRAIN):
            try:
                data, addr = self.sock.recvfrom(MAX_BYTES + 1)
            except OSError:  # BlockingIOError: nothing waits; anything else: nothing to read now
                break
            self.received += 1
            if self.admit(data, addr, now_ns):
                got = True
        if not got:
            return None
        gate = self.gate
        self.x, self.y, self.last_ns = gate.x, gate.y, gate.stamp_ns
        return gate.x, gate.y, gate.stamp_ns

    def admit(self, data: bytes, addr, now_ns: int) -> bool:
        """The one check of a datagram ``data`` from ``addr`` (host, port) received at ``now_ns`` [ns]: True if
        accepted (then in ``gate.x``, ``gate.y``, ``gate.stamp_ns``); else counted by reason. Never raises."""
        rej = self.rejections
        if not self.allow.allows(addr[0] if isinstance(addr, tuple) and addr else None):
            rej.add("source_not_allowed", lambda: f"from {addr!r}, allowed {self.allow.text!r}")
            return False
        if len(data) > MAX_BYTES:
            self.malformed += 1
            rej.add("too_big", lambda: f"{len(data)} bytes from {addr!r}: at most {MAX_BYTES}")
            return False
        if self.key is not None:
            why = verify(self.key, data)
            if why is not None:
                rej.add(why, lambda: f"from {addr!r}: " + ("no tag" if why == "unsigned" else "the tag does not match"))
                return False
        try:
            t, frame, a, b, polar = decode(data)
        except DatagramError as e:
            self.malformed += 1
            # bind the exception now: Python unbinds ``e`` when the except block ends, a closure would not see it
            rej.add(e.reason, lambda err=e: f"from {addr!r}: {err}")
            return False
        if not polar and frame != self.world_frame:
            self.wrong_frame += 1
            rej.add("wrong_frame", lambda: f"frame={frame!r}: x/y datagrams are in {self.world_frame!r}")
            return False
        # the sender's wall-clock stamp -> its age now [s], checked before it becomes a stamp on the loop's clock
        wall = self.wall()
        age_s = wall - t
        if t <= self._last_t and abs(age_s) <= self.gate.timeout_s:  # a fresh stamp that did not advance
            self.gate.jump.reordered += 1
            rej.add("reordered", lambda: f"t={t!r} s: not after the last accepted t={self._last_t!r} s (a replay?)")
            return False
        if not self.gate.admit_age(now_ns, age_s, a, b, polar):
            return False
        self._last_t = t  # within the timeout of now: a stamp far ahead can never become the bar
        self.ages.observe(t * 1e9, int(wall * 1e9))  # within the timeout: a finite, small age
        return True

    def publish(self, box, now_ns: int) -> None:
        """Put the newest accepted target (stamped with its own time) into ``box``."""
        if self.poll(now_ns) is not None:
            box.put(self.x, self.y, 0.0, self.last_ns)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """A real target decides for itself (the simulated evader's hook)."""

    def counters(self) -> dict:
        """Datagrams [-]: received, malformed, wrong_frame, the admission's (accepted, stale, no_pose, jumps ...),
        ``rejected``: every refusal by reason (:data:`bridge.target.reasons.REASONS`), and ``ages``: the accepted
        datagrams' ages (:meth:`controller.clock_offset.ClockOffset.summary`, [s])."""
        return {"received": self.received, "malformed": self.malformed, "wrong_frame": self.wrong_frame,
                **self.gate.counters(), "rejected": self.rejections.as_dict(), "ages": self.ages.summary(),
                "authenticated": self.key is not None, "allow": self.allow.text}

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self.sock.close()
