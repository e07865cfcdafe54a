"""How old each observation is, from the stamp it carries: a per-source clock offset and age estimator.

A source stamps a sample with its own clock (``stamp``); we note when it arrived
(``arrival``, our clock). ``d = arrival - stamp`` is the clock offset plus the
sample's delay on the way. Three cases, by what is known about the sender's clock:

* ``shared``: the same clock as ours up to a known mapping (a perception process on
  this machine or an NTP-synchronised one, ROS 2's system time): the age is
  ``d - known_offset``. The smallest ``d`` seen is the fastest sample's age; one
  more than :data:`MISMATCH_S` below zero says the declared mapping is wrong
  (``clock_mismatch``).
* ``synced``: the offset measured by a round trip (MAVLink TIMESYNC: the
  autopilot read its clock between our request and our reading of its answer),
  good to +- half a ``width``: the age is ``d - offset`` (:meth:`ClockOffset.sync`).
  No sample arrives before it was sent: one that would (an age below zero, within
  the sync's own bound) tightens the offset to it (``tightened``).
* ``free``: nothing known: the offset is the minimum-delay bound, the least ``d``
  over a sliding window (it follows drift between the clocks: an old minimum ages
  out), so the fastest sample has age 0 and the age is a lower bound (the path's
  fixed part is unknown; what it gives is the jitter the controller would not see).

Stamps are integers in nanoseconds (or floats: checked before use). A sender clock
that wraps (MAVLink ``time_boot_ms`` is a uint32 of milliseconds: ``wrap_ns``) is
unwrapped towards the last stamp; one that goes back by more than ``reset_ns``
(an autopilot reboot) restarts the estimate (``resets``), as do ``RESTART_AFTER``
refusals by age in a row (a sender clock stepped forward). A stamp that is not
finite, beyond +-``STAMP_MAX_NS``, an age beyond ``max_age_ns`` or ahead by more
than ``tolerance_ns`` is refused and counted by reason (:data:`REASONS`): this is
the one place that judges a stamp's time. Nothing here raises on any number, and
:meth:`ClockOffset.observe` builds no container (fixed rings; the statistics of
:meth:`ClockOffset.summary` sort a copy: for reports, not for the receive step).
"""
from __future__ import annotations

import math
from array import array

__all__ = ["ClockOffset", "REASONS", "MODES", "REFUSED", "STAMP_MAX_NS", "RESTART_AFTER", "MISMATCH_S", "wrap_ms"]

#: what :meth:`ClockOffset.observe` returns for a refused stamp (no age is this negative)
REFUSED = -(1 << 62)
#: stamps beyond this are refused [ns] (about 146 years: no clock counts further)
STAMP_MAX_NS = 1 << 62
#: refusals by age in a row after which the estimate restarts (the sender's clock stepped) [-]
RESTART_AFTER = 8
#: a shared or synced clock whose fastest sample is this far ahead of ours is wrong [s] (NTP and a
#: TIMESYNC round trip are good to a few milliseconds)
MISMATCH_S = 0.01
#: why a stamp was refused
REASONS = ("non_finite", "out_of_range", "stale", "future_stamp")
MODES = ("free", "shared", "synced")
_INF = 1 << 63
#: a synced sample may tighten the offset by half the sync's width plus this [ns] (a millisecond stamp's
#: truncation and rounding)
_TIGHTEN_NS = 2_000_000


def wrap_ms(bits: int = 32) -> int:
    """The wrap [ns] of a ``bits``-bit counter of milliseconds (MAVLink ``time_boot_ms``: 32)."""
    return (1 << bits) * 1_000_000


class ClockOffset:
    """One source's clock offset and observation age.

    Parameters
    ----------
    name : str
        The source (``target udp``, ``mavlink pose`` ...), for reports.
    shared : bool
        The sender's clock is ours up to ``known_offset_ns`` [ns] (``shared`` mode); else ``free``
        until :meth:`sync`.
    window_s : float
        The minimum-delay window [s] (``free`` mode; the offset follows drift over this span).
    buckets : int
        Sub-windows of the sliding minimum [-] (an old minimum ages out one bucket at a time).
    wrap_ns : int
        The sender's counter wraps at this [ns] (0: never).
    reset_ns : int
        A stamp this far [ns] behind the last one is a restart of the sender's clock.
    max_age_ns, tolerance_ns : int
        Ages above ``max_age_ns`` [ns] or below ``-tolerance_ns`` [ns] are refused.
    size : int
        Ages kept for the statistics [-].
    """

    __slots__ = ("name", "mode", "known_offset_ns", "offset_ns", "width_ns", "tightened", "span_ns", "wrap_ns", "reset_ns",
                 "max_age_ns", "tolerance_ns", "_bmin", "_bidx", "_bkey", "_last", "_ages", "_n", "n", "resets",
                 "refused", "_run", "age_ns", "capture_ns", "min_d_ns", "syncs")

    def __init__(self, name: str, *, shared: bool = False, known_offset_ns: int = 0, window_s: float = 10.0,
                 buckets: int = 8, wrap_ns: int = 0, reset_ns: int = 5_000_000_000,
                 max_age_ns: int = 10_000_000_000, tolerance_ns: int = 100_000_000, size: int = 256) -> None:
        if not (math.isfinite(window_s) and window_s > 0.0):
            raise ValueError(f"window_s={window_s!r}: must be finite and > 0 [s]")
        self.name = str(name)
        self.mode = "shared" if shared else "free"
        self.known_offset_ns = int(known_offset_ns)
        self.span_ns = max(1, int(window_s * 1e9) // max(1, int(buckets)))
        self.wrap_ns = max(0, int(wrap_ns))
        self.reset_ns = max(1, int(reset_ns))
        self.max_age_ns = max(1, int(max_age_ns))
        self.tolerance_ns = max(0, int(tolerance_ns))
        self._bmin = array("q", [0] * max(1, int(buckets)))
        self._ages = array("q", [0] * max(1, int(size)))
        self.refused = dict.fromkeys(REASONS, 0)
        self.resets = 0
        self.syncs = 0
        self.tightened = 0
        self.width_ns = -1
        self.offset_ns = self.known_offset_ns
        self._restart()

    def _restart(self) -> None:
        """Forget the sender's clock (a reboot, a step): the window, the unwrap reference and the ages."""
        for i in range(len(self._bmin)):
            self._bmin[i] = _INF - 1
        self._bidx = 0
        self._bkey: int | None = None
        self._last: int | None = None
        self._n = 0
        self.n = 0
        self._run = 0
        self.min_d_ns: int | None = None
        self.age_ns = REFUSED
        self.capture_ns = REFUSED
        if self.mode == "synced":  # the round trip belongs to the old clock: measure it again
            self.mode = "free"
            self.width_ns = -1

    # -- the round trip ---------------------------------------------------------------------
    def sync(self, offset_ns: int, width_ns: int) -> None:
        """Take the offset ``offset_ns`` [ns] (our clock minus the sender's) measured by a round trip, good to
        +- ``width_ns`` / 2 [ns]: ``synced`` mode from now on (a shared clock stays shared)."""
        if self.mode == "shared":
            return
        self.mode = "synced"
        self.min_d_ns = None  # the fastest sample since this sync (``min_delay_s``: against this offset)
        self.offset_ns = int(offset_ns)
        self.width_ns = max(0, int(width_ns))
        self.syncs += 1

    # -- one sample ---------------------------------------------------------------------------
    def observe(self, stamp, arrival_ns: int) -> int:
        """The age [ns] of a sample stamped ``stamp`` [ns, the sender's clock] that arrived at ``arrival_ns``
        [ns, ours], or :data:`REFUSED` (counted by reason). Also in ``age_ns`` and ``capture_ns`` (the
        capture time on our clock [ns]). Never raises."""
        s = self._stamp(stamp)
        if s is None:
            return REFUSED
        d = arrival_ns - s
        if self.min_d_ns is None or d < self.min_d_ns:
            self.min_d_ns = d
        self._window(d, arrival_ns)
        mode = self.mode
        if mode == "free":
            off = self._bmin_min()
            self.offset_ns = off
        else:
            off = self.offset_ns
        age = d - off
        if age < 0 and mode == "synced" and -age <= self.width_ns // 2 + _TIGHTEN_NS:
            self.offset_ns = d  # it cannot have arrived before it was sent: the offset is at most d
            self.tightened += 1
            age = 0
        if age > self.max_age_ns or age < -self.tolerance_ns:
            return self._refuse_age("stale" if age > 0 else "future_stamp")
        self._run = 0
        self.age_ns = age
        self.capture_ns = arrival_ns - age
        self._ages[self._n % len(self._ages)] = age
        self._n += 1
        self.n += 1
        return age

    def _stamp(self, stamp):
        """``stamp`` as an int [ns] on the unwrapped sender clock (a reset restarts), None: refused."""
        if isinstance(stamp, float):
            if not math.isfinite(stamp):
                self.refused["non_finite"] += 1
                return None
            if not -STAMP_MAX_NS < stamp < STAMP_MAX_NS:
                self.refused["out_of_range"] += 1
                return None
            stamp = int(stamp)
        elif not isinstance(stamp, int) or isinstance(stamp, bool):
            self.refused["non_finite"] += 1
            return None
        if not -STAMP_MAX_NS < stamp < STAMP_MAX_NS:
            self.refused["out_of_range"] += 1
            return None
        w = self.wrap_ns
        last = self._last
        if w:
            if not 0 <= stamp < w:
                self.refused["out_of_range"] += 1
                return None
            if last is not None:  # the unwrapped candidate nearest the last stamp
                base = last - last % w
                stamp += base
                if stamp - last > w // 2:
                    stamp -= w
                elif last - stamp > w // 2:
                    stamp += w
        if last is not None and last - stamp > self.reset_ns:
            self.resets += 1
            self._restart()
            stamp = stamp % w if w else stamp
        if self._last is None or stamp > self._last:
            self._last = stamp
        return stamp

    def _window(self, d: int, arrival_ns: int) -> None:
        """Put ``d`` [ns] in the sliding minimum's bucket of ``arrival_ns`` [ns]; buckets passed are emptied."""
        key = arrival_ns // self.span_ns
        b = self._bmin
        nb = len(b)
        if self._bkey is None:
            self._bkey = key
        elif key > self._bkey:
            steps = key - self._bkey
            i = self._bidx
            for _ in range(steps if steps < nb else nb):
                i = (i + 1) % nb
                b[i] = _INF - 1
            self._bidx = (self._bidx + steps) % nb
            self._bkey = key
        i = self._bidx
        if d < b[i]:
            b[i] = d if d > -_INF else -_INF + 1

    def _bmin_min(self) -> int:
        b = self._bmin
        m = b[0]
        for v in b:
            if v < m:
                m = v
        return m

    def _refuse_age(self, reason: str) -> int:
        self.refused[reason] += 1
        self._run += 1
        if self._run >= RESTART_AFTER:  # the sender's clock stepped: measure it afresh
            self.resets += 1
            self._restart()
        return REFUSED

    # -- reports --------------------------------------------------------------------------------
    def quantile(self, q: float) -> float:
        """The ``q`` quantile (0..1) of the kept ages [s]; NaN before the first."""
        n = min(self._n, len(self._ages))
        if n == 0 or not 0.0 <= q <= 1.0:
            return math.nan
        v = sorted(self._ages[:n])
        return v[min(n - 1, int(q * (n - 1) + 0.5))] * 1e-9

    def summary(self) -> dict:
        """``{"mode", "n", "median_s", "p95_s", "offset_s", "width_s", "min_delay_s", "resets", "refused",
        "clock_mismatch"}`` [s, -], None where nothing is known yet (JSON-safe: for the record and reports;
        allocates)."""
        md = self.min_d_ns
        min_delay = None if md is None or self.mode == "free" else (md - self.offset_ns) * 1e-9
        med, p95 = self.quantile(0.5), self.quantile(0.95)
        return {"mode": self.mode, "n": self.n, "median_s": None if med != med else med,
                "p95_s": None if p95 != p95 else p95,
                "offset_s": self.offset_ns * 1e-9 if self.n or self.mode != "free" else None,
                "width_s": self.width_ns * 1e-9 if self.width_ns >= 0 else None,
                "min_delay_s": min_delay, "resets": self.resets,
                "refused": {k: v for k, v in self.refused.items() if v},
                "clock_mismatch": min_delay is not None and min_delay < -MISMATCH_S}

    def words(self) -> str:
        """``age 42 ms median, 61 ms p95, offset 3.2 ms (+- 0.6 ms)`` for the status line and
        ``bringup`` (``no stamped sample yet`` before the first)."""
        if not self.n:
            return "no stamped sample yet"
        s = self.summary()
        text = f"age {s['median_s'] * 1e3:.0f} ms median, {s['p95_s'] * 1e3:.0f} ms p95"
        if self.mode == "free":
            text += " (jitter only: the sender's clock offset is unknown)"
        elif self.mode == "synced":
            text += f", offset {s['offset_s'] * 1e3:.1f} ms (+- {s['width_s'] * 5e2:.1f} ms)"
        if s["clock_mismatch"]:
            text += f", CLOCK MISMATCH: stamps up to {-s['min_delay_s'] * 1e3:.0f} ms ahead"
        if self.resets:
            text += f", {self.resets} clock resets"
        return text
