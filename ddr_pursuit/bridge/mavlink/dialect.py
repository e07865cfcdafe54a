"""The one place that imports pymavlink: MAVLink 2 is forced *before* the import.

pymavlink picks the wire protocol when ``mavutil`` is first imported (from the
``MAVLINK20`` environment variable). Without it, mavutil starts on MAVLink 1 and,
on the first 0xFD byte, silently replaces its parser object, losing any signing
setup. Everything in :mod:`bridge.mavlink` imports ``mavutil`` / ``mavlink`` from
here; :mod:`sim.autopilot` (its own process) sets the variable itself before its import.
"""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402  (must follow the environment variable)

mavlink = mavutil.mavlink

if mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported elsewhere first without MAVLINK20
    raise ImportError(
        "pymavlink was imported with MAVLink 1 before bridge.mavlink; "
        "set MAVLINK20=1 or import bridge.mavlink first"
    )

__all__ = ["mavutil", "mavlink", "new_parser"]


def new_parser(src_system: int = 0, src_component: int = 0):
    """A standalone MAVLink 2 parser/encoder (no file), robust parsing on.

    Robust parsing turns garbage and CRC errors into ``BAD_DATA`` messages
    instead of exceptions.
    """
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav
