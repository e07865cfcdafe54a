"""The SIL drive side of a CAN run: emulated drives and the plant on the run's bus.

``ddr_pursuit.runtime.can.SIL_RIGS`` names these by string, so a run on real drives never
imports the simulator. Each opener fills ``transport.bench`` (:class:`.drives.bench.DriveBench`)
and queues its closers on ``transport._closers`` (closed first, before the bridge's bus).
"""
from __future__ import annotations

from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.runtime.bringup.can_rig import physical_wheels
from ddr_pursuit.runtime.options import WheelMap

from .drives import emulator_class
from .drives.bench import DriveBench, SeededDrop
from .drives.gearing import MotorSidePlant
from .plant import DDRPlant, PlantConfig

__all__ = ["open_run_drives", "open_bench_drives"]


def _emulators(transport, name: str, **kw):
    ecls = emulator_class(name)
    dbus = open_bus(transport.spec, ecls.filters(transport.nodes))
    transport._closers.append(dbus.shutdown)
    emulators = ecls(dbus, transport.nodes, **kw)
    transport._closers.insert(0, emulators.close)
    return emulators


def _attach(transport, emulators, plant) -> None:
    transport.bench = DriveBench(emulators, plant)
    transport._closers.insert(0, transport.bench.close)


def open_run_drives(transport, name: str, robot, pose, seed: int, relaxed: bool) -> None:
    """``run --sil``: drives set up as the bring-up asks (watchdog on; the emulators default to a stock
    drive, watchdog off), ``--drop-rate`` frames lost, an ideal plant with the robot's ``b``, ``r`` [m]."""
    opts = transport.opts
    drop = SeededDrop(opts.drop_rate, seed) if opts.drop_rate > 0 else None
    emulators = _emulators(transport, name, drop=drop, watchdog_timeout_s=0.5 if relaxed else 0.2)
    plant: DDRPlant | MotorSidePlant = DDRPlant(PlantConfig.ideal(robot.vp_max, robot.b, robot.r, seed=seed), pose)
    if transport.wheels != WheelMap():
        plant = MotorSidePlant(plant, transport.wheels)  # the emulated drives turn motors, not wheels
    _attach(transport, emulators, plant)


def open_bench_drives(transport, name: str, robot, pose, seed: int, relaxed: bool) -> None:
    """``bringup --sil``: the robot's wheel lag [s] and acceleration bound [rad/s^2], and the injected fault."""
    off = transport._fault == "watchdog-off"
    if name == "cia402":
        # the bridge writes the RPDO deadline itself; "off" is a drive that reads it back but ignores it
        kw: dict = {"enforce_deadline": False} if off else {}
    else:
        kw = {"watchdog_timeout_s": 0.0 if off else 0.2}  # 0: the stock ODrive
    emulators = _emulators(transport, name, **kw)
    cfg = PlantConfig(b=robot.b, r=robot.r, wheel_rate_max=robot.vp_max / robot.r, tau=transport._lag_s,
                      accel_max=transport._accel, seed=seed)
    _attach(transport, emulators, MotorSidePlant(DDRPlant(cfg, pose), physical_wheels(transport.wheels,
                                                                                        transport._fault)))
