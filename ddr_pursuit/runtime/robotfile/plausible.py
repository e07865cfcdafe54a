"""What real robots have: the ranges ``config check`` warns outside of, and the unit mistake a value suggests.

A value can pass every rule of :data:`ddr_pursuit.runtime.robotfile.schema.SCHEMA`
and still be a mistake: ``max_motor_speed = 3000`` is valid (rad/s) but is the
3000 rpm of a data sheet (314 rad/s), and gives a robot of Vp = 150 m/s;
``wheel_radius = 5`` is the 5 cm of a drawing. The rules stay wide (a robot
file may describe an unusual machine); these ranges only warn, naming the unit
the key is in and the value the likely other unit would give. The ranges are
those of wheeled ground robots, from a 2 cm hobby base to an agricultural
platform.
"""
from __future__ import annotations

import math

__all__ = ["RANGES", "CAN_BITRATES", "warnings", "defaults"]

#: other units a number is often written in: name -> factor to the key's unit
_AS = {
    "m": (("cm", 0.01), ("mm", 0.001), ("inches", 0.0254)),
    "rad/s": (("rpm", 2.0 * math.pi / 60.0), ("deg/s", math.pi / 180.0)),
    "rad/s^2": (("deg/s^2", math.pi / 180.0),),
    "m/s": (("km/h", 1.0 / 3.6), ("cm/s", 0.01), ("mm/s", 0.001)),
    "s": (("ms", 0.001),),
}

#: key -> (lowest, highest) value real robots have, in the key's unit; 0 is never warned about where 0 means
#: "none" or "the default" (max_wheel_accel, motor_lag, sensing_*, rate)
RANGES: dict[str, tuple[float, float]] = {
    "robot.wheel_radius": (0.01, 1.0),
    "robot.track_width": (0.05, 3.0),
    "robot.gear_ratio": (0.2, 200.0),
    "robot.max_motor_speed": (1.0, 2100.0),  # 2100 rad/s = 20 000 rpm
    "robot.max_wheel_accel": (0.1, 2000.0),
    "robot.motor_lag": (0.001, 0.5),
    "robot.sensing_delay": (0.0005, 1.0),
    "robot.sensing_noise": (0.0005, 1.0),
    "game.evader_speed": (0.05, 15.0),  # a sprinting person is about 10 m/s
    "game.capture_radius": (0.05, 20.0),
    "game.track_distance": (0.1, 100.0),
    "game.band_min": (0.1, 100.0),
    "game.band_max": (0.1, 100.0),
    "game.band_goal": (0.1, 100.0),
    "game.rate": (10.0, 1000.0),  # a drive reports at 1 kHz at most; under 10 Hz a robot moves blind
    "can.arm_timeout": (0.5, 30.0),
    "mavlink.heartbeat_timeout": (1.5, 10.0),  # heartbeats come at 1 Hz: under 1.5 s one late one halts
    "mavlink.pose_timeout": (0.05, 5.0),
    "ros2.timeout": (0.05, 5.0),
}

#: the nominal bitrates of classic CAN [bit/s] (CiA 102, and what CAN adapters offer)
CAN_BITRATES = (10_000, 20_000, 50_000, 100_000, 125_000, 250_000, 500_000, 800_000, 1_000_000)

#: the robot's top speed real ground robots have [m/s]
VP_RANGE = (0.05, 20.0)


def _likely(value: float, unit: str, lo: float, hi: float) -> str:
    """``; if it is in cm, write 0.05 (in inches: 0.127)``: the other units that put ``value`` in [lo, hi]."""
    fits = [(name, value * f) for name, f in _AS.get(unit, ()) if lo <= value * f <= hi]
    if not fits:
        return ""
    more = "".join(f" (in {name}: {x:.4g})" for name, x in fits[1:])
    return f"; if it is in {fits[0][0]}, write {fits[0][1]:.4g}{more}"


def _gear(value: float, lo: float, hi: float) -> str:
    inv = 1.0 / value if value else math.inf
    return f"; if it is wheel turns per motor turn, write {inv:.4g}" if lo <= inv <= hi else ""


def _one(path: str, value, unit: str) -> str | None:
    lo, hi = RANGES[path]
    if value == 0 or lo <= value <= hi:
        return None
    shown = f"{value:g}" + ("" if unit == "-" else f" {unit}")
    what = "above" if value > hi else "below"
    hint = _gear(value, lo, hi) if path == "robot.gear_ratio" else _likely(value, unit, lo, hi)
    span = f"{lo:g}..{hi:g}" + ("" if unit == "-" else f" {unit}")
    return f"{path} = {shown}: {what} what real robots have ({span}){hint}"


def warnings(rf) -> list[str]:
    """One line per implausible value of robot file ``rf`` (given or derived), in file order."""
    from .schema import key
    v = rf.values
    out = []
    for path in RANGES:
        if path not in rf.given:
            continue
        line = _one(path, v[path], key(path).unit)
        if line:
            out.append(line)
    if "can.bitrate" in rf.given and v["can.bitrate"] not in CAN_BITRATES:
        b = v["can.bitrate"]
        hint = f"; if it is in kbit/s: {b * 1000} bit/s" if b * 1000 in CAN_BITRATES else ""
        out.append(f"can.bitrate = {b} bit/s: not a classic CAN bitrate ({', '.join(str(x) for x in CAN_BITRATES)})"
                   f"{hint}")
    lo, hi = VP_RANGE
    if not lo <= rf.vp <= hi:
        out.append(f"Vp = {rf.vp:.4g} m/s (robot.max_motor_speed x robot.wheel_radius / robot.gear_ratio = "
                   f"{v['robot.max_motor_speed']:g} rad/s x {v['robot.wheel_radius']:g} m / {v['robot.gear_ratio']:g})"
                   f": {'above' if rf.vp > hi else 'below'} what ground robots run ({lo:g}..{hi:g} m/s); the speed is "
                   f"in rad/s at the motor shaft (rpm x 0.1047), the radius in m")
    return out


#: the sections a transport reads besides robot, game, target, output and log
_OWN = {"can": "can", "mavlink": "mavlink", "ros2": "ros2"}


def defaults(rf) -> dict[str, object]:
    """``section.name -> value`` of every key robot file ``rf`` leaves to its default, among the sections its
    transport reads (a CAN robot's file is not told about the [ros2] keys it does not use)."""
    from .schema import SCHEMA
    own = _OWN.get(rf.values["output.transport"])
    used = [k for k in SCHEMA if k.section not in _OWN.values() or k.section == own]
    return {k.path: rf.values[k.path] for k in used if k.path not in rf.given}
