"""CiA 402 velocity units: device velocity units per wheel rad/s, from the factor / unit objects.

The bridge commands [rad/s] (of what the drive turns); a CiA 402 drive takes target velocity
0x60FF and reports velocity actual 0x606C in its *velocity units*, which depend on:

* **0x6096 velocity factor** (numerator sub 1 / divisor sub 2, default 1/1). Kollmorgen's
  AKD2G CANopen reference ("6096h, 6896h Velocity factor"): the factor is applied to the
  position value per second, so with 1/1 velocity units are position units (increments) per
  second, and with 2^16 increments per revolution a factor of 60 / 2^16 gives rpm. So
  ``device = inc/s * numerator / divisor``; the older 0x6094 "velocity encoder factor"
  (TR-Electronic MP-200 manual) is written the other way round (increments from user
  units), and is not read here.
* **0x60A9 SI unit velocity** (UNSIGNED32; Nanotec PD6-C manual: bits 8-15 time unit,
  16-23 position unit, 24-31 signed decimal exponent; preset 0x00B44700 = rpm, Synapticon:
  0xFFB44700 = 0.1 rpm). Where a drive has it, it states the unit outright.

Only the codes quoted in those sources are decoded (position 0xB4 revolution; time 0x47
minute), plus 0x03 second, the CiA 303-2 code for the second (from the standard's table,
not quoted from a stored vendor page). Any other code is refused with its value: the robot
must then say the factor itself.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["SI_REVOLUTION", "SI_MINUTE", "SI_SECOND", "SI_RPM", "decode_si_velocity", "units_per_rad_s",
           "check_range", "describe_units"]

SI_REVOLUTION = 0xB4
SI_MINUTE = 0x47
SI_SECOND = 0x03
SI_RPM = 0x00B44700                      # Nanotec's preset, Synapticon's "1 RPM"
_TIME_S = {SI_MINUTE: 60.0, SI_SECOND: 1.0}
_INT32_MAX = 2**31 - 1


def decode_si_velocity(code: int) -> tuple[int, int, int]:
    """(position unit, time unit, exponent) of a 0x60A9 value; ParameterError unless 0 <= code < 2**32."""
    if isinstance(code, bool) or not isinstance(code, int) or not 0 <= code < 2**32:
        raise ParameterError(f"0x60A9 SI unit velocity {code!r}: must be an UNSIGNED32")
    exp = (code >> 24) & 0xFF
    return (code >> 16) & 0xFF, (code >> 8) & 0xFF, exp - 256 if exp >= 128 else exp


def units_per_rad_s(counts_per_rev: int, factor: tuple[int, int] | None = None, si_unit: int | None = None) -> float:
    """Device velocity units per rad/s [unit / (rad/s)].

    ``counts_per_rev`` [inc/rev] position increments per revolution; ``factor`` the 0x6096
    (numerator, divisor), None = 1/1; ``si_unit`` the 0x60A9 value, None = absent. With
    0x60A9 present the factor must be 1/1 (two statements of one unit would be ambiguous).
    ParameterError names the value it cannot use.
    """
    if factor is not None:
        num, div = factor
        if num <= 0 or div <= 0:
            raise ParameterError(f"velocity factor 0x6096 = {num}/{div}: numerator and divisor must be > 0")
    if si_unit is not None:
        if factor not in (None, (1, 1)):
            raise ParameterError(f"0x60A9 = 0x{si_unit:08X} and velocity factor 0x6096 = {factor[0]}/{factor[1]}: "
                                 "set the factor to 1/1, the SI unit then says the unit")
        pos, time, exp = decode_si_velocity(si_unit)
        if pos != SI_REVOLUTION or time not in _TIME_S:
            raise ParameterError(f"0x60A9 SI unit velocity 0x{si_unit:08X} (position unit 0x{pos:02X}, time unit "
                                 f"0x{time:02X}): only revolutions per minute / second are known; set the drive to "
                                 "0x00B44700 (rpm) or give the velocity factor in the robot file")
        return _TIME_S[time] / (2.0 * math.pi) / 10.0 ** exp
    inc = counts_per_rev / (2.0 * math.pi)
    return inc if factor is None else inc * factor[0] / factor[1]


def check_range(k: float, wheel_rate_max: float) -> None:
    """ParameterError if ``wheel_rate_max`` [rad/s] does not fit an INT32 in units of ``k`` [unit/(rad/s)], or is < 1 unit."""
    top = wheel_rate_max * k
    if top > _INT32_MAX:
        raise ParameterError(f"wheel_rate_max {wheel_rate_max:g} rad/s is {top:.3g} device units: beyond INT32")
    if top < 1.0:
        raise ParameterError(f"wheel_rate_max {wheel_rate_max:g} rad/s is {top:.3g} device units: the unit is "
                             "coarser than the whole speed range")


def describe_units(factor: tuple[int, int] | None, si_unit: int | None, k: float) -> str:
    """One line for the setup report: where the unit came from and its size."""
    src = (f"0x60A9 = 0x{si_unit:08X}" if si_unit is not None else
           "no unit objects (inc/s)" if factor is None else f"0x6096 = {factor[0]}/{factor[1]}")
    return f"{src}: {k:.6g} units per rad/s"

