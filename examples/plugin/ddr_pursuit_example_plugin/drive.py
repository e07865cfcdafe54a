"""A CAN drive profile from outside the tree: ODrive CAN Simple with its own default nodes.

A real plug-in would implement :class:`ddr_pursuit.bridge.can.drive.WheelDrive` for its own protocol;
this one reuses the ODrive profile so that the project's ODrive emulator can stand in for the drives
(:mod:`.emulator`, kept apart: a run on real drives never imports the simulator).
"""
from __future__ import annotations

from ddr_pursuit.bridge.can.odrive import ODriveDrive

__all__ = ["ExampleODrive"]


class ExampleODrive(ODriveDrive):
    """ODrive CAN Simple axes on nodes 4 (left) and 5 (right) unless configured otherwise."""

    name = "example-odrive"
    default_nodes = (4, 5)
    summary = "example plug-in: ODrive CAN Simple on nodes 4,5"

