"""TIMESYNC with the autopilot: its clock's offset from ours, measured by a round trip.

We send ``TIMESYNC(tc1=0, ts1=our time [ns])``; ArduPilot answers a request (``tc1``
zero) with ``tc1`` = its own time since boot in nanoseconds (its microsecond clock
x 1000, read when it handles the request) and ``ts1`` echoed. The answer arrives at
``now``: the round trip is ``now - ts1`` and the autopilot read its clock somewhere
in between, best taken at the midpoint, so ``offset = (ts1 + now) / 2 - tc1`` [ns]
(our clock minus the autopilot's boot clock, which also counts ``time_boot_ms``)
is good to half the round trip. Of the last :data:`KEEP` answers the one with the
shortest round trip is used (a queued answer is late, not wrong: it only widens
the bound); an offset that moves by more than :data:`MAX_RTT_NS` is a new clock
(the autopilot rebooted: ``resets``) and the kept answers are dropped.

An answer is taken only from the autopilot component, only with the ``ts1`` of
our last request (an old or forged one is refused), a ``tc1`` within a century
and a round trip of at most :data:`MAX_RTT_NS`; every refusal is counted by
reason (:attr:`TimeSync.refused`). The autopilot's own requests to us (``tc1``
zero) are not answered (``requests_ignored``): nothing here needs our clock
known there. Nothing here raises on any message.
"""
from __future__ import annotations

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

    ``period_ns`` [ns] between requests once synced (``fast_ns`` [ns] until the first :data:`KEEP` answers).
    ``offset_ns`` [ns] (our clock minus the autopilot's) and ``rtt_ns`` [ns] are None until an answer.
    """

    __slots__ = ("target_system", "target_component", "period_ns", "fast_ns", "_due", "_ts1", "_rtt", "_off",
                 "_i", "answers", "sent", "refused", "resets", "requests_ignored", "offset_ns", "rtt_ns")

    def __init__(self, target_system: int = 1, target_component: int = 1, *, period_ns: int = 10_000_000_000,
                 fast_ns: int = 200_000_000) -> None:
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.period_ns = max(1, int(period_ns))
        self.fast_ns = max(1, int(fast_ns))
        self._due: int | None = None
        self._ts1 = 0
        self._rtt = [MAX_RTT_NS + 1] * KEEP
        self._off = [0] * KEEP
        self._i = 0
        self.answers = self.sent = self.requests_ignored = self.resets = 0
        self.refused = dict.fromkeys(REASONS, 0)
        self.offset_ns: int | None = None
        self.rtt_ns: int | None = None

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
        off = (ts1 + now_ns) // 2 - tc1
        if self.offset_ns is not None and abs(off - self.offset_ns) > MAX_RTT_NS:
            self.resets += 1  # the autopilot's clock restarted (a reboot): the kept answers are of the old one
            self.forget()
        i = self._i % KEEP
        self._rtt[i] = rtt
        self._off[i] = off
        self._i += 1
        self.answers += 1
        best = min(range(KEEP), key=self._rtt.__getitem__)
        self.rtt_ns, self.offset_ns = self._rtt[best], self._off[best]
        return True

    def forget(self) -> None:
        """Drop the kept answers (the autopilot's clock restarted); the next answer starts afresh."""
        self._rtt = [MAX_RTT_NS + 1] * KEEP
        self.offset_ns = self.rtt_ns = None
        self._due = None  # ask again now, at the fast rate
        self.answers = 0

    def counters(self) -> dict:
        """Requests sent, answers taken, the autopilot's own requests ignored, refusals by reason [-];
        ``offset_s``, ``rtt_s`` [s] (None before an answer)."""
        return {"sent": self.sent, "answers": self.answers, "requests_ignored": self.requests_ignored,
                "resets": self.resets,
                "refused": {k: v for k, v in self.refused.items() if v},
                "offset_s": None if self.offset_ns is None else self.offset_ns * 1e-9,
                "rtt_s": None if self.rtt_ns is None else self.rtt_ns * 1e-9}
