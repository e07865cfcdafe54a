"""The ODrive emulator's own view of the wire, written from ODrive's definitions, not from the bridge.

The bridge (:mod:`ddr_pursuit.bridge.can.odrive_protocol`) packs and parses CAN Simple frames with its own
``struct`` layouts; if the emulator used those, the CAN SIL would check the bridge against itself. So the
emulator has its own table, taken from what ODrive publishes, and encodes and decodes every frame with
cantools (an independent DBC codec):

* numbers (axis states, control and input modes, error bits): ODrive's own Python package ``odrive``
  0.6.11, ``odrive/enums.py`` (``AxisState``, ``ControlMode``, ``InputMode``, the 0.6 ``ODriveError``
  and the legacy 0.5.x ``AxisError``); ``tests/test_emulator_wire.py`` checks every value below against
  that package (the dev extra), so the simulator itself does not need ODrive's package installed;
* message ids, lengths and signal layouts: ODrive's DBC ``tools/odrive-cansimple.dbc`` (firmware 0.5.6,
  ODrive repository, commit 2b5a3e5) and, for what 0.6 added or changed (Get_Version 0x00, Estop 0x02,
  the heartbeat's Procedure_Result byte, Clear_Errors' Identify byte), ODrive's 0.6 CAN protocol page.
  The 0.5.6 DBC labels Set_Input_Vel's units the wrong way round (Input_Vel "rev", the torque "rev/s");
  the units here are the firmware's: [rev/s] and [Nm]. Floats are IEEE-754 binary32, little endian.

Arbitration id = node id << 5 | command id (11 bit, node 0..63), as ODrive's protocol page states.
"""
from __future__ import annotations

from cantools.database.can import Message, Signal
from cantools.database.conversion import BaseConversion

__all__ = ["AXIS_IDLE", "AXIS_CLOSED_LOOP_CONTROL", "VELOCITY_CONTROL", "INPUT_PASSTHROUGH",
           "ODRIVE_ERROR_WATCHDOG_TIMER_EXPIRED", "ODRIVE_ERROR_ESTOP_REQUESTED", "AXIS_ERROR_WATCHDOG_TIMER_EXPIRED",
           "AXIS_ERROR_ESTOP_REQUESTED", "CMD", "NODE_MAX", "frame_id", "node_of", "command_of", "message", "decode", "min_length"]

# -- odrive.enums (0.6.11) ---------------------------------------------------------------------------------
AXIS_IDLE = 1                                 # AxisState.IDLE
AXIS_CLOSED_LOOP_CONTROL = 8                  # AxisState.CLOSED_LOOP_CONTROL
VELOCITY_CONTROL = 2                          # ControlMode.VELOCITY_CONTROL
INPUT_PASSTHROUGH = 1                         # InputMode.PASSTHROUGH
ODRIVE_ERROR_WATCHDOG_TIMER_EXPIRED = 0x01000000  # ODriveError (0.6)
ODRIVE_ERROR_ESTOP_REQUESTED = 0x02000000     # ODriveError (0.6)
AXIS_ERROR_WATCHDOG_TIMER_EXPIRED = 0x00000800  # AxisError (0.5.x, legacy)
AXIS_ERROR_ESTOP_REQUESTED = 0x00004000       # AxisError (0.5.x, legacy)

# -- ODrive's DBC (0.5.6) and 0.6 CAN protocol page ---------------------------------------------------------
#: command name -> command id (the low 5 bits of the arbitration id)
CMD = {"Get_Version": 0x00, "Heartbeat": 0x01, "Estop": 0x02, "Set_Axis_State": 0x07,
       "Get_Encoder_Estimates": 0x09, "Set_Controller_Mode": 0x0B, "Set_Input_Vel": 0x0D, "Clear_Errors": 0x18}
NODE_MAX = 63

_F32 = BaseConversion.factory(is_float=True)


def _u(name: str, start: int, length: int) -> Signal:
    return Signal(name, start, length)


def _f(name: str, start: int, unit: str) -> Signal:
    return Signal(name, start, 32, conversion=_F32, unit=unit)


def _messages(legacy: bool) -> dict[int, Message]:
    """The messages the emulated axis speaks, by command id (``legacy``: firmware 0.5.x)."""
    version = [_u(n, 8 * i, 8) for i, n in enumerate((
        "Protocol_Version", "Hw_Version_Major", "Hw_Version_Minor", "Hw_Version_Variant",
        "Fw_Version_Major", "Fw_Version_Minor", "Fw_Version_Revision", "Fw_Version_Unreleased"))]
    heartbeat = [_u("Axis_Error", 0, 32), _u("Axis_State", 32, 8)]
    # 0.5.6: error flag bits 40 / 48 / 56 and Trajectory_Done at 63; 0.6: Procedure_Result byte, done bit 48
    heartbeat += ([_u("Motor_Error_Flag", 40, 1), _u("Encoder_Error_Flag", 48, 1), _u("Controller_Error_Flag", 56, 1),
                   _u("Trajectory_Done_Flag", 63, 1)] if legacy
                  else [_u("Procedure_Result", 40, 8), _u("Trajectory_Done_Flag", 48, 1)])
    table = [
        ("Heartbeat", 8, heartbeat),
        ("Estop", 0, []),
        ("Set_Axis_State", 8, [_u("Axis_Requested_State", 0, 32)]),
        ("Get_Encoder_Estimates", 8, [_f("Pos_Estimate", 0, "rev"), _f("Vel_Estimate", 32, "rev/s")]),
        ("Set_Controller_Mode", 8, [_u("Control_Mode", 0, 32), _u("Input_Mode", 32, 32)]),
        ("Set_Input_Vel", 8, [_f("Input_Vel", 0, "rev/s"), _f("Input_Torque_FF", 32, "Nm")]),
        # 0.5.6: no payload; 0.6: one Identify byte
        ("Clear_Errors", 0 if legacy else 1, [] if legacy else [_u("Identify", 0, 8)]),
    ]
    if not legacy:  # 0.5.x has no Get_Version: id 0x00 is its CANopen NMT slot
        table.insert(0, ("Get_Version", 8, version))
    return {CMD[name]: Message(CMD[name], name, length, signals, strict=True) for name, length, signals in table}


_TABLES = {False: _messages(False), True: _messages(True)}
#: bytes the firmware reads of a command, where fewer than its DLC suffice (Set_Axis_State: bits 0..31)
_READS = {CMD["Set_Axis_State"]: 4}


def frame_id(node: int, cmd: int) -> int:
    """11-bit arbitration id of command ``cmd`` for ``node`` [-]."""
    return (node << 5) | cmd


def node_of(arbitration_id: int) -> int:
    """The node id an 11-bit arbitration id addresses [-]."""
    return arbitration_id >> 5


def command_of(arbitration_id: int) -> int:
    """The command id of an 11-bit arbitration id [-]."""
    return arbitration_id & 0x1F


def message(cmd: int, legacy: bool) -> Message:
    """The cantools message of command ``cmd`` (KeyError: one this firmware line does not speak)."""
    return _TABLES[legacy][cmd]


def decode(cmd: int, legacy: bool, data: bytes) -> dict[str, float]:
    """The signals of a command's payload, by name (a payload shorter than the DLC: the signals it holds)."""
    out = message(cmd, legacy).decode(data, decode_choices=False, allow_truncated=True)
    return {k: v for k, v in out.items() if isinstance(v, (int, float))} if isinstance(out, dict) else {}


def min_length(cmd: int, legacy: bool) -> int | None:
    """How many payload bytes the firmware needs to act on ``cmd`` [byte] (None: not spoken)."""
    m = _TABLES[legacy].get(cmd)
    return None if m is None else _READS.get(cmd, m.length)
