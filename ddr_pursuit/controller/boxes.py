"""Single-slot "latest value" hand-off between I/O threads and the control loop."""
from __future__ import annotations

import math
import threading
from array import array

__all__ = ["LatestBox"]


class LatestBox:
    """Single-slot "latest value" hand-off: three floats and a timestamp [ns].

    One or more writers (I/O threads) call :meth:`put`; one reader (the loop)
    calls :meth:`take`, which never blocks: if a writer holds the lock, the
    reader keeps its last good value and tries again next cycle.
    """

    __slots__ = ("_lock", "_v", "_t", "_seq", "_seen")

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._v = array("d", (math.nan, math.nan, math.nan))
        self._t = array("q", (0,))
        self._seq = 0
        self._seen = 0

    def put(self, a: float, b: float, c: float, t_ns: int) -> None:
        """Publish a sample (units per box, see the module doc) taken at ``t_ns`` [ns]."""
        with self._lock:
            v = self._v
            v[0] = a
            v[1] = b
            v[2] = c
            self._t[0] = t_ns
            self._seq += 1

    def take(self, dest, dest_t) -> int:
        """Copy a new sample into ``dest`` (3 doubles) and ``dest_t`` (1 int64).

        Returns 1 if a new sample was copied, 0 if nothing new, -1 if the
        lock was busy (nothing copied; try next cycle).
        """
        lock = self._lock
        if not lock.acquire(False):
            return -1
        try:
            if self._seq == self._seen:
                return 0
            v = self._v
            dest[0] = v[0]
            dest[1] = v[1]
            dest[2] = v[2]
            dest_t[0] = self._t[0]
            self._seen = self._seq
            return 1
        finally:
            lock.release()

    def clear(self) -> None:
        """Drop any unread sample (used at activate: old samples are not "valid input")."""
        with self._lock:
            self._seen = self._seq
