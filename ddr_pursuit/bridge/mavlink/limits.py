"""The vehicle's own limits, read back from the autopilot at connect (PARAM_REQUEST_READ).

ArduPilot Rover clips what it is told in Guided: the speed to WP_SPEED (and its cruise
model, CRUISE_SPEED), the turn rate to ATC_STR_RAT_MAX [deg/s], the turn acceleration
to ATC_STR_ACC_MAX [deg/s^2], the speed change to ATC_ACCEL_MAX / ATC_DECEL_MAX [m/s^2]
(0: the decel limit is the accel one; 0 on the others: no limit); streams at most at 80 %
of SCHED_LOOP_RATE [Hz]. Stock: 120 deg/s, 120 deg/s^2, 1 m/s^2, 50 Hz.

:class:`VehicleLimits` asks for each (by name, index -1), re-asks the missing ones
after 1, 2 and 4 s (four rounds at most: never a storm), and keeps the answers.
``settled(now)`` once every one answered or the rounds are spent; what never came is
reported as missing and not assumed. The setpoint writer clips to what is known
(:class:`~.setpoint.SetpointWriter`), the run reports it, ``bringup`` warns on it.
"""
from __future__ import annotations

import math

from .dialect import mavlink

__all__ = ["VehicleLimits", "PARAMS"]

#: SCHED_LOOP_RATE first: the stream requests wait on nothing, but the sooner they know the limit the better
PARAMS = ("SCHED_LOOP_RATE", "WP_SPEED", "CRUISE_SPEED", "ATC_STR_RAT_MAX", "ATC_STR_ACC_MAX", "ATC_ACCEL_MAX",
          "ATC_DECEL_MAX")
_ROUNDS_NS = (0, 1_000_000_000, 2_000_000_000, 4_000_000_000)  # after the first ask [ns]
_GIVE_UP_NS = 5_000_000_000  # answers to the last round may come until then [ns]


def _positive(v: float | None) -> float | None:
    return v if v is not None and math.isfinite(v) and v > 0.0 else None


class VehicleLimits:
    """The autopilot's limits [SI units] from its parameters; None where unknown or "no limit".

    ``speed_max`` [m/s] (WP_SPEED), ``turn_rate_max`` [rad/s], ``turn_accel_max`` [rad/s^2],
    ``accel_max``, ``decel_max`` [m/s^2], ``loop_hz`` [Hz].
    """

    __slots__ = ("values", "_msgs", "_first_ns", "_round", "_next", "requests", "source")

    def __init__(self, target_system: int, target_component: int) -> None:
        self.values: dict = {}  # parameter name -> value as the autopilot sent it
        self._msgs = [mavlink.MAVLink_param_request_read_message(target_system, target_component, n.encode(), -1)
                      for n in PARAMS]
        self._first_ns: int | None = None
        self._round = 0
        self._next = 0           # index of the next message of this round
        self.requests = 0
        self.source = "autopilot"

    # -- in -------------------------------------------------------------------------------
    def on_param(self, name: str, value: float) -> None:
        """A PARAM_VALUE of the autopilot."""
        if name in PARAMS and math.isfinite(value):
            self.values[name] = float(value)

    # -- out ------------------------------------------------------------------------------
    def due(self, now_ns: int):
        """The next PARAM_REQUEST_READ to send at ``now_ns`` [ns] (one per call), or None."""
        if self._first_ns is None:
            self._first_ns = now_ns
        while self._round < len(_ROUNDS_NS):
            if now_ns - self._first_ns < _ROUNDS_NS[self._round]:
                return None
            while self._next < len(PARAMS):
                i = self._next
                self._next += 1
                if PARAMS[i] not in self.values:
                    self.requests += 1
                    return self._msgs[i]
            self._round += 1
            self._next = 0
        return None

    @property
    def complete(self) -> bool:
        return all(n in self.values for n in PARAMS)

    def settled(self, now_ns: int) -> bool:
        """Every parameter answered, or every round asked and 1 s more waited for the last answers."""
        if self.complete:
            return True
        return self._first_ns is not None and now_ns - self._first_ns >= _GIVE_UP_NS

    @property
    def missing(self) -> list[str]:
        return [n for n in PARAMS if n not in self.values]

    # -- derived --------------------------------------------------------------------------
    @property
    def speed_max(self) -> float | None:
        return _positive(self.values.get("WP_SPEED"))

    @property
    def turn_rate_max(self) -> float | None:
        v = _positive(self.values.get("ATC_STR_RAT_MAX"))
        return math.radians(v) if v is not None else None

    @property
    def turn_accel_max(self) -> float | None:
        v = _positive(self.values.get("ATC_STR_ACC_MAX"))
        return math.radians(v) if v is not None else None

    @property
    def accel_max(self) -> float | None:
        return _positive(self.values.get("ATC_ACCEL_MAX"))

    @property
    def decel_max(self) -> float | None:
        """ATC_DECEL_MAX, or ATC_ACCEL_MAX where it is 0 (ArduPilot's rule) [m/s^2]."""
        return _positive(self.values.get("ATC_DECEL_MAX")) or self.accel_max

    @property
    def loop_hz(self) -> float | None:
        return _positive(self.values.get("SCHED_LOOP_RATE"))

    def as_dict(self) -> dict:
        return {"params": dict(self.values), "missing": self.missing, "requests": self.requests,
                "speed_max": self.speed_max, "turn_rate_max": self.turn_rate_max,
                "turn_accel_max": self.turn_accel_max, "accel_max": self.accel_max, "decel_max": self.decel_max,
                "loop_hz": self.loop_hz}
