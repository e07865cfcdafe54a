"""Generator of ``odrive_cansimple.dbc`` (ODrive CAN Simple 0.6, per-node messages).

ODrive's own DBC is for 0.5.6, covers nodes 0..7 and swaps the units of
Set_Input_Vel; this one is generated from :mod:`bridge.can.odrive_protocol`
so that the layouts have one source. Regenerate with
``python -m ddr_pursuit.bridge.can.odrive_dbc > ddr_pursuit/bridge/can/odrive_cansimple.dbc``;
a test checks the shipped file equals the output.
"""
from __future__ import annotations

import sys
from pathlib import Path

from . import odrive_protocol as p

__all__ = ["DBC_PATH", "DBC_NODES", "dbc_text"]

DBC_PATH = Path(__file__).with_name("odrive_cansimple.dbc")
DBC_NODES = range(0, 64)

_AXIS_STATES = ("0 \"UNDEFINED\" 1 \"IDLE\" 2 \"STARTUP_SEQUENCE\" 3 \"FULL_CALIBRATION_SEQUENCE\" "
                "4 \"MOTOR_CALIBRATION\" 6 \"ENCODER_INDEX_SEARCH\" 7 \"ENCODER_OFFSET_CALIBRATION\" "
                "8 \"CLOSED_LOOP_CONTROL\" 9 \"LOCKIN_SPIN\" 10 \"ENCODER_DIR_FIND\" 11 \"HOMING\" "
                "12 \"ENCODER_HALL_POLARITY_CALIBRATION\" 13 \"ENCODER_HALL_PHASE_CALIBRATION\" "
                "14 \"ANTICOGGING_CALIBRATION\"")
_CONTROL_MODES = "0 \"VOLTAGE_CONTROL\" 1 \"TORQUE_CONTROL\" 2 \"VELOCITY_CONTROL\" 3 \"POSITION_CONTROL\""
_INPUT_MODES = ("0 \"INACTIVE\" 1 \"PASSTHROUGH\" 2 \"VEL_RAMP\" 3 \"POS_FILTER\" 4 \"MIX_CHANNELS\" "
                "5 \"TRAP_TRAJ\" 6 \"TORQUE_RAMP\" 7 \"MIRROR\" 8 \"TUNING\"")

# (cmd, name, sender, [(signal, start, length, signed/float, unit, max)])
_U32 = 4294967295
#: one signal: (name, start bit, length [bit], "u" unsigned / "f" float, unit, maximum)
_Signal = tuple[str, int, int, str, str, int]
_MESSAGES: tuple[tuple[int, str, str, list[_Signal]], ...] = (
    (p.GET_VERSION, "Get_Version", "ODrive", [(n, 8 * i, 8, "u", "", 255) for i, n in enumerate((
        "Protocol_Version", "Hw_Version_Major", "Hw_Version_Minor", "Hw_Version_Variant", "Fw_Version_Major",
        "Fw_Version_Minor", "Fw_Version_Revision", "Fw_Version_Unreleased"))]),
    (p.HEARTBEAT, "Heartbeat", "ODrive", [("Axis_Error", 0, 32, "u", "", _U32), ("Axis_State", 32, 8, "u", "", 255),
                                          ("Procedure_Result", 40, 8, "u", "", 255),
                                          ("Trajectory_Done_Flag", 48, 1, "u", "", 1)]),
    (p.ESTOP, "Estop", "Host", []),
    (p.SET_AXIS_STATE, "Set_Axis_State", "Host", [("Axis_Requested_State", 0, 32, "u", "", _U32)]),
    (p.GET_ENCODER_ESTIMATES, "Get_Encoder_Estimates", "ODrive", [("Pos_Estimate", 0, 32, "f", "rev", 0),
                                                                  ("Vel_Estimate", 32, 32, "f", "rev/s", 0)]),
    (p.SET_CONTROLLER_MODE, "Set_Controller_Mode", "Host", [("Control_Mode", 0, 32, "u", "", _U32),
                                                            ("Input_Mode", 32, 32, "u", "", _U32)]),
    (p.SET_INPUT_VEL, "Set_Input_Vel", "Host", [("Input_Vel", 0, 32, "f", "rev/s", 0),
                                                ("Input_Torque_FF", 32, 32, "f", "Nm", 0)]),
    (p.CLEAR_ERRORS, "Clear_Errors", "Host", [("Identify", 0, 8, "u", "", 255)]),
)
_CHOICES = {"Axis_State": _AXIS_STATES, "Axis_Requested_State": _AXIS_STATES,
            "Control_Mode": _CONTROL_MODES, "Input_Mode": _INPUT_MODES}


def dbc_text(nodes=DBC_NODES) -> str:
    """The DBC for ``nodes`` (node ids 0..63) as text."""
    out = ['VERSION "ddr-pursuit ODrive CAN Simple 0.6"', "", "NS_ :", "", "BS_:", "", "BU_: Host ODrive", ""]
    vals, valtypes = [], []
    for n in nodes:
        for cmd, name, sender, sigs in _MESSAGES:
            fid = p.arb_id(n, cmd)
            receiver = "Host" if sender == "ODrive" else "ODrive"
            out.append(f"BO_ {fid} Axis{n}_{name}: {p.DLC[cmd]} {sender}")
            for sig, start, length, kind, unit, mx in sigs:
                sign = "-" if kind == "f" else "+"
                out.append(f' SG_ {sig} : {start}|{length}@1{sign} (1,0) [0|{mx}] "{unit}" {receiver}')
                if kind == "f":
                    valtypes.append(f"SIG_VALTYPE_ {fid} {sig} : 1;")
                if sig in _CHOICES:
                    vals.append(f"VAL_ {fid} {sig} {_CHOICES[sig]} ;")
            out.append("")
    out += valtypes + [""] + vals + [""]
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(dbc_text())
