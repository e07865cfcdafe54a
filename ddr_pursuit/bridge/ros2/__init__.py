"""ROS 2 without a ROS install: a plain DDS participant (Eclipse Cyclone DDS) that ROS 2 nodes see as a node's topics.

ROS 2 nodes talk DDS (RTPS) on the wire; with ROS 2's topic names (``rt/`` +
the fully qualified name), type names (``geometry_msgs::msg::dds_::Twist_``),
plain CDR (XCDR1) and ROS 2's QoS, ``ros2 topic echo`` sees our topics like any
other node's. Modules: ``types`` (the ROS 2 messages as IDL structs), ``qos``
(profiles, topic names), ``stamp`` (``std_msgs/Header`` stamps <-> the loop's
clock), ``node`` (participant, readers, writers), ``target`` (the target
source: PointStamped/PoseStamped + Odometry, with its gates), ``cmd_vel`` (the
Twist output), ``status`` (the DiagnosticArray status publisher).

Everything but this module needs the optional ``cyclonedds`` package (the
``[ros2]`` extra): call :func:`require` first for a one-line error without it.
"""
from __future__ import annotations

from ddr_pursuit.controller.errors import DDRPursuitError

__all__ = ["Ros2Unavailable", "require", "INSTALL_HINT"]

INSTALL_HINT = "pip install 'ddr-pursuit[ros2]' (the cyclonedds package)"


class Ros2Unavailable(DDRPursuitError, ImportError):
    """The ``cyclonedds`` package (the ``[ros2]`` extra) is not installed or does not load."""


def require() -> None:
    """Import Cyclone DDS's Python binding, or raise :class:`Ros2Unavailable` with the install hint."""
    try:
        import cyclonedds.domain  # noqa: F401
        import cyclonedds.idl  # noqa: F401
    except ImportError as e:  # also an installed wheel whose C library does not load
        raise Ros2Unavailable(f"ROS 2 needs the [ros2] extra: {INSTALL_HINT} ({e})") from None
