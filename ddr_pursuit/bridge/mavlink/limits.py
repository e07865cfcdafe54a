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

The ground-station failsafe (:data:`FAILSAFE`: FS_GCS_ENABLE, FS_GCS_TIMEOUT [s], FS_TIMEOUT [s],
FS_ACTION) is asked once, in the first round, and never waited for: it only feeds ``bringup``'s advice
on the stop after a SIGKILL (a simulated autopilot that does not know it costs nothing).

:func:`law_model` turns the limits into the wheel model the capture law must plan with
(:class:`LawModel`): a capped turn rate is a wider track, WP_SPEED a lower speed, ATC_ACCEL_MAX /
ATC_STR_ACC_MAX a wheel acceleration bound.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .dialect import mavlink

__all__ = ["VehicleLimits", "PARAMS", "FAILSAFE", "LawModel", "law_model"]

#: SCHED_LOOP_RATE first: the stream requests wait on nothing, but the sooner they know the limit the better
PARAMS = ("SCHED_LOOP_RATE", "WP_SPEED", "CRUISE_SPEED", "ATC_STR_RAT_MAX", "ATC_STR_ACC_MAX", "ATC_ACCEL_MAX",
          "ATC_DECEL_MAX")
#: asked once, never waited for (bringup's SIGKILL advice): Rover's ground-station failsafe
FAILSAFE = ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_TIMEOUT", "FS_ACTION")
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
                      for n in PARAMS + FAILSAFE]
        self._first_ns: int | None = None
        self._round = 0
        self._next = 0           # index of the next message of this round
        self.requests = 0
        self.source = "autopilot"

    # -- in -------------------------------------------------------------------------------
    def on_param(self, name: str, value: float) -> None:
        """A PARAM_VALUE of the autopilot."""
        if (name in PARAMS or name in FAILSAFE) and math.isfinite(value):
            self.values[name] = float(value)

    # -- out ------------------------------------------------------------------------------
    def due(self, now_ns: int):
        """The next PARAM_REQUEST_READ to send at ``now_ns`` [ns] (one per call), or None."""
        if self._first_ns is None:
            self._first_ns = now_ns
        while self._round < len(_ROUNDS_NS):
            if now_ns - self._first_ns < _ROUNDS_NS[self._round]:
                return None
            # the failsafe parameters in the first round only: nothing waits for them
            names = PARAMS + FAILSAFE if self._round == 0 else PARAMS
            while self._next < len(names):
                i = self._next
                self._next += 1
                if names[i] not in self.values:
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

    @property
    def gcs_failsafe(self) -> tuple[float, float, float] | None:
        """(FS_GCS_TIMEOUT, FS_TIMEOUT, FS_ACTION) [s, s, -] when FS_GCS_ENABLE is on, else None (off or
        not read). After the last heartbeat of MAV_GCS_SYSID, Rover acts (FS_ACTION: 2 = Hold) once the GCS
        timeout and then FS_TIMEOUT have passed (Rover's gcs_failsafe_check, failsafe_trigger)."""
        v = self.values
        if not v.get("FS_GCS_ENABLE"):
            return None
        return v.get("FS_GCS_TIMEOUT", math.nan), v.get("FS_TIMEOUT", math.nan), v.get("FS_ACTION", math.nan)

    def as_dict(self) -> dict:
        return {"params": dict(self.values), "missing": self.missing, "requests": self.requests,
                "speed_max": self.speed_max, "turn_rate_max": self.turn_rate_max,
                "turn_accel_max": self.turn_accel_max, "accel_max": self.accel_max, "decel_max": self.decel_max,
                "loop_hz": self.loop_hz}


@dataclass(frozen=True)
class LawModel:
    """The wheel model the capture law plans with once the vehicle's limits are known.

    ``vp`` [m/s] top speed, ``b`` [m] half track, ``accel_max`` [rad/s^2] wheel acceleration bound (None:
    the vehicle sets none), ``why`` one sentence per change from the robot file's model.
    """

    vp: float
    b: float
    accel_max: float | None
    why: tuple[str, ...]

    def changes(self, vp: float, b: float) -> bool:
        """The speed or the track differ from ``vp`` [m/s], ``b`` [m] by more than 0.1 %."""
        return abs(self.vp - vp) > 1e-3 * vp or abs(self.b - b) > 1e-3 * b


def law_model(lim: VehicleLimits, vp: float, b: float, r: float) -> LawModel:
    """The vehicle's wheel model for a robot file of speed ``vp`` [m/s], half track ``b`` [m], wheel radius
    ``r`` [m].

    * Speed: Guided clamps to WP_SPEED, so ``vp' = min(vp, WP_SPEED)``.
    * Turn rate: the law's fastest turn is the pivot, ``vp / b`` [rad/s]. Rover caps every turn at
      ``w = ATC_STR_RAT_MAX``, so the robot it drives is one with ``b' = max(b, vp' / w)``: its pivot is
      the vehicle's ``w`` and its straight line the full ``vp'``; its arcs (``v + |omega| b' <= vp'``)
      lie inside what the vehicle can do (``|v| <= vp'``, ``|omega| <= w``). Keeping ``b`` and lowering
      the speed to ``w b`` instead would give up most of the speed (0.4 of 1.95 m/s at b = 0.19 m).
    * Acceleration: a common wheel acceleration ``a_w`` [rad/s^2] speeds the vehicle up by ``r a_w``
      [m/s^2] and, wheels opposed, turns it faster by ``r a_w / b'`` [rad/s^2]. Both must stay within
      the vehicle's ATC_ACCEL_MAX / ATC_DECEL_MAX [m/s^2] and ATC_STR_ACC_MAX [rad/s^2]:
      ``a_w = min(ATC_ACCEL_MAX / r, ATC_DECEL_MAX / r, ATC_STR_ACC_MAX b' / r)``.
    """
    why = []
    vp2 = vp
    if lim.speed_max is not None and lim.speed_max < vp:
        vp2 = lim.speed_max
        why.append(f"WP_SPEED = {vp2:g} m/s: the law plans with Vp = {vp2:g} m/s, not the robot file's {vp:g}")
    b2 = b
    w = lim.turn_rate_max
    if w is not None and vp2 / b > w * (1.0 + 1e-9):
        b2 = vp2 / w
        why.append(f"ATC_STR_RAT_MAX = {math.degrees(w):g} deg/s caps the pivot at {w:.2f} rad/s of the "
                   f"{vp2 / b:.2f} the robot file's model turns: the law plans with track_width = {2 * b2:.3f} m "
                   f"(b = Vp / ATC_STR_RAT_MAX), not {2 * b:g}")
    bounds = [a / r for a in (lim.accel_max, lim.decel_max) if a is not None]
    if lim.turn_accel_max is not None:
        bounds.append(lim.turn_accel_max * b2 / r)
    acc = min(bounds) if bounds else None
    return LawModel(vp2, b2, acc, tuple(why))
