"""Ground-station telemetry: NAMED_VALUE_FLOAT values and STATUSTEXT events.

Values (NAMED_VALUE_FLOAT #251, names <= 10 chars): ``mode`` (controller mode
code), ``region`` (region code of the game partition), ``t_capture`` (predicted
time to capture [s], NaN if not applicable) and ``M`` (the game's value /
margin, NaN if not applicable). STATUSTEXT (#253, <= 50 chars) on a mode or
region change and on every halt / resume. Messages are preallocated.
"""
from __future__ import annotations

import math

from .dialect import mavlink

__all__ = ["Telemetry", "VALUE_NAMES"]

VALUE_NAMES = ("mode", "region", "t_capture", "M")
SEV_NOTICE = mavlink.MAV_SEVERITY_NOTICE
SEV_WARNING = mavlink.MAV_SEVERITY_WARNING
SEV_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL


class Telemetry:
    """Sends values at a fixed period and events on change.

    Parameters
    ----------
    send : callable
        ``send(msg)``, e.g. :meth:`MavlinkLink.send`.
    period_ns : int
        Period of the NAMED_VALUE_FLOAT burst [ns] (default 0.5 s).
    """

    __slots__ = ("_send", "period_ns", "_due_ns", "_values", "_text", "last_mode", "last_region",
                 "sent_values", "sent_texts")

    def __init__(self, send, period_ns: int = 500_000_000) -> None:
        self._send = send
        self.period_ns = int(period_ns)
        self._due_ns: int | None = None  # next NAMED_VALUE_FLOAT deadline [ns]
        self._values = [mavlink.MAVLink_named_value_float_message(0, n.encode(), 0.0) for n in VALUE_NAMES]
        self._text = mavlink.MAVLink_statustext_message(SEV_NOTICE, b"", 0, 0)
        self.last_mode: str | None = None
        self.last_region: str | None = None
        self.sent_values = 0
        self.sent_texts = 0

    def text(self, severity: int, text: str) -> None:
        """Send one STATUSTEXT (truncated to 50 chars, ASCII)."""
        m = self._text
        m.severity = severity
        raw = text.encode("ascii", "replace")[:50]
        # pymavlink packs char arrays from ``_<field>_raw``; ``.text`` is only the decoded view
        m._text_raw = raw
        m.text = raw.decode("ascii")
        self._send(m)
        self.sent_texts += 1

    def values(self, now_ns: int, time_boot_ms: int, mode: float, region: float, t_capture: float, M: float) -> bool:
        """Send the four values if the period is due; returns True when sent."""
        if self._due_ns is not None and now_ns < self._due_ns:
            return False
        # absolute deadline: no drift; after a long gap restart from now
        self._due_ns = now_ns + self.period_ns if self._due_ns is None or now_ns - self._due_ns > self.period_ns \
            else self._due_ns + self.period_ns
        for m, v in zip(self._values, (mode, region, t_capture, M)):
            m.time_boot_ms = time_boot_ms & 0xFFFFFFFF
            m.value = float(v) if v is not None else math.nan
            self._send(m)
            self.sent_values += 1
        return True

    def mode_changed(self, mode_name: str) -> bool:
        """STATUSTEXT if the controller mode differs from the last one reported; True if sent."""
        if mode_name == self.last_mode:
            return False
        self.last_mode = mode_name
        self.text(SEV_NOTICE, f"ddr: mode {mode_name}")
        return True

    def region_changed(self, region_name: str) -> bool:
        """STATUSTEXT if the region differs from the last one reported; True if sent."""
        if region_name == self.last_region:
            return False
        self.last_region = region_name
        self.text(SEV_NOTICE, f"ddr: region {region_name}")
        return True
