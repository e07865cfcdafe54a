"""The drive emulators speak from vendors' definitions, not the bridge's: the CAN SIL is an independent check.

* the ODrive emulator's numbers (:mod:`ddr_pursuit.sim.drives.odrive_wire`) against ODrive's own
  ``odrive.enums`` (the dev extra), its frames against byte vectors quoted from ODrive's documentation
  and examples, encoded and decoded by cantools;
* the CiA 402 emulator's state machine (:mod:`ddr_pursuit.sim.drives.cia402_states`) against python
  canopen's ``State402``;
* neither emulator module imports the bridge's protocol modules.
"""
import ast
import math
from pathlib import Path

import odrive.enums as enums  # ODrive's package: imports without a device
import pytest
from canopen.profiles.p402 import OperationMode, State402

from ddr_pursuit.sim.drives import cia402_states as st
from ddr_pursuit.sim.drives import odrive_wire as w
from ddr_pursuit.sim.drives.odrive_node import ODriveAxisEmulator

DRIVES = Path(__file__).resolve().parents[1] / "ddr_pursuit" / "sim" / "drives"
BRIDGE_PROTOCOLS = {"ddr_pursuit.bridge.can.odrive_protocol", "ddr_pursuit.bridge.can.cia402_protocol",
                    "ddr_pursuit.bridge.can.odrive_dbc", "ddr_pursuit.bridge.can.odrive",
                    "ddr_pursuit.bridge.can.odrive05", "ddr_pursuit.bridge.can.cia402"}


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


@pytest.mark.parametrize("name", ["odrive_node.py", "odrive_wire.py", "cia402_node.py", "cia402_states.py"])
def test_the_emulators_import_none_of_the_bridges_protocol_modules(name):
    assert not _imports(DRIVES / name) & BRIDGE_PROTOCOLS


def test_odrive_numbers_are_odrives():
    assert w.AXIS_IDLE == enums.AxisState.IDLE
    assert w.AXIS_CLOSED_LOOP_CONTROL == enums.AxisState.CLOSED_LOOP_CONTROL
    assert w.VELOCITY_CONTROL == enums.ControlMode.VELOCITY_CONTROL
    assert w.INPUT_PASSTHROUGH == enums.InputMode.PASSTHROUGH
    assert w.ODRIVE_ERROR_WATCHDOG_TIMER_EXPIRED == enums.ODriveError.WATCHDOG_TIMER_EXPIRED
    assert w.ODRIVE_ERROR_ESTOP_REQUESTED == enums.ODriveError.ESTOP_REQUESTED
    assert w.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED == enums.AxisError.WATCHDOG_TIMER_EXPIRED
    assert w.AXIS_ERROR_ESTOP_REQUESTED == enums.AxisError.ESTOP_REQUESTED


def test_odrive_arbitration_id_example_from_the_can_protocol_doc():
    # ODrive docs/can-protocol.rst (fw-v0.5.6): "an Axis ID of 0x01 with a command of 0x0C ... 0x2C"
    assert w.frame_id(0x01, 0x0C) == 0x2C and w.node_of(0x2C) == 1 and w.command_of(0x2C) == 0x0C


@pytest.mark.parametrize("legacy", [False, True], ids=["0.6", "0.5"])
def test_odrive_frames_decode_as_odrives_examples_build_them(legacy):
    """ODriveResources examples/can_simple.py: struct.pack('<ff', 1.0, 0.0), struct.pack('<I', 8), ..."""
    vel = w.message(w.CMD["Set_Input_Vel"], legacy).decode(bytes.fromhex("0000803f00000000"))
    assert vel == {"Input_Vel": 1.0, "Input_Torque_FF": 0.0}
    state = w.message(w.CMD["Set_Axis_State"], legacy).decode(bytes.fromhex("08000000"), allow_truncated=True)
    assert state == {"Axis_Requested_State": 8} and w.min_length(w.CMD["Set_Axis_State"], legacy) == 4
    mode = w.message(w.CMD["Set_Controller_Mode"], legacy).decode(bytes.fromhex("0200000001000000"))
    assert mode == {"Control_Mode": 2, "Input_Mode": 1}
    assert w.min_length(w.CMD["Estop"], legacy) == 0
    # Clear_Errors: no payload in 0.5.6's DBC, one Identify byte in 0.6; Get_Version only in 0.6
    assert w.min_length(w.CMD["Clear_Errors"], legacy) == (0 if legacy else 1)
    assert (w.min_length(w.CMD["Get_Version"], legacy) is None) is legacy


def test_odrive_emulator_replies_and_reports_in_odrives_layouts():
    import can
    ax = ODriveAxisEmulator(1, firmware=(0, 6, 11))
    reply = ax.handle(can.Message(arbitration_id=w.frame_id(1, 0x00), data=b"", is_extended_id=False), 0)
    assert reply is not None and bytes(reply.data)[4:7] == bytes([0, 6, 11])  # fw major/minor/revision
    ax.handle(can.Message(arbitration_id=w.frame_id(1, 0x07), data=bytes.fromhex("0800000000000000"),
                          is_extended_id=False), 0)
    ax.handle(can.Message(arbitration_id=w.frame_id(1, 0x0D), data=bytes.fromhex("0000803f00000000"),
                          is_extended_id=False), 0)
    assert ax.state == enums.AxisState.CLOSED_LOOP_CONTROL and ax.velocity_command == 1.0
    hb, enc = ax.due_frames(0, 2.5, -0.5)
    assert bytes(hb.data) == bytes.fromhex("0000000008000000")  # Axis_Error 0, Axis_State 8 (byte 4)
    assert bytes(enc.data) == bytes.fromhex("00002040000000bf")  # Pos 2.5 rev, Vel -0.5 rev/s (binary32)
    nan_enc = ODriveAxisEmulator(2).due_frames(0, math.nan, 0.0)[1]
    assert math.isnan(w.message(0x09, False).decode(bytes(nan_enc.data))["Pos_Estimate"])


def test_cia402_states_and_statuswords_are_canopens():
    assert set(st.STATES) == set(State402.SW_MASK)
    for i, name in enumerate(st.STATES):
        mask, value = State402.SW_MASK[name]
        assert st.STATUSWORD[i] & mask == value, name
    assert st.PROFILED_VELOCITY == OperationMode.PROFILED_VELOCITY == 3


def test_cia402_transitions_follow_canopens_table():
    automatic = {("START", "NOT READY TO SWITCH ON"), ("FAULT REACTION ACTIVE", "FAULT"),
                 ("NOT READY TO SWITCH ON", "SWITCH ON DISABLED")}
    optional = {("QUICK STOP ACTIVE", "OPERATION ENABLED")}  # transition 16: quick stop codes 5..8 only
    index = {name: i for i, name in enumerate(st.STATES)}
    checked = 0
    for (src, dst), cw in State402.TRANSITIONTABLE.items():
        if (src, dst) in automatic | optional:
            continue
        assert st.next_state(index[src], cw, 0) == index[dst], (src, dst, hex(cw))
        checked += 1
    assert checked == 12
