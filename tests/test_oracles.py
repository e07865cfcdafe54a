"""The CAN constants and frames checked against code and documents nobody here wrote.

* ``odrive.enums`` from ODrive's own PyPI package (0.6.11): axis states, control and input
  modes, the 0.6 ODriveError and the legacy (0.5.x) AxisError watchdog bits;
* python canopen's ``State402`` (canopen/profiles/p402.py): controlwords, statusword masks
  and its transition table, against the bridge's constants and the emulator's state machine;
* byte vectors quoted from ODrive's documentation and example code, each with its source.
"""
import struct

import odrive.enums as enums  # the dev extra's oracle; imports without a device or libusb
from canopen.profiles import p402

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.odrive05 import ODrive05Drive
from ddr_pursuit.sim.drives.cia402_node import next_state


# -- odrive.enums -----------------------------------------------------------------------------------------
def test_odrive_axis_states_control_and_input_modes():
    assert p.AXIS_IDLE == enums.AxisState.IDLE
    assert p.AXIS_CLOSED_LOOP == enums.AxisState.CLOSED_LOOP_CONTROL
    assert p.CONTROL_VELOCITY == enums.ControlMode.VELOCITY_CONTROL
    assert p.INPUT_PASSTHROUGH == enums.InputMode.PASSTHROUGH
    assert p.INPUT_VEL_RAMP == enums.InputMode.VEL_RAMP


def test_odrive_error_bits_per_firmware_line():
    assert p.WATCHDOG_TIMER_EXPIRED == enums.ODriveError.WATCHDOG_TIMER_EXPIRED      # 0.6 (0x01000000)
    assert p.ESTOP_REQUESTED == enums.ODriveError.ESTOP_REQUESTED
    assert p.WATCHDOG_TIMER_EXPIRED_05 == enums.AxisError.WATCHDOG_TIMER_EXPIRED      # 0.5.x legacy (0x800)
    assert ODriveDrive.watchdog_error == enums.ODriveError.WATCHDOG_TIMER_EXPIRED
    assert ODrive05Drive.watchdog_error == enums.AxisError.WATCHDOG_TIMER_EXPIRED


# -- vendor byte vectors ------------------------------------------------------------------------------------
def test_odrive_arbitration_id_example_from_the_can_protocol_doc():
    # ODrive docs/can-protocol.rst (fw-v0.5.6): "an Axis ID of 0x01 with a command of 0x0C ... 0x2C"
    assert p.arb_id(0x01, 0x0C) == 0x2C


def test_odrive_frames_as_odrives_examples_build_them():
    """ODriveResources examples/can_simple.py and can_simple_utils.py (struct.pack lines quoted)."""
    # Set_Input_Vel: struct.pack('<ff', 1.0, 0.0)
    assert p.FLOAT2_FMT.pack(1.0, 0.0) == bytes.fromhex("0000803f00000000")
    # Set_Axis_State(CLOSED_LOOP): struct.pack('<I', 8) = 08 00 00 00; the DBCs (0.5.6 tools/odrive-cansimple.dbc
    # "BO_ 7 Axis0_Set_Axis_State: 8 Master", 0.6 can_simple_messages.hpp msg_length 8) make it 8 bytes
    frame = bytearray(p.DLC[p.SET_AXIS_STATE])
    frame[:4] = struct.pack("<I", 8)
    assert bytes(frame) == bytes.fromhex("0800000000000000") and p.DLC[p.SET_AXIS_STATE] == 8
    # Clear_Errors: data=[0] (identify off); Get_Version: data=b'' (DLC 0) to node << 5 | 0x00
    assert p.DLC[p.CLEAR_ERRORS] == 1 and p.GET_VERSION == 0x00 and p.DLC[p.ESTOP] == 0
    # Get_Version reply: struct.unpack('<BBBBBBBB'): fw major/minor/revision at bytes 4..6
    assert p.decode_version(bytes([2, 3, 6, 56, 0, 6, 11, 0])) == (0, 6, 11)


def test_odrive_frames_the_profile_sends_match_the_vectors():
    import can

    from ddr_pursuit.bridge.can.bus import CanBus
    sent = []

    class Cap(can.BusABC):
        def __init__(self):
            self.channel_info = "cap"
            super().__init__(channel="cap")

        def send(self, msg, timeout=None):
            sent.append((msg.arbitration_id, bytes(msg.data)))

        def _recv_internal(self, timeout):
            return None, False
    d = ODriveDrive(CanBus(Cap()), (1, 2), wheel_rate_max=100.0)
    d.arm(0)
    assert (p.arb_id(1, p.GET_VERSION), b"") in sent                      # DLC 0, as ODrive's example
    d._enter(3, 0)                                                        # the closed-loop phase
    assert (p.arb_id(1, p.SET_AXIS_STATE), bytes.fromhex("0800000000000000")) in sent
    assert (p.arb_id(1, p.CLEAR_ERRORS), b"\x00") in sent
    assert (p.arb_id(1, p.SET_CONTROLLER_MODE), bytes.fromhex("0200000001000000")) in sent  # VELOCITY, PASSTHROUGH
    sent.clear()
    d.send_wheel_rates(2 * 3.141592653589793, 0.0)                       # 1 rev/s
    assert sent[0] == (p.arb_id(1, p.SET_INPUT_VEL), bytes.fromhex("0000803f00000000"))


# -- canopen's CiA 402 state machine -------------------------------------------------------------------------
def test_cia402_controlwords_are_canopens():
    s = p402.State402
    assert c.CW_SHUTDOWN == s.CW_SHUTDOWN and c.CW_SWITCH_ON == s.CW_SWITCH_ON
    assert c.CW_ENABLE_OPERATION == s.CW_OPERATION_ENABLED and c.CW_DISABLE_VOLTAGE == s.CW_DISABLE_VOLTAGE
    assert c.CW_QUICK_STOP == s.CW_QUICK_STOP and c.CW_FAULT_RESET == s.CW_SWITCH_ON_DISABLED


def test_cia402_statusword_decoding_agrees_with_canopens_masks():
    names = {name: i for i, name in enumerate(c.STATE_NAMES)}
    for name, (mask, value) in p402.State402.SW_MASK.items():
        assert c.state_of(value) == names[name], name
        assert c.state_of(value | (~mask & 0xFFFF & 0xFF90)) == names[name], name  # don't-care bits ignored


def test_the_emulators_transitions_follow_canopens_table():
    names = {name: i for i, name in enumerate(c.STATE_NAMES)}
    automatic = {("START", "NOT READY TO SWITCH ON"), ("FAULT REACTION ACTIVE", "FAULT"),
                 ("NOT READY TO SWITCH ON", "SWITCH ON DISABLED")}
    optional = {("QUICK STOP ACTIVE", "OPERATION ENABLED")}  # transition 16: only with quick stop codes 5..8
    checked = 0
    for (src, dst), cw in p402.State402.TRANSITIONTABLE.items():
        if (src, dst) in automatic | optional:
            continue
        assert next_state(names[src], cw, 0) == names[dst], (src, dst, hex(cw))
        checked += 1
    assert checked == 12
