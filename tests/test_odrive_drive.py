"""ODrive profile against the ODrive emulator over python-can virtual, on simulated time.

Arm, run, watchdog expiry, axis fault, heartbeat loss, estop, recovery.
"""
import math

import pytest
from rigs import LockstepDrives

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.sim.drives.odrive_node import ODriveEmulators


class Rig(LockstepDrives):
    """The ODrive profile against emulated axes set up as the bring-up asks (watchdog 0.2 s)."""

    def __init__(self, nodes=(0, 1), with_drives=True, **drive_kw):
        super().__init__(ODriveDrive, ODriveEmulators if with_drives else None, nodes,
                         em_kw={"watchdog_timeout_s": 0.2}, **drive_kw)

    def arm(self, limit_s=2.0):
        """Tick (zero commands) through the checked arming: version, watchdog probe, closed loop."""
        for _ in range(int(limit_s * 1e9 / self.dt_ns)):
            self.tick()
            if self.drive.armed or self.sup.halted:
                return

    def run(self, seconds, **kw):
        if not self.sup.started:
            self.arm()
        for _ in range(int(round(seconds * 1e9 / self.dt_ns))):
            self.tick(**kw)


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_arms_to_closed_loop_and_wheels_follow(rig):
    rig.run(0.3, left=1.0, right=-0.5)
    assert rig.drive.armed and rig.sup.reason is None
    assert all(ax.state == p.AXIS_CLOSED_LOOP and ax.control_mode == p.CONTROL_VELOCITY for ax in rig.em.axes)
    assert rig.plant.wheel_speeds == pytest.approx((1.0, -0.5), rel=1e-6)
    # feedback turned into wheel angles [rad] matching the plant's encoders
    assert rig.drive.feedback.pos[0] == pytest.approx(rig.plant.encoder_angles[0], abs=0.02)
    assert rig.drive.feedback.vel[1] == pytest.approx(-0.5, rel=1e-5)


def test_zero_is_sent_while_arming(rig):
    rig.tick(left=1.0, right=1.0)  # arming: version, watchdog probe, closed loop
    assert rig.sup.zero_commands == 1 and rig.sup.commands_sent == 0
    assert all(ax.input_vel == 0.0 for ax in rig.em.axes)
    while not rig.drive.armed:
        rig.tick(left=1.0, right=1.0)
        assert rig.now < 2e9 and all(ax.input_vel == 0.0 for ax in rig.em.axes)
    rig.tick(left=1.0, right=1.0)
    assert rig.sup.commands_sent == 1


def test_watchdog_expiry_stops_the_wheel_and_halts(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.run(0.35, send=False)  # the loop stops feeding the watchdog (0.2 s)
    assert all(ax.error & p.WATCHDOG_TIMER_EXPIRED and ax.state == p.AXIS_IDLE for ax in rig.em.axes)
    assert rig.plant.wheel_speeds == (0.0, 0.0)
    assert rig.sup.halted and "axis error 0x01000000" in rig.sup.reason


def test_axis_fault_halts_then_recovery_rearms(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.em.axes[1].inject_error(0x40)
    rig.run(0.2, left=1.0, right=1.0)
    assert rig.sup.halted and "node 1" in rig.sup.reason
    assert rig.plant.wheel_speeds == (0.0, 0.0)
    sent_before = rig.sup.commands_sent
    rig.run(0.2, left=1.0, right=1.0)
    assert rig.sup.commands_sent == sent_before  # halted: zeros only
    rig.sup.recover(rig.now)
    rig.run(0.4, left=0.7, right=0.7)
    assert rig.drive.armed and not rig.sup.halted
    assert rig.plant.wheel_speeds == pytest.approx((0.7, 0.7))


def test_heartbeat_loss_halts(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.publish = False
    rig.run(0.6, left=1.0, right=1.0)
    assert rig.sup.halted
    assert "heartbeat missing" in rig.sup.reason or "encoder estimates missing" in rig.sup.reason


def test_estop_latches_until_clear_errors(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.drive.estop()
    rig.run(0.2, left=1.0, right=1.0)
    assert all(ax.error & p.ESTOP_REQUESTED for ax in rig.em.axes)
    assert rig.sup.halted and rig.sup.reason == "estop sent by the host"
    assert rig.plant.wheel_speeds == (0.0, 0.0)
    rig.sup.recover(rig.now)
    rig.run(0.3, left=1.0, right=1.0)
    assert rig.drive.armed and rig.plant.wheel_speeds == pytest.approx((1.0, 1.0))


def test_arming_times_out_without_drives():
    rig = Rig(with_drives=False, arm_timeout_s=0.5)
    try:
        rig.run(0.6, left=1.0, right=1.0)
        assert rig.sup.halted and "arming timed out" in rig.sup.reason
    finally:
        rig.close()


def test_an_arming_timeout_with_no_heartbeat_at_all_says_what_to_check():
    rig = Rig(with_drives=False, arm_timeout_s=0.5)
    try:
        rig.run(0.6)
        assert rig.sup.reason == (f"arming timed out after 0.5 s: no heartbeat from nodes 0, 1 on {rig.bus.spec}: "
                                  "is the drive powered, the node id right, the bitrate right?")
        assert str(rig.bus.spec).startswith("virtual:rig-")
    finally:
        rig.close()


def test_mirrored_right_motor():
    rig = Rig(directions=(1.0, -1.0))
    rig.em.directions = (1.0, -1.0)
    try:
        rig.run(0.3, left=0.5, right=0.5)
        assert rig.em.axes[1].input_vel == pytest.approx(-0.5 / (2 * math.pi), rel=1e-6)
        assert rig.plant.wheel_speeds == pytest.approx((0.5, 0.5), rel=1e-6)
        assert rig.drive.feedback.vel[1] == pytest.approx(0.5, rel=1e-5)
    finally:
        rig.close()
