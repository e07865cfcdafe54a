"""The controller's status as ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics``, about once a second.

One ``DiagnosticStatus`` named ``ddr_pursuit``: ``level`` OK while the policy
commands (reason ``ok``), WARN while it holds the robot for want of input
(``no_input``, ``stale``, ``estimating``, ``mode_change``, ``inactive``), ERROR
on a fault (``exception``, ``bad_output``, ``clock``); ``message`` the reason;
``values`` mode, region, reason, distance [m], time to capture [s], and
the caller's extra counters. ``rqt_robot_monitor`` and the diagnostic
aggregator read this topic by default.
"""
from __future__ import annotations

import math

from .node import Ros2Node
from .qos import check_topic
from .stamp import StampClock
from .types import DIAG_ERROR, DIAG_OK, DIAG_WARN, DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time

__all__ = ["StatusPublisher", "level_of"]

_ERRORS = frozenset(("exception", "bad_output", "clock"))


def level_of(reason: str) -> int:
    """DiagnosticStatus level of controller reason ``reason`` (see the module doc)."""
    if reason == "ok":
        return DIAG_OK
    return DIAG_ERROR if reason in _ERRORS else DIAG_WARN


def _num(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}f}" if math.isfinite(v) else "nan"


class StatusPublisher:
    """Publishes ``status`` (a :class:`controller.status.ControllerStatus`) on ``topic`` every ``period_s`` [s].

    ``extra()`` returns further key -> value pairs (counters); ``hardware_id``
    names the robot.
    """

    def __init__(self, node: Ros2Node, status, clock: StampClock, *, topic: str = "/diagnostics",
                 period_s: float = 1.0, hardware_id: str = "ddr-pursuit", extra=None) -> None:
        self.topic = check_topic(topic)
        self.status, self.clock = status, clock
        self.period_ns = max(1, int(period_s * 1e9))
        self.hardware_id = str(hardware_id)
        self.extra = extra
        self.writer = node.writer(self.topic, DiagnosticArray, "default")
        self.next_ns: int | None = None
        self.published = 0

    def due(self, now_ns: int) -> bool:
        """True when the next status is due at ``now_ns`` [ns] (the first at once)."""
        return self.next_ns is None or now_ns >= self.next_ns

    def message(self, now_ns: int, ending: str | None = None) -> DiagnosticArray:
        """The DiagnosticArray of now (allocates: once a second, not per tick); ``ending`` why the run ends."""
        st = self.status
        reason = st.reason
        values = [KeyValue("mode", st.mode), KeyValue("region", st.region), KeyValue("reason", reason),
                  KeyValue("distance", _num(st.distance())), KeyValue("time_to_capture", _num(st.time_to_capture))]
        if self.extra is not None:
            values += [KeyValue(str(k), str(v)) for k, v in self.extra().items()]
        level, message = level_of(reason), reason
        if ending is not None:
            level, message = DIAG_WARN, f"stopped: {ending}"
            values.append(KeyValue("end", ending))
        sec, nsec = self.clock.to_ros(now_ns)
        return DiagnosticArray(Header(Time(sec, nsec), ""),
                               [DiagnosticStatus(level, "ddr_pursuit", message, self.hardware_id, values)])

    def publish(self, now_ns: int, ending: str | None = None) -> None:
        """Publish the status now (never raises: the status is informative, the control loop goes on)."""
        self.next_ns = now_ns + self.period_ns
        try:
            self.writer.write(self.message(now_ns, ending))
            self.published += 1
        except Exception:
            pass

    def tick(self, now_ns: int) -> None:
        """Publish if due (call once per control tick)."""
        if self.next_ns is None or now_ns >= self.next_ns:
            self.publish(now_ns)
