"""CANopen CiA 402 (profile velocity) constants, PDO layouts and non-raising decoders.

COB-IDs (CiA 301 predefined connection set, node ``n`` in 1..127): NMT 0x000,
EMCY 0x080+n, TPDO1 0x180+n, RPDO1 0x200+n, TPDO2 0x280+n, SDO 0x580+n / 0x600+n,
heartbeat 0x700+n. PDO layouts the bridge writes and reads back at configure time
(:mod:`.cia402_setup`; a stock device maps RPDO1 = controlword only):

* RPDO1: Controlword 0x6040 U16, Target velocity 0x60FF INT32 (6 bytes)
* TPDO1: Statusword 0x6041 U16, Velocity actual 0x606C INT32 (6 bytes)
* TPDO2: Position actual 0x6064 INT32, Modes of operation display 0x6061 INT8 (5 bytes)

Units: position [inc], velocity [inc/s] with ``counts_per_rev`` increments per
wheel revolution (4096 by default).
"""
from __future__ import annotations

import struct
from pathlib import Path

__all__ = [
    "EDS_PATH", "CW_SHUTDOWN", "CW_SWITCH_ON", "CW_ENABLE_OPERATION", "CW_DISABLE_VOLTAGE", "CW_QUICK_STOP",
    "CW_FAULT_RESET", "MODE_PROFILE_VELOCITY", "NMT_OPERATIONAL", "NMT_PRE_OPERATIONAL", "NMT_STOPPED",
    "STATE_NAMES", "state_of", "RPDO1", "TPDO1", "TPDO2", "decode_tpdo1", "decode_tpdo2", "decode_heartbeat",
    "decode_emcy", "MAX_NODE",
    "NOT_READY", "SWITCH_ON_DISABLED", "READY_TO_SWITCH_ON", "SWITCHED_ON", "OPERATION_ENABLED",
    "QUICK_STOP_ACTIVE", "FAULT_REACTION_ACTIVE", "FAULT",
]

EDS_PATH = Path(__file__).with_name("cia402_drive.eds")
MAX_NODE = 127

CW_DISABLE_VOLTAGE, CW_QUICK_STOP, CW_SHUTDOWN, CW_SWITCH_ON = 0x00, 0x02, 0x06, 0x07
CW_ENABLE_OPERATION, CW_FAULT_RESET = 0x0F, 0x80
MODE_PROFILE_VELOCITY = 3
NMT_STOPPED, NMT_OPERATIONAL, NMT_PRE_OPERATIONAL = 0x04, 0x05, 0x7F

(NOT_READY, SWITCH_ON_DISABLED, READY_TO_SWITCH_ON, SWITCHED_ON, OPERATION_ENABLED,
 QUICK_STOP_ACTIVE, FAULT_REACTION_ACTIVE, FAULT) = range(8)
STATE_NAMES = ("NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON",
               "OPERATION ENABLED", "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT")
#: (mask, value, state) in the order they must be tested (CiA 402 statusword table)
_SW_TABLE = ((0x4F, 0x00, NOT_READY), (0x4F, 0x40, SWITCH_ON_DISABLED), (0x6F, 0x21, READY_TO_SWITCH_ON),
             (0x6F, 0x23, SWITCHED_ON), (0x6F, 0x27, OPERATION_ENABLED), (0x6F, 0x07, QUICK_STOP_ACTIVE),
             (0x4F, 0x0F, FAULT_REACTION_ACTIVE), (0x4F, 0x08, FAULT))

RPDO1 = struct.Struct("<Hi")
TPDO1 = struct.Struct("<Hi")
TPDO2 = struct.Struct("<ib")
_EMCY = struct.Struct("<HB")


def state_of(statusword: int) -> int:
    """CiA 402 state of a statusword (NOT_READY for a pattern that matches none)."""
    for mask, value, state in _SW_TABLE:
        if statusword & mask == value:
            return state
    return NOT_READY


def decode_tpdo1(data) -> tuple[int, int] | None:
    """(statusword, velocity actual [inc/s]) or None unless exactly 6 bytes."""
    if len(data) != 6:
        return None
    return TPDO1.unpack_from(data, 0)


def decode_tpdo2(data) -> tuple[int, int] | None:
    """(position actual [inc], mode display) or None unless exactly 5 bytes."""
    if len(data) != 5:
        return None
    return TPDO2.unpack_from(data, 0)


def decode_heartbeat(data) -> int | None:
    """NMT state (toggle bit masked) or None unless exactly 1 byte."""
    if len(data) != 1:
        return None
    return data[0] & 0x7F


def decode_emcy(data) -> tuple[int, int] | None:
    """(error code, error register) or None unless exactly 8 bytes."""
    if len(data) != 8:
        return None
    return _EMCY.unpack_from(data, 0)
