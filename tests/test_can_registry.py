"""Profile registry, node parsing, and the drive bench's thread."""
import time
import uuid

import pytest

from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.drive import DRIVES, WheelDrive, drive_class, parse_nodes, register_drive
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.sim.drives import emulator_class
from ddr_pursuit.sim.drives.bench import DriveBench, SeededDrop
from ddr_pursuit.sim.drives.odrive_node import ODriveEmulators
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig


def test_registry_by_name():
    assert drive_class("odrive") is ODriveDrive and drive_class("cia402") is CiA402Drive
    assert issubclass(ODriveDrive, WheelDrive) and issubclass(CiA402Drive, WheelDrive)
    assert emulator_class("odrive") is ODriveEmulators
    with pytest.raises(ParameterError, match="drive='canopen-ds301': one of odrive, odrive05, cia402"):
        drive_class("canopen-ds301")
    with pytest.raises(ParameterError):
        emulator_class("nosuch")


def test_register_a_profile_lazily():
    register_drive("x", "ddr_pursuit.bridge.can.odrive:ODriveDrive")
    register_drive("broken", "no.such.module:Thing")
    register_drive("not-a-drive", "ddr_pursuit.bridge.can.odrive:math")
    try:
        assert drive_class("x") is ODriveDrive and "x" in DRIVES.names()
        with pytest.raises(ParameterError, match="cannot be loaded"):
            drive_class("broken")
        with pytest.raises(ParameterError, match="is not a WheelDrive subclass"):
            drive_class("not-a-drive")
        with pytest.raises(ParameterError, match="registered already"):
            register_drive("odrive", "ddr_pursuit.bridge.can.odrive:ODriveDrive")
    finally:
        for name in ("x", "broken", "not-a-drive"):
            DRIVES.remove(name)
    assert "x" not in DRIVES
    with pytest.raises(ParameterError):
        register_drive("bad", "no-colon")


@pytest.mark.parametrize("text, want", [("0,1", (0, 1)), ("5, 3", (5, 3)), ("0x10,0x11", (16, 17))])
def test_parse_nodes(text, want):
    assert parse_nodes(text, 0, 63) == want


@pytest.mark.parametrize("text", ["1", "1,1", "0,64", "a,b", "1,2,3", ""])
def test_parse_nodes_refuses(text):
    with pytest.raises(ParameterError):
        parse_nodes(text, 0, 63)


def test_seeded_drop_is_repeatable_and_near_its_rate():
    a, b = SeededDrop(0.1, seed=4), SeededDrop(0.1, seed=4)
    seq = [a() for _ in range(5000)]
    assert seq == [b() for _ in range(5000)]
    assert 0.08 < sum(seq) / 5000 < 0.12
    with pytest.raises(ParameterError):
        SeededDrop(1.0)


def test_bench_thread_starts_stops_and_surfaces_its_death():
    bus = open_bus(f"virtual:bench-{uuid.uuid4().hex[:8]}")
    try:
        bench = DriveBench(ODriveEmulators(bus, (0, 1)), DDRPlant(PlantConfig()))
        bench.start(period_s=0.001)
        bench.start()  # idempotent
        deadline = time.monotonic() + 30.0
        while bench.steps < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        bench.stop()
        bench.stop()
        assert bench.steps >= 3
        bench.emulators.update = None  # a broken emulator: the thread dies on its next step
        bench.start(period_s=0.001)
        deadline = time.monotonic() + 30.0
        while bench.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        with pytest.raises(TypeError):
            bench.stop()
    finally:
        bus.shutdown()
