"""ODrive drive-side safety, verified: firmware version at arming, the watchdog probe, 0.5.x profile,
and the loop killed with SIGKILL while the emulated drives stop by their own watchdog.

Stock facts (ODrive fw-v0.5.6 axis.hpp: ``watchdog_timeout = 0.0f``, ``enable_watchdog = false``;
0.5.x ignores id 0x00, the CANopen NMT slot; 0.6 answers Get_Version): docs/notes/can.md.
"""
import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest
from rigs import LockstepDrives

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.drive import drive_class, drive_names
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.odrive05 import ODrive05Drive
from ddr_pursuit.sim.drives import emulator_class
from ddr_pursuit.sim.drives.bench import DriveBench
from ddr_pursuit.sim.drives.odrive_node import ODrive05Emulators, ODriveEmulators
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig


def _rig(cls=ODriveDrive, ecls=ODriveEmulators, em_kw=None, **drive_kw):
    return LockstepDrives(cls, ecls, (0, 1), em_kw=em_kw, **drive_kw)


@pytest.fixture
def rigs(closing):
    return lambda *a, **kw: closing(_rig(*a, **kw))


def test_a_stock_odrive_with_its_watchdog_off_is_refused_with_the_setup(rigs):
    r = rigs()                                   # the emulator's default: a stock drive, watchdog off
    r.run(3.0)
    assert not r.drive.armed and r.sup.halted
    assert "watchdog did not stop the axis" in r.sup.reason and "enable_watchdog = True" in r.sup.reason
    assert "--allow-no-drive-stop" in r.sup.reason and "allow_no_watchdog" not in r.sup.reason.replace(
        "ODriveDrive(allow_no_watchdog=True)", "")  # the real flag, and the library's real keyword
    assert all(ax.input_vel == 0.0 for ax in r.em.axes)   # nothing but zero ever reached it


def test_allow_no_watchdog_arms_and_says_the_stop_is_not_verified(rigs):
    r = rigs(allow_no_watchdog=True)
    r.run(0.5)
    r.run(0.3, left=1.0, right=1.0)
    assert r.drive.armed and r.drive.drive_side_stop.startswith("NOT verified")
    assert r.plant.wheel_speeds == pytest.approx((1.0, 1.0))


@pytest.mark.parametrize("cls, ecls, bit", [(ODriveDrive, ODriveEmulators, 0x01000000),
                                            (ODrive05Drive, ODrive05Emulators, 0x800)])
def test_bring_up_the_probe_sees_the_axis_disarm_then_the_profile_drives(rigs, cls, ecls, bit):
    r = rigs(cls, ecls, em_kw={"watchdog_timeout_s": 0.2})   # after the one-time odrivetool setup
    r.run(1.5)
    assert r.drive.armed, r.sup.reason
    assert r.drive.drive_side_stop.startswith("verified") and f"0x{bit:08x}" in r.drive.drive_side_stop
    r.run(0.5, left=1.0, right=-0.5)
    assert r.plant.wheel_speeds == pytest.approx((1.0, -0.5), rel=1e-6)   # 0.5.x round trip: turns/s both ways
    assert r.drive.feedback.vel[1] == pytest.approx(-0.5, rel=1e-5)
    r.run(0.4, send=False)                                   # the feed stops: the axes drop out by themselves
    assert all(ax.error & bit and ax.state == p.AXIS_IDLE for ax in r.em.axes)
    assert r.plant.wheel_speeds == (0.0, 0.0)


def test_firmware_0_5_is_detected_and_refused_by_the_0_6_profile(rigs):
    r = rigs(ODriveDrive, ODrive05Emulators, em_kw={"watchdog_timeout_s": 0.2})
    r.run(2.0)
    assert r.sup.halted and "does not answer Get_Version" in r.sup.reason and "odrive05" in r.sup.reason


def test_firmware_0_6_is_refused_by_the_0_5_profile(rigs):
    r = rigs(ODrive05Drive, ODriveEmulators, em_kw={"watchdog_timeout_s": 0.2})
    r.run(2.0)
    assert r.sup.halted and "answers Get_Version with firmware 0.6.11" in r.sup.reason


def test_another_firmware_line_is_refused(rigs):
    r = rigs(em_kw={"watchdog_timeout_s": 0.2, "firmware": (0, 7, 1)})
    r.run(1.0)
    assert r.sup.halted and "firmware 0.7.1" in r.sup.reason


def test_recovery_rearms_without_probing_again(rigs):
    r = rigs(em_kw={"watchdog_timeout_s": 0.2})
    r.run(1.5)
    r.em.axes[0].inject_error(0x40)
    r.run(0.3, left=1.0, right=1.0)
    assert r.sup.halted
    r.sup.recover(r.now)
    r.run(0.2, left=1.0, right=1.0)              # shorter than a probe: re-armed at once
    assert r.drive.armed and r.plant.wheel_speeds == pytest.approx((1.0, 1.0))


def test_the_0_5_profile_is_one_registry_line_with_its_emulator():
    assert "odrive05" in drive_names() and drive_class("odrive05") is ODrive05Drive
    assert emulator_class("odrive05") is ODrive05Emulators


def test_run_sil_with_the_0_5_profile_from_the_cli(capsys):
    from ddr_pursuit.runtime.cli import main
    rc = main(["run", "--sil", "--drive", "odrive05", "--sim-time", "--scenario", "fig3.8", "--seconds", "2",
               "--json", "--no-plot"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["drive"] == "odrive05" and out["outcome"] is not None
    assert out["drive_side_stop"].startswith("verified") and "0x00000800" in out["drive_side_stop"]


# -- the loop dies (kill -9): the drives stop by their own timeout ----------------------------------
_LOOP = """
import sys, time, can
from ddr_pursuit.bridge.can.bus import CanBus
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor
from udp_bus import UdpPairBus
port, peer, nodes, allow = int(sys.argv[1]), int(sys.argv[2]), (int(sys.argv[3]), int(sys.argv[4])), sys.argv[5] == "1"
bus = CanBus(UdpPairBus(port, peer), ODriveDrive.filters(nodes))
drive = ODriveDrive(bus, nodes, wheel_rate_max=2.0, allow_no_watchdog=allow)
sup = DriveSupervisor(drive, bus.stats)
due = time.monotonic_ns()
while True:
    now = time.monotonic_ns()
    if not sup.started:
        sup.start(now)
    sup.poll(now)
    sup.command(now, 1.0, 1.0)
    if drive.armed:
        print("armed", flush=True)
    due += 10_000_000
    time.sleep(max(0.0, (due - time.monotonic_ns()) * 1e-9))
"""


def _killed_loop(watchdog_s):
    """Start the loop in a subprocess against emulators here; SIGKILL it while the wheels turn.

    Returns (emulators, plant) 1 s after the kill.
    """
    from udp_bus import UdpPairBus, free_port

    from ddr_pursuit.bridge.can.bus import CanBus
    nodes = tuple(random.sample(range(2, 63), 2))
    port, loop_port = free_port(), free_port()
    dbus = CanBus(UdpPairBus(port, loop_port), ODriveEmulators.filters(nodes))  # unicast on 127.0.0.1 only
    em = ODriveEmulators(dbus, nodes, **({"watchdog_timeout_s": watchdog_s} if watchdog_s else {}))
    plant = DDRPlant(PlantConfig(b=0.25, r=0.1, wheel_rate_max=2.0))
    bench = DriveBench(em, plant)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join((root, os.path.join(root, "tests"))))
    proc = subprocess.Popen([sys.executable, "-c", _LOOP, str(loop_port), str(port), str(nodes[0]), str(nodes[1]),
                             "0" if watchdog_s else "1"], stdout=subprocess.PIPE, env=env, text=True)
    try:
        bench.start(period_s=0.005)
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not (plant.wheel_speeds[0] > 0.9 and plant.wheel_speeds[1] > 0.9):
            time.sleep(0.05)
        assert plant.wheel_speeds == pytest.approx((1.0, 1.0)), "the loop never drove the wheels"
        os.kill(proc.pid, signal.SIGKILL)       # no stop frame, no disarm: the process is just gone
        proc.wait(10)
        time.sleep(1.0)
        bench.stop()
        return em, plant
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        bench.close()
        dbus.shutdown()


@pytest.mark.timeout(90)
def test_kill_9_of_the_loop_the_emulated_drives_stop_by_their_watchdog():
    em, plant = _killed_loop(watchdog_s=0.2)
    assert plant.wheel_speeds == (0.0, 0.0)
    assert all(ax.state == p.AXIS_IDLE and ax.error & p.WATCHDOG_TIMER_EXPIRED for ax in em.axes)


@pytest.mark.timeout(90)
def test_kill_9_without_a_watchdog_the_wheels_keep_turning():
    """The control: what the watchdog probe refuses to arm (allowed explicitly here)."""
    em, plant = _killed_loop(watchdog_s=0.0)
    assert plant.wheel_speeds == pytest.approx((1.0, 1.0))
