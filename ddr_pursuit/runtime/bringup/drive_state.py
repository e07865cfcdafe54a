"""What each drive profile said about itself: heartbeats, errors, firmware, identity, state.

The profiles keep one ``_Axis`` record per node (:mod:`bridge.can.odrive`,
:mod:`bridge.can.cia402`), filled from the heartbeats, TPDOs and Get_Version replies
they decode; the bring-up reads them here, in this one place, and asks a CiA 402 node
its identity objects over SDO (configure time: nothing is armed).
"""
from __future__ import annotations

from .checks import FAIL, PASS, SKIP, Check

__all__ = ["errors_check", "identity_check", "running_nodes"]


def errors_check(rig) -> Check:
    """Errors the drives show before arming (heartbeats and states of the last ``settle_s``)."""
    d = rig.drive
    axes = getattr(d, "_axes", ())  # the profiles' per-node state: what their heartbeats / TPDOs said
    bad, silent = [], []
    for ax in axes:
        if d.name.startswith("odrive"):
            if ax.hb_count == 0:
                silent.append(ax.node)
            elif ax.error:
                bad.append(f"node {ax.node} axis error 0x{ax.error:08x}")
        else:
            from ddr_pursuit.bridge.can import cia402_protocol as c
            if ax.hb_ns == 0:
                silent.append(ax.node)
            elif ax.state == c.FAULT:
                bad.append(f"node {ax.node} in FAULT (EMCY 0x{ax.emcy[0]:04x})")
    if silent:
        return Check("errors", f"no heartbeat from node {', '.join(map(str, silent))}", "heartbeats, no error", FAIL,
                     "wiring, termination, can.bitrate, and the node ids can.node_left / can.node_right")
    if bad:
        return Check("errors", "; ".join(bad), "no error", FAIL,
                     "read the error with odrivetool / the drive's tool; arming clears latched errors once")
    return Check("errors", "none", "no error", PASS)


def identity_check(rig, reason) -> Check:
    """ODrive: the firmware its arming asked for (``reason``: why arming stopped, or None); CiA 402: the
    identity objects over SDO (call it before arming: SDO blocks, and armed drives must be fed)."""
    d = rig.drive
    if d.name.startswith("odrive"):
        line = d.firmware_line
        fws = [ax.firmware for ax in getattr(d, "_axes", ())]
        shown = ", ".join(f"node {ax.node}: " + (".".join(map(str, ax.firmware)) if ax.firmware else "no reply")
                          for ax in d._axes)
        expected = f"firmware {line[0]}.{line[1]}.x" if line else "no Get_Version reply (0.5.x)"
        ok = all(f is not None and f[:2] == line for f in fws) if line else all(f is None for f in fws)
        if reason is not None and "firmware" in reason or (reason is None and not ok):
            return Check("identity", shown, expected, FAIL, (reason or "") + " (robot file: can.drive)")
        return Check("identity", shown, expected, PASS if ok else SKIP, "" if ok else "not read: arming stopped first")
    return _cia402_identity(rig)


def _cia402_identity(rig) -> Check:
    d = rig.drive
    parts, bad = [], []
    for node in d.nodes:
        sdo = d.remote[node].sdo
        try:
            dev = int.from_bytes(bytes(sdo.upload(0x1000, 0))[:4], "little")
            vendor, product, rev = (int.from_bytes(bytes(sdo.upload(0x1018, s))[:4], "little") for s in (1, 2, 3))
        except Exception as e:  # noqa: BLE001 - any SDO failure is this check's verdict
            bad.append(f"node {node}: {type(e).__name__}")
            continue
        parts.append(f"node {node}: device type 0x{dev:08x}, vendor 0x{vendor:x} product 0x{product:x} rev {rev}")
        if dev & 0xFFFF != 402:
            bad.append(f"node {node}: device profile {dev & 0xFFFF}, not 402")
    if bad:
        return Check("identity", "; ".join(parts + bad), "device profile 402 (0x1000)", FAIL,
                     "not a CiA 402 drive at this node id: can.node_left / can.node_right, can.drive")
    return Check("identity", "; ".join(parts), "device profile 402 (0x1000)", PASS)


def running_nodes(rig) -> list:
    """Nodes whose last heartbeat (ODrive) or statusword (CiA 402) still shows closed-loop control."""
    d = rig.drive
    if d.name.startswith("odrive"):
        from ddr_pursuit.bridge.can import odrive_protocol as p
        return [ax.node for ax in d._axes if ax.state == p.AXIS_CLOSED_LOOP]
    from ddr_pursuit.bridge.can import cia402_protocol as c
    return [ax.node for ax in d._axes if ax.state == c.OPERATION_ENABLED]
