"""One DDS participant with ROS 2's naming: readers and writers of ROS 2 topics.

This is a plain DDS participant, not an rclpy node: it publishes no
``ros_discovery_info``, so ``ros2 node list`` does not show it, but
``ros2 topic list/echo/info`` see its topics (they come from DDS discovery).
The network setup is Cyclone's own (``CYCLONEDDS_URI``: interfaces,
multicast, unicast peers); the domain id is ROS 2's ``ROS_DOMAIN_ID``.
"""
from __future__ import annotations

import os

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ddr_pursuit.controller.errors import DDRPursuitError, ParameterError

from .qos import dds_topic, qos_profile

__all__ = ["Ros2Node", "DdsSetupError", "check_domain", "MAX_DOMAIN_ID"]

#: highest DDS domain id whose RTPS ports fit in 16 bits with the default port mapping (ROS 2's limit too)
MAX_DOMAIN_ID = 232


class DdsSetupError(DDRPursuitError, ValueError):
    """The DDS participant could not be created: a configuration Cyclone cannot read or use
    (``CYCLONEDDS_URI``: a missing file, bad XML, an interface that is not there)."""


def check_domain(domain_id: int) -> int:
    """``domain_id`` [-] if it is an int in 0..232 (``ROS_DOMAIN_ID``), else ParameterError."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ParameterError(f"domain_id={domain_id!r}: an integer in 0..{MAX_DOMAIN_ID} (ROS_DOMAIN_ID)")
    return domain_id


class Ros2Node:
    """A DDS participant on ``domain_id`` with ROS 2 topic/type naming. Context manager; :meth:`close` is idempotent."""

    def __init__(self, domain_id: int = 0) -> None:
        self.domain_id = check_domain(domain_id)
        try:
            self.participant = DomainParticipant(self.domain_id)
        except Exception as e:  # cyclonedds.core.DDSException: the C library says no more than "error"
            uri = os.environ.get("CYCLONEDDS_URI")
            raise DdsSetupError(f"no DDS participant on domain {domain_id} ({e}); check CYCLONEDDS_URI="
                                f"{uri!r}" if uri else f"no DDS participant on domain {domain_id} ({e})") from None
        self._topics: dict[str, tuple[Topic, type]] = {}
        self._entities: list = []
        self._closed = False

    def _topic(self, name: str, cls) -> Topic:
        wire = dds_topic(name)
        t = self._topics.get(wire)
        if t is None:
            t = self._topics[wire] = (Topic(self.participant, wire, cls), cls)
        elif t[1] is not cls:
            raise ParameterError(f"topic {name!r}: already used with {t[1].__name__}, not {cls.__name__}")
        return t[0]

    def reader(self, topic: str, cls, qos: str = "default") -> DataReader:
        """A reader of ROS 2 topic ``topic`` (``/target`` -> DDS ``rt/target``) of IDL struct ``cls``."""
        r = DataReader(self.participant, self._topic(topic, cls), qos=qos_profile(qos))
        self._entities.append(r)
        return r

    def writer(self, topic: str, cls, qos: str = "default") -> DataWriter:
        """A writer of ROS 2 topic ``topic`` of IDL struct ``cls`` with ROS 2 profile ``qos``."""
        w = DataWriter(self.participant, self._topic(topic, cls), qos=qos_profile(qos, writer=True))
        self._entities.append(w)
        return w

    def close(self) -> None:
        """Delete the participant (and with it every reader, writer and topic). Idempotent; never raises."""
        if self._closed:
            return
        self._closed = True
        for e in reversed(self._entities + [t for t, _ in self._topics.values()] + [self.participant]):
            try:
                e.__del__()  # dds_delete now, not whenever the garbage collector runs; a second call is a no-op
            except Exception:
                pass
        self._entities.clear()
        self._topics.clear()

    def __enter__(self) -> Ros2Node:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
