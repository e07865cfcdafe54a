"""The CiA 402 emulator's drive state machine, built from python canopen's 402 profile, not from the bridge.

The bridge's :mod:`ddr_pursuit.bridge.can.cia402_protocol` has its own statusword masks and controlwords;
an emulator built on those would check the bridge against itself. Here the state names, the statusword
each state shows and the transitions each controlword makes come from ``canopen.profiles.p402.State402``
(``SW_MASK``, ``TRANSITIONTABLE``, the ``CW_*`` codes) and the operation mode numbers from
``p402.OperationMode``. What canopen's table leaves out and a drive does (CiA 402's command coding with
its don't-care bits, quick stop from the states before OPERATION ENABLED, ``0x0F`` from READY TO SWITCH
ON) is added below, each line saying so.
"""
from __future__ import annotations

from canopen.profiles.p402 import OperationMode, State402

__all__ = ["STATES", "NOT_READY", "SWITCH_ON_DISABLED", "READY_TO_SWITCH_ON", "SWITCHED_ON", "OPERATION_ENABLED",
           "QUICK_STOP_ACTIVE", "FAULT_REACTION_ACTIVE", "FAULT", "STATUSWORD", "PROFILED_VELOCITY", "next_state"]

#: canopen's state names, in the order of CiA 402's state diagram; a state is its index here [-]
STATES = ("NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON",
          "OPERATION ENABLED", "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT")
if set(STATES) != set(State402.SW_MASK):  # a canopen that renamed a state must not pass unnoticed
    raise ImportError(f"canopen's CiA 402 states {sorted(State402.SW_MASK)} are not {sorted(STATES)}")
(NOT_READY, SWITCH_ON_DISABLED, READY_TO_SWITCH_ON, SWITCHED_ON, OPERATION_ENABLED,
 QUICK_STOP_ACTIVE, FAULT_REACTION_ACTIVE, FAULT) = range(len(STATES))
_INDEX = {name: i for i, name in enumerate(STATES)}

#: statusword a drive shows in each state: canopen's (mask, value) value bits
STATUSWORD = tuple(State402.SW_MASK[name][1] for name in STATES)
#: the velocity mode the emulator runs (profile velocity, 3)
PROFILED_VELOCITY = OperationMode.PROFILED_VELOCITY

# canopen's transitions that a controlword makes: (state, controlword code) -> next state. Its entries with
# code 0 out of START, NOT READY and FAULT REACTION ACTIVE are the drive's own (automatic), not commands;
# QUICK STOP ACTIVE -> OPERATION ENABLED (transition 16) exists only for quick stop option codes 5..8, which
# the emulated drive does not implement
_AUTOMATIC = {"START", "NOT READY TO SWITCH ON", "FAULT REACTION ACTIVE"}
_NEXT = {(_INDEX[src], code): _INDEX[dst] for (src, dst), code in State402.TRANSITIONTABLE.items()
         if src not in _AUTOMATIC and (src, dst) != ("QUICK STOP ACTIVE", "OPERATION ENABLED")}
# CiA 402 transitions 7 and 10 (quick stop before OPERATION ENABLED goes to SWITCH ON DISABLED), a repeated
# quick stop ending QUICK STOP ACTIVE (transition 12), and 0x0F from READY TO SWITCH ON switching on first
# (transition 3): not in canopen's table, which lists one controlword per transition
_NEXT.update({(READY_TO_SWITCH_ON, State402.CW_QUICK_STOP): SWITCH_ON_DISABLED,
              (SWITCHED_ON, State402.CW_QUICK_STOP): SWITCH_ON_DISABLED,
              (QUICK_STOP_ACTIVE, State402.CW_QUICK_STOP): SWITCH_ON_DISABLED,
              (READY_TO_SWITCH_ON, State402.CW_OPERATION_ENABLED): SWITCHED_ON})


def _command(cw: int) -> int | None:
    """CiA 402's command coding (bits 7 and 3..0, the rest don't care) -> canopen's controlword code."""
    if cw & 0x02 == 0:                      # disable voltage: 0xxx xx0x (bit 7 included)
        return State402.CW_DISABLE_VOLTAGE
    if cw & 0x06 == 0x02:                   # quick stop: 0xxx x01x
        return State402.CW_QUICK_STOP
    if cw & 0x87 == 0x06:                   # shutdown: 0xxx x110
        return State402.CW_SHUTDOWN
    if cw & 0x8F == 0x07:                   # switch on / disable operation: 0xxx 0111
        return State402.CW_SWITCH_ON
    if cw & 0x8F == 0x0F:                   # enable operation: 0xxx 1111
        return State402.CW_OPERATION_ENABLED
    return None


def next_state(state: int, cw: int, prev_cw: int) -> int:
    """Drive-side CiA 402 transition for controlword ``cw`` (``prev_cw`` for the fault-reset edge) [-]."""
    if state == FAULT:  # only the rising edge of bit 7 (fault reset) leaves FAULT
        edge = cw & 0x80 and not prev_cw & 0x80
        return _NEXT[(FAULT, State402.CW_SWITCH_ON_DISABLED)] if edge else FAULT
    if state in (NOT_READY, FAULT_REACTION_ACTIVE):
        return state                        # the drive leaves these by itself
    code = _command(cw)
    if code is None:
        return state
    return _NEXT.get((state, code), state)  # a command with no transition from here keeps the state
