"""The SIL side of :class:`~.drive.ExampleODrive`: the project's ODrive emulator (same wire)."""
from __future__ import annotations

from ddr_pursuit.sim.drives.odrive_node import ODriveEmulators

__all__ = ["ExampleEmulators"]


class ExampleEmulators(ODriveEmulators):
    """Two emulated ODrive axes, on the nodes :class:`~.drive.ExampleODrive` addresses."""
