"""Oracle: the project's CiA 402 profile sets up a python-canopen ``LocalNode`` built from a vendor-style EDS.

The node is canopen's own SDO server and object dictionary (no project code on the drive
side) loaded from ``bridge/can/cia402_stock_akd_style.eds``, a stock drive modelled on
Kollmorgen's AKD CANopen manual: RPDO1 = controlword only, controlword + 0x60FF on RPDO4,
0x1400..0x1403 without an event timer (sub 1..2 only), one heartbeat-consumer entry,
2^16 counts per revolution. Both sides are on a python-can virtual bus. What prepare()
wrote is checked in the LocalNode's dictionary, and decoded there by canopen's own PDO
reader (``PdoMap.read``), not by the project's code.
"""
import math
import struct
import uuid
from pathlib import Path

import canopen
import pytest

from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.drive import DriveSetupError
from ddr_pursuit.runtime.can import lockstep_wait

EDS = str(Path(__file__).resolve().parents[1] / "bridge" / "can" / "cia402_stock_akd_style.eds")
NODES = (3, 4)


@pytest.fixture
def akd():
    """(drive, {node: LocalNode}) on one private virtual channel."""
    ch = f"virtual:akd-{uuid.uuid4().hex[:8]}"
    dbus = open_bus(ch)
    net = canopen.Network(dbus)
    locals_ = {n: canopen.LocalNode(n, EDS) for n in NODES}
    for node in locals_.values():
        net.add_node(node)
    net.connect()
    for node in locals_.values():
        node.nmt.state = "PRE-OPERATIONAL"
    bus = open_bus(ch, CiA402Drive.filters(NODES))
    drive = CiA402Drive(bus, NODES, counts_per_rev=65536, wheel_rate_max=20.0, sdo_timeout_s=2.0)
    yield drive, locals_
    drive.close()
    for node in locals_.values():
        node.nmt.stop_heartbeat()
    net.notifier.stop(timeout=1.0)
    bus.shutdown()
    dbus.shutdown()


def _firmware_mode_display(node):
    """What a drive's firmware does and a bare LocalNode does not: 0x6061 shows the mode 0x6060 holds."""
    def cb(index, subindex, od):
        if index == 0x6061:
            return struct.unpack("<b", node.get_data(0x6060, 0))[0]
        return None
    node.add_read_callback(cb)


def _u32(node, index, sub):
    return struct.unpack("<I", node.get_data(index, sub))[0]


def test_a_bare_localnode_is_refused_for_its_mode_display(akd):
    """canopen's LocalNode stores 0x6060 but its 0x6061 stays 0: prepare refuses, naming the object."""
    drive, nodes = akd
    with pytest.raises(DriveSetupError, match=r"node 3: mode display 0x6061 = 0 after writing 3"):
        drive.prepare()
    assert nodes[3].get_data(0x6060, 0) == b"\x03"          # the write itself landed


def test_prepare_configures_the_akd_style_node_and_it_lands_in_the_dictionary(akd):
    drive, nodes = akd
    for node in nodes.values():
        _firmware_mode_display(node)
    drive.prepare()
    for n, node in nodes.items():
        assert drive.setup[n]["stop"] == "heartbeat_consumer"     # no RPDO event timer on this drive
        assert _u32(node, 0x1016, 1) == 0x007F00C8                # node 127, 200 ms
        assert node.get_data(0x6007, 0) == struct.pack("<h", 1)
        assert node.get_data(0x1017, 0) == struct.pack("<H", 100)
        assert node.get_data(0x6060, 0) == b"\x03"
        assert _u32(node, 0x1400, 1) == 0x200 + n and node.get_data(0x1400, 2) == b"\xff"
        assert node.get_data(0x1600, 0) == b"\x02"
        assert (_u32(node, 0x1600, 1), _u32(node, 0x1600, 2)) == (0x60400010, 0x60FF0020)
        assert (_u32(node, 0x1A00, 1), _u32(node, 0x1A00, 2)) == (0x60410010, 0x606C0020)
        assert (_u32(node, 0x1A01, 1), _u32(node, 0x1A01, 2)) == (0x60640020, 0x60610008)
        assert node.get_data(0x1800, 5) == struct.pack("<H", 10)
        assert lockstep_wait(lambda node=node: node.nmt.state == "OPERATIONAL", lambda: None, 5.0)   # NMT START arrived
        # 2^16 counts/rev, factor 1/1: 65536 / 2 pi units per rad/s
        assert drive._axes[0].k == pytest.approx(65536 / (2 * math.pi))
    assert drive.hb_produce_ns == 50_000_000


def test_canopens_own_pdo_reader_decodes_what_prepare_wrote(akd):
    drive, nodes = akd
    for node in nodes.values():
        _firmware_mode_display(node)
    drive.prepare()
    remote = canopen.RemoteNode(3, EDS)
    drive.network.nodes.pop(3, None)
    drive.network.add_node(remote)
    remote.sdo.RESPONSE_TIMEOUT = 2.0
    remote.rpdo.read()
    remote.tpdo.read()
    r1, t1, t2 = remote.rpdo[1], remote.tpdo[1], remote.tpdo[2]
    assert r1.enabled and r1.cob_id == 0x203 and r1.trans_type == 255
    assert [(v.index, v.length) for v in r1.map] == [(0x6040, 16), (0x60FF, 32)]
    assert [(v.index, v.length) for v in t1.map] == [(0x6041, 16), (0x606C, 32)] and t1.event_timer == 10
    assert [(v.index, v.length) for v in t2.map] == [(0x6064, 32), (0x6061, 8)]
    r4 = remote.rpdo[4]                                          # the vendor's own cw + target PDO, left alone
    assert [v.index for v in r4.map] == [0x6040, 0x60FF]
