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
"""
from __future__ import annotations

import math

import can

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import CanBus, send_ok

__all__ = ["ODriveAxisEmulator", "ODriveEmulators", "ODrive05Emulators"]

TWO_PI = 2.0 * math.pi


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
        self.wd_error = p.WATCHDOG_TIMER_EXPIRED_05 if self.legacy else p.WATCHDOG_TIMER_EXPIRED
        self.wd_ns = int(watchdog_timeout_s * 1e9)
        self.hb_ns = int(heartbeat_period_s * 1e9)
        self.enc_ns = int(encoder_period_s * 1e9)
        self.vel_limit = float(vel_limit)
        self.state = p.AXIS_IDLE
        self.error = 0
        self.control_mode = p.CONTROL_VELOCITY
        self.input_mode = p.INPUT_PASSTHROUGH
        self.input_vel = 0.0          # [rev/s]
        self.last_feed_ns = 0
        self.next_hb_ns = 0
        self.next_enc_ns = 0
        self.commands = 0             # frames acted on
        self.ignored = 0              # frames for this node it did not understand
        self._hb = can.Message(arbitration_id=p.arb_id(node, p.HEARTBEAT), data=bytearray(8), is_extended_id=False)
        self._enc = can.Message(arbitration_id=p.arb_id(node, p.GET_ENCODER_ESTIMATES), data=bytearray(8),
                                is_extended_id=False)

    @property
    def velocity_command(self) -> float:
        """What the motor is told to turn at now [rev/s]: 0 unless closed loop."""
        if self.state != p.AXIS_CLOSED_LOOP:
            return 0.0
        v = self.input_vel
        return self.vel_limit if v > self.vel_limit else (-self.vel_limit if v < -self.vel_limit else v)

    def inject_error(self, bits: int) -> None:
        """Latch ``bits`` in the axis error and disarm, as a real fault would."""
        self.error |= int(bits)
        self.state = p.AXIS_IDLE
        self.input_vel = 0.0

    def handle(self, msg: can.Message, now_ns: int) -> can.Message | None:
        """Act on one frame addressed to this node; returns the reply to send, if any."""
        cmd = msg.arbitration_id & 0x1F
        data = msg.data
        if self.legacy:
            self.last_feed_ns = now_ns  # 0.5.x: do_command() feeds the watchdog first, for any frame
        if cmd == p.GET_VERSION and not msg.is_remote_frame and len(data) == 0:
            if self.legacy:
                self.ignored += 1  # 0.5.x: the CANopen NMT slot, ignored
                return None
            self.commands += 1
            reply = bytes((2, 3, 6, 0) + self.firmware + (0,))
            return can.Message(arbitration_id=msg.arbitration_id, data=reply, is_extended_id=False)
        want = 4 if cmd == p.SET_AXIS_STATE else p.DLC.get(cmd)  # the firmware reads only bits 0..31
        if msg.is_remote_frame or want is None or len(data) < want or cmd == p.GET_VERSION:
            self.ignored += 1
            return None
        self.commands += 1
        if cmd == p.SET_INPUT_VEL:
            v, _ = p.FLOAT2_FMT.unpack_from(data, 0)
            if math.isfinite(v):
                self.input_vel = v
                self.last_feed_ns = now_ns
        elif cmd == p.SET_AXIS_STATE:
            (req,) = p.U32_FMT.unpack_from(data, 0)
            self.last_feed_ns = now_ns
            if req == p.AXIS_CLOSED_LOOP:
                if self.error == 0:  # a latched error refuses closed loop, as on the real drive
                    self.state = p.AXIS_CLOSED_LOOP
                    self.input_vel = 0.0
            elif req == p.AXIS_IDLE:
                self.state = p.AXIS_IDLE
        elif cmd == p.SET_CONTROLLER_MODE:
            self.control_mode, self.input_mode = p.U32X2_FMT.unpack_from(data, 0)
        elif cmd == p.CLEAR_ERRORS:
            self.error = 0
        elif cmd == p.ESTOP:
            self.inject_error(p.ESTOP_REQUESTED)
        else:
            self.commands -= 1
            self.ignored += 1  # our own cyclic ids sent by someone else
        return None

    def update(self, now_ns: int) -> None:
        """Run the watchdog at ``now_ns`` [ns] (0.5.x: in every state; 0.6: in closed loop)."""
        if (self.wd_ns and (self.legacy or self.state == p.AXIS_CLOSED_LOOP)
                and now_ns - self.last_feed_ns > self.wd_ns and not self.error & self.wd_error):
            self.inject_error(self.wd_error)

    def due_frames(self, now_ns: int, pos_rev: float, vel_rev_s: float) -> list[can.Message]:
        """Heartbeat / encoder frames due at ``now_ns`` [ns], for wheel ``pos`` [rev], ``vel`` [rev/s]."""
        out = []
        if now_ns >= self.next_hb_ns:
            p.HEARTBEAT_FMT.pack_into(self._hb.data, 0, self.error & 0xFFFFFFFF, self.state, 0, 0)
            out.append(self._hb)
            self.next_hb_ns = _next_due(self.next_hb_ns, self.hb_ns, now_ns)
        if now_ns >= self.next_enc_ns:
            p.FLOAT2_FMT.pack_into(self._enc.data, 0, pos_rev, vel_rev_s)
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
        return [p.node_filter(int(n)) for n in nodes]

    def poll(self, now_ns: int) -> int:
        """Take in every waiting frame [-]."""
        n = 0
        by_node, drop, stats = self._by_node, self.drop, self.bus.stats
        for msg in self.bus.drain():
            n += 1
            if msg.is_error_frame or msg.is_extended_id:
                continue
            ax = by_node.get(msg.arbitration_id >> 5)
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
