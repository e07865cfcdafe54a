"""Emulated motor drives on a CAN bus (ODrive CAN Simple, CiA 402) driving the SIL plant.

``emulator_class(name)`` mirrors :func:`bridge.can.drive.drive_class`: the same
profile names, each group taking ``(bus, nodes, *, drop=None, **kw)`` and
offering ``poll / update / wheel_commands / publish / close`` to
:class:`sim.drives.bench.DriveBench`.
"""
from __future__ import annotations

from ddr_pursuit.registry import Registry

__all__ = ["EMULATORS", "emulator_class"]

#: drive profile name -> emulator group; another package adds one through ``ddr_pursuit.emulators``
EMULATORS = Registry("ddr_pursuit.emulators", {
    "odrive": "ddr_pursuit.sim.drives.odrive_node:ODriveEmulators",
    "odrive05": "ddr_pursuit.sim.drives.odrive_node:ODrive05Emulators",
    "cia402": "ddr_pursuit.sim.drives.cia402_node:CiA402Emulators",
}, what="drive emulator")


def emulator_class(name: str):
    """The emulator group class for drive profile ``name`` (ParameterError for one without an emulator)."""
    return EMULATORS.load(name)
