"""Asking the autopilot for the streams the loop needs, and checking it delivers them.

ArduPilot Rover streams LOCAL_POSITION_NED, ATTITUDE and GLOBAL_POSITION_INT at
1 Hz by default (SRn_POSITION / SRn_EXTRA1 = 1), far below any pose timeout of the
loop. :class:`StreamRequests` sends MAV_CMD_SET_MESSAGE_INTERVAL (511) for each
message the loop reads, one at a time (an ACK names the command, not the message),
re-sends a request that is not ACCEPTED within ``ack_timeout_ns``, and measures
the arrival rate of every message over ``window_ns``. A rate below
``min_fraction`` of the requested one is reported (``low``) and the request is
sent again: a ground station on the same link may have reset it with
REQUEST_DATA_STREAM. While no EKF origin is known it also asks for
GPS_GLOBAL_ORIGIN with MAV_CMD_REQUEST_MESSAGE (512).

Preallocated messages and counters: :meth:`due` and :meth:`note` allocate nothing
in steady state.
"""
from __future__ import annotations

from .dialect import mavlink

__all__ = ["StreamRequests", "Stream", "CMD_SET_MESSAGE_INTERVAL", "CMD_REQUEST_MESSAGE"]

CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL  # 511
CMD_REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE            # 512
_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
_ORIGIN = mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN


class Stream:
    """One requested message from one system: its request and what arrived [-].

    ``result``: last COMMAND_ACK result (-1: none yet); ``rate_hz``: arrival rate
    measured over the last full window [Hz] (-1.0: not measured yet).
    """

    __slots__ = ("system", "component", "msg_id", "rate_hz", "command", "result", "count",
                 "measured_hz", "requests")

    def __init__(self, system: int, component: int, msg_id: int, rate_hz: float) -> None:
        self.system, self.component, self.msg_id, self.rate_hz = system, component, msg_id, rate_hz
        self.command = mavlink.MAVLink_command_long_message(
            system, component, CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id), 1e6 / rate_hz, 0, 0, 0, 0, 0)
        self.result = -1
        self.count = 0
        self.measured_hz = -1.0
        self.requests = 0

    @property
    def name(self) -> str:
        return mavlink.mavlink_map[self.msg_id].msgname

    def as_dict(self) -> dict:
        return {"system": self.system, "message": self.name, "requested_hz": self.rate_hz,
                "ack": self.result, "measured_hz": round(self.measured_hz, 1), "requests": self.requests}


class StreamRequests:
    """SET_MESSAGE_INTERVAL requests for ``streams`` and their verification.

    Parameters
    ----------
    streams : list of (system, component, msg_id)
        The messages the loop reads [-].
    rate_hz : float
        The rate wanted for each [Hz] (the loop's rate).
    ack_timeout_ns, window_ns : int
        Re-send an unanswered request after [ns]; rate measurement window [ns].
    min_fraction : float
        A measured rate under ``min_fraction * rate_hz`` is too low [-].
    """

    def __init__(self, streams, rate_hz: float, *, ack_timeout_ns: int = 500_000_000,
                 window_ns: int = 2_000_000_000, min_fraction: float = 0.8) -> None:
        self.streams = [Stream(s, c, m, float(rate_hz)) for s, c, m in streams]
        self.ack_timeout_ns, self.window_ns, self.min_fraction = int(ack_timeout_ns), int(window_ns), min_fraction
        self._pending = -1          # index of the stream whose ACK we wait for
        self._sent_ns = 0
        self._window_start = None
        self._origin_ns = None
        s0 = self.streams[0] if self.streams else Stream(1, 1, 0, 1.0)
        self._origin_req = mavlink.MAVLink_command_long_message(
            s0.system, s0.component, CMD_REQUEST_MESSAGE, 0, float(_ORIGIN), 0, 0, 0, 0, 0, 0)

    # -- in -------------------------------------------------------------------------------
    def note(self, system: int, msg_id: int) -> None:
        """One message ``msg_id`` arrived from ``system``."""
        for s in self.streams:
            if s.msg_id == msg_id and s.system == system:
                s.count += 1
                return

    def on_ack(self, system: int, command: int, result: int) -> None:
        """A COMMAND_ACK from ``system`` arrived."""
        i = self._pending
        if command != CMD_SET_MESSAGE_INTERVAL or i < 0:
            return
        s = self.streams[i]
        if s.system == system:
            s.result = int(result)
            self._pending = -1

    # -- out ------------------------------------------------------------------------------
    def due(self, now_ns: int, need_origin: bool = False):
        """The next request to send at ``now_ns`` [ns], or None."""
        self._measure(now_ns)
        if need_origin and (self._origin_ns is None or now_ns - self._origin_ns >= 1_000_000_000):
            self._origin_ns = now_ns
            return self._origin_req
        if self._pending >= 0 and now_ns - self._sent_ns < self.ack_timeout_ns:
            return None
        for i, s in enumerate(self.streams):
            if s.result != _ACCEPTED or self._low(s):
                if i == self._pending and now_ns - self._sent_ns < self.ack_timeout_ns:
                    return None
                self._pending, self._sent_ns = i, now_ns
                s.requests += 1
                if self._low(s):
                    s.measured_hz = -1.0  # measure afresh after the new request
                return s.command
        self._pending = -1
        return None

    def _low(self, s: Stream) -> bool:
        return 0.0 <= s.measured_hz < self.min_fraction * s.rate_hz

    def _measure(self, now_ns: int) -> None:
        w0 = self._window_start
        if w0 is None:
            self._window_start = now_ns
            return
        span = now_ns - w0
        if span < self.window_ns:
            return
        for s in self.streams:
            s.measured_hz = s.count * 1e9 / span
            s.count = 0
        self._window_start = now_ns

    # -- verdict --------------------------------------------------------------------------
    @property
    def verified(self) -> bool:
        """Every request ACCEPTED and every measured rate reached."""
        return all(s.result == _ACCEPTED and s.measured_hz >= self.min_fraction * s.rate_hz for s in self.streams)

    def problems(self) -> list[str]:
        """One sentence per stream that is not (yet) as requested."""
        out = []
        for s in self.streams:
            if s.result not in (-1, _ACCEPTED):
                out.append(f"{s.name} from system {s.system}: SET_MESSAGE_INTERVAL refused (result {s.result})")
            elif s.result == -1:
                out.append(f"{s.name} from system {s.system}: SET_MESSAGE_INTERVAL not acknowledged")
            elif self._low(s):
                out.append(f"{s.name} from system {s.system}: {s.measured_hz:.1f} Hz measured, "
                           f"{s.rate_hz:g} Hz requested")
        return out

    def as_dict(self) -> dict:
        return {"verified": self.verified, "streams": [s.as_dict() for s in self.streams],
                "problems": self.problems()}
