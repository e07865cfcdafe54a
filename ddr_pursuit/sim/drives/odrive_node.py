"""ODrive CAN Simple node emulator (firmware 0.6, or 0.5.x with ``firmware=(0, 5, 6)``).

One :class:`ODriveAxisEmulator` per node: the axis state machine (IDLE <->
CLOSED_LOOP_CONTROL), Get_Version (0.6 only: 0.5.x ignores id 0x00, its CANopen
NMT slot), the watchdog, Estop, Clear_Errors, the 0.1 s heartbeat and the 0.01 s
encoder estimates. Like a stock ODrive the watchdog is **off** unless
``watchdog_timeout_s`` is given (``enable_watchdog = False`` out of the box), so a
test shows the bridge's watchdog probe is needed. 0.6: Set_Input_Vel and
Set_Axis_State feed it, expiry in closed loop latches WATCHDOG_TIMER_EXPIRED
(0x01000000) and drops to IDLE. 0.5.x (fw-v0.5.6 ``CANSimple::do_command`` /
``Axis::watchdog_check``): every frame to the axis feeds it, it runs in every state,
and expiry latches 0x800. :class:`ODriveEmulators` puts
several axes on one bus and is what :class:`sim.drives.bench.DriveBench` drives.
Time is the ``now_ns`` [ns] given by the caller.

The emulator takes nothing from the bridge's protocol module: its ids, layouts and numbers are ODrive's
(:mod:`.odrive_wire`, from ODrive's enums and DBC) and cantools encodes and decodes its frames, so the
CAN SIL checks the bridge's own packing against an independent one.
"""
from __future__ import annotations

import math

import can

from ddr_pursuit.bridge.can.bus import CanBus, send_ok

from . import odrive_wire as w

__all__ = ["ODriveAxisEmulator", "ODriveEmulators", "ODrive05Emulators"]

TWO_PI = 2.0 * math.pi
_VERSION_FIELDS = ("Protocol_Version", "Hw_Version_Major", "Hw_Version_Minor", "Hw_Version_Variant",
                   "Fw_Version_Major", "Fw_Version_Minor", "Fw_Version_Revision", "Fw_Version_Unreleased")


def _next_due(due: int, period: int, now_ns: int) -> int:
    """Next deadline on the grid ``due + k period`` [ns] (absolute: no drift); restart if a period was missed."""
    due += period
    return due if due > now_ns else now_ns + period


class ODriveAxisEmulator:
    """One ODrive axis.

    Parameters
    ----------
    node : int
        Node id 0..63.
    watchdog_timeout_s : float
        Watchdog timeout [s]; 0 (stock) disables it.
    firmware : (int, int, int)
        Firmware version (major, minor, revision); minor 5 behaves like 0.5.x.
    heartbeat_period_s, encoder_period_s : float
        Cyclic message periods [s].
    vel_limit : float
        Velocity limit [rev/s]; larger inputs are clipped (ODrive's vel_limit).
    """

    def __init__(self, node: int, *, watchdog_timeout_s: float = 0.0, heartbeat_period_s: float = 0.1,
                 encoder_period_s: float = 0.01, vel_limit: float = math.inf, firmware=(0, 6, 11)) -> None:
        self.node = int(node)
        self.firmware = tuple(int(v) for v in firmware)
        self.legacy = self.firmware[:2] < (0, 6)
        self.wd_error = w.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED if self.legacy else w.ODRIVE_ERROR_WATCHDOG_TIMER_EXPIRED
        self.estop_error = w.AXIS_ERROR_ESTOP_REQUESTED if self.legacy else w.ODRIVE_ERROR_ESTOP_REQUESTED
        self.wd_ns = int(watchdog_timeout_s * 1e9)
        self.hb_ns = int(heartbeat_period_s * 1e9)
        self.enc_ns = int(encoder_period_s * 1e9)
        self.vel_limit = float(vel_limit)
        self.state = w.AXIS_IDLE
        self.error = 0
        self.control_mode = w.VELOCITY_CONTROL
        self.input_mode = w.INPUT_PASSTHROUGH
        self.input_vel = 0.0          # [rev/s]
        self.last_feed_ns = 0
        self.next_hb_ns = 0
        self.next_enc_ns = 0
        self.commands = 0             # frames acted on
        self.ignored = 0              # frames for this node it did not understand
        hb, enc = w.CMD["Heartbeat"], w.CMD["Get_Encoder_Estimates"]
        self._hb_msg, self._enc_msg = w.message(hb, self.legacy), w.message(enc, self.legacy)
        self._hb = can.Message(arbitration_id=w.frame_id(node, hb), data=bytearray(8), is_extended_id=False)
        self._enc = can.Message(arbitration_id=w.frame_id(node, enc), data=bytearray(8), is_extended_id=False)
        self._hb_sig = {s.name: 0 for s in self._hb_msg.signals}  # refilled in place each heartbeat
        self._enc_sig = {"Pos_Estimate": 0.0, "Vel_Estimate": 0.0}

    @property
    def velocity_command(self) -> float:
        """What the motor is told to turn at now [rev/s]: 0 unless closed loop."""
        if self.state != w.AXIS_CLOSED_LOOP_CONTROL:
            return 0.0
        v = self.input_vel
        return self.vel_limit if v > self.vel_limit else (-self.vel_limit if v < -self.vel_limit else v)

    def inject_error(self, bits: int) -> None:
        """Latch ``bits`` in the axis error and disarm, as a real fault would."""
        self.error |= int(bits)
        self.state = w.AXIS_IDLE
        self.input_vel = 0.0

    def handle(self, msg: can.Message, now_ns: int) -> can.Message | None:
        """Act on one frame addressed to this node; returns the reply to send, if any."""
        cmd = w.command_of(msg.arbitration_id)
        data = msg.data
        if self.legacy:
            self.last_feed_ns = now_ns  # 0.5.x: do_command() feeds the watchdog first, for any frame
        want = w.min_length(cmd, self.legacy)  # None: a command this firmware line does not speak
        if cmd == w.CMD["Get_Version"] and want is not None and not msg.is_remote_frame and len(data) == 0:
            self.commands += 1  # the request is DLC 0; the reply is the 8-byte message
            reply = w.message(cmd, False).encode(dict(zip(_VERSION_FIELDS, (2, 3, 6, 0) + self.firmware + (0,))))
            return can.Message(arbitration_id=msg.arbitration_id, data=reply, is_extended_id=False)
        if msg.is_remote_frame or want is None or len(data) < want or cmd == w.CMD["Get_Version"]:
            self.ignored += 1
            return None
        self.commands += 1
        if not self._act(cmd, w.decode(cmd, self.legacy, bytes(data)), now_ns):
            self.commands -= 1
            self.ignored += 1  # our own cyclic ids sent by someone else
        return None

    def _act(self, cmd: int, sig: dict[str, float], now_ns: int) -> bool:
        """Carry out one decoded command; False for one an axis does not act on (its own cyclic ids)."""
        if cmd == w.CMD["Set_Input_Vel"]:
            v = sig["Input_Vel"]
            if math.isfinite(v):
                self.input_vel = v
                self.last_feed_ns = now_ns
        elif cmd == w.CMD["Set_Axis_State"]:
            req = sig["Axis_Requested_State"]
            self.last_feed_ns = now_ns
            if req == w.AXIS_CLOSED_LOOP_CONTROL:
                if self.error == 0:  # a latched error refuses closed loop, as on the real drive
                    self.state = w.AXIS_CLOSED_LOOP_CONTROL
                    self.input_vel = 0.0
            elif req == w.AXIS_IDLE:
                self.state = w.AXIS_IDLE
        elif cmd == w.CMD["Set_Controller_Mode"]:
            self.control_mode, self.input_mode = int(sig["Control_Mode"]), int(sig["Input_Mode"])
        elif cmd == w.CMD["Clear_Errors"]:
            self.error = 0
        elif cmd == w.CMD["Estop"]:
            self.inject_error(self.estop_error)
        else:
            return False
        return True

    def update(self, now_ns: int) -> None:
        """Run the watchdog at ``now_ns`` [ns] (0.5.x: in every state; 0.6: in closed loop)."""
        if (self.wd_ns and (self.legacy or self.state == w.AXIS_CLOSED_LOOP_CONTROL)
                and now_ns - self.last_feed_ns > self.wd_ns and not self.error & self.wd_error):
            self.inject_error(self.wd_error)

    def due_frames(self, now_ns: int, pos_rev: float, vel_rev_s: float) -> list[can.Message]:
        """Heartbeat / encoder frames due at ``now_ns`` [ns], for wheel ``pos`` [rev], ``vel`` [rev/s]."""
        out = []
        if now_ns >= self.next_hb_ns:
            hb = self._hb_sig
            hb["Axis_Error"], hb["Axis_State"] = self.error & 0xFFFFFFFF, self.state
            self._hb.data[:] = self._hb_msg.encode(hb)
            out.append(self._hb)
            self.next_hb_ns = _next_due(self.next_hb_ns, self.hb_ns, now_ns)
        if now_ns >= self.next_enc_ns:
            enc = self._enc_sig
            enc["Pos_Estimate"], enc["Vel_Estimate"] = pos_rev, vel_rev_s
            self._enc.data[:] = self._enc_msg.encode(enc, strict=False)  # a non-finite estimate goes out as is
            out.append(self._enc)
            self.next_enc_ns = _next_due(self.next_enc_ns, self.enc_ns, now_ns)
        return out


class ODriveEmulators:
    """Left and right ODrive axes on one bus (the drive side of the SIL).

    ``directions`` must match the bridge's (+1/-1 motor turns per wheel turn).
    ``drop`` is an optional callable returning True to drop a frame (fault injection).
    """

    name = "odrive"

    def __init__(self, bus: CanBus, nodes=(0, 1), *, directions=(1.0, 1.0), drop=None, **axis_kw) -> None:
        self.bus = bus
        self.axes = tuple(ODriveAxisEmulator(n, **axis_kw) for n in nodes)
        self._by_node = {ax.node: ax for ax in self.axes}
        self.directions = tuple(float(d) for d in directions)
        self.drop = drop

    @staticmethod
    def filters(nodes) -> list[tuple[int, int]]:
        """Drive-side receive filters: every command id of each node."""
        return [(w.frame_id(int(n), 0), 0x7E0) for n in nodes]  # the node's 6 id bits, any command

    def poll(self, now_ns: int) -> int:
        """Take in every waiting frame [-]."""
        n = 0
        by_node, drop, stats = self._by_node, self.drop, self.bus.stats
        for msg in self.bus.drain():
            n += 1
            if msg.is_error_frame or msg.is_extended_id:
                continue
            ax = by_node.get(w.node_of(msg.arbitration_id))
            if ax is None:
                continue
            if drop is not None and drop():
                stats.dropped += 1
                continue
            reply = ax.handle(msg, now_ns)
            if reply is not None:
                send_ok(self.bus, reply)
        return n

    def update(self, now_ns: int) -> None:
        for ax in self.axes:
            ax.update(now_ns)

    def wheel_commands(self) -> tuple[float, float]:
        """(left, right) wheel speed commands [rad/s]."""
        a, b = self.axes
        d = self.directions
        return a.velocity_command * TWO_PI * d[0], b.velocity_command * TWO_PI * d[1]

    def publish(self, now_ns: int, angles, speeds) -> None:
        """Send what is due for wheel ``angles`` [rad] and ``speeds`` [rad/s] (left, right)."""
        drop, stats = self.drop, self.bus.stats
        for i, ax in enumerate(self.axes):
            k = self.directions[i] / TWO_PI
            for msg in ax.due_frames(now_ns, angles[i] * k, speeds[i] * k):
                if drop is not None and drop():
                    stats.dropped += 1
                    continue
                send_ok(self.bus, msg)

    def close(self) -> None:
        return None


class ODrive05Emulators(ODriveEmulators):
    """Two axes running firmware 0.5.6 (ODrive v3.6): no Get_Version, watchdog error 0x800."""

    name = "odrive05"

    def __init__(self, bus: CanBus, nodes=(0, 1), **kw) -> None:
        kw.setdefault("firmware", (0, 5, 6))
        super().__init__(bus, nodes, **kw)
