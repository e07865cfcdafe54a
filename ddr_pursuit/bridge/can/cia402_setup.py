"""Configure-time SDO setup of one CiA 402 node, every value written then read back.

A stock drive maps RPDO1 = controlword only (controlword + target velocity is often
RPDO4), has RPDO deadline monitoring off (0x1400 sub 5 = 0) or none at all, and may run in
another mode or unit. :func:`configure_node` therefore, in PRE-OPERATIONAL:

1. checks profile velocity is supported (0x6502 bit 2), writes mode 3 (0x6060) and
   confirms it on the mode display 0x6061 (as canopen's ``BaseNode402`` does);
2. reads the velocity unit objects, 0x6096 velocity factor and 0x60A9 SI unit velocity,
   where the node has them (:mod:`.cia402_units` converts; nothing is refused for a
   non-1/1 factor);
3. writes the heartbeat producer time 0x1017 and the profile accelerations;
4. writes RPDO1 (controlword + target velocity), TPDO1 (statusword + velocity
   actual), TPDO2 (position actual + mode display) with the CiA 301 sequence
   (disable COB-ID, transmission type 255, event timer, mapping count 0, entries,
   count, enable COB-ID), RPDO1's event timer being the **deadline**: no RPDO for
   that long and the drive reacts by itself (the loop has died);
5. where the node has no RPDO event timer (0x1400 sub 5 absent or read-only, e.g.
   Kollmorgen AKD: 0x1400 holds sub 1..2 only), the **heartbeat consumer** instead:
   0x1016 sub n = (our node id << 16) | time [ms], CiA 301's layout; the bridge then
   produces heartbeats (0x700 + its id) from the loop, so they stop when the loop does;
6. writes the abort connection option 0x6007 (1 = fault: the drive stops and stays
   stopped until a fault reset);

and reads every one of these back. Any SDO abort or mismatch is a
:class:`~.drive.DriveSetupError` naming the object. Raw SDO up/downloads: no
reliance on what a vendor EDS lists. :func:`read_drive_side_stop` reads the stop set-up
back on its own (for a bring-up check).
"""
from __future__ import annotations

import struct
from typing import Any

import can
import canopen

from .drive import DriveSetupError

__all__ = ["configure_node", "read_drive_side_stop", "RPDO1_MAP", "TPDO1_MAP", "TPDO2_MAP", "ABORT_FAULT",
           "MASTER_NODE_ID"]

RPDO1_MAP = (0x60400010, 0x60FF0020)   # controlword U16, target velocity INT32
TPDO1_MAP = (0x60410010, 0x606C0020)   # statusword U16, velocity actual INT32
TPDO2_MAP = (0x60640020, 0x60610008)   # position actual INT32, mode display INT8
TRANS_ASYNC = 0xFF                     # asynchronous, device-profile event
ABORT_FAULT = 1                        # 0x6007: "fault signal"
_PV_SUPPORTED = 0x0004                 # 0x6502 bit 2: profile velocity
_MODE_PV = 3
_DISABLED = 0x80000000
MASTER_NODE_ID = 0x7F                  # the bridge's own node id for its heartbeat (CANopen masters often use 127)
#: SDO abort codes that mean "this device has no such (writable) entry": object / sub-index absent, read-only
_ABSENT = (0x06020000, 0x06090011)
_NOT_WRITABLE = (0x06010002,)


def _w(sdo, index: int, sub: int, fmt: str, value: int) -> None:
    sdo.download(index, sub, struct.pack(fmt, value))


def _r(sdo, index: int, sub: int, fmt: str) -> int:
    data = bytes(sdo.upload(index, sub))
    size = struct.calcsize(fmt)
    return struct.unpack(fmt, data[:size].ljust(size, b"\0"))[0]


def _pdo(sdo, comm: int, mapping: int, cob: int, entries, event_ms: int, *, event_optional: bool = False) -> dict:
    """CiA 301 PDO reconfiguration, then read back; returns what was read.

    ``event_optional``: a node without a writable event timer (sub 5) is set up without one,
    and ``event_ms`` reads back as None (the caller then needs another drive-side stop).
    """
    _w(sdo, comm, 1, "<I", cob | _DISABLED)
    _w(sdo, comm, 2, "<B", TRANS_ASYNC)
    try:
        _w(sdo, comm, 5, "<H", event_ms)
        has_event = True
    except canopen.SdoAbortedError as e:
        if not event_optional or e.code not in _ABSENT + _NOT_WRITABLE:
            raise
        has_event = False
    _w(sdo, mapping, 0, "<B", 0)
    for i, entry in enumerate(entries):
        _w(sdo, mapping, i + 1, "<I", entry)
    _w(sdo, mapping, 0, "<B", len(entries))
    _w(sdo, comm, 1, "<I", cob)
    n = _r(sdo, mapping, 0, "<B")
    return {"cob_id": _r(sdo, comm, 1, "<I"), "trans_type": _r(sdo, comm, 2, "<B"),
            "event_ms": _r(sdo, comm, 5, "<H") if has_event else None, "entries": tuple(_r(sdo, mapping, i + 1, "<I") for i in range(n))}


def _expect(node: int, what: str, got, want) -> None:
    if got != want:
        show = (lambda v: tuple(hex(x) for x in v)) if isinstance(want, tuple) else hex
        raise DriveSetupError(f"node {node}: {what} reads back {show(got)}, wrote {show(want)}")


def configure_node(sdo, node: int, *, deadline_ms: int, tpdo_ms: int, heartbeat_ms: int, accel: int,
                   abort_option: int = ABORT_FAULT, master_id: int = MASTER_NODE_ID) -> dict:
    """Set ``node`` up through ``sdo`` (a canopen SdoClient); returns what it read back.

    ``deadline_ms`` [ms] RPDO1 deadline, or the heartbeat consumer time where the node has no
    RPDO event timer; ``tpdo_ms`` [ms] TPDO event timer; ``heartbeat_ms`` [ms] producer time;
    ``accel`` [velocity units/s]; ``master_id`` our node id (the consumer watches its heartbeat).
    The result's ``"stop"`` says which drive-side stop was set up: ``"rpdo_deadline"`` or
    ``"heartbeat_consumer"`` (then ``"consumer"`` = (sub-index, value)). Blocks (SDO).
    """
    step = "0x6502 supported drive modes"
    try:
        modes = _r(sdo, 0x6502, 0, "<I")
        if not modes & _PV_SUPPORTED:
            raise DriveSetupError(f"node {node}: profile velocity not supported (0x6502 = 0x{modes:08x})")
        step = "0x6060 / 0x6061 mode"
        _w(sdo, 0x6060, 0, "<b", _MODE_PV)
        mode = _r(sdo, 0x6061, 0, "<b")
        if mode != _MODE_PV:
            raise DriveSetupError(f"node {node}: mode display 0x6061 = {mode} after writing 3 (profile velocity)")
        step = "0x6096 / 0x60A9 velocity units"
        out: dict[str, Any] = {"mode": mode, "velocity_factor": _velocity_factor(sdo), "si_unit_velocity": _optional(sdo, 0x60A9, 0)}
        step = "0x1017 / 0x6083 / 0x6084"
        _w(sdo, 0x1017, 0, "<H", heartbeat_ms)
        _w(sdo, 0x6083, 0, "<I", accel)
        _w(sdo, 0x6084, 0, "<I", accel)
        for name, comm, mp, cob, entries, ev in (("rpdo1", 0x1400, 0x1600, 0x200 + node, RPDO1_MAP, deadline_ms),
                                                  ("tpdo1", 0x1800, 0x1A00, 0x180 + node, TPDO1_MAP, tpdo_ms),
                                                  ("tpdo2", 0x1801, 0x1A01, 0x280 + node, TPDO2_MAP, tpdo_ms)):
            step = f"{name} (0x{comm:04X} / 0x{mp:04X})"
            got = _pdo(sdo, comm, mp, cob, entries, ev, event_optional=name == "rpdo1")
            _expect(node, f"{name} mapping", got["entries"], entries)
            _expect(node, f"{name} COB-ID", got["cob_id"], cob)
            _expect(node, f"{name} transmission type", got["trans_type"], TRANS_ASYNC)
            if got["event_ms"] is not None:
                _expect(node, f"{name} event timer [ms]", got["event_ms"], ev)
            out[name] = got
        out["stop"] = "rpdo_deadline"
        if out["rpdo1"]["event_ms"] is None:
            step = "0x1016 heartbeat consumer"
            out["stop"] = "heartbeat_consumer"
            out["consumer"] = _heartbeat_consumer(sdo, node, master_id, deadline_ms)
        step = "0x6007 abort connection option"
        _w(sdo, 0x6007, 0, "<h", abort_option)
        out["abort_option"] = _r(sdo, 0x6007, 0, "<h")
        _expect(node, "0x6007 abort connection option", out["abort_option"], abort_option)
    except canopen.SdoAbortedError as e:
        raise DriveSetupError(f"node {node}: {step}: SDO abort 0x{e.code:08x}") from None
    except (canopen.SdoCommunicationError, can.CanError) as e:
        raise DriveSetupError(f"node {node}: {step}: {type(e).__name__}: {e}") from None
    return out


def _heartbeat_consumer(sdo, node: int, master_id: int, time_ms: int) -> tuple[int, int]:
    """Write and read back 0x1016 sub n = (``master_id`` << 16) | ``time_ms``; returns (n, value).

    Takes the entry that already watches ``master_id``, else the first unused one (CiA 301
    refuses a second entry for one producer). DriveSetupError if the node has no 0x1016 or
    no free entry: it then has no drive-side stop the bridge can set up.
    """
    n = _optional(sdo, 0x1016, 0, "<B")
    if not n:
        raise DriveSetupError(f"node {node}: no RPDO deadline monitoring (0x1400 sub 5) and no heartbeat consumer "
                              "(0x1016): the drive cannot stop by itself when the loop dies")
    entries = [_r(sdo, 0x1016, i, "<I") for i in range(1, n + 1)]
    ours = [i for i, v in enumerate(entries, 1) if (v >> 16) & 0xFF == master_id]
    free = [i for i, v in enumerate(entries, 1) if (v >> 16) & 0xFF == 0 or v & 0xFFFF == 0]
    if not ours and not free:
        raise DriveSetupError(f"node {node}: 0x1016 heartbeat consumer: all {n} entries watch other nodes "
                              f"({', '.join(hex(v) for v in entries)})")
    sub = (ours or free)[0]
    value = (master_id & 0xFF) << 16 | time_ms
    _w(sdo, 0x1016, sub, "<I", value)
    _expect(node, f"0x1016 sub {sub} heartbeat consumer", _r(sdo, 0x1016, sub, "<I"), value)
    return sub, value


def _optional(sdo, index: int, sub: int, fmt: str = "<I") -> int | None:
    """An object's value, or None if the node has no such object."""
    try:
        return _r(sdo, index, sub, fmt)
    except canopen.SdoAbortedError as e:
        if e.code in _ABSENT:
            return None
        raise


def read_drive_side_stop(sdo, node: int, master_id: int = MASTER_NODE_ID) -> dict:
    """What the node will do on its own when the loop dies, read back by SDO (for bring-up checks).

    Returns ``{"rpdo_deadline_ms": int | None, "consumer_ms": int | None, "abort_option": int | None,
    "ok": bool}``: ``ok`` when a deadline or a consumer of ``master_id``'s heartbeat is set and
    0x6007 makes the drive stop (1, 2 or 3). Blocks (SDO); DriveSetupError on a failed SDO.
    """
    try:
        deadline = _optional(sdo, 0x1400, 5, "<H")
        n = _optional(sdo, 0x1016, 0, "<B") or 0
        consumer = None
        for i in range(1, n + 1):
            v = _r(sdo, 0x1016, i, "<I")
            if (v >> 16) & 0xFF == master_id and v & 0xFFFF:
                consumer = v & 0xFFFF
        abort = _optional(sdo, 0x6007, 0, "<h")
    except (canopen.SdoAbortedError, canopen.SdoCommunicationError, can.CanError) as e:
        raise DriveSetupError(f"node {node}: reading the drive-side stop: {type(e).__name__}: {e}") from None
    ok = bool(deadline or consumer) and abort in (1, 2, 3)
    return {"rpdo_deadline_ms": deadline or None, "consumer_ms": consumer, "abort_option": abort, "ok": ok}


def _velocity_factor(sdo) -> tuple[int, int] | None:
    """0x6096 (numerator, divisor), or None if the node has no such object."""
    try:
        return _r(sdo, 0x6096, 1, "<I"), _r(sdo, 0x6096, 2, "<I")
    except canopen.SdoAbortedError as e:
        if e.code in (0x06020000, 0x06090011):  # object / sub-index does not exist
            return None
        raise
