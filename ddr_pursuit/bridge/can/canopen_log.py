"""Rate limit and count canopen's per-frame error log.

canopen's ``MessageListener`` logs one ERROR line (``logger.error(str(e))`` on
the ``canopen.network`` logger) for every received frame one of its own
callbacks fails on, e.g. an EMCY shorter than 8 bytes or an empty heartbeat:
a noisy or hostile bus turns that into thousands of stderr lines a second.
:func:`limit_canopen_log` installs one :class:`LogLimiter` on that logger:
every record is counted, at most one per ``period_s`` [s] is let through, and
the one let through says how many were suppressed before it.
"""
from __future__ import annotations

import logging
import math
import time

__all__ = ["LogLimiter", "limit_canopen_log", "CANOPEN_LOGGER"]

CANOPEN_LOGGER = "canopen.network"


class LogLimiter(logging.Filter):
    """A logging filter passing at most one record per ``period_s`` [s]; ``count`` records seen [-].

    Parameters
    ----------
    period_s : float
        Minimum time between two records let through [s].
    clock : callable
        Monotonic clock [s] (injected in tests).
    """

    def __init__(self, period_s: float = 10.0, clock=time.monotonic) -> None:
        super().__init__()
        self.period_s = float(period_s)
        self.clock = clock
        self.count = 0           # records seen [-]
        self.suppressed = 0      # records dropped since the last one let through [-]
        self.suppressed_total = 0
        self._next = -math.inf

    def filter(self, record: logging.LogRecord) -> bool:
        self.count += 1
        now = self.clock()
        if now < self._next:
            self.suppressed += 1
            self.suppressed_total += 1
            return False
        if self.suppressed:
            record.msg = f"{record.getMessage()} ({self.suppressed} similar canopen errors suppressed)"
            record.args = ()
        self.suppressed = 0
        self._next = now + self.period_s
        return True


def limit_canopen_log(period_s: float = 10.0) -> LogLimiter:
    """The one :class:`LogLimiter` on canopen's network logger (installed on first call)."""
    log = logging.getLogger(CANOPEN_LOGGER)
    for f in log.filters:
        if isinstance(f, LogLimiter):
            return f
    f = LogLimiter(period_s)
    log.addFilter(f)
    return f
