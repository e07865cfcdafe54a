"""CiA 402 configure time against a stock device: mapping, transmission types, deadline or heartbeat
consumer, 0x6007, mode, velocity units (converted).

The emulator is a stock drive (the shipped EDS's defaults): RPDO1 = controlword only, RPDO
deadline monitoring off (0x1400 sub 5 = 0), heartbeat consumer 0x1016 empty. A 6-byte RPDO1
(controlword + target velocity) is refused by it until the bridge has written the mapping.
``no_deadline_eds`` makes a drive without 0x1400 sub 5 (like Kollmorgen AKD), which gets the
heartbeat consumer instead. SDO byte vectors quoted from the
CiA 301 expedited-download format as printed in vendor manuals (sources in each test).
"""
import struct
import threading
import uuid

import canopen
import pytest
from rigs import LockstepDrives

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.cia402_setup import RPDO1_MAP, TPDO1_MAP, TPDO2_MAP
from ddr_pursuit.bridge.can.drive import DriveSetupError
from ddr_pursuit.runtime.can import lockstep_wait
from ddr_pursuit.sim.drives.cia402_node import EMCY_HEARTBEAT, EMCY_RPDO_TIMEOUT, CiA402Emulators

S = c
DT = 10_000_000


@pytest.fixture
def rig(closing):
    return lambda em_kw=None, **kw: closing(LockstepDrives(CiA402Drive, CiA402Emulators, (1, 2), em_kw=em_kw,
                                                           poll_while_waiting=False, **kw))


def test_the_emulator_starts_as_a_stock_device(rig):
    r = rig()
    for ax in r.em.axes:
        assert ax.rpdo_map == ((0x6040, 16),)           # RPDO1 = controlword only
        assert ax.rpdo_timeout_ns == 0                  # no deadline monitoring
    # a 6-byte RPDO1 (what the bridge sends) does not match the stock mapping: dropped, like a real device
    r.drive.remote[1].nmt.state = "OPERATIONAL"
    r.bus.send(__import__("can").Message(arbitration_id=0x201, data=struct.pack("<Hi", 0x06, 1000),
                                         is_extended_id=False))
    assert lockstep_wait(lambda: r.em.axes[0].ignored == 1, lambda: None, 5.0)
    assert r.em.axes[0].target == 0


def test_prepare_writes_and_reads_back_everything_it_relies_on(rig):
    r = rig()
    r.drive.prepare()
    for node, ax in zip((1, 2), r.em.axes):
        got = r.drive.setup[node]
        assert got["rpdo1"] == {"cob_id": 0x200 + node, "trans_type": 255, "event_ms": 200, "entries": RPDO1_MAP}
        assert got["tpdo1"]["entries"] == TPDO1_MAP and got["tpdo2"]["entries"] == TPDO2_MAP
        assert got["tpdo1"]["event_ms"] == 10 and got["abort_option"] == 1 and got["mode"] == 3
        assert got["velocity_factor"] == (1, 1)
        lockstep_wait(lambda ax=ax: not ax._dirty, lambda ax=ax: ax.update(0), 1.0)
        assert ax.rpdo_map == ((0x6040, 16), (0x60FF, 32)) and ax.rpdo_timeout_ns == 200_000_000
    assert r.drive.drive_side_stop.startswith("configured: node 1: RPDO1 deadline 200 ms; node 2: RPDO1 deadline")
    assert r.drive.hb_produce_ns == 0                   # nobody watches our heartbeat: none is sent


def test_configured_stock_device_drives_and_stops_by_its_own_deadline(rig):
    r = rig()
    r.drive.prepare()
    r.run(0.4, left=1.0, right=-0.5)
    assert r.drive.armed and r.plant.wheel_speeds == pytest.approx((1.0, -0.5), abs=2e-3)
    r.run(0.3, send=False)            # the loop stops sending RPDOs
    assert all(ax.state == S.FAULT and ax.error_code == EMCY_RPDO_TIMEOUT for ax in r.em.axes)
    assert r.plant.wheel_speeds == (0.0, 0.0)


def test_without_the_deadline_the_device_keeps_turning(rig):
    """The control: the same set-up device with 0x1400 sub 5 back at its stock 0."""
    r = rig()
    r.drive.prepare()
    for ax in r.em.axes:
        ax.node.set_data(0x1400, 5, struct.pack("<H", 0), check_writable=False)
    r.run(0.4, left=1.0, right=1.0)
    assert r.drive.armed
    r.run(0.5, send=False)
    assert all(ax.state == S.OPERATION_ENABLED for ax in r.em.axes)
    assert r.plant.wheel_speeds == pytest.approx((1.0, 1.0), abs=2e-3)


def test_a_zero_deadline_is_refused_at_construction():
    bus = open_bus(f"virtual:cia402s-{uuid.uuid4().hex[:8]}")
    try:
        from ddr_pursuit.controller.errors import ParameterError
        with pytest.raises(ParameterError):
            CiA402Drive(bus, (1, 2), rpdo_deadline_s=0.0)
    finally:
        bus.shutdown()


def no_deadline_eds(tmp_path, *, consumer: bool = True) -> str:
    """The shipped EDS with 0x1400 sub 1..2 only, like Kollmorgen AKD (and without 0x1016 unless ``consumer``)."""
    text = c.EDS_PATH.read_text()
    start = text.index("[1400sub5]")
    text = text[:start] + text[text.index("[1600]"):]
    text = text.replace("[1400]\nParameterName=RPDO1 communication parameter\nObjectType=0x9\nSubNumber=4",
                        "[1400]\nParameterName=RPDO1 communication parameter\nObjectType=0x9\nSubNumber=3")
    if not consumer:
        start = text.index("[1016]")
        text = text[:start] + text[text.index("[1017]"):]
        text = text.replace("22=0x1016\n", "").replace("SupportedObjects=22", "SupportedObjects=21")
    eds = tmp_path / ("no-deadline.eds" if consumer else "no-drive-stop.eds")
    eds.write_text(text)
    return str(eds)


# -- velocity units: converted ------------------------------------------------------------------------------
@pytest.mark.parametrize("num, div", [(10, 1), (60, 4096), (3, 7)])
def test_a_velocity_factor_other_than_1_is_converted_and_round_trips(rig, num, div):
    """0x6096 = num/div: device units = inc/s * num/div (Kollmorgen AKD2G); the wheels turn at the commanded rate."""
    r = rig()
    for ax in r.em.axes:
        ax.node.set_data(0x6096, 1, struct.pack("<I", num), check_writable=False)
        ax.node.set_data(0x6096, 2, struct.pack("<I", div), check_writable=False)
    r.drive.prepare()
    assert r.drive.setup[1]["velocity_factor"] == (num, div)
    r.run(0.5, left=1.5, right=-0.7)
    assert r.drive.armed and not r.sup.halted
    unit = 2 * 3.141592653589793 / 4096 * div / num     # one device unit [rad/s]: the command's resolution
    assert r.plant.wheel_speeds == pytest.approx((1.5, -0.7), abs=unit / 2 + 1e-9)
    assert r.em.axes[0].target == round(1.5 * 4096 / (2 * 3.141592653589793) * num / div)
    # 0x606C converted back (the emulator counts whole increments/s, then rounds to whole device units)
    assert r.drive.feedback.vel[0] == pytest.approx(1.5, abs=unit + 2 * 3.141592653589793 / 4096)


def test_an_si_unit_velocity_in_rpm_is_converted(rig, tmp_path):
    """0x60A9 = 0xFFB44700 (0.1 rpm, Synapticon's table): 1 rad/s = 95.49 units."""
    text = c.EDS_PATH.read_text().replace("22=0x1016\n", "22=0x1016\n23=0x60A9\n").replace(
        "SupportedObjects=22", "SupportedObjects=23")
    text += ("\n[60A9]\nParameterName=SI unit velocity\nObjectType=0x7\nDataType=0x0007\nAccessType=rw\n"
             "DefaultValue=0xFFB44700\nPDOMapping=0\n")
    eds = tmp_path / "rpm.eds"
    eds.write_text(text)
    r = rig(em_kw={"eds": str(eds)})
    r.drive.prepare()
    assert r.drive.setup[2]["si_unit_velocity"] == 0xFFB44700
    r.run(0.5, left=1.0, right=2.0)
    assert r.em.axes[0].target == round(60 / (2 * 3.141592653589793) * 10) == 95
    assert r.plant.wheel_speeds == pytest.approx((1.0, 2.0), abs=0.011)


def test_a_robot_factor_that_contradicts_the_drive_is_refused(rig):
    r = rig(velocity_factor=(60, 4096))
    with pytest.raises(DriveSetupError, match="node 1: velocity factor 0x6096 = 1/1, the robot says 60/4096"):
        r.drive.prepare()


# -- no RPDO deadline monitoring: the heartbeat consumer ---------------------------------------------------
def test_a_device_without_rpdo_deadline_gets_the_heartbeat_consumer(rig, tmp_path):
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    r.drive.prepare()
    for node, ax in zip((1, 2), r.em.axes):
        got = r.drive.setup[node]
        assert got["stop"] == "heartbeat_consumer" and got["rpdo1"]["event_ms"] is None
        assert got["consumer"] == (1, 0x007F00C8)                       # node 127, 200 ms, in sub 1
        assert ax.node.get_data(0x1016, 1) == struct.pack("<I", 0x007F00C8)   # landed in the dictionary
    assert "heartbeat consumer 0x1016 sub 1 watches node 127 for 200 ms" in r.drive.drive_side_stop
    assert r.drive.hb_produce_ns == 50_000_000


def test_the_consumer_takes_the_entry_already_watching_us(rig, tmp_path):
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    for ax in r.em.axes:
        ax.node.set_data(0x1016, 1, struct.pack("<I", 0x00050064), check_writable=False)   # node 5 watched
        ax.node.set_data(0x1016, 2, struct.pack("<I", 0x007F03E8), check_writable=False)   # us, 1000 ms
    r.drive.prepare()
    assert r.drive.setup[1]["consumer"] == (2, 0x007F00C8)


def test_a_consumer_with_every_entry_taken_is_refused(rig, tmp_path):
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    for ax in r.em.axes:
        for sub, v in ((1, 0x00050064), (2, 0x00060064)):
            ax.node.set_data(0x1016, sub, struct.pack("<I", v), check_writable=False)
    with pytest.raises(DriveSetupError, match="node 1: 0x1016 heartbeat consumer: all 2 entries watch other nodes"):
        r.drive.prepare()


def test_a_device_with_neither_deadline_nor_consumer_is_refused(rig, tmp_path):
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path, consumer=False)})
    with pytest.raises(DriveSetupError, match="no RPDO deadline monitoring .*and no heartbeat consumer"):
        r.drive.prepare()


def _loop_dead(r, seconds):
    """Only the drive side runs on: the loop (RPDOs and heartbeats) is gone."""
    for _ in range(int(seconds * 1e9 / DT)):
        r.now += DT
        r.bench.step(r.now)


def test_heartbeat_consumer_stops_the_drive_when_the_loop_dies(rig, tmp_path):
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    r.drive.prepare()
    r.run(0.4, left=1.0, right=-0.5)
    assert r.drive.armed and r.plant.wheel_speeds == pytest.approx((1.0, -0.5), abs=2e-3)
    r.run(0.5, send=False)       # RPDOs stop, the loop lives (heartbeats go on): no deadline here, still turning
    assert all(ax.state == S.OPERATION_ENABLED for ax in r.em.axes)
    _loop_dead(r, 0.3)
    assert all(ax.state == S.FAULT and ax.error_code == EMCY_HEARTBEAT for ax in r.em.axes)
    assert r.plant.wheel_speeds == (0.0, 0.0)


def test_without_the_consumer_the_device_keeps_turning_when_the_loop_dies(rig, tmp_path):
    """The control: the same drive with 0x1016 cleared again after prepare."""
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    r.drive.prepare()
    for ax in r.em.axes:
        ax.node.set_data(0x1016, 1, struct.pack("<I", 0), check_writable=False)
    r.run(0.4, left=1.0, right=1.0)
    _loop_dead(r, 0.5)
    assert all(ax.state == S.OPERATION_ENABLED for ax in r.em.axes)
    assert r.plant.wheel_speeds == pytest.approx((1.0, 1.0), abs=2e-3)


def test_read_drive_side_stop_reports_what_the_drive_will_do(rig, tmp_path):
    from ddr_pursuit.bridge.can.cia402_setup import read_drive_side_stop
    r = rig(em_kw={"eds": no_deadline_eds(tmp_path)})
    sdo = r.drive.remote[1].sdo
    assert read_drive_side_stop(sdo, 1) == {"rpdo_deadline_ms": None, "consumer_ms": None, "abort_option": 1,
                                            "ok": False}
    r.drive.prepare()
    assert read_drive_side_stop(sdo, 1) == {"rpdo_deadline_ms": None, "consumer_ms": 200, "abort_option": 1,
                                            "ok": True}
    assert all(v["ok"] for v in r.drive.read_drive_side_stop().values())
    for ax in r.em.axes:                                   # 0x6007 = 0 "no action": not a stop
        ax.node.set_data(0x6007, 0, struct.pack("<h", 0), check_writable=False)
    assert not any(v["ok"] for v in r.drive.read_drive_side_stop().values())


def test_read_drive_side_stop_on_a_deadline_drive(rig):
    r = rig()
    r.drive.prepare()
    assert r.drive.read_drive_side_stop() == {n: {"rpdo_deadline_ms": 200, "consumer_ms": None, "abort_option": 1,
                                                  "ok": True} for n in (1, 2)}


def test_mode_not_confirmed_on_the_display_is_refused(rig):
    r = rig()
    r.em.axes[0].node._read_callbacks.insert(0, lambda index, subindex, od: 1 if index == 0x6061 else None)
    with pytest.raises(DriveSetupError, match="node 1: mode display 0x6061 = 1"):
        r.drive.prepare()


# -- oracle: canopen's BaseNode402 drives the emulator -------------------------------------------------
def test_canopen_basenode402_drives_the_emulator_to_operation_enabled(rig):
    r = rig()
    net = r.drive.network
    node = canopen.BaseNode402(1, str(c.EDS_PATH))
    node.sdo.RESPONSE_TIMEOUT = 2.0
    net.nodes.pop(1, None)
    net.add_node(node)
    node.nmt.state = "PRE-OPERATIONAL"
    node.op_mode = "PROFILED VELOCITY"       # reads 0x6502, writes 0x6060, confirms on 0x6061
    assert node.op_mode == "PROFILED VELOCITY"
    node.setup_402_state_machine(read_pdos=False)
    node.nmt.state = "OPERATIONAL"
    stop = threading.Event()

    def bench():
        t = 0
        while not stop.is_set():
            t += DT
            r.bench.step(t)
            stop.wait(0.005)
    th = threading.Thread(target=bench, daemon=True)
    th.start()
    try:
        node.state = "OPERATION ENABLED"      # controlwords 0x06, 0x07, 0x0F by SDO, statusword checked
        assert node.state == "OPERATION ENABLED"
        assert r.em.axes[0].state == S.OPERATION_ENABLED
        node.state = "SWITCH ON DISABLED"
        assert r.em.axes[0].state == S.SWITCH_ON_DISABLED
    finally:
        stop.set()
        th.join(5)


def test_sdo_byte_vectors_of_the_setup():
    """Expedited SDO downloads as CiA 301 prints them (cs 0x2F/0x2B/0x23 for 1/2/4 bytes, index LE, sub).

    0x6007 = 3: ``2B 07 60 00 03 00 00 00``; 0x1016 sub 1 = 0x007F00FA: ``23 16 10 01 FA 00 7F 00`` (CiA 301
    frame layout, quoted in the project's upstream notes from the Lenze 931M manual and the CiA 402 text).
    """
    def expedited(index, sub, data):
        cs = {1: 0x2F, 2: 0x2B, 4: 0x23}[len(data)]
        return bytes([cs]) + struct.pack("<HB", index, sub) + data.ljust(4, b"\0")
    assert expedited(0x6007, 0, struct.pack("<h", 3)) == bytes.fromhex("2B07600003000000")
    assert expedited(0x1016, 1, struct.pack("<I", 0x007F00FA)) == bytes.fromhex("23161001FA007F00")
    # and canopen builds the same frame for a download (the bridge's path)
    sent = []

    class _Net:
        def send_message(self, can_id, data):
            sent.append((can_id, bytes(data)))
            client.responses.put(bytes.fromhex("6007600000000000"))  # the server's "download OK"
    client = canopen.sdo.SdoClient(0x600 + 1, 0x580 + 1, canopen.ObjectDictionary())
    client.network = _Net()
    client.download(0x6007, 0, struct.pack("<h", 3))
    assert sent[0] == (0x601, bytes.fromhex("2B07600003000000"))
