"""Continuous operation: after a capture the run goes on, holding station or waiting for the next target.

:class:`AfterCapture` watches the controller's view of the game once per tick
(the session's ``observe``) and :class:`HoldingTransport` zeroes the wheel
command while it holds. Policies (``RunOptions.on_capture``):

``hold``
    zero wheels from the capture until the target is farther than
    ``rearm_distance_m`` [m], then chase again;
``next``
    zero wheels from the capture until the target input has gone stale (the
    controller's input timeout: the target left the sensor or the perception
    process stopped sending) and a fresh target is seen, then chase that one.

The run ends at its time limit or a signal, like any run; a service restarts it.
Every chase is recorded: :class:`ChaseRecorder` keeps rows after the first
capture (the summary's outcome and capture time stay the first chase's), and each
capture and resume is an event of the run record (:mod:`ddr_pursuit.runtime.record_mcap`).
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.session import Transport
from ddr_pursuit.controller.status import REASON_NAMES
from ddr_pursuit.runtime.record import Recorder

__all__ = ["AfterCapture", "HoldingTransport", "ChaseRecorder", "MAX_CAPTURE_TIMES"]

#: capture instants kept for the summary (the count goes on)
MAX_CAPTURE_TIMES = 100
_STALE = (REASON_NAMES[1], REASON_NAMES[2])  # no_input, stale


class AfterCapture:
    """The ``observe`` of a continuous run: ``inner`` (the recorder's observer) then the hold logic.

    ``policy`` ``hold`` or ``next``; ``capture_m`` [m] the capture distance; ``rearm_m`` [m] the
    distance that ends a ``hold``; ``status`` the controller's read-only status; ``tap`` the run tap
    (:class:`ddr_pursuit.runtime.record_mcap.RunTap`) told of each capture and resume, or None.
    """

    def __init__(self, inner, status, policy: str, capture_m: float, rearm_m: float, tap=None) -> None:
        if policy not in ("hold", "next"):
            raise ValueError(f"on_capture={policy!r}: one of 'hold', 'next'")
        if not rearm_m > capture_m:
            raise ValueError(f"rearm_distance={rearm_m!r}: must be > the capture distance {capture_m!r} m")
        self.inner, self.status, self.policy = inner, status, policy
        self.capture_m, self.rearm_m = float(capture_m), float(rearm_m)
        self.holding = False
        self._gap = False
        self.captures = 0
        self.capture_times: list[float] = []
        self.held_ticks = 0
        self.resumed = 0
        self.tap = tap

    def _distance(self) -> float:
        xp, yp, _ = self.status.pursuer
        xe, ye = self.status.evader
        return math.hypot(xe - xp, ye - yp)

    def __call__(self, t: float, now_ns: int) -> bool:
        self.inner(t, now_ns)  # records the first part of the run; its verdict does not end this one
        st = self.status
        fresh = st.has_inputs and st.reason not in _STALE
        d = self._distance() if fresh else math.nan
        if not self.holding:
            if d <= self.capture_m:
                self.holding, self._gap = True, False
                self.captures += 1
                if len(self.capture_times) < MAX_CAPTURE_TIMES:
                    self.capture_times.append(round(t, 6))
                if self.tap is not None and self.captures > 1:  # the first is the recorder's (interpolated)
                    self.tap.capture(t, d)
        else:
            self.held_ticks += 1
            if not fresh:
                self._gap = True
            rearm = d > self.rearm_m if self.policy == "hold" else (self._gap and d > self.capture_m)
            if rearm:
                self.holding = False
                self.resumed += 1
                if self.tap is not None:
                    self.tap.resume(t, d)
        return True

    def report(self) -> dict:
        return {"on_capture": self.policy, "captures": self.captures, "capture_times": self.capture_times,
                "resumed": self.resumed, "held_ticks": self.held_ticks, "holding_at_end": self.holding}


class HoldingTransport(Transport):
    """``inner`` with the wheel command zeroed while ``after.holding``; everything else passes through."""

    def __init__(self, inner: Transport, after: AfterCapture) -> None:
        self.inner, self.after = inner, after

    def __getattr__(self, name):  # the composition hooks read the transport's own attributes
        return getattr(self.inner, name)

    def open(self, controller) -> None:
        self.inner.open(controller)

    def ready(self, now_ns: int) -> bool:
        return self.inner.ready(now_ns)

    def receive(self, now_ns: int) -> None:
        self.inner.receive(now_ns)

    def send(self, now_ns: int, left: float, right: float) -> None:
        if self.after.holding:
            left = right = 0.0
        self.inner.send(now_ns, left, right)

    def sync(self, now_ns: int) -> None:
        self.inner.sync(now_ns)

    def fault(self, now_ns: int):
        return self.inner.fault(now_ns)

    def sent(self):
        return self.inner.sent()

    def truth(self):
        return self.inner.truth()

    def stop(self, now_ns: int) -> None:
        self.inner.stop(now_ns)

    def close(self) -> None:
        self.inner.close()

    def report(self, run_s: float = 0.0) -> dict:
        return {**self.inner.report(run_s), "continuous": self.after.report()}


class ChaseRecorder(Recorder):
    """A :class:`ddr_pursuit.runtime.record.Recorder` that goes on after the game is decided: rows of every chase until
    the rows are full; ``outcome`` and ``capture_time`` stay the first capture's."""

    def add(self, t: float, *row, **kw) -> bool:
        first, when = self.outcome, self.capture_time
        self.outcome = None
        super().add(t, *row, **kw)
        if first is not None:
            self.outcome, self.capture_time = first, when
        return not self.full
