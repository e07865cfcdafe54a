"""CANopen CiA 402 profile (profile velocity mode) behind :class:`WheelDrive`, via ``canopen``.

Configure time (:meth:`CiA402Drive.prepare`, may block): each node is put in
PRE-OPERATIONAL and set up by :func:`~.cia402_setup.configure_node` (mode 3
confirmed on 0x6061, velocity units read and converted, RPDO1/TPDO1/TPDO2
mappings, transmission types and event timers written and read back, RPDO1
deadline monitoring -- or, on a drive without it, the heartbeat consumer 0x1016
watching the bridge's heartbeat -- and the abort connection option 0x6007), then
NMT START. canopen's Notifier thread receives; our
callbacks only store the latest TPDO / heartbeat / EMCY values (single-slot,
with a counter) and the loop stamps them with its own ``now_ns``.

Run time: every tick one RPDO1 per node (controlword + target velocity),
which also feeds the drive's RPDO timeout; where a node watches our heartbeat
instead, :meth:`poll` sends it (0x700 + ``master_node_id``, NMT state 0x05)
every ``rpdo_deadline_s / 4``: from the loop itself, so a dead or hung loop
stops it. Velocities are converted per node by :mod:`.cia402_units`. The controlword follows the
statusword through the CiA 402 state machine: SWITCH ON DISABLED -(0x06)->
READY TO SWITCH ON -(0x07)-> SWITCHED ON -(0x0F)-> OPERATION ENABLED; FAULT
-> fault reset (0x00 then 0x80: the reset is the rising edge of bit 7) while
arming. The target velocity is non-zero only in OPERATION ENABLED.

Every frame counts, not only the latest of a poll: the callbacks also count
each statusword other than OPERATION ENABLED, each heartbeat other than
OPERATIONAL and each EMCY with an error code, so once armed a fault shown by
any frame halts even if a later frame says healthy. Positions pass the
:class:`~.plausibility.EncoderGate` (an impossible jump halts with the reason).
"""
from __future__ import annotations

import math

import can
import canopen

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import check_positive

from . import cia402_protocol as c
from .bus import CanBus, send_ok
from .canopen_log import limit_canopen_log
from .cia402_setup import ABORT_FAULT, MASTER_NODE_ID, configure_node, read_drive_side_stop
from .cia402_units import check_range, describe_units, units_per_rad_s
from .drive import DriveSetupError, WheelDrive, no_heartbeat
from .plausibility import EncoderGate, GatedFeedback

__all__ = ["CiA402Drive"]

TWO_PI = 2.0 * math.pi


class _Axis:
    __slots__ = ("node", "sign", "tpdo1", "tpdo2", "hb", "emcy", "n1", "n2", "nhb", "nemcy",
                 "bad1", "badhb", "bademcy", "bad1_v", "badhb_v", "bademcy_v", "seenbad",
                 "seen1", "seen2", "seenhb", "t1_ns", "t2_ns", "hb_ns", "state", "cw", "msg", "nmt", "k")

    def __init__(self, node: int, sign: float) -> None:
        self.node, self.sign = node, sign
        # written by the Notifier thread (one attribute store each: atomic under the GIL)
        self.tpdo1 = (0, 0)
        self.tpdo2 = (0, 0)
        self.hb = 0
        self.emcy = (0, 0)
        self.n1 = self.n2 = self.nhb = self.nemcy = 0
        # every unhealthy frame, counted (the value slots above keep only the latest)
        self.bad1 = self.badhb = self.bademcy = 0
        self.bad1_v: tuple[int, int] = (0, 0)   # a refused TPDO1 (statusword, velocity), like tpdo1
        self.badhb_v, self.bademcy_v = 0, (0, 0)
        self.seenbad = (0, 0, 0)
        # loop side
        self.seen1 = self.seen2 = self.seenhb = 0
        self.t1_ns = self.t2_ns = self.hb_ns = 0
        self.state = c.NOT_READY
        self.nmt = 0
        self.cw = c.CW_SHUTDOWN
        self.msg = can.Message(arbitration_id=0x200 + node, data=bytearray(6), is_extended_id=False)
        self.k = 1.0        # device velocity units per rad/s (set from the node's unit objects at prepare)


class CiA402Drive(GatedFeedback, WheelDrive):
    """Left/right CiA 402 drives on ``bus``.

    Parameters
    ----------
    bus : CanBus
    nodes : (int, int)
        Left and right node ids, 1..127.
    wheel_rate_max : float
        Command bound [rad/s].
    counts_per_rev : int
        Position increments per wheel revolution [inc] (velocity unit [inc/s] unless the
        node's 0x6096 / 0x60A9 say otherwise).
    directions : (float, float)
        +1/-1 per wheel.
    heartbeat_timeout_s, feedback_timeout_s, arm_timeout_s : float
        Fault thresholds [s] (heartbeat producer time is ``heartbeat_period_s``).
    heartbeat_period_s : float
        Written to 0x1017 at prepare [s].
    accel : float
        Profile acceleration/deceleration 0x6083/0x6084 [inc/s^2].
    sdo_timeout_s : float
        SDO response timeout at prepare [s] (generous: the vcan VM is slow).
    eds : str
        Path of the EDS (default: the shipped ``cia402_drive.eds``).
    rpdo_deadline_s : float
        RPDO1 deadline written to 0x1400 sub 5 [s]: the drive faults by itself when the
        loop's RPDOs stop for this long (several loop periods). On a drive without that
        object, the heartbeat-consumer time written to 0x1016 instead.
    tpdo_period_s : float
        TPDO1/TPDO2 event timer written to 0x1800/0x1801 sub 5 [s].
    master_node_id : int
        The bridge's own node id [-], 1..127, not a drive's: a drive without RPDO deadline
        monitoring watches this node's heartbeat (0x1016), which :meth:`poll` produces.
    velocity_factor : (int, int), optional
        (numerator, divisor) as 0x6096 would hold it, for a drive that has no 0x6096 / 0x60A9
        but does not take inc/s (device units = inc/s * numerator / divisor). Where the
        node has 0x6096, its value is used, and a different value given here is refused.
    """

    name = "cia402"
    default_nodes = (1, 2)
    node_range = (1, 127)
    summary = ("CiA 402 velocity mode over CANopen (RPDO/TPDO; mapping, units, deadline or heartbeat consumer, "
               "0x6007 written and read back)")
    #: the constructor option that sets the drive-side stop timeout [s]
    drive_side_timeout_option = "rpdo_deadline_s"

    def __init__(self, bus: CanBus, nodes=(1, 2), *, wheel_rate_max: float = 1.0, counts_per_rev: int = 4096,
                 directions=(1.0, 1.0), heartbeat_timeout_s: float = 0.5, feedback_timeout_s: float = 0.25,
                 arm_timeout_s: float = 3.0, heartbeat_period_s: float = 0.1, accel: float = 1e6,
                 sdo_timeout_s: float = 2.0, eds: str | None = None, rpdo_deadline_s: float = 0.2,
                 tpdo_period_s: float = 0.01, master_node_id: int = MASTER_NODE_ID,
                 velocity_factor: tuple[int, int] | None = None) -> None:
        super().__init__()
        left, right = (int(n) for n in nodes)
        if left == right or not (1 <= left <= c.MAX_NODE and 1 <= right <= c.MAX_NODE):
            raise ParameterError(f"nodes={nodes!r}: need two distinct CANopen node ids in 1..{c.MAX_NODE}")
        if any(d not in (1.0, -1.0) for d in directions):
            raise ParameterError(f"directions={directions!r}: each must be +1 or -1")
        if isinstance(counts_per_rev, bool) or int(counts_per_rev) != counts_per_rev or counts_per_rev < 1:
            raise ParameterError(f"counts_per_rev={counts_per_rev!r}: must be an integer >= 1")
        if not 1 <= int(master_node_id) <= c.MAX_NODE or int(master_node_id) in (left, right):
            raise ParameterError(f"master_node_id={master_node_id!r}: must be in 1..{c.MAX_NODE} and not a drive's")
        self.master_id = int(master_node_id)
        self.velocity_factor: tuple[int, int] | None = None
        if velocity_factor is not None:
            num, div = velocity_factor  # a pair, else ValueError (as units_per_rad_s's own unpacking raised)
            self.velocity_factor = (int(num), int(div))
        self.bus = bus
        self.stats = bus.stats
        self.nodes = (left, right)
        self.wheel_rate_max = check_positive("wheel_rate_max", wheel_rate_max)
        self.cpr = int(counts_per_rev)
        self.hb_timeout_ns = int(check_positive("heartbeat_timeout_s", heartbeat_timeout_s) * 1e9)
        self.fb_timeout_ns = int(check_positive("feedback_timeout_s", feedback_timeout_s) * 1e9)
        self.arm_timeout_ns = int(check_positive("arm_timeout_s", arm_timeout_s) * 1e9)
        self.hb_period_ms = int(round(check_positive("heartbeat_period_s", heartbeat_period_s) * 1000))
        self.accel = int(check_positive("accel", accel))
        self.sdo_timeout_s = check_positive("sdo_timeout_s", sdo_timeout_s)
        self.eds = str(eds or c.EDS_PATH)
        self.deadline_ms = int(round(check_positive("rpdo_deadline_s", rpdo_deadline_s) * 1000))
        self.tpdo_ms = int(round(check_positive("tpdo_period_s", tpdo_period_s) * 1000))
        if not 1 <= self.deadline_ms <= 65535 or not 1 <= self.tpdo_ms <= 65535:
            raise ParameterError("rpdo_deadline_s / tpdo_period_s: must be 0.001 .. 65.535 s")
        self.setup: dict = {}          # node -> what configure_node read back
        self.drive_side_stop = "not configured yet"
        self._axes = (_Axis(left, float(directions[0])), _Axis(right, float(directions[1])))
        k = units_per_rad_s(self.cpr, self.velocity_factor)   # until prepare reads the node's own objects
        check_range(k, self.wheel_rate_max)
        for ax in self._axes:
            ax.k = k
        # our heartbeat, produced from poll() once a node consumes it (see prepare)
        self._hb_msg = can.Message(arbitration_id=0x700 + self.master_id, data=bytearray((c.NMT_OPERATIONAL,)),
                                   is_extended_id=False)
        self.hb_produce_ns = 0          # 0: no node watches our heartbeat
        self._hb_due_ns: int | None = None
        self.network, self.remote = self._connect(bus)
        self._arming = self._armed = False
        self._arm_ns = 0
        self._fault: str | None = None
        self._closed = False
        self.gate = EncoderGate(self.wheel_rate_max)

    def _connect(self, bus: CanBus):
        """canopen Network on ``bus`` with our subscriptions and one RemoteNode (SDO client) per drive."""
        network, remote = canopen.Network(bus), {}
        self.log_limiter = limit_canopen_log()   # canopen logs one line per frame it fails on
        self._log_base = self.log_limiter.count
        for ax in self._axes:
            # ours first: canopen's own EMCY / heartbeat callbacks raise on a short frame, and the
            # network then skips the callbacks after theirs (ours would miss, and not count, it)
            network.subscribe(0x180 + ax.node, self._on_frame(ax, "tpdo1"))
            network.subscribe(0x280 + ax.node, self._on_frame(ax, "tpdo2"))
            network.subscribe(0x700 + ax.node, self._on_frame(ax, "hb"))
            network.subscribe(0x080 + ax.node, self._on_frame(ax, "emcy"))
            node = canopen.RemoteNode(ax.node, self.eds)
            node.sdo.RESPONSE_TIMEOUT = self.sdo_timeout_s
            network.add_node(node)
            remote[ax.node] = node
        network.connect()
        return network, remote

    @staticmethod
    def filters(nodes) -> list[tuple[int, int]]:
        """Receive filters: EMCY, TPDO1, TPDO2, SDO response, heartbeat of each node."""
        out = []
        for n in nodes:
            n = int(n)
            out += [(base + n, 0x7FF) for base in (0x080, 0x180, 0x280, 0x580, 0x700)]
        return out

    # -- Notifier thread ---------------------------------------------------------------
    #: frame kind -> (decoder, attribute for the value, attribute for the count, "unhealthy?" or None)
    _FRAME_KINDS = {
        "tpdo1": (c.decode_tpdo1, "tpdo1", "n1", lambda v: c.state_of(v[0]) != c.OPERATION_ENABLED),
        "tpdo2": (c.decode_tpdo2, "tpdo2", "n2", None),
        "hb": (c.decode_heartbeat, "hb", "nhb", lambda v: v != c.NMT_OPERATIONAL),
        "emcy": (c.decode_emcy, "emcy", "nemcy", lambda v: v[0] != 0),
    }

    def _on_frame(self, ax: _Axis, kind: str):
        """A canopen subscriber for one node's frames of ``kind`` (any other kind: EMCY)."""
        stats = self.stats
        kind = kind if kind in self._FRAME_KINDS else "emcy"
        decode, value_attr, count_attr, unhealthy = self._FRAME_KINDS[kind]
        bad_attr = "bad" + kind[-1] if kind == "tpdo1" else "bad" + kind

        def cb(can_id, data, timestamp):
            v = decode(data)
            if v is None:
                stats.ignored_malformed += 1
                return
            if unhealthy is not None and unhealthy(v):
                setattr(ax, bad_attr + "_v", v)           # value first: the count publishes it
                setattr(ax, bad_attr, getattr(ax, bad_attr) + 1)
            setattr(ax, value_attr, v)
            setattr(ax, count_attr, getattr(ax, count_attr) + 1)
        return cb

    # -- configure time ----------------------------------------------------------------
    def prepare(self) -> None:
        """SDO setup of both nodes (:func:`~.cia402_setup.configure_node`), then NMT START. Blocks; DriveSetupError."""
        stops = []
        for ax in self._axes:
            node = self.remote[ax.node]
            try:
                node.nmt.state = "PRE-OPERATIONAL"
            except can.CanError as e:
                raise DriveSetupError(f"node {ax.node}: NMT PRE-OPERATIONAL failed ({e})") from None
            got = configure_node(node.sdo, ax.node, deadline_ms=self.deadline_ms, tpdo_ms=self.tpdo_ms,
                                 heartbeat_ms=self.hb_period_ms, accel=self.accel, master_id=self.master_id)
            ax.k = self._units_of(ax.node, got)
            self.setup[ax.node] = got
            if got["stop"] == "heartbeat_consumer":
                stops.append(f"node {ax.node}: heartbeat consumer 0x1016 sub {got['consumer'][0]} watches node "
                             f"{self.master_id} for {self.deadline_ms} ms")
            else:
                stops.append(f"node {ax.node}: RPDO1 deadline {self.deadline_ms} ms")
        if any(self.setup[n]["stop"] == "heartbeat_consumer" for n in self.nodes):
            # a quarter of the consumer time: three heartbeats may be late or lost before the drive stops
            self.hb_produce_ns = max(1, self.deadline_ms // 4) * 1_000_000
            # one now: the consumer starts watching at the first heartbeat (CiA 301), which must come before
            # OPERATION ENABLED, or a loop that dies while arming would never be noticed
            send_ok(self.bus, self._hb_msg)
        self.drive_side_stop = f"configured: {'; '.join(stops)}; abort option 0x6007 = {ABORT_FAULT} (fault)"
        for ax in self._axes:
            self.remote[ax.node].nmt.state = "OPERATIONAL"

    def read_drive_side_stop(self) -> dict:
        """{node: what it will do by itself when the loop dies} (:func:`~.cia402_setup.read_drive_side_stop`).

        For a bring-up check, before or after :meth:`prepare`; blocks (SDO); DriveSetupError.
        """
        return {n: read_drive_side_stop(self.remote[n].sdo, n, self.master_id) for n in self.nodes}

    def _units_of(self, node: int, got: dict) -> float:
        """Velocity units per rad/s of ``node`` from what it reported; DriveSetupError if unusable."""
        factor, si = got["velocity_factor"], got["si_unit_velocity"]
        if factor is None:
            factor = self.velocity_factor
        elif self.velocity_factor is not None and factor != self.velocity_factor:
            raise DriveSetupError(f"node {node}: velocity factor 0x6096 = {factor[0]}/{factor[1]}, the robot says "
                                  f"{self.velocity_factor[0]}/{self.velocity_factor[1]}")
        try:
            k = units_per_rad_s(self.cpr, factor, si)
            check_range(k, self.wheel_rate_max)
        except ParameterError as e:
            raise DriveSetupError(f"node {node}: {e}") from None
        got["velocity_units"] = describe_units(factor, si, k)
        return k

    # -- WheelDrive --------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, now_ns: int) -> None:
        self._arm_ns = now_ns
        self._arming = True
        self._armed = False
        self._fault = None

    def disarm(self, now_ns: int) -> None:
        """Zero velocity and SHUTDOWN (power stage off, READY TO SWITCH ON)."""
        for ax in self._axes:
            ax.cw = c.CW_SHUTDOWN
        self._arming = self._armed = False
        self.send_wheel_rates(0.0, 0.0)

    def clear_faults(self, now_ns: int) -> None:
        self.arm(now_ns)  # arming resets faults on the rising edge of bit 7

    def poll(self, now_ns: int) -> int:
        if self.hb_produce_ns:
            self._produce_heartbeat(now_ns)
        n = 0
        fb = self.feedback
        got = False
        armed = self._armed
        for i, ax in enumerate(self._axes):
            if ax.n1 != ax.seen1:
                n += ax.n1 - ax.seen1
                ax.seen1 = ax.n1
                sw, vel = ax.tpdo1
                ax.state = c.state_of(sw)
                ax.t1_ns = now_ns
                fb.vel[i] = vel * ax.sign / ax.k
            if ax.n2 != ax.seen2:
                n += ax.n2 - ax.seen2
                ax.seen2 = ax.n2
                pos = ax.tpdo2[0] * ax.sign * TWO_PI / self.cpr
                if self._gate(i, ax.node, "position", pos, fb.vel[i] if fb.vel[i] == fb.vel[i] else None, now_ns):
                    fb.pos[i] = pos
                    ax.t2_ns = now_ns
                    got = True
            if ax.nhb != ax.seenhb:
                n += ax.nhb - ax.seenhb
                ax.seenhb = ax.nhb
                ax.nmt = ax.hb
                ax.hb_ns = now_ns
            bad = (ax.bad1, ax.badhb, ax.bademcy)
            if bad != ax.seenbad:
                if armed and self._fault is None:
                    self._fault = self._frame_fault(ax, bad)
                    self._armed = False  # latched: a later "healthy" frame cannot undo it
                ax.seenbad = bad
        if got:
            fb.stamp_ns = now_ns
            fb.count += 1
        self.stats.library_errors = self.log_limiter.count - self._log_base
        self._next_controlwords()
        return n

    def _produce_heartbeat(self, now_ns: int) -> None:
        """Our heartbeat every ``hb_produce_ns`` [ns] of loop time (a failed send shows in the bus counters)."""
        due = self._hb_due_ns
        if due is None or now_ns >= due:
            send_ok(self.bus, self._hb_msg)
            self._hb_due_ns = now_ns + self.hb_produce_ns

    @staticmethod
    def _frame_fault(ax: _Axis, bad: tuple) -> str:
        """Why an armed axis halts: the unhealthy frames counted since the last poll."""
        b1, bhb, bemcy = ax.seenbad
        if bad[0] != b1:
            st = c.state_of(ax.bad1_v[0])
            if st == c.FAULT:
                return f"node {ax.node} in FAULT (EMCY 0x{ax.emcy[0]:04x})"
            return f"node {ax.node} left OPERATION ENABLED ({c.STATE_NAMES[st]})"
        if bad[1] != bhb:
            return f"node {ax.node} NMT state 0x{ax.badhb_v:02x}, not OPERATIONAL"
        code, reg = ax.bademcy_v
        return f"node {ax.node} EMCY 0x{code:04x} (error register 0x{reg:02x})"

    def _next_controlwords(self) -> None:
        all_enabled = True
        for ax in self._axes:
            s = ax.state
            if not self._arming and not self._armed:
                ax.cw = c.CW_SHUTDOWN if s != c.FAULT else c.CW_DISABLE_VOLTAGE
                all_enabled = False
                continue
            if s == c.FAULT:
                # fault reset acts on the rising edge of bit 7: alternate 0x00 / 0x80 while arming
                ax.cw = (c.CW_FAULT_RESET if ax.cw != c.CW_FAULT_RESET else c.CW_DISABLE_VOLTAGE) if self._arming \
                    else c.CW_DISABLE_VOLTAGE
            elif s == c.SWITCH_ON_DISABLED:
                ax.cw = c.CW_SHUTDOWN
            elif s == c.READY_TO_SWITCH_ON:
                ax.cw = c.CW_SWITCH_ON
            elif s in (c.SWITCHED_ON, c.OPERATION_ENABLED):
                ax.cw = c.CW_ENABLE_OPERATION
            elif s == c.QUICK_STOP_ACTIVE:
                ax.cw = c.CW_DISABLE_VOLTAGE
            all_enabled = all_enabled and s == c.OPERATION_ENABLED and ax.nmt == c.NMT_OPERATIONAL \
                and ax.t1_ns >= self._arm_ns and ax.t1_ns != 0
        if self._arming and all_enabled:
            self._arming = False
            self._armed = True

    def send_wheel_rates(self, left: float, right: float) -> bool:
        m = self.wheel_rate_max
        ok = True
        for ax, w in ((self._axes[0], left), (self._axes[1], right)):
            if not math.isfinite(w):
                w = 0.0
            elif w > m:
                w = m
            elif w < -m:
                w = -m
            target = int(round(w * ax.sign * ax.k)) if self._armed and ax.state == c.OPERATION_ENABLED else 0
            c.RPDO1.pack_into(ax.msg.data, 0, ax.cw, target)
            ok = send_ok(self.bus, ax.msg) and ok
        return ok

    def health(self, now_ns: int) -> str | None:
        if self._fault is not None:
            return self._fault
        if self._arming:
            if now_ns - self._arm_ns > self.arm_timeout_ns:
                a, b = self._axes
                silent = [ax.node for ax in self._axes if ax.hb_ns == 0]
                self._fault = (f"arming timed out after {self.arm_timeout_ns / 1e9:g} s: " + (
                    no_heartbeat(silent, self.bus) if silent else
                    f"node {a.node} {c.STATE_NAMES[a.state]} (NMT 0x{a.nmt:02x}), node {b.node} "
                    f"{c.STATE_NAMES[b.state]} (NMT 0x{b.nmt:02x})"))
            return self._fault
        if not self._armed:
            return "not armed"
        for ax in self._axes:
            if now_ns - ax.hb_ns > self.hb_timeout_ns:
                self._fault = f"node {ax.node} heartbeat missing for {(now_ns - ax.hb_ns) / 1e9:.3f} s"
            elif ax.nmt != c.NMT_OPERATIONAL:
                self._fault = f"node {ax.node} NMT state 0x{ax.nmt:02x}, not OPERATIONAL"
            elif ax.state == c.FAULT:
                self._fault = f"node {ax.node} in FAULT (EMCY 0x{ax.emcy[0]:04x})"
            elif ax.state != c.OPERATION_ENABLED:
                self._fault = f"node {ax.node} left OPERATION ENABLED ({c.STATE_NAMES[ax.state]})"
            elif now_ns - ax.t2_ns > self.fb_timeout_ns or now_ns - ax.t1_ns > self.fb_timeout_ns:
                self._fault = f"node {ax.node} TPDOs missing for {(now_ns - min(ax.t1_ns, ax.t2_ns)) / 1e9:.3f} s"
            if self._fault is not None:
                self._armed = False
                return self._fault
        return None

    def close(self) -> None:
        """Stop canopen's Notifier (the bus stays open: it belongs to the caller)."""
        if self._closed:
            return
        self._closed = True
        notifier = getattr(self.network, "notifier", None)
        if notifier is not None:
            notifier.stop(timeout=1.0)
            self.network.notifier = None
