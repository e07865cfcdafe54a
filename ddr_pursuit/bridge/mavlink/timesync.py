"""TIMESYNC with the autopilot: its clock's offset from ours, measured by a round trip.

We send ``TIMESYNC(tc1=0, ts1=our time [ns])``; ArduPilot answers a request (``tc1``
zero) with ``tc1`` = its own time since boot in nanoseconds (its microsecond clock
x 1000, read when it handles the request) and ``ts1`` echoed. The answer is read at
``now``: the autopilot read its clock between ``ts1`` and ``now``, so the offset (our
clock minus the autopilot's boot clock, which also counts ``time_boot_ms``) lies in
``[ts1 - tc1, now - tc1]``. The paths are not symmetric (measured on Rover SITL: the
request waits for the autopilot's next loop, the answer goes out at once; the
midpoint of one round trip placed the rover's poses 5 ms in our future, median),
so the intervals of the last :data:`KEEP` answers are intersected (each bounds the
same offset; the intersection is as narrow as the fastest request and the fastest
answer) and the estimate is its midpoint, good to half its width (``width_ns``).
Intervals that do not meet (drift over the kept span) leave the newest answer's;
an offset that moves by more than :data:`MAX_RTT_NS` is a new clock (the
autopilot rebooted: ``resets``) and the kept answers are dropped.

An answer is taken only from the autopilot component, only with the ``ts1`` of
our last request (an old or forged one is refused), a ``tc1`` within a century
and a round trip of at most :data:`MAX_RTT_NS`; every refusal is counted by
reason (:attr:`TimeSync.refused`). The autopilot's own requests to us (``tc1``
zero) are not answered (``requests_ignored``): nothing here needs our clock
known there. Nothing here raises on any message.
"""
from __future__ import annotations

from array import array

from .dialect import mavlink

__all__ = ["TimeSync", "KEEP", "MAX_RTT_NS", "REASONS"]

#: answers kept; the shortest round trip of them is the estimate [-]
KEEP = 8
#: a longer round trip says nothing useful about a 20-50 ms age [ns]
MAX_RTT_NS = 500_000_000
#: the largest ``tc1`` taken [ns] (a century of uptime)
_TC1_MAX = 100 * 365 * 86_400 * 10**9
REASONS = ("unexpected_ts1", "bad_tc1", "bad_rtt", "other_component")


class TimeSync:
    """Round-trip clock offset to the autopilot ``(target_system, target_component)``.

    ``period_ns`` [ns] between requests once synced (``fast_ns`` [ns] until the first :data:`KEEP` answers; 2 s:
    Rover SITL's clock drifted about 10 ms in 6 s against ours, a crystal's 20-50 ppm far less).
    ``offset_ns`` [ns] (our clock minus the autopilot's), ``width_ns`` [ns] (it is good to half that) and the
    shortest round trip ``rtt_ns`` [ns] are None until an answer.
    """

    __slots__ = ("target_system", "target_component", "period_ns", "fast_ns", "_due", "_ts1", "_lo", "_hi", "width_ns",
                 "_i", "answers", "sent", "refused", "resets", "requests_ignored", "offset_ns", "rtt_ns")

    def __init__(self, target_system: int = 1, target_component: int = 1, *, period_ns: int = 2_000_000_000,
                 fast_ns: int = 200_000_000) -> None:
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.period_ns = max(1, int(period_ns))
        self.fast_ns = max(1, int(fast_ns))
        self._due: int | None = None
        self._ts1 = 0
        self._lo = array("q", [0] * KEEP)
        self._hi = array("q", [0] * KEEP)
        self._i = 0
        self.answers = self.sent = self.requests_ignored = self.resets = 0
        self.refused = dict.fromkeys(REASONS, 0)
        self.offset_ns: int | None = None
        self.rtt_ns: int | None = None    # the shortest round trip seen [ns]
        self.width_ns: int | None = None  # the offset is offset_ns +- width_ns / 2 [ns]

    def due(self, now_ns: int):
        """The request to send at ``now_ns`` [ns] when one is due, else None."""
        d = self._due
        if d is not None and now_ns < d:
            return None
        self._due = now_ns + (self.fast_ns if self.answers < KEEP else self.period_ns)
        self._ts1 = now_ns if now_ns != 0 else 1  # tc1 = 0 marks a request; ts1 = 0 would look unset
        self.sent += 1
        return mavlink.MAVLink_timesync_message(0, self._ts1)

    def on_message(self, m, now_ns: int) -> bool:
        """Take a received TIMESYNC ``m`` at ``now_ns`` [ns]; True when it improved or refreshed the estimate."""
        tc1, ts1 = m.tc1, m.ts1
        if tc1 == 0:
            self.requests_ignored += 1
            return False
        if m.get_srcSystem() != self.target_system or m.get_srcComponent() != self.target_component:
            self.refused["other_component"] += 1
            return False
        if ts1 != self._ts1 or self._ts1 == 0:
            self.refused["unexpected_ts1"] += 1  # not our last request: old, duplicated or forged
            return False
        if not 0 < tc1 <= _TC1_MAX:
            self.refused["bad_tc1"] += 1
            return False
        rtt = now_ns - ts1
        if not 0 <= rtt <= MAX_RTT_NS:
            self.refused["bad_rtt"] += 1
            return False
        self._ts1 = 0  # one answer per request
        lo, hi = ts1 - tc1, now_ns - tc1  # the autopilot read its clock between our send and our read
        if self.offset_ns is not None and abs((lo + hi) // 2 - self.offset_ns) > MAX_RTT_NS:
            self.resets += 1  # the autopilot's clock restarted (a reboot): the kept answers are of the old one
            self.forget()
        i = self._i % KEEP
        self._lo[i], self._hi[i] = lo, hi
        self._i += 1
        self.answers += 1
        n = min(self._i, KEEP)
        a, b = max(self._lo[:n]), min(self._hi[:n])
        if a > b:  # the kept intervals do not meet (the clocks drifted apart): the newest alone
            a, b = lo, hi
            self._lo[:] = array("q", [lo] * KEEP)
            self._hi[:] = array("q", [hi] * KEEP)
        self.rtt_ns = rtt if self.rtt_ns is None or rtt < self.rtt_ns else self.rtt_ns
        self.offset_ns, self.width_ns = (a + b) // 2, b - a
        return True

    def awaiting(self, sent_ns: int) -> bool:
        """True while the request we sent at ``sent_ns`` [ns] is unanswered, from an autopilot that has answered
        one before (one that never answers is not waited for). A lockstep tick waits for it: otherwise an answer
        that comes in just after the tick's read is taken a period late, and the offset's bound and the ages
        measured through it depend on the machine's load."""
        return self._ts1 != 0 and self._ts1 == (sent_ns if sent_ns != 0 else 1) and self.answers > 0

    def forget(self) -> None:
        """Drop the kept answers (the autopilot's clock restarted); the next answer starts afresh."""
        self._i = 0
        self.offset_ns = self.rtt_ns = self.width_ns = None
        self._due = None  # ask again now, at the fast rate
        self.answers = 0

    def counters(self) -> dict:
        """Requests sent, answers taken, the autopilot's own requests ignored, refusals by reason [-];
        ``offset_s``, the shortest ``rtt_s`` and the offset's bound ``width_s`` [s] (None before an answer)."""
        return {"sent": self.sent, "answers": self.answers, "requests_ignored": self.requests_ignored,
                "resets": self.resets,
                "refused": {k: v for k, v in self.refused.items() if v},
                "offset_s": None if self.offset_ns is None else self.offset_ns * 1e-9,
                "rtt_s": None if self.rtt_ns is None else self.rtt_ns * 1e-9,
                "width_s": None if self.width_ns is None else self.width_ns * 1e-9}
