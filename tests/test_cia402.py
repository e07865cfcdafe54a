"""CiA 402 profile velocity: drive-side state machine, master arming, RPDO timeout, faults, recovery.

The master (canopen RemoteNode + our PDO handling) and the emulated drives
(canopen LocalNode + state machine in callbacks) run on two canopen Networks
over one python-can virtual channel, on simulated time.
"""
import uuid

import pytest
from rigs import LockstepDrives

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.drive import DriveSetupError
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime.can import lockstep_wait
from ddr_pursuit.sim.drives.cia402_node import EMCY_COMM_ABORT, EMCY_RPDO_TIMEOUT, CiA402Emulators, next_state

S = c  # short alias for the states


@pytest.mark.parametrize("state, cw, new", [
    (S.SWITCH_ON_DISABLED, c.CW_SHUTDOWN, S.READY_TO_SWITCH_ON),            # 2
    (S.READY_TO_SWITCH_ON, c.CW_SWITCH_ON, S.SWITCHED_ON),                 # 3
    (S.SWITCHED_ON, c.CW_ENABLE_OPERATION, S.OPERATION_ENABLED),           # 4
    (S.OPERATION_ENABLED, c.CW_SWITCH_ON, S.SWITCHED_ON),                  # 5 disable operation
    (S.SWITCHED_ON, c.CW_SHUTDOWN, S.READY_TO_SWITCH_ON),                  # 6
    (S.READY_TO_SWITCH_ON, c.CW_DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),    # 7
    (S.OPERATION_ENABLED, c.CW_SHUTDOWN, S.READY_TO_SWITCH_ON),            # 8
    (S.OPERATION_ENABLED, c.CW_DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),     # 9
    (S.SWITCHED_ON, c.CW_DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),           # 10
    (S.OPERATION_ENABLED, c.CW_QUICK_STOP, S.QUICK_STOP_ACTIVE),           # 11
    (S.QUICK_STOP_ACTIVE, c.CW_DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),     # 12
    (S.QUICK_STOP_ACTIVE, c.CW_ENABLE_OPERATION, S.QUICK_STOP_ACTIVE),
    (S.SWITCH_ON_DISABLED, c.CW_ENABLE_OPERATION, S.SWITCH_ON_DISABLED),   # no skipping ahead
    (S.FAULT, c.CW_ENABLE_OPERATION, S.FAULT),
])
def test_drive_side_transitions(state, cw, new):
    assert next_state(state, cw, 0) == new


def test_fault_reset_needs_a_rising_edge_of_bit_7():
    assert next_state(S.FAULT, c.CW_FAULT_RESET, 0x00) == S.SWITCH_ON_DISABLED   # 15
    assert next_state(S.FAULT, c.CW_FAULT_RESET, 0x80) == S.FAULT


@pytest.mark.parametrize("sw, state", [
    (0x0000, S.NOT_READY), (0x0040, S.SWITCH_ON_DISABLED), (0x0221, S.READY_TO_SWITCH_ON),
    (0x0233, S.SWITCHED_ON), (0x0237, S.OPERATION_ENABLED), (0x0217, S.QUICK_STOP_ACTIVE),
    (0x0208, S.FAULT), (0x021F, S.FAULT_REACTION_ACTIVE), (0x0060, S.SWITCH_ON_DISABLED),
])
def test_statusword_decoding(sw, state):
    assert c.state_of(sw) == state


class Rig(LockstepDrives):
    """The CiA 402 profile against emulated stock drives (its frames arrive in canopen's thread)."""

    def __init__(self, nodes=(1, 2), emulate=True, **kw):
        super().__init__(CiA402Drive, CiA402Emulators if emulate else None, nodes, poll_while_waiting=False, **kw)

    def run(self, seconds, **kw):
        for _ in range(int(round(seconds * 1e9 / self.dt_ns))):
            self.tick(**kw)


@pytest.fixture
def rig():
    r = Rig()
    r.drive.prepare()
    yield r
    r.close()


def test_prepare_configures_the_drives_by_sdo_and_starts_them(rig):
    for ax in rig.em.axes:
        assert ax.mode == c.MODE_PROFILE_VELOCITY and ax.hb_period_ms == 100
        # NMT START is unconfirmed in CANopen: it lands when the drive's receive thread gets to it
        assert lockstep_wait(lambda ax=ax: ax.node.nmt.state == "OPERATIONAL", lambda: None, 5.0)
    # the emulator serves its live state to SDO reads
    assert rig.drive.remote[1].sdo[0x6041].raw & 0x4F == 0x40


def test_arms_to_operation_enabled_and_wheels_follow(rig):
    rig.run(0.3, left=1.0, right=-0.5)
    assert rig.drive.armed and rig.sup.reason is None
    assert all(ax.state == S.OPERATION_ENABLED for ax in rig.em.axes)
    assert rig.plant.wheel_speeds == pytest.approx((1.0, -0.5), abs=2e-3)  # 1 inc/s = 1.5e-3 rad/s
    rig.drive.poll(rig.now)  # take in the frames of the last bench step
    assert rig.drive.feedback.vel[0] == pytest.approx(1.0, abs=2e-3)
    assert rig.drive.feedback.pos[1] == pytest.approx(rig.plant.wheel_angles[1], abs=3e-3)


def test_rpdo_timeout_faults_the_drive_and_halts(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.run(0.4, send=False)
    assert all(ax.state == S.FAULT and ax.error_code == EMCY_RPDO_TIMEOUT for ax in rig.em.axes)
    assert rig.plant.wheel_speeds == (0.0, 0.0)
    assert rig.sup.halted and "in FAULT (EMCY 0x8250)" in rig.sup.reason


def test_fault_then_fault_reset_recovers(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.em.axes[1].inject_fault(0x7300)
    rig.run(0.1, left=1.0, right=1.0)
    assert rig.sup.halted and rig.sup.reason == "node 2 in FAULT (EMCY 0x7300)"
    assert rig.plant.wheel_speeds[1] == 0.0
    rig.sup.recover(rig.now)
    rig.run(0.3, left=0.5, right=0.5)
    assert rig.drive.armed and not rig.sup.halted
    assert rig.em.axes[1].state == S.OPERATION_ENABLED and rig.em.axes[1].error_code == 0
    assert rig.plant.wheel_speeds == pytest.approx((0.5, 0.5), abs=2e-3)


def test_heartbeat_loss_halts(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.publish = False
    rig.run(0.6, left=1.0, right=1.0)
    assert rig.sup.halted and "missing" in rig.sup.reason


def test_nmt_stop_halts(rig):
    rig.run(0.3, left=1.0, right=1.0)
    rig.drive.remote[2].nmt.state = "STOPPED"
    rig.run(0.3, left=1.0, right=1.0)
    assert rig.sup.halted and "node 2" in rig.sup.reason
    assert rig.em.axes[1].state == S.FAULT and rig.em.axes[1].error_code == EMCY_COMM_ABORT
    assert rig.plant.wheel_speeds[1] == 0.0


def test_prepare_without_drives_raises_setup_error():
    r = Rig(emulate=False, sdo_timeout_s=0.05)
    try:
        with pytest.raises(DriveSetupError, match="node 1: 0x6502 supported drive modes: .*No SDO response"):
            r.drive.prepare()
    finally:
        r.close()


def test_an_arming_timeout_with_no_heartbeat_at_all_says_what_to_check():
    r = Rig(emulate=False, arm_timeout_s=0.3)
    try:
        r.run(0.4)
        assert r.sup.halted and r.sup.reason.startswith("arming timed out after 0.3 s: no heartbeat from nodes 1, 2 on "
                                                        f"{r.bus.spec}: is the drive powered")
    finally:
        r.close()


def test_bad_node_ids_are_refused():
    bus = open_bus(f"virtual:cia402-{uuid.uuid4().hex[:8]}")
    try:
        for nodes in ((0, 1), (1, 1), (1, 128)):
            with pytest.raises(ParameterError):
                CiA402Drive(bus, nodes)
    finally:
        bus.shutdown()
