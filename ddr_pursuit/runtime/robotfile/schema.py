"""The robot description file's one declarative schema: every key's type, unit, default, bounds and sentence.

Everything else about the file -- validation (:mod:`ddr_pursuit.runtime.robotfile.load`), the
commented template of ``ddr-pursuit config example`` and ``docs/robot-file.md``
(:mod:`ddr_pursuit.runtime.robotfile.render`) -- is generated from :data:`SCHEMA`, so a key
documented is a key checked, and the other way round.
"""
from __future__ import annotations

import difflib
import math
import reprlib
import unicodedata
from dataclasses import dataclass

from ddr_pursuit.bridge.can.drive import DRIVES
from ddr_pursuit.runtime import TRANSPORTS
from ddr_pursuit.runtime.games import GAMES
from ddr_pursuit.runtime.options import ON_CAPTURE
from ddr_pursuit.runtime.scenario import EVADERS
from ddr_pursuit.runtime.targets import TARGETS

__all__ = ["Key", "SCHEMA", "SECTIONS", "IMPERFECTIONS", "RobotFileError", "key", "check_value", "suggest", "show"]


class RobotFileError(ValueError):
    """A robot file breaks a rule; the message names the key, the value and the rule."""


@dataclass(frozen=True)
class Key:
    """One key: ``section.name`` of ``type`` (float, int, str, bool) in ``unit``, ``default``, the numeric
    bounds ``lo``/``hi`` (``lo_open``: lo excluded) or the allowed ``choices``, and one sentence ``doc``.
    ``drives``: the ``config example --drive`` templates that show it (None: all). ``zero_or``: 0 is allowed and
    means "the default", any other value must be at least this (a rate of 1e-300 Hz is no setting)."""

    section: str
    name: str
    type: type
    default: object
    doc: str
    unit: str = "-"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple | None = None
    drives: tuple[str, ...] | None = None
    zero_or: float | None = None

    @property
    def path(self) -> str:
        return f"{self.section}.{self.name}"

    def rule(self) -> str:
        """The rule in words, as errors and the docs state it."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        kind = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}[self.type]
        if self.lo is None:
            return kind
        left = "(" if self.lo_open else "["
        fmt = (lambda v: str(int(v))) if self.type is int else (lambda v: f"{v:g}")
        lo = self.lo if self.zero_or is None else self.zero_or
        words = f"{kind} in {left}{fmt(lo)}, {fmt(self.hi)}]" + ("" if self.unit == "-" else f" {self.unit}")
        return words if self.zero_or is None else f"0 (the default) or {words}"


_CAN = ("odrive", "cia402")
_D = "drives"
# the choices of keys that name a registered thing come from the registry (the single source of choices)
_GAMES, _TARGETS, _TRANSPORTS, _DRIVES = tuple(GAMES), tuple(TARGETS), tuple(TRANSPORTS), tuple(DRIVES)
_EVADERS = ("", *sorted(EVADERS))  # "": the game's optimal evader


def _k(section, name, typ, default, doc, unit="-", lo=None, hi=None, lo_open=False, choices=None, drives=None,
       zero_or=None):
    return Key(section, name, typ, default, doc, unit, lo, hi, lo_open, choices, drives, zero_or)


#: section -> what it holds (the order of the template and of the docs)
SECTIONS: dict[str, str] = {
    "robot": "the machine: geometry, gearing, wheel directions, limits, sensing",
    "game": "what the robot plays and against what it assumes of the target",
    "target": "where the target's position comes from",
    "output": "how the wheel command leaves the process",
    "can": "CAN drives (output.transport = \"can\")",
    "mavlink": "an ArduPilot / PX4 autopilot (output.transport = \"mavlink\")",
    "ros2": "ROS 2 over DDS, no ROS install (output.transport = \"ros2\"; needs the [ros2] extra)",
    "log": "logging and the run summary",
}

#: robot-file key -> the name the capture law (controller.capture.robust) and the track game's real-wheel
#: refusal (controller.track_check.real_wheel_refusal) give it. Left out of a file such a key is undeclared, which
#: is not a declared 0: the template shows it commented out
IMPERFECTIONS = {"robot.sensing_delay": "delay", "robot.sensing_noise": "noise",
                 "robot.max_wheel_accel": "accel_max", "robot.motor_lag": "tau"}
_LEFT_OUT = (" Left out: undeclared, which the capture law measures or assumes conservatively and the track "
             "game's configure-time real-wheel check counts as 0 (it refuses only what is declared); write it, "
             "even as 0, to declare it.")
#: the acceleration bound is the one undeclared key the track check still plays (for a warning, not a refusal)
_LEFT_OUT_ACCEL = (" Left out: undeclared, which the capture law measures or assumes conservatively; the track "
                   "game's configure-time real-wheel check refuses only what is declared, but plays the start at "
                   "the capture law's conservative 6 rad/s^2 and, where that loses it, warns (config check and "
                   "run) with the bound the start needs. Write it, even as 0, to declare it.")

SCHEMA: tuple[Key, ...] = (
    # -- robot ------------------------------------------------------------------------------------------------
    _k("robot", "wheel_radius", float, 0.05, "Radius of each drive wheel.", "m", 1e-3, 5.0),
    _k("robot", "track_width", float, 0.30, "Distance between the two wheels' contact points (the game's b is half "
       "of it).", "m", 2e-3, 20.0),
    _k("robot", "gear_ratio", float, 1.0, "Motor turns per wheel turn: the drives are commanded and read at the "
       "motor shaft.", "-", 0.01, 1000.0),
    _k("robot", "direction_left", int, 1, "+1 if a positive motor command drives the left wheel forward, -1 if the "
       "motor is mounted mirrored.", choices=(1, -1)),
    _k("robot", "direction_right", int, 1, "+1 if a positive motor command drives the right wheel forward, -1 if "
       "the motor is mounted mirrored (usual on a symmetric base).", choices=(1, -1)),
    _k("robot", "max_motor_speed", float, 62.8, "Highest motor shaft speed the drive may be asked for; the robot's "
       "top speed is Vp = max_motor_speed x wheel_radius / gear_ratio.", "rad/s", 0.0, 1e5, lo_open=True),
    _k("robot", "max_wheel_accel", float, 0.0, "Wheel acceleration bound of the drive (0: declared unlimited); the "
       "capture game's robust pursuer plans with it (its accel_max)." + _LEFT_OUT_ACCEL, "rad/s^2", 0.0, 1e5),
    _k("robot", "motor_lag", float, 0.0, "First-order time constant of the wheel speed response (0: declared "
       "ideal); the capture game's robust pursuer plans with it (its tau)." + _LEFT_OUT, "s", 0.0, 10.0),
    _k("robot", "sensing_delay", float, 0.0, "Age of a target position when it reaches the controller (0: declared "
       "fresh); the capture game's robust pursuer predicts over it (its delay)." + _LEFT_OUT, "s", 0.0, 5.0),
    _k("robot", "sensing_noise", float, 0.0, "Standard deviation of the target position noise (0: declared exact); "
       "for the robust capture pursuer's noise, and the slack of the target plausibility gate." + _LEFT_OUT, "m", 0.0, 10.0),
    # -- game -------------------------------------------------------------------------------------------------
    _k("game", "mode", str, "capture", "The game: capture (time-optimal capture, thesis chapter 6), track "
       "(constant distance, chapter 3) or band (bounded distance, chapter 4).", choices=_GAMES),
    _k("game", "evader_speed", float, 0.5, "Top speed the target is assumed to have (Ve); must be below the "
       "robot's Vp.", "m/s", 0.0, 100.0, lo_open=True),
    _k("game", "capture_radius", float, 0.5, "capture: the target is caught within this distance of the robot's "
       "centre (l, at least half the track width).", "m", 1e-3, 1000.0),
    _k("game", "track_distance", float, 1.0, "track: the distance to hold (L); band: the starting distance.", "m",
       1e-3, 1000.0),
    _k("game", "band_min", float, 1.0, "band: the smallest allowed distance (L_min, at least half the track "
       "width).", "m", 1e-3, 1000.0),
    _k("game", "band_max", float, 2.0, "band: the largest allowed distance (L_max >= band_min).", "m", 1e-3,
       1000.0),
    _k("game", "band_goal", float, 1.25, "band: the distance to steer to (L_G, inside the band).", "m", 1e-3,
       1000.0),
    _k("game", "band_tolerance", float, 0.2, "band: how close to band_goal counts as reached (epsilon).", "m", 0.0,
       1000.0, lo_open=True),
    _k("game", "table_resolution", float, 0.0, "capture: cell size of the policy table built at start-up (0: "
       "capture_radius / 200); coarser builds faster and uses less memory.", "m", 0.0, 10.0, zero_or=1e-4),
    _k("game", "seconds", float, 60.0, "Length of one run; with on_capture = hold or next the run goes on after "
       "captures until then (a service restarts it).", "s", 0.0, 86400.0, lo_open=True),
    _k("game", "rate", float, 0.0, "Control rate (0: the transport's default, 100 Hz on CAN).", "Hz", 0.0, 2000.0,
       zero_or=1.0),
    _k("game", "on_capture", str, "end", "After a capture: end the run, hold station (zero wheels) until the "
       "target is farther than rearm_distance, or wait for the next target (zero wheels until the target input "
       "has been silent for target.timeout, then chase the next one).", choices=ON_CAPTURE),
    _k("game", "rearm_distance", float, 1.0, "hold: the chase resumes once the target is farther than this.", "m",
       1e-3, 1000.0),
    # -- target -----------------------------------------------------------------------------------------------
    _k("target", "source", str, "sim", "Where the target comes from: sim (a simulated evader, for bench runs), "
       "udp (datagrams from a perception process), mavlink (a second vehicle or tracker's GPS position), python "
       "(a TargetFeed in the same process, only through ddr_pursuit.runtime.background); see docs/targets.md. The "
       "mavlink and ros2 transports bring their own.", choices=_TARGETS),
    _k("target", "evader", str, "", "sim: the simulated evader's strategy (sim.evaders; empty: the game's optimal "
       "evader).", choices=_EVADERS),
    _k("target", "start_ahead", float, -3.0, "sim: the simulated evader's start, ahead of the robot (negative: "
       "behind).", "m", -1e4, 1e4),
    _k("target", "start_left", float, 2.0, "sim: the simulated evader's start, to the robot's left (negative: "
       "right).", "m", -1e4, 1e4),
    _k("target", "udp_host", str, "127.0.0.1", "udp: address to listen on (127.0.0.1: this machine only; 0.0.0.0: "
       "every interface, an explicit choice; empty is refused)."),
    _k("target", "udp_port", int, 47800, "udp: port to listen on.", "-", 1, 65535),
    _k("target", "udp_allow", str, "127.0.0.0/8", "udp: the sender addresses taken, comma-separated IPv4 addresses "
       "or networks (192.168.1.20, 10.0.0.0/24; 0.0.0.0/0: anyone); datagrams from others are refused and "
       "counted (source_not_allowed)."),
    _k("target", "udp_key_file", str, "", "udp: file holding a 32-byte shared key (64 hex digits or 32 raw bytes, "
       "chmod 600); every datagram must then carry its HMAC-SHA256 tag (docs/targets.md; empty: no tag)."),
    _k("target", "timeout", float, 0.5, "udp, mavlink, python: a target older than this stops the robot.", "s", 0.0, 60.0,
       lo_open=True),
    _k("target", "gate_margin", float, 1.5, "udp, mavlink, python: the plausibility gate allows jumps up to this many times the "
       "evader's top speed (plus the robot's own motion in the robot frame).", "-", 1.0, 100.0),
    _k("target", "world_frame", str, "odom", "udp: the frame x/y datagrams are in (the robot's odometry frame, "
       "starting at its power-on pose); datagrams naming another frame are rejected and counted."),
    _k("target", "mavlink_url", str, "udpin:127.0.0.1:14560", "mavlink: the link the target's MAVLink messages "
       "arrive on (udpin:HOST:PORT listens; a serial device /dev/ttyX,BAUD works too)."),
    _k("target", "mavlink_sysid", int, 2, "mavlink: system id of the vehicle or tracker sending GLOBAL_POSITION_INT "
       "or FOLLOW_TARGET.", "-", 1, 255),
    _k("target", "mavlink_allow", str, "127.0.0.0/8", "mavlink: on a UDP link, the sender addresses taken "
       "(as udp_allow); datagrams from others are refused and counted."),
    _k("target", "mavlink_key_file", str, "", "mavlink: MAVLink 2 signing key file (as mavlink.signing_key_file); "
       "unsigned or wrongly signed positions are then refused (empty: unsigned accepted, docs/security.md)."),
    _k("target", "origin_lat", float, 0.0, "mavlink: latitude of the robot's world-frame origin (where it powered "
       "on); 0 with origin_lon 0: take GPS_GLOBAL_ORIGIN from system origin_sysid.", "deg", -90.0, 90.0),
    _k("target", "origin_lon", float, 0.0, "mavlink: longitude of the robot's world-frame origin.", "deg", -180.0,
       180.0),
    _k("target", "origin_heading", float, 90.0, "mavlink: compass direction the robot's world +x points (its "
       "heading at power-on), clockwise from north; 90 = east.", "deg", -360.0, 360.0),
    _k("target", "origin_sysid", int, 1, "mavlink: system id whose GPS_GLOBAL_ORIGIN is the origin when "
       "origin_lat/origin_lon are 0; must differ from mavlink_sysid.", "-", 1, 255),
    # -- output -----------------------------------------------------------------------------------------------
    _k("output", "transport", str, "can", "How the command leaves: can (two drives on a CAN bus), mavlink (an "
       "autopilot), ros2 (cmd_vel over DDS) or plant (the in-process plant, no hardware).",
       choices=_TRANSPORTS),
    _k("output", "sil", bool, False, "Simulate the other side too (emulated drives, a simulated autopilot or ROS 2 "
       "robot): a bench run without hardware."),
    # -- can --------------------------------------------------------------------------------------------------
    _k("can", "bus", str, "socketcan:can0", "python-can interface:channel of the bus (a SIL run, output.sil or "
       "--sil, uses a private virtual bus instead unless --can names one).", drives=_CAN),
    _k("can", "bitrate", int, 1_000_000, "Nominal bitrate of the bus (set it on the interface too: ip link set can0 "
       "type can bitrate ...).", "bit/s", 10_000, 8_000_000, drives=_CAN),
    _k("can", "drive", str, "odrive", "Motor-driver profile: odrive (ODrive CAN Simple, firmware 0.6), odrive05 "
       "(ODrive CAN Simple, firmware 0.5) or cia402 (CiA 402 over CANopen).", choices=_DRIVES, drives=_CAN),
    _k("can", "node_left", int, -1, "Node id of the left drive (-1: the profile's default, 0 for odrive, 1 for "
       "cia402).", "-", -1, 127, drives=_CAN),
    _k("can", "node_right", int, -1, "Node id of the right drive (-1: the profile's default, 1 for odrive, 2 for "
       "cia402).", "-", -1, 127, drives=_CAN),
    _k("can", "arm_timeout", float, 3.0, "The drives must arm within this (a drive answers in tens of ms).", "s",
       0.1, 60.0, drives=_CAN),
    # -- mavlink ----------------------------------------------------------------------------------------------
    _k("mavlink", "url", str, "udpin:0.0.0.0:14550", "pymavlink connection (udpin:HOST:PORT, tcp:HOST:PORT or a "
       "serial device,BAUD).", drives=("mavlink",)),
    _k("mavlink", "target_sysid", int, 1, "System id of the autopilot.", "-", 1, 255, drives=("mavlink",)),
    _k("mavlink", "target_compid", int, 1, "Component id of the autopilot.", "-", 0, 255, drives=("mavlink",)),
    _k("mavlink", "evader_sysid", int, 2, "System id publishing the target's position (0: none).", "-", 0, 255,
       drives=("mavlink",)),
    _k("mavlink", "signing_key_file", str, "", "File with the 32-byte MAVLink 2 signing key (empty: unsigned).",
       drives=("mavlink",)),
    _k("mavlink", "allow_unsigned_inputs", bool, False, "With a signing key: also accept unsigned heartbeat, pose, "
       "target and origin (only behind a router that strips signatures; signed links refuse them by default).",
       drives=("mavlink",)),
    _k("mavlink", "peer", str, "", "udpin only: the one HOST:PORT to send to (empty: the autopilot's address, "
       "learnt from its heartbeat; no other sender is ever answered).", drives=("mavlink",)),
    _k("mavlink", "heartbeat_timeout", float, 3.0, "Halt after this long without an autopilot heartbeat (sent at "
       "1 Hz).", "s", 0.1, 60.0, drives=("mavlink",)),
    _k("mavlink", "pose_timeout", float, 0.5, "Halt after this long without a pose.", "s", 0.01, 60.0,
       drives=("mavlink",)),
    _k("mavlink", "connect_timeout", float, 20.0, "Give up if no heartbeat, pose and target arrive within this.",
       "s", 0.1, 3600.0, drives=("mavlink",)),
    # -- ros2 -------------------------------------------------------------------------------------------------
    _k("ros2", "domain_id", int, 0, "DDS domain id (ROS_DOMAIN_ID).", "-", 0, 232, drives=("ros2",)),
    _k("ros2", "target_topic", str, "/target", "Topic of the target (PointStamped or PoseStamped).",
       drives=("ros2",)),
    _k("ros2", "target_type", str, "point", "point (geometry_msgs/PointStamped) or pose (PoseStamped).",
       choices=("point", "pose"), drives=("ros2",)),
    _k("ros2", "target_qos", str, "sensor_data", "QoS of the target reader.", choices=("sensor_data", "default"),
       drives=("ros2",)),
    _k("ros2", "odom_topic", str, "/odom", "nav_msgs/Odometry topic of the robot's pose (\"none\": robot-frame "
       "targets only, capture game only).", drives=("ros2",)),
    _k("ros2", "base_frame", str, "base_link", "The robot's frame id.", drives=("ros2",)),
    _k("ros2", "world_frame", str, "odom", "The odometry's frame id.", drives=("ros2",)),
    _k("ros2", "cmd_vel_topic", str, "/cmd_vel", "geometry_msgs/Twist output topic.", drives=("ros2",)),
    _k("ros2", "cmd_vel_qos", str, "default", "QoS of the cmd_vel writer.", choices=("default", "sensor_data"),
       drives=("ros2",)),
    _k("ros2", "status_topic", str, "/diagnostics", "diagnostic_msgs/DiagnosticArray status topic (about 1 Hz).",
       drives=("ros2",)),
    _k("ros2", "timeout", float, 0.5, "A target or pose older than this stops the robot.", "s", 0.01, 60.0,
       drives=("ros2",)),
    _k("ros2", "connect_timeout", float, 10.0, "Give up if no fresh target and pose arrive within this.", "s", 0.1,
       3600.0, drives=("ros2",)),
    # -- log --------------------------------------------------------------------------------------------------
    _k("log", "level", str, "info", "Logging level on stderr (journald keeps it under systemd).",
       choices=("debug", "info", "warning", "error")),
    _k("log", "json", bool, False, "Print the run summary as one JSON line instead of text."),
    _k("log", "plot", str, "", "Write the trajectory plot to this .png after each run (empty: none; needs the "
       "[plot] extra)."),
    _k("log", "record", str, "", "Write a run record (MCAP: every tick's inputs, outputs and reasons, the events "
       "and this file) to this .mcap; `ddr-pursuit replay` reads it (empty: none)."),
)

_BY_PATH = {k.path: k for k in SCHEMA}


def key(path: str) -> Key:
    """The :class:`Key` at ``section.name``."""
    return _BY_PATH[path]


def suggest(word: str, options) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options``, else the list of them."""
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(options)})"


#: how much of a value an error message shows (a 5 000-deep array or a 10^4000 integer is not printed whole)
_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict, _SHOW.maxlong = 2, 80, 80, 4, 4, 40
#: the smallest non-zero magnitude a number may have [its unit]: 1e-320 s or m is a typo, and a denominator
#: that overflows what it divides
TINY = 1e-12
#: the longest string a key may hold [characters] (paths, URLs, topics: far below it)
STR_MAX = 4096


def show(value) -> str:
    """``repr(value)``, shortened for a one-line message (and safe for any nesting or size)."""
    try:
        return _SHOW.repr(value)
    except (RecursionError, ValueError):  # ValueError: an int beyond the digits Python prints
        return f"<a {type(value).__name__}>"


def _control(text: str) -> int:
    """Index of the first control character (NUL, newline, escape, ...) of ``text``, or -1."""
    return next((i for i, c in enumerate(text) if unicodedata.category(c) == "Cc"), -1)


def check_value(k: Key, value):
    """``value`` checked against ``k`` (an int is accepted for a float key); RobotFileError naming key, value, rule."""
    bad = RobotFileError(f"{k.path} = {show(value)}: must be {k.rule()}")
    if k.type is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float
            raise bad from None
        if not math.isfinite(value):
            raise bad
    elif k.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
    elif not isinstance(value, k.type):
        raise bad
    if isinstance(value, str):
        _check_text(k, value)
    if k.choices is not None and value not in k.choices:
        close = difflib.get_close_matches(str(value), [str(c) for c in k.choices], n=1, cutoff=0.6)
        raise RobotFileError(f"{bad}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    if k.zero_or is not None and value == 0:
        return value
    lo = k.lo if k.zero_or is None else k.zero_or
    if k.lo is not None and not ((lo < value if k.lo_open else lo <= value) and value <= k.hi):
        raise bad
    if k.type is float and 0.0 < abs(value) < TINY:
        raise RobotFileError(f"{k.path} = {show(value)}: must be 0 or at least {TINY:g} in magnitude (no setting "
                             f"in {k.unit if k.unit != '-' else 'any unit'} is this small)")
    return value


def _check_text(k: Key, value: str) -> None:
    """A string key holds one line of printable text: a NUL ends a C string early (a host name, a path), a
    newline splits a log line."""
    if len(value) > STR_MAX:
        raise RobotFileError(f"{k.path} = {show(value)}: must be at most {STR_MAX} characters (it has {len(value)})")
    at = _control(value)
    if at >= 0:
        raise RobotFileError(f"{k.path} = {show(value)}: must not hold a control character ({value[at]!r} at "
                             f"position {at})")
