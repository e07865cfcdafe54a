"""HIL/SIL suite over a CAN bus. One knob selects the bus: the ``DDR_CAN_BUS`` environment variable.

``virtual:NAME`` is python-can's virtual bus (threads in this process); unset,
each test gets a fresh ``virtual:ddr-hil-<random>``. ``socketcan:vcan0`` runs
on real SocketCAN (inside tools/vcan-vm). Tests marked ``vcan`` run on
simulated time (lockstep with generous timeouts), so they do not depend on how
fast the machine is (the VM is ~18x slower).
"""
import os
import uuid

import pytest


@pytest.fixture
def can_bus_spec() -> str:
    """The bus every endpoint of one test opens."""
    spec = os.environ.get("DDR_CAN_BUS", "").strip()
    return spec or f"virtual:ddr-hil-{uuid.uuid4().hex[:10]}"


@pytest.fixture
def virtual_bus_spec() -> str:
    """Always a fresh python-can virtual channel: for in-process fault injection (error frames, noise)."""
    return f"virtual:ddr-hil-{uuid.uuid4().hex[:10]}"


from hil_tests.sitl import sitl, sitl_session  # noqa: E402,F401  (the ArduPilot Rover SITL fixtures)
