"""Asking the autopilot for the streams the loop needs at what it grants, and checking they arrive.

ArduPilot Rover streams LOCAL_POSITION_NED, ATTITUDE and GLOBAL_POSITION_INT at
1 Hz by default (SRn_POSITION / SRn_EXTRA1 = 1), far below any pose timeout of the
loop. :class:`StreamRequests` asks for every message the loop reads with
MAV_CMD_SET_MESSAGE_INTERVAL (511). An ACK names the command, not the message, so
one request per target system is outstanding at a time; an unanswered one is given
up after ``ack_timeout_ns`` and the next stream is asked, so one refusal never
blocks the others (all streams are requested within a few round trips).

Refusals: ArduPilot denies (MAV_RESULT_DENIED, and a STATUSTEXT "Requested rate for
message ID N too fast") any rate above 80 % of its main loop rate (SCHED_LOOP_RATE;
Rover 50 Hz -> at most 40 Hz). The stream then falls back to the autopilot's limit
when the loop rate is known (:meth:`StreamRequests.set_loop_rate`), else to 40 Hz,
then halves per further refusal down to ``floor_hz``: what is granted is what the
loop gets.

No storm: every stream is re-asked at most ``max_requests`` times in a run, each
re-request at least ``backoff_ns`` after the previous one, doubled every time (a
refusal makes ArduPilot broadcast a STATUSTEXT on every link). A stream is done
once its arrivals reach ``min_fraction`` of the rate granted (ACCEPTED). A sender
that never acknowledges (a follow target, system 2, usually does not take commands)
is asked twice at most, and its arrivals verify it when they reach ``need_hz``. A
verified stream that drops below that (a ground station reset it with
REQUEST_DATA_STREAM) is asked again, inside the same budget. While no EKF origin is
known it also asks for GPS_GLOBAL_ORIGIN (MAV_CMD_REQUEST_MESSAGE, 512), with the
same doubling backoff.

Preallocated messages and counters: :meth:`due` and :meth:`note` allocate nothing
in steady state.
"""
from __future__ import annotations

import math
import re

from .dialect import mavlink

__all__ = ["StreamRequests", "Stream", "CMD_SET_MESSAGE_INTERVAL", "CMD_REQUEST_MESSAGE", "ARDUPILOT_STREAM_FRACTION"]

CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL  # 511
CMD_REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE            # 512
_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
_REFUSED = (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
_ORIGIN = mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN
#: ArduPilot sends a stream at most at this fraction of its main loop rate (GCS_Common.cpp) [-]
ARDUPILOT_STREAM_FRACTION = 0.8
#: the fallback when the loop rate is unknown: Rover's 50 Hz loop x 0.8 [Hz]
_DEFAULT_LIMIT_HZ = 40.0
_TOO_FAST = re.compile(r"message ID (\d+) too fast")
_NEVER = -1


class Stream:
    """One requested message from one system: its request and what arrived [-].

    ``rate_hz``: the rate asked now [Hz] (lowered after a refusal); ``wanted_hz``: the first
    ask [Hz]; ``result``: last COMMAND_ACK result (-1: none yet); ``measured_hz``: arrival rate
    over the last full window [Hz] (-1.0: not measured yet); ``requests``, ``refusals`` [-];
    ``verified``: the arrivals reached the rate asked at least once since the last request.
    """

    __slots__ = ("system", "component", "msg_id", "rate_hz", "wanted_hz", "command", "result", "count",
                 "measured_hz", "requests", "refusals", "next_ns", "backoff_ns", "verified", "asked", "window_start")

    def __init__(self, system: int, component: int, msg_id: int, rate_hz: float, backoff_ns: int) -> None:
        self.system, self.component, self.msg_id = system, component, msg_id
        self.rate_hz = self.wanted_hz = rate_hz
        self.command = mavlink.MAVLink_command_long_message(
            system, component, CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id), 0, 0, 0, 0, 0, 0)
        self.set_rate(rate_hz)
        self.result = -1
        self.count = 0
        self.measured_hz = -1.0
        self.requests = 0
        self.refusals = 0
        self.next_ns = _NEVER      # earliest next request [ns] (NEVER: now)
        self.backoff_ns = backoff_ns
        self.verified = False
        self.asked = False         # a request is out for this stream and not settled
        self.window_start = _NEVER  # start of the running measurement window [ns]

    def set_rate(self, hz: float) -> None:
        """Ask ``hz`` [Hz] from now on (interval rounded up to a whole microsecond: never faster)."""
        self.rate_hz = hz
        self.command.param2 = float(math.ceil(1e6 / hz - 1e-6))

    @property
    def name(self) -> str:
        return mavlink.mavlink_map[self.msg_id].msgname

    def as_dict(self) -> dict:
        return {"system": self.system, "message": self.name, "wanted_hz": self.wanted_hz,
                "requested_hz": round(self.rate_hz, 3), "ack": self.result, "measured_hz": round(self.measured_hz, 1),
                "requests": self.requests, "refusals": self.refusals, "verified": self.verified}


class StreamRequests:
    """SET_MESSAGE_INTERVAL requests for ``streams`` and their verification (see the module doc).

    Parameters
    ----------
    streams : list of (system, component, msg_id)
        The messages the loop reads [-].
    rate_hz : float
        The rate wanted for each [Hz] (the loop's rate).
    ack_timeout_ns, window_ns : int
        Give up waiting for an ACK after [ns]; rate measurement window [ns].
    min_fraction : float
        A measured rate under ``min_fraction * rate`` asked is too low [-].
    max_requests : int
        Requests per stream in a whole run, the first one included [-].
    backoff_ns : int
        Least time between two requests of one stream, doubled after each [ns].
    floor_hz : float
        Refusals never lower a stream below this [Hz].
    need_hz : float
        The least rate the loop can use [Hz]: what verifies a stream whose sender never acknowledges.
    """

    def __init__(self, streams, rate_hz: float, *, ack_timeout_ns: int = 500_000_000,
                 window_ns: int = 2_000_000_000, min_fraction: float = 0.8, max_requests: int = 6,
                 backoff_ns: int = 1_000_000_000, floor_hz: float = 2.0, need_hz: float = 5.0) -> None:
        self.streams = [Stream(s, c, m, float(rate_hz), int(backoff_ns)) for s, c, m in streams]
        self.ack_timeout_ns, self.window_ns, self.min_fraction = int(ack_timeout_ns), int(window_ns), min_fraction
        self.max_requests, self.floor_hz, self.need_hz = int(max_requests), float(floor_hz), float(need_hz)
        self.limit_hz: float | None = None  # the autopilot's stream limit, once its loop rate is known [Hz]
        self.too_fast_texts = 0     # "Requested rate ... too fast" STATUSTEXTs seen [-]
        self._pending: dict = {}    # system -> (stream index, sent [ns]) awaiting its ACK
        self._origin_next = _NEVER
        self._origin_backoff = int(backoff_ns)
        self.origin_requests = 0
        s0 = self.streams[0] if self.streams else Stream(1, 1, 0, 1.0, 0)
        self._origin_req = mavlink.MAVLink_command_long_message(
            s0.system, s0.component, CMD_REQUEST_MESSAGE, 0, float(_ORIGIN), 0, 0, 0, 0, 0, 0)

    # -- in -------------------------------------------------------------------------------
    def set_loop_rate(self, loop_hz: float) -> None:
        """The autopilot's main loop rate (SCHED_LOOP_RATE) [Hz]: its stream limit follows; asks above it
        are lowered before they are refused."""
        if not (math.isfinite(loop_hz) and loop_hz > 0.0):
            return
        lim = self.limit_hz = ARDUPILOT_STREAM_FRACTION * loop_hz
        for s in self.streams:
            if s.system == self.streams[0].system and s.rate_hz > lim and not s.verified:
                s.set_rate(lim)
                s.next_ns = _NEVER if not s.asked else s.next_ns

    def note(self, system: int, msg_id: int) -> None:
        """One message ``msg_id`` arrived from ``system``."""
        for s in self.streams:
            if s.msg_id == msg_id and s.system == system:
                s.count += 1
                return

    def on_text(self, text: str) -> None:
        """A STATUSTEXT from the autopilot: ArduPilot names the message of a refused rate."""
        m = _TOO_FAST.search(text)
        if m is not None:
            self.too_fast_texts += 1

    def on_ack(self, system: int, command: int, result: int) -> None:
        """A COMMAND_ACK from ``system`` arrived."""
        if command != CMD_SET_MESSAGE_INTERVAL:
            return
        p = self._pending.pop(system, None)
        if p is None:
            return
        s = self.streams[p[0]]
        s.result = int(result)
        s.asked = False
        if result in _REFUSED:
            s.refusals += 1
            self._fall_back(s)

    def _fall_back(self, s: Stream) -> None:
        """A refused rate: the autopilot's limit if known and lower, else 40 Hz, else half; at once."""
        lim = self.limit_hz
        if lim is not None and lim < s.rate_hz:
            new = lim
        elif s.rate_hz > _DEFAULT_LIMIT_HZ:
            new = _DEFAULT_LIMIT_HZ
        else:
            new = 0.5 * s.rate_hz
        if new >= self.floor_hz:
            s.set_rate(new)
            s.next_ns = _NEVER  # a lower rate is a new question: no backoff for it

    # -- out ------------------------------------------------------------------------------
    def due(self, now_ns: int, need_origin: bool = False):
        """The next request to send at ``now_ns`` [ns], or None."""
        self._measure(now_ns)
        if need_origin and (self._origin_next == _NEVER or now_ns >= self._origin_next):
            self._origin_next = now_ns + self._origin_backoff
            self._origin_backoff = min(2 * self._origin_backoff, 8_000_000_000)
            self.origin_requests += 1
            return self._origin_req
        for sysid, (i, sent) in list(self._pending.items()):
            if now_ns - sent >= self.ack_timeout_ns:   # unanswered: settle it, let the next one go
                del self._pending[sysid]
                self.streams[i].asked = False
        for i, s in enumerate(self.streams):
            if s.system in self._pending or s.asked or not self._wants_request(s, now_ns):
                continue
            self._pending[s.system] = (i, now_ns)
            s.asked = True
            s.requests += 1
            s.next_ns = now_ns + s.backoff_ns
            s.backoff_ns = min(2 * s.backoff_ns, 16_000_000_000)
            s.verified = False
            s.measured_hz = -1.0  # measure afresh after the request, over a whole window
            s.count = 0
            s.window_start = now_ns
            return s.command
        return None

    def _wants_request(self, s: Stream, now_ns: int) -> bool:
        if s.requests >= self.max_requests or (s.next_ns != _NEVER and now_ns < s.next_ns):
            return False
        if s.requests == 0:
            return True
        if s.verified:
            return self._low(s)     # verified, then dropped: a ground station reset it
        if s.result in _REFUSED:
            return s.next_ns == _NEVER  # a fallback rate to ask (else the floor was reached: stop)
        if s.result == -1 and s.requests >= 2:
            return False            # it does not answer commands: asking again will not help
        return s.measured_hz >= 0.0 and self._low(s)  # one full window after the request, still low

    def _low(self, s: Stream) -> bool:
        """Measured, and below what verifies it: ``min_fraction`` of the rate granted, or ``need_hz`` from a
        sender that never acknowledged."""
        want = self.need_hz if s.result == -1 else self.min_fraction * s.rate_hz
        return 0.0 <= s.measured_hz < want

    def _measure(self, now_ns: int) -> None:
        """Close every stream's window that is ``window_ns`` old (each starts at its latest request)."""
        for s in self.streams:
            w0 = s.window_start
            if w0 == _NEVER:
                s.window_start, s.count = now_ns, 0
                continue
            span = now_ns - w0
            if span < self.window_ns:
                continue
            s.measured_hz = s.count * 1e9 / span
            s.count = 0
            s.window_start = now_ns
            if not self._low(s):
                s.verified = True

    # -- verdict --------------------------------------------------------------------------
    @property
    def verified(self) -> bool:
        """Every stream arrived at (``min_fraction`` of) the rate asked in the last window."""
        return all(s.verified and not self._low(s) for s in self.streams)

    @property
    def requests(self) -> int:
        """SET_MESSAGE_INTERVAL requests sent in all [-]."""
        return sum(s.requests for s in self.streams)

    def problems(self) -> list[str]:
        """One sentence per stream that is not (yet) as wanted."""
        out = []
        for s in self.streams:
            if s.verified and not self._low(s):
                if s.rate_hz < s.wanted_hz:
                    out.append(f"{s.name} from system {s.system}: {s.rate_hz:g} Hz granted, {s.wanted_hz:g} Hz "
                               f"wanted ({s.refusals} refused)")
                continue
            if s.result in _REFUSED:
                out.append(f"{s.name} from system {s.system}: SET_MESSAGE_INTERVAL refused (result {s.result}) at "
                           f"{s.rate_hz:g} Hz")
            elif s.result == -1:
                out.append(f"{s.name} from system {s.system}: SET_MESSAGE_INTERVAL not acknowledged")
            if self._low(s):
                out.append(f"{s.name} from system {s.system}: {s.measured_hz:.1f} Hz measured, "
                           f"{s.rate_hz:g} Hz requested")
        return out

    def as_dict(self) -> dict:
        return {"verified": self.verified, "requests": self.requests, "too_fast_texts": self.too_fast_texts,
                "limit_hz": self.limit_hz, "streams": [s.as_dict() for s in self.streams],
                "problems": self.problems()}
