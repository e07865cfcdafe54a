"""ROS 2's QoS profiles in Cyclone DDS terms, and ROS 2 topic names on the wire.

Profiles (ros2/rmw ``rmw/qos_profiles.h``, mapped as rmw_cyclonedds_cpp's
``create_readwrite_qos`` does):

* ``default`` (``rmw_qos_profile_default``): RELIABLE, VOLATILE, KEEP_LAST 10;
  what ``ros2 topic echo`` and ``diff_drive_controller`` use for ``cmd_vel``.
* ``sensor_data`` (``rmw_qos_profile_sensor_data``): BEST_EFFORT, VOLATILE,
  KEEP_LAST 5. A best-effort reader matches reliable and best-effort writers
  alike, so it is the tolerant choice for the target input (a RELIABLE reader
  does not match a BEST_EFFORT publisher: "incompatible QoS").

Every profile pins the data representation to plain CDR (XCDR1), which is what
ROS 2 speaks, and writers do not auto-dispose (as the RMW).
"""
from __future__ import annotations

import re

from cyclonedds.core import Policy
from cyclonedds.qos import Qos
from cyclonedds.util import duration

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["QOS_PROFILES", "qos_profile", "dds_topic", "check_topic", "check_frame"]

_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
#: how long a reliable write may block when the reader's history is full [s] (rmw: DDS_INFINITY; ours is
#: bounded so that a stuck reader cannot freeze the control loop)
_MAX_BLOCKING_S = 0.05

#: profile name -> (reliable, history depth [-])
QOS_PROFILES: dict[str, tuple[bool, int]] = {
    "default": (True, 10),
    "sensor_data": (False, 5),
}

_TOPIC = re.compile(r"^/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_FRAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_./-]*$")


def qos_profile(name: str, *, writer: bool = False) -> Qos:
    """The Cyclone QoS of ROS 2 profile ``name`` (:data:`QOS_PROFILES`); ParameterError for another name."""
    try:
        reliable, depth = QOS_PROFILES[name]
    except KeyError:
        raise ParameterError(f"qos={name!r}: one of {', '.join(QOS_PROFILES)}") from None
    rel = (Policy.Reliability.Reliable(duration(seconds=_MAX_BLOCKING_S)) if reliable
           else Policy.Reliability.BestEffort)
    policies = [rel, Policy.Durability.Volatile, Policy.History.KeepLast(depth), _XCDR1]
    if writer:
        policies.append(Policy.WriterDataLifecycle(autodispose=False))
    return Qos(*policies)


def check_topic(name: str) -> str:
    """A ROS 2 topic name, made absolute (``cmd_vel`` -> ``/cmd_vel``); ParameterError for an invalid one.

    Relative names resolve against the root namespace (this participant is no
    node with a namespace); ``~`` (private names) has no node to expand to.
    """
    if not isinstance(name, str) or not _TOPIC.match(name) or "~" in name or "__" in name or name.endswith("_/"):
        raise ParameterError(f"topic={name!r}: a ROS 2 topic name like /cmd_vel or /robot1/target "
                             f"(letters, digits, '_' and '/'; no '~', no '__')")
    return name if name.startswith("/") else "/" + name


def dds_topic(name: str) -> str:
    """The DDS topic of ROS 2 topic ``name``: ``rt`` + the absolute name (``/cmd_vel`` -> ``rt/cmd_vel``)."""
    return "rt" + check_topic(name)


def check_frame(name: str) -> str:
    """A tf frame id (``base_link``, ``odom``, ``map``); ParameterError for an empty or odd one."""
    if not isinstance(name, str) or not _FRAME.match(name):
        raise ParameterError(f"frame={name!r}: a tf frame id like base_link, odom or map")
    return name
