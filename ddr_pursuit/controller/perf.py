"""Perf counters in preallocated rings (PX4 ``perf_counter`` style).

A :class:`PerfRing` keeps the last ``size`` samples [ns] in an ``array('q')``
allocated once, plus running count / min / max / sum over the whole run, so a
report can give exact extremes even after the ring has wrapped. ``add`` only
stores into the array and rebinds ints: nothing survives the call.

Statistics (percentiles) are computed off the hot path, on demand.
"""
from __future__ import annotations

import math
from array import array

from .errors import ParameterError

__all__ = ["PerfRing", "StagePerf", "percentile"]


class PerfRing:
    """Ring of int samples [ns] with running count, min, max and sum.

    Parameters
    ----------
    name : str
        Label used in reports.
    size : int
        Number of samples kept [-], > 0.
    """

    __slots__ = ("name", "buf", "size", "idx", "count", "min", "max", "total")

    def __init__(self, name: str, size: int = 65536) -> None:
        size = int(size)
        if size <= 0:
            raise ParameterError(f"size={size!r}: ring size must be > 0")
        self.name = name
        self.size = size
        self.buf = array("q", bytes(8 * size))
        self.reset()

    def reset(self) -> None:
        """Forget every sample (the buffer is kept, not reallocated)."""
        self.idx = 0
        self.count = 0
        self.min = 0
        self.max = 0
        self.total = 0

    def add(self, v: int) -> None:
        """Record one sample ``v`` [ns]."""
        i = self.idx
        self.buf[i] = v
        i += 1
        self.idx = 0 if i == self.size else i
        if self.count == 0:
            self.min = v
            self.max = v
        elif v < self.min:
            self.min = v
        elif v > self.max:
            self.max = v
        self.count += 1
        self.total += v

    def samples(self) -> list[int]:
        """The samples still in the ring, oldest first (allocates: off the hot path)."""
        if self.count < self.size:
            return self.buf[: self.count].tolist()
        return self.buf[self.idx:].tolist() + self.buf[: self.idx].tolist()

    def summary(self) -> dict:
        """count, mean, min, p50, p99, p99.9, max of the samples [ns] (off the hot path).

        Percentiles are over the samples still in the ring; min, max, mean and
        count over the whole run.
        """
        s = sorted(self.samples())
        n = self.count
        return {
            "count": n,
            "mean": (self.total / n) if n else math.nan,
            "min": self.min if n else math.nan,
            "p50": percentile(s, 50.0),
            "p99": percentile(s, 99.0),
            "p99_9": percentile(s, 99.9),
            "max": self.max if n else math.nan,
        }


def percentile(sorted_samples: list, q: float) -> float:
    """Percentile ``q`` [%] of already sorted samples, linear interpolation; NaN if empty."""
    n = len(sorted_samples)
    if n == 0:
        return math.nan
    if not (0.0 <= q <= 100.0):
        raise ParameterError(f"q={q!r}: percentile must be in [0, 100]")
    pos = (n - 1) * q / 100.0
    lo = int(pos)
    hi = lo + 1 if lo + 1 < n else lo
    f = pos - lo
    return float(sorted_samples[lo]) * (1.0 - f) + float(sorted_samples[hi]) * f


class StagePerf:
    """The loop's counters: wake-up lateness, period interval, and one elapsed ring per stage.

    Attributes (all :class:`PerfRing`, samples in [ns])
    ----------
    lateness : wake-up time minus the absolute deadline.
    interval : time between consecutive wake-ups (period jitter = interval - period).
    read, compute, write : elapsed time of each stage.
    cycle : read + compute + write, measured end to end.
    """

    __slots__ = ("lateness", "interval", "read", "compute", "write", "cycle")

    def __init__(self, size: int = 65536) -> None:
        self.lateness = PerfRing("lateness", size)
        self.interval = PerfRing("interval", size)
        self.read = PerfRing("read", size)
        self.compute = PerfRing("compute", size)
        self.write = PerfRing("write", size)
        self.cycle = PerfRing("cycle", size)

    def rings(self) -> tuple[PerfRing, ...]:
        return (self.lateness, self.interval, self.read, self.compute, self.write, self.cycle)

    def reset(self) -> None:
        for r in self.rings():
            r.reset()

    def summary(self) -> dict:
        """``{ring name: ring summary}`` [ns] (off the hot path)."""
        return {r.name: r.summary() for r in self.rings()}
