"""Plausibility gate on wheel encoder readings: what a wheel cannot do is a fault, not odometry.

A reading is implausible when it is non-finite, beyond ``pos_limit`` [rad]
(float32 positions lose whole revolutions long before; a drive reporting
1e30 rev is broken or forged), a speed beyond ``vel_limit`` [rad/s], or a
position jump since the last accepted reading larger than the wheel could
turn at ``vel_limit`` in the time between them plus ``slack_s`` [s] (several
readings can arrive in one poll, stamped with the same ``now_ns``).

``vel_limit`` is a multiple of the command bound: a wheel can be pushed
faster than it is commanded (downhill, by hand), but not by an order of
magnitude. Scalar float math, no allocation: safe on the hot path.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from .bus import BusStats

__all__ = ["EncoderGate", "GatedFeedback", "POS_LIMIT_RAD", "VEL_FACTOR", "SLACK_S"]

#: |wheel angle| beyond this is implausible [rad] (2^24 rev: float32 resolution reaches 1 rev)
POS_LIMIT_RAD = 2.0 * math.pi * 2.0 ** 24
#: plausible speed = this x the command bound [-]
VEL_FACTOR = 10.0
#: timing slack of the jump test [s]
SLACK_S = 0.1


class EncoderGate:
    """Per wheel (0 left, 1 right): accept or refuse each new (position [rad], speed [rad/s]) reading.

    Parameters
    ----------
    wheel_rate_max : float
        The drive's command bound [rad/s]; the plausible speed is ``VEL_FACTOR`` times it.
    """

    __slots__ = ("vel_limit", "pos_limit", "slack_ns", "_pos", "_ns", "rejected")

    def __init__(self, wheel_rate_max: float, pos_limit: float = POS_LIMIT_RAD, slack_s: float = SLACK_S) -> None:
        self.vel_limit = VEL_FACTOR * float(wheel_rate_max)
        self.pos_limit = float(pos_limit)
        self.slack_ns = int(slack_s * 1e9)
        self._pos = [math.nan, math.nan]   # last accepted position [rad]
        self._ns = [0, 0]                  # its now_ns [ns]
        self.rejected = 0                  # implausible readings [-]

    def check(self, i: int, pos: float, vel: float | None, now_ns: int, strict: bool = True) -> str | None:
        """None if wheel ``i``'s reading at ``now_ns`` [ns] is plausible (it becomes the reference), else why not.

        ``vel`` is None when the drive sends no speed with this reading. With
        ``strict`` False (a disarmed drive: the wheel may be turned by hand) only
        non-finite or out-of-range values are refused.
        """
        why = None
        if not math.isfinite(pos) or abs(pos) > self.pos_limit:
            why = f"position {pos!r} rad"
        elif vel is not None and not math.isfinite(vel):
            why = f"speed {vel!r} rad/s"
        elif strict:
            last = self._pos[i]
            if vel is not None and abs(vel) > self.vel_limit:
                why = f"speed {vel!r} rad/s beyond {self.vel_limit:g}"
            elif last == last:
                dt = (now_ns - self._ns[i] + self.slack_ns) * 1e-9
                jump = abs(pos - last)
                if jump > self.vel_limit * dt:
                    why = f"position jumped {jump:.6g} rad in {(now_ns - self._ns[i]) * 1e-9:.3f} s"
        if why is not None:
            self.rejected += 1
            return why
        self._pos[i] = pos
        self._ns[i] = now_ns
        return None


class _Gated(Protocol):
    """What :class:`GatedFeedback` needs of the drive it is mixed into."""

    gate: EncoderGate
    stats: BusStats
    _armed: bool
    _arming: bool
    _fault: str | None


class GatedFeedback:
    """Mixin for a :class:`~.drive.WheelDrive` with ``gate`` (an EncoderGate), ``stats``,
    ``_armed``, ``_arming`` and ``_fault``: the one way a profile admits an encoder reading."""

    __slots__ = ()
    _fault: str | None   # declared here for the drives' own assignments; the drive holds the value

    def _gate(self: _Gated, i: int, node: int, what: str, pos: float, vel: float | None, now_ns: int) -> bool:
        """True if wheel ``i``'s reading (position [rad], speed [rad/s] or None) may be used. An
        implausible one is counted, never used, and halts an armed (or arming) drive with the reason."""
        live = self._armed or self._arming
        why = self.gate.check(i, pos, vel, now_ns, strict=live)
        if why is None:
            return True
        self.stats.ignored_malformed += 1
        if live and self._fault is None:
            self._fault = f"node {node} {what} implausible: {why}"
            self._armed = self._arming = False
        return False
