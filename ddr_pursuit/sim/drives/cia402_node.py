"""CiA 402 drive emulator: canopen ``LocalNode`` s with the drive-side state machine in callbacks.

Each emulated drive is a ``canopen.LocalNode`` built from the shipped EDS (SDO
server, NMT slave, object dictionary). canopen keeps neither a LocalNode's
PDOs in sync with its dictionary nor any CiA 402 behaviour, so this module adds:

* RPDO1 handled by our own subscription, decoded with the mapping the dictionary
  holds *now* (0x1600; a stock device maps the controlword only, as the EDS says,
  so a 6-byte RPDO is then refused) and only while 0x1400 sub 1 is enabled;
  controlword writes by SDO go through the same state machine (write callback);
* statusword / velocity / position / mode display served to SDO reads from the
  emulated state (read callback); 0x6061 follows 0x6060;
* TPDO1 / TPDO2 with their current mappings every event timer (0x1800/0x1801
  sub 5), the heartbeat every 0x1017 ms and EMCY on a fault, all produced on the
  caller's time (``publish(now_ns)``): canopen's own heartbeat task would run on
  wall-clock time, so it is replaced;
* RPDO deadline monitoring: 0x1400 sub 5 [ms], **0 (off) on a stock device**; no
  RPDO for that long in OPERATION ENABLED -> EMCY 0x8250 and the 0x6007 reaction;
* the heartbeat consumer 0x1016 (CiA 301: sub n = producer id << 16 | time [ms], 0 = off;
  monitoring starts with the first heartbeat received): no heartbeat from a watched
  producer for that long in OPERATION ENABLED -> EMCY 0x8130 and the 0x6007 reaction;
* NMT leaving OPERATIONAL under OPERATION ENABLED -> EMCY 0x8100 and the 0x6007
  reaction (0 none, 1 FAULT, 2 disable voltage, 3 quick stop; default 1);
* velocity units: 0x60FF / 0x606C in the units 0x6096 (velocity factor) or 0x60A9 (SI
  unit velocity, rpm x 10^exponent) say, converted to the motor's increments per second
  by the definitions Kollmorgen (AKD2G) and Nanotec print: device = inc/s * num / div.

The state machine runs under one lock: frames arrive in canopen's Notifier
thread, time advances in the bench thread.
"""
from __future__ import annotations

import math
import struct
import threading
from importlib import resources

import can
import canopen

from ddr_pursuit.bridge.can.bus import CanBus, send_ok
from ddr_pursuit.controller.errors import ParameterError

from . import cia402_states as st
from .cia402_states import next_state
from .odrive_node import _next_due

__all__ = ["CiA402DriveEmulator", "CiA402Emulators", "EMCY_RPDO_TIMEOUT", "EMCY_COMM_ABORT", "EMCY_HEARTBEAT",
           "next_state"]

TWO_PI = 2.0 * math.pi
EMCY_RPDO_TIMEOUT = 0x8250
EMCY_COMM_ABORT = 0x8100
EMCY_HEARTBEAT = 0x8130          # CiA 301: "life guard error or heartbeat error"
_NODE_MAX = 127                  # CiA 301: node ids 1..127
#: the drive's object dictionary: the EDS the project ships for its CiA 402 drives (a data file, read by canopen)
EDS_PATH = resources.files("ddr_pursuit.bridge.can").joinpath("cia402_drive.eds")
#: NMT state name (canopen's) -> heartbeat byte
_NMT_CODE = {name: code for code, name in canopen.nmt.NMT_STATES.items()}


class CiA402DriveEmulator:
    """One drive: state, targets and the watchdog. Thread-safe through ``lock``."""

    def __init__(self, node: int, network: canopen.Network, lock: threading.RLock, *, counts_per_rev: int = 4096,
                 rpdo_timeout_s: float | None = None, tpdo_period_s: float = 0.01, eds: str | None = None, drop=None,
                 stats=None, enforce_deadline: bool = True) -> None:
        self.node_id = int(node)
        self.lock = lock
        self.cpr = int(counts_per_rev)
        self.preset_deadline_ms = None if rpdo_timeout_s is None else int(round(rpdo_timeout_s * 1000))
        self.rpdo_timeout_ns = 0        # from 0x1400 sub 5 (see _remap)
        # False: a faulty device that stores and reads back the deadline but never acts on it (bring-up test)
        self.enforce_deadline = bool(enforce_deadline)
        self.tpdo_ns = int(tpdo_period_s * 1e9)
        self.default_tpdo_ns = self.tpdo_ns
        self.rpdo_map: tuple = ()
        self.tpdo_maps: tuple = ((), ())
        self.rpdo_on = True
        self.abort_option = 1
        self._dirty = True
        self._aborted = False
        self.drop = drop
        self.stats = stats
        self.state = st.SWITCH_ON_DISABLED
        self.cw = 0
        self.mode = 0
        self.target = 0                 # [inc/s]
        self.hb_period_ms = 0
        self.rpdo_count = 0
        self._rpdo_seen = 0
        self.last_rpdo_ns = 0
        self.error_code = 0
        self.emcy_pending: list[int] = []
        self.pos = 0
        self.vel = 0
        self.next_hb_ns = 0
        self.next_tpdo_ns = 0
        self.ignored = 0
        self.consumers: dict[int, int] = {}     # producer id -> consumer time [ms] (0x1016)
        self.hb_counts: dict[int, int] = {}     # producer id -> heartbeats received (Notifier thread)
        self._hb_seen: dict[int, tuple[int, int]] = {}   # producer id -> (count, bench time [ns]) seen
        self.inc_per_unit = 1.0                 # motor increments/s per device velocity unit
        node_ = canopen.LocalNode(self.node_id, eds or str(EDS_PATH))
        # canopen would start a wall-clock heartbeat task on writes to 0x1017 / boot: keep it on our time
        # (setattr: replacing a library method on one instance is the point here, not a slip mypy should flag)
        setattr(node_.nmt, "start_heartbeat", self._set_heartbeat)  # noqa: B010
        setattr(node_.nmt, "stop_heartbeat", lambda: self._set_heartbeat(0))  # noqa: B010
        node_.add_read_callback(self._on_read)
        node_.add_write_callback(self._on_write)
        network.add_node(node_)
        network.subscribe(0x200 + self.node_id, self._on_rpdo)
        for pid in range(1, _NODE_MAX + 1):   # every producer, from boot: a heartbeat right after the 0x1016
            if pid != self.node_id:            # write must count even before the dictionary is re-read
                network.subscribe(0x700 + pid, self._on_heartbeat)
        self.node = node_
        self._tp1 = can.Message(arbitration_id=0x180 + self.node_id, data=bytearray(6), is_extended_id=False)
        self._tp2 = can.Message(arbitration_id=0x280 + self.node_id, data=bytearray(5), is_extended_id=False)
        self._hb = can.Message(arbitration_id=0x700 + self.node_id, data=bytearray(1), is_extended_id=False)
        with lock:
            hb = node_.object_dictionary[0x1017]
            if not isinstance(hb, canopen.objectdictionary.ODVariable):  # CiA 301: one UNSIGNED16
                raise ParameterError(f"eds={eds!r}: 0x1017 (producer heartbeat time) is not a variable")
            self.hb_period_ms = int(hb.default or 0)  # no default: heartbeat off, as CiA 301's 0
        if self.preset_deadline_ms is not None:  # a device whose deadline was set up before (not stock)
            node_.set_data(0x1400, 5, struct.pack("<H", self.preset_deadline_ms), check_writable=False)
        node_.nmt.state = "PRE-OPERATIONAL"   # boot: INITIALISING -> PRE-OPERATIONAL
        self._remap()

    def _od(self, index: int, sub: int, fmt: str) -> int:
        try:
            data = self.node.get_data(index, sub, check_readable=False)
        except canopen.SdoAbortedError:
            return 0  # an object this device does not have (e.g. no RPDO deadline, 0x1400 sub 5)
        size = struct.calcsize(fmt)
        return struct.unpack(fmt, bytes(data)[:size].ljust(size, b"\0"))[0]

    def _entries(self, mapping: int) -> tuple:
        n = self._od(mapping, 0, "<B")
        return tuple(((e >> 16), e & 0xFF) for e in (self._od(mapping, i + 1, "<I") for i in range(n)))

    def _remap(self) -> None:
        """Take the PDO setup, deadline and abort option from the dictionary (after SDO writes)."""
        self._dirty = False
        self.rpdo_on = not self._od(0x1400, 1, "<I") & 0x80000000
        self.rpdo_map = self._entries(0x1600)
        self.rpdo_timeout_ns = self._od(0x1400, 5, "<H") * 1_000_000
        self.tpdo_maps = (self._entries(0x1A00), self._entries(0x1A01))
        ev = self._od(0x1800, 5, "<H")
        self.tpdo_ns = ev * 1_000_000 if ev else self.default_tpdo_ns
        self.abort_option = self._od(0x6007, 0, "<h")
        self.inc_per_unit = self._inc_per_unit()
        consumers = {}
        for i in range(1, self._od(0x1016, 0, "<B") + 1):
            v = self._od(0x1016, i, "<I")
            if (v >> 16) & 0xFF and v & 0xFFFF:
                consumers[(v >> 16) & 0xFF] = v & 0xFFFF
        self.consumers = consumers

    def _inc_per_unit(self) -> float:
        """Increments/s per velocity unit, from 0x60A9 (rpm x 10^e) if the device has it, else 0x6096."""
        try:
            si = struct.unpack("<I", bytes(self.node.get_data(0x60A9, 0)))[0]
        except canopen.SdoAbortedError:
            si = None
        if si is not None:
            exp = (si >> 24) & 0xFF
            exp = exp - 256 if exp >= 128 else exp
            per_s = {0x47: 1 / 60.0, 0x03: 1.0}[(si >> 8) & 0xFF]     # revolutions per minute / second
            return self.cpr * per_s * 10.0 ** exp
        num, div = self._od(0x6096, 1, "<I"), self._od(0x6096, 2, "<I")
        return div / num if num and div else 1.0

    # -- callbacks (Notifier thread) ----------------------------------------------------
    def _set_heartbeat(self, ms: int) -> None:
        self.hb_period_ms = int(ms)

    def _on_heartbeat(self, can_id, data, timestamp) -> None:
        with self.lock:
            pid = can_id - 0x700
            self.hb_counts[pid] = self.hb_counts.get(pid, 0) + 1

    def _apply_cw(self, cw: int) -> None:
        new = next_state(self.state, cw, self.cw)
        if new == st.SWITCH_ON_DISABLED and self.state == st.FAULT:
            self.error_code = 0
            self.emcy_pending.append(0)  # EMCY "error reset / no error"
        self.state = new
        self.cw = cw

    def _on_rpdo(self, can_id, data, timestamp) -> None:
        if self.drop is not None and self.drop():
            if self.stats is not None:
                self.stats.dropped += 1
            return
        with self.lock:
            if self._dirty:
                self._remap()
            values = _unpack(self.rpdo_map, data) if self.rpdo_on else None
            if values is None:
                self.ignored += 1  # not the length the current mapping says: a real device drops it too
                return
            self.rpdo_count += 1
            if self.node.nmt.state != "OPERATIONAL":
                return  # PDOs only count in OPERATIONAL
            if 0x60FF in values:
                self.target = values[0x60FF]
            if 0x6060 in values:
                self.mode = values[0x6060]
            if 0x6040 in values:
                self._apply_cw(values[0x6040])

    def _on_write(self, index, subindex, od, data) -> None:
        with self.lock:
            if index == 0x6040:
                self._apply_cw(struct.unpack_from("<H", data)[0])
            elif index == 0x60FF:
                self.target = struct.unpack_from("<i", data)[0]
            elif index == 0x6060:
                self.mode = struct.unpack_from("<b", data)[0]
            elif index == 0x1017:
                self.hb_period_ms = struct.unpack_from("<H", data)[0]
            elif index in (0x1016, 0x1400, 0x1600, 0x1800, 0x1801, 0x1A00, 0x1A01, 0x6007, 0x6096, 0x60A9):
                self._dirty = True  # stored after this callback returns: re-read on the next use

    def _on_read(self, index, subindex, od):
        with self.lock:
            if index == 0x6041:
                return st.STATUSWORD[self.state]
            if index == 0x6061:
                return self.mode
            if index == 0x606C:
                return self._vel_units(self.vel)
            if index == 0x6064:
                return self.pos
            if index == 0x603F:
                return self.error_code
            if index == 0x6040:
                return self.cw
            if index == 0x1017:
                return self.hb_period_ms
        return None

    # -- bench thread --------------------------------------------------------------------
    def inject_fault(self, code: int = 0x7300) -> None:
        """Enter FAULT with EMCY ``code`` (default 0x7300: sensor), as a real drive fault would."""
        with self.lock:
            self._fault(code)

    def _fault(self, code: int) -> None:
        if self.state != st.FAULT:
            self.state = st.FAULT
            self.error_code = code
            self.target = 0
            self.emcy_pending.append(code)

    def _abort(self, code: int) -> None:
        """A communication loss under OPERATION ENABLED: EMCY ``code``, then the 0x6007 reaction."""
        opt = self.abort_option
        if opt == 1:
            self._fault(code)
        elif opt in (2, 3):
            self.emcy_pending.append(code)
            self.state = st.SWITCH_ON_DISABLED if opt == 2 else st.QUICK_STOP_ACTIVE
            self.target = 0
        # 0 (or a manufacturer code): no action -- the motor keeps its last target

    def update(self, now_ns: int) -> None:
        with self.lock:
            if self._dirty:
                self._remap()
            if self.state == st.OPERATION_ENABLED and self.node.nmt.state != "OPERATIONAL" and not self._aborted:
                self._aborted = True   # PDOs stopped under a running motor
                self._abort(EMCY_COMM_ABORT)
            if self.rpdo_count != self._rpdo_seen:
                self._rpdo_seen = self.rpdo_count
                self.last_rpdo_ns = now_ns
                self._aborted = False
            elif self.state == st.OPERATION_ENABLED and self.rpdo_timeout_ns and self.enforce_deadline and \
                    not self._aborted and \
                    now_ns - self.last_rpdo_ns > self.rpdo_timeout_ns:
                self._aborted = True
                self._abort(EMCY_RPDO_TIMEOUT)
            self._watch_heartbeats(now_ns)

    def _watch_heartbeats(self, now_ns: int) -> None:
        """The 0x1016 consumer: a watched producer silent for its time -> EMCY 0x8130, 0x6007 reaction."""
        for pid, ms in self.consumers.items():
            count = self.hb_counts.get(pid, 0)
            seen = self._hb_seen.get(pid)
            if count and (seen is None or seen[0] != count):
                self._hb_seen[pid] = (count, now_ns)      # monitoring starts with the first heartbeat
            elif seen is not None and self.state == st.OPERATION_ENABLED and not self._aborted and \
                    now_ns - seen[1] > ms * 1_000_000:
                self._aborted = True
                self._abort(EMCY_HEARTBEAT)

    @property
    def velocity_command(self) -> float:
        """Wheel speed the motor is driven at [inc/s] (0 unless OPERATION ENABLED in mode 3)."""
        if self.state == st.OPERATION_ENABLED and self.mode == st.PROFILED_VELOCITY:
            return self.target * self.inc_per_unit
        return 0.0

    def _vel_units(self, vel_inc_s: int) -> int:
        """Velocity actual in the device's units (rounded as a drive's INT32 object is)."""
        return int(round(vel_inc_s / self.inc_per_unit))

    def due_frames(self, now_ns: int, pos_inc: int, vel_inc_s: int) -> list[can.Message]:
        out = []
        with self.lock:
            self.pos, self.vel = pos_inc, vel_inc_s
            nmt = self.node.nmt
            while self.emcy_pending:
                code = self.emcy_pending.pop(0)
                out.append(can.Message(arbitration_id=0x80 + self.node_id, is_extended_id=False,
                                       data=struct.pack("<HB5x", code, 0x01 if code else 0x00)))
            if self.hb_period_ms and now_ns >= self.next_hb_ns:
                self._hb.data[0] = _NMT_CODE.get(nmt.state, 0)
                out.append(self._hb)
                self.next_hb_ns = _next_due(self.next_hb_ns, self.hb_period_ms * 1_000_000, now_ns)
            if nmt.state == "OPERATIONAL" and now_ns >= self.next_tpdo_ns:
                vals = {0x6041: st.STATUSWORD[self.state], 0x606C: self._vel_units(vel_inc_s), 0x6064: pos_inc, 0x6061: self.mode}
                for msg, mapping in ((self._tp1, self.tpdo_maps[0]), (self._tp2, self.tpdo_maps[1])):
                    if mapping:
                        msg.data = bytearray(_pack(mapping, vals))
                        msg.dlc = len(msg.data)
                        out.append(msg)
                self.next_tpdo_ns = _next_due(self.next_tpdo_ns, self.tpdo_ns, now_ns)
        return out


#: mapped objects whose value is signed (INT8 / INT32), the rest are unsigned
_SIGNED = frozenset((0x60FF, 0x606C, 0x6064, 0x6060, 0x6061))


def _unpack(mapping, data) -> dict | None:
    """{index: value} of a PDO ``data`` for ``mapping`` ((index, bits), ...), or None on a length mismatch."""
    if sum(bits for _, bits in mapping) != 8 * len(data) or not mapping:
        return None
    out, off = {}, 0
    for index, bits in mapping:
        n = bits // 8
        out[index] = int.from_bytes(data[off:off + n], "little", signed=index in _SIGNED)
        off += n
    return out


def _pack(mapping, values: dict) -> bytes:
    """A PDO payload for ``mapping`` from ``values`` (0 for an object not emulated)."""
    out = b""
    for index, bits in mapping:
        n = bits // 8
        v = int(values.get(index, 0)) % (1 << bits)
        out += v.to_bytes(n, "little")
    return out


def _i32(v: float) -> int:
    v = int(round(v))
    return ((v + 2**31) % 2**32) - 2**31  # position counters wrap like the drive's INT32


class CiA402Emulators:
    """Left and right CiA 402 drives on one canopen Network over ``bus``."""

    name = "cia402"

    def __init__(self, bus: CanBus, nodes=(1, 2), *, directions=(1.0, 1.0), drop=None, counts_per_rev: int = 4096,
                 watchdog_timeout_s: float | None = None, **kw) -> None:
        if watchdog_timeout_s is not None:  # the common name of the SIL's drive watchdog
            kw["rpdo_timeout_s"] = watchdog_timeout_s
        self.bus = bus
        self.lock = threading.RLock()  # _remap reads the dictionary, whose read callback locks too
        self.network = canopen.Network(bus)
        self.cpr = int(counts_per_rev)
        self.directions = tuple(float(d) for d in directions)
        self.drop = drop
        self.axes = tuple(CiA402DriveEmulator(n, self.network, self.lock, counts_per_rev=counts_per_rev, drop=drop,
                                              stats=bus.stats, **kw) for n in nodes)
        self.network.connect()
        for ax in self.axes:  # boot-up message (NMT state 0), as after power-on
            send_ok(bus, can.Message(arbitration_id=0x700 + ax.node_id, data=b"\x00", is_extended_id=False))
        self._closed = False

    @staticmethod
    def filters(nodes) -> list[tuple[int, int]]:
        """Drive-side receive filters: NMT, SYNC, heartbeats and each node's RPDO1 and SDO requests."""
        out = [(0x000, 0x7FF), (0x080, 0x7FF), (0x700, 0x780)]   # NMT, SYNC, any heartbeat (0x1016 consumer)
        for n in nodes:
            out += [(0x200 + int(n), 0x7FF), (0x600 + int(n), 0x7FF)]
        return out

    def poll(self, now_ns: int) -> int:
        return 0  # frames arrive in canopen's Notifier thread

    def update(self, now_ns: int) -> None:
        for ax in self.axes:
            ax.update(now_ns)

    def wheel_commands(self) -> tuple[float, float]:
        k = TWO_PI / self.cpr
        a, b = self.axes
        return a.velocity_command * k * self.directions[0], b.velocity_command * k * self.directions[1]

    def publish(self, now_ns: int, angles, speeds) -> None:
        k = self.cpr / TWO_PI
        drop, stats = self.drop, self.bus.stats
        for i, ax in enumerate(self.axes):
            d = self.directions[i]
            for msg in ax.due_frames(now_ns, _i32(angles[i] * k * d), _i32(speeds[i] * k * d)):
                if drop is not None and drop():
                    stats.dropped += 1
                    continue
                send_ok(self.bus, msg)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        notifier = getattr(self.network, "notifier", None)
        if notifier is not None:
            notifier.stop(timeout=1.0)
            self.network.notifier = None
