"""The ROS 2 tests' rig: Cyclone DDS on 127.0.0.1 only (unicast, no multicast) on a domain of this run alone.

``ros2_env`` writes the unicast config, points ``CYCLONEDDS_URI`` at it (for this
process and for the children the tests start) and hands out a fresh domain id
per test: derived from the pid so that two test runs on one host (other
worktrees' suites) do not hear each other, stepping per test so that one test's
late samples cannot reach the next.
"""
from __future__ import annotations

import itertools
import os

import pytest
from needs import need

LOOPBACK_XML = """<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer Address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
"""

#: 8 domains per test run, 26 runs apart: 1..208 (<= 232, the last domain whose ports fit)
_BASE = 1 + 8 * (os.getpid() % 26)
_NEXT = itertools.count()


class Ros2Env:
    """``domain`` [-] and ``env`` (os.environ with CYCLONEDDS_URI) of one test."""

    def __init__(self, domain: int, env: dict) -> None:
        self.domain, self.env = domain, env


@pytest.fixture
def ros2_env(tmp_path_factory, monkeypatch):
    need("cyclonedds")
    cfg = tmp_path_factory.getbasetemp() / "cyclone-loopback.xml"
    if not cfg.exists():
        cfg.write_text(LOOPBACK_XML)
    uri = cfg.as_uri()
    monkeypatch.setenv("CYCLONEDDS_URI", uri)
    return Ros2Env(_BASE + next(_NEXT) % 8, dict(os.environ, CYCLONEDDS_URI=uri))
