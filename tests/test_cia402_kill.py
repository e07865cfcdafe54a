"""The loop dies (kill -9) and the emulated CiA 402 drives stop by their own timeout, in two variants.

The loop runs in a subprocess (``CiA402Drive.prepare()`` over SDO, then the supervisor at
100 Hz), the emulated drives and the plant here; the CAN bus between the two processes is
unicast UDP on 127.0.0.1 (``udp_bus.py``). After SIGKILL nothing more comes from the loop:
no stop frame, no disarm, no heartbeat.

* ``rpdo_deadline``: the shipped (stock) EDS; prepare writes the RPDO1 event timer, the drive
  faults with EMCY 0x8250 when the RPDOs stop;
* ``heartbeat_consumer``: a drive whose 0x1400 has no sub 5 (like Kollmorgen AKD); prepare
  writes 0x1016 to watch the bridge's heartbeat, which the loop produces; the drive faults
  with EMCY 0x8130 when the heartbeats stop.

Timeouts are 0.5 s (as the wall-clock SIL uses): a scheduling hiccup on the shared 2 cores
must not fault the drives before the kill.
"""
import os
import random
import signal
import subprocess
import sys
import time

import pytest
from test_cia402_setup import no_deadline_eds
from udp_bus import UdpPairBus, free_port

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can.bus import CanBus
from ddr_pursuit.sim.drives.bench import DriveBench
from ddr_pursuit.sim.drives.cia402_node import EMCY_HEARTBEAT, EMCY_RPDO_TIMEOUT, CiA402Emulators
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig

_LOOP = """
import sys, time
from ddr_pursuit.bridge.can.bus import CanBus
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor
from udp_bus import UdpPairBus
port, peer, nodes = int(sys.argv[1]), int(sys.argv[2]), (int(sys.argv[3]), int(sys.argv[4]))
bus = CanBus(UdpPairBus(port, peer), CiA402Drive.filters(nodes))
drive = CiA402Drive(bus, nodes, wheel_rate_max=2.0, rpdo_deadline_s=0.5, heartbeat_timeout_s=1.0,
                    feedback_timeout_s=0.5, arm_timeout_s=10.0)
drive.prepare()
print("prepared:", drive.drive_side_stop, flush=True)
sup = DriveSupervisor(drive, bus.stats)
due = time.monotonic_ns()
while True:
    now = time.monotonic_ns()
    if not sup.started:
        sup.start(now)
    sup.poll(now)
    sup.command(now, 1.0, 1.0)
    due += 10_000_000
    time.sleep(max(0.0, (due - time.monotonic_ns()) * 1e-9))
"""


def _killed_loop(eds):
    """Start the loop in a subprocess against emulators here; SIGKILL it while the wheels turn.

    Returns (emulators, plant, the loop's "prepared:" line) 1.5 s after the kill.
    """
    nodes = tuple(random.sample(range(2, 63), 2))
    port, loop_port = free_port(), free_port()
    dbus = CanBus(UdpPairBus(port, loop_port), CiA402Emulators.filters(nodes))  # unicast on 127.0.0.1 only
    em = CiA402Emulators(dbus, nodes, **({"eds": eds} if eds else {}))
    plant = DDRPlant(PlantConfig(b=0.25, r=0.1, wheel_rate_max=2.0))
    bench = DriveBench(em, plant)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join((root, os.path.join(root, "tests"))))
    proc = subprocess.Popen([sys.executable, "-c", _LOOP, str(loop_port), str(port), str(nodes[0]), str(nodes[1])],
                            stdout=subprocess.PIPE, env=env, text=True)
    try:
        bench.start(period_s=0.005)
        line = proc.stdout.readline()          # prepare() done (SDO answered by the emulators' thread)
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not (plant.wheel_speeds[0] > 0.9 and plant.wheel_speeds[1] > 0.9):
            time.sleep(0.05)
        assert plant.wheel_speeds == pytest.approx((1.0, 1.0), abs=2e-3), f"the loop never drove the wheels {line}"
        assert all(ax.state == c.OPERATION_ENABLED for ax in em.axes)
        os.kill(proc.pid, signal.SIGKILL)       # no stop frame, no disarm, no heartbeat: the process is just gone
        proc.wait(10)
        time.sleep(1.5)
        bench.stop()
        return em, plant, line
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        bench.close()
        dbus.shutdown()


@pytest.mark.timeout(90)
def test_kill_9_the_rpdo_deadline_stops_the_drives():
    em, plant, line = _killed_loop(None)
    assert "RPDO1 deadline 500 ms" in line and "heartbeat" not in line
    assert plant.wheel_speeds == (0.0, 0.0)
    assert all(ax.state == c.FAULT and ax.error_code == EMCY_RPDO_TIMEOUT for ax in em.axes)


@pytest.mark.timeout(90)
def test_kill_9_the_heartbeat_consumer_stops_the_drives(tmp_path):
    em, plant, line = _killed_loop(no_deadline_eds(tmp_path))
    assert "heartbeat consumer 0x1016 sub 1 watches node 127 for 500 ms" in line
    assert plant.wheel_speeds == (0.0, 0.0)
    assert all(ax.state == c.FAULT and ax.error_code == EMCY_HEARTBEAT for ax in em.axes)
    assert all(ax.rpdo_timeout_ns == 0 for ax in em.axes)      # it was the consumer, not a deadline
