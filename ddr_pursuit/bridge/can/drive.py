"""The one small interface every motor-driver profile implements, and its registry.

A :class:`WheelDrive` drives a left and a right wheel. The control loop calls,
once per tick and in this order: ``poll(now_ns)`` (take in what the drives
sent), ``health(now_ns)``, ``send_wheel_rates(left, right)``. The drive never
reads a clock: every timeout is measured on the injected ``now_ns`` [ns], so
the same code runs on wall-clock and on simulated time.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

from ddr_pursuit.controller.errors import DDRPursuitError, ParameterError
from ddr_pursuit.registry import Registry


class DriveSetupError(DDRPursuitError, RuntimeError):
    """A drive could not be set up before the loop started.

    Examples: no SDO answer from the node, a PDO mapping other than the
    bridge's, NMT start refused.
    """

__all__ = ["DriveSetupError", "WheelFeedback", "WheelDrive", "DRIVES", "drive_class", "register_drive", "parse_nodes",
           "drive_names", "no_heartbeat"]


class WheelFeedback:
    """Latest wheel feedback, updated in place by :meth:`WheelDrive.poll`.

    ``pos`` left/right wheel angle [rad] (NaN until the first reading), ``vel``
    wheel angular speed [rad/s], ``stamp_ns`` the ``now_ns`` [ns] of the last poll
    that brought a position reading of either wheel (0 = never), ``count`` such polls [-].
    """

    __slots__ = ("pos", "vel", "stamp_ns", "count")

    def __init__(self) -> None:
        self.pos = [math.nan, math.nan]
        self.vel = [math.nan, math.nan]
        self.stamp_ns = 0
        self.count = 0

    @property
    def valid(self) -> bool:
        return self.pos[0] == self.pos[0] and self.pos[1] == self.pos[1]  # not NaN


class WheelDrive(ABC):
    """Two wheel drives (left, right) on one bus.

    Subclasses set ``name`` and implement the abstract methods. ``halt_reason``
    style strings from :meth:`health` are for humans (logs, the run summary).
    """

    name: str = ""
    #: (left, right) node ids used when none are configured
    default_nodes: tuple[int, int] = (0, 1)
    #: lowest and highest node id the protocol can address [-]
    node_range: tuple[int, int] = (0, 127)
    #: one line for ``--help``: the protocol and what the drives must be set up for
    summary: str = ""

    @classmethod
    def check_nodes(cls, nodes) -> tuple[int, int]:
        """``(left, right)`` as two distinct ints inside :attr:`node_range`; ParameterError otherwise."""
        lo, hi = cls.node_range
        try:
            left, right = (int(n) for n in nodes)
        except (TypeError, ValueError):
            raise ParameterError(f"nodes={nodes!r}: expected two node ids (left, right)") from None
        if left == right or not (lo <= left <= hi and lo <= right <= hi):
            raise ParameterError(f"nodes={nodes!r}: expected two distinct node ids in [{lo}, {hi}] for {cls.name}")
        return left, right

    def __init__(self) -> None:
        self.feedback = WheelFeedback()

    def prepare(self) -> None:  # noqa: B027  (an optional hook: a drive without setup keeps this no-op)
        """Configure-time setup that may block (e.g. SDO writes); default: nothing.

        Raises :class:`DriveSetupError` when a drive does not answer or refuses.
        """

    @staticmethod
    @abstractmethod
    def filters(nodes) -> list[tuple[int, int]]:
        """Receive filters [(can_id, mask)] [-] for the frames of the node ids ``nodes`` this profile reads
        (the transport opens the bus with them, before any drive object exists)."""

    @abstractmethod
    def arm(self, now_ns: int) -> None:
        """Start bringing both drives to closed-loop velocity control (non-blocking)."""

    @abstractmethod
    def disarm(self, now_ns: int) -> None:
        """Command zero once, then take both drives out of closed-loop control."""

    @abstractmethod
    def poll(self, now_ns: int) -> int:
        """Process every frame waiting on the bus; returns how many [-]. Never raises on bad frames."""

    @abstractmethod
    def send_wheel_rates(self, left: float, right: float) -> bool:
        """Command wheel angular speeds [rad/s]; non-finite -> 0. False if a frame failed to send."""

    @abstractmethod
    def health(self, now_ns: int) -> str | None:
        """None when both drives are armed and alive, else the reason they are not."""

    @property
    @abstractmethod
    def armed(self) -> bool:
        """True once both drives report closed-loop / OPERATION ENABLED."""

    def clear_faults(self, now_ns: int) -> None:
        """Ask the drives to clear latched faults and re-arm (default: just re-arm)."""
        self.arm(now_ns)

    def close(self) -> None:  # noqa: B027  (an optional hook: a drive holding nothing keeps this no-op)
        """Release library resources (the bus itself belongs to the caller)."""


#: drive profile name -> ``"module:Class"``, imported lazily (an unused profile costs nothing); another
#: package adds a profile through the ``ddr_pursuit.drives`` entry-point group (docs/architecture.md)
DRIVES = Registry("ddr_pursuit.drives", {
    "odrive": "ddr_pursuit.bridge.can.odrive:ODriveDrive",
    "odrive05": "ddr_pursuit.bridge.can.odrive05:ODrive05Drive",
    "cia402": "ddr_pursuit.bridge.can.cia402:CiA402Drive",
}, what="drive")


def register_drive(name: str, target: str) -> None:
    """Add a profile ``name`` implemented by ``"module:Class"`` (the run-time twin of an entry point)."""
    if ":" not in target:
        raise ParameterError(f"target={target!r}: expected 'module:Class'")
    DRIVES.add(name, target)


def drive_class(name: str) -> type[WheelDrive]:
    """The :class:`WheelDrive` subclass registered as ``name`` (ParameterError: unknown, or not a drive)."""
    cls = DRIVES.load(name)
    if not (isinstance(cls, type) and issubclass(cls, WheelDrive)):
        raise ParameterError(f"drive={name!r}: {DRIVES.target(name)} is not a WheelDrive subclass")
    return cls


def drive_names() -> tuple[str, ...]:
    """The registered profile names (CLI choices come from here)."""
    return DRIVES.names()


def parse_nodes(text: str, lo: int, hi: int) -> tuple[int, int]:
    """``"0,1"`` -> (left node, right node), each in ``[lo, hi]`` and distinct."""
    try:
        parts = [int(p, 0) for p in str(text).split(",")]
    except ValueError:
        raise ParameterError(f"nodes={text!r}: expected two integers LEFT,RIGHT") from None
    if len(parts) != 2 or parts[0] == parts[1] or not all(lo <= p <= hi for p in parts):
        raise ParameterError(f"nodes={text!r}: expected two distinct node ids LEFT,RIGHT in [{lo}, {hi}]")
    return parts[0], parts[1]


def no_heartbeat(nodes, bus) -> str:
    """What an arming timeout says when ``nodes`` sent no heartbeat at all on ``bus`` (nothing answered:
    power, node id and bitrate are the usual causes, not the drive's state)."""
    spec = getattr(bus, "spec", None)
    where = str(spec) if spec is not None else getattr(bus, "channel_info", "the bus")
    ids = ", ".join(str(n) for n in nodes)
    return (f"no heartbeat from node{'s' if len(nodes) > 1 else ''} {ids} on {where}: is the drive powered, "
            f"the node id right, the bitrate right?")
