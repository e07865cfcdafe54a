"""ODrive CAN Simple profile for firmware 0.5.x (ODrive v3.6 boards): :class:`ODrive05Drive`.

What differs from 0.6 (ODrive fw-v0.5.6 ``can_simple.cpp``; docs/notes/can.md):

* no Get_Version: id 0x00 is the CANopen NMT slot and ignored, so a reply means
  the board is *not* 0.5.x and is refused (choose ``odrive``);
* the watchdog error is AXIS_ERROR_WATCHDOG_TIMER_EXPIRED = 0x800, the watchdog runs
  in every axis state, and *any* frame to the axis feeds it (only the control loop
  sends to the drives, so a dead loop still stops them);
* the heartbeat's bytes 5..7 are error flags (motor / encoder / controller) instead
  of Procedure_Result and Trajectory_Done; the profile reads only Axis_Error and
  Axis_State (u8 at byte 4; 0.5.2 sent a u32 there, whose low byte is the same).

Units are turns and turns/s as on 0.6 (since 0.5.1; 0.4.x used counts and is not
supported). Everything else, the watchdog probe included, is :class:`ODriveDrive`.
"""
from __future__ import annotations

from . import odrive_protocol as p
from .odrive import ODriveDrive

__all__ = ["ODrive05Drive"]


class ODrive05Drive(ODriveDrive):
    """Left/right ODrive axes running firmware 0.5.x (see :class:`ODriveDrive` for the parameters)."""

    name = "odrive05"
    summary = "ODrive CAN Simple, firmware 0.5.x (v3.6 boards; watchdog verified at arming)"
    firmware_line = None
    watchdog_error = p.WATCHDOG_TIMER_EXPIRED_05
