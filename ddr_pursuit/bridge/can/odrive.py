"""ODrive CAN Simple profile (firmware 0.6): two axes (left, right node) behind :class:`WheelDrive`.

Arming runs three checked phases (non-blocking, on the injected clock):

1. **version**: Get_Version (cmd 0x00, DLC 0) to both nodes; the firmware must
   answer 0.6.x within ``version_timeout_s``. A node that sends heartbeats but never
   answers is 0.5.x or older (id 0x00 is the CANopen NMT slot there, ignored):
   refused with the advice to choose the ``odrive05`` profile.
2. **watchdog probe**: a stock ODrive has its watchdog off (``enable_watchdog =
   False``, ``watchdog_timeout = 0``), and 0.5.x cannot set it over CAN, so the
   profile verifies it by behaviour: closed loop at zero velocity, then *no*
   setpoint; each axis must drop out with the watchdog error bit within
   ``watchdog_probe_s``. If not, arming is refused with the one-time odrivetool
   setup, unless ``allow_no_watchdog`` (then :attr:`drive_side_stop` says so).
3. **closed loop**: Clear_Errors, Set_Controller_Mode(VELOCITY, input mode),
   Set_Axis_State(CLOSED_LOOP); *armed* once both heartbeats report
   CLOSED_LOOP_CONTROL with no axis error.

Each control tick then sends one Set_Input_Vel per axis, which feeds the (verified)
watchdog: if the loop dies, the drives stop by themselves (never a background
periodic task). Outgoing frames are preallocated and filled with ``struct.pack_into``.

Every frame of a poll counts, not only the last: once armed, a heartbeat with
an axis error or a state other than CLOSED_LOOP latches the fault at once, so
a later (or forged) "healthy" heartbeat in the same poll cannot hide it.
Encoder estimates pass the :class:`~.plausibility.EncoderGate` (a non-finite,
huge or impossible reading halts with the reason; it never reaches odometry).
"""
from __future__ import annotations

import math

import can

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import check_positive

from . import odrive_protocol as p
from .bus import CanBus, send_ok
from .drive import WheelDrive, no_heartbeat
from .plausibility import EncoderGate, GatedFeedback

__all__ = ["ODriveDrive", "TWO_PI", "WATCHDOG_SETUP"]

TWO_PI = 2.0 * math.pi
#: the one-time setup the watchdog probe asks for (both firmware lines; 0.5.x cannot do it over CAN)
WATCHDOG_SETUP = ("one-time setup with odrivetool: odrv0.axisN.config.watchdog_timeout = 0.2, then "
                  "odrv0.axisN.config.enable_watchdog = True for both axes, odrv0.save_configuration()")
_VERSION, _PROBE, _CLOSING = 1, 2, 3   # arming phases


def _msg(node: int, cmd: int) -> can.Message:
    return can.Message(arbitration_id=p.arb_id(node, cmd), data=bytearray(p.DLC[cmd]), is_extended_id=False)


class _Axis:
    """What we know of one ODrive axis (updated by ``poll``)."""

    __slots__ = ("node", "sign", "error", "state", "hb_ns", "hb_count", "enc_ns", "firmware", "tripped", "req_ns")

    def __init__(self, node: int, sign: float) -> None:
        self.node, self.sign = node, sign
        self.firmware: tuple[int, int, int] | None = None   # (major, minor, revision) from Get_Version
        self.tripped = False           # the watchdog probe saw this axis drop out
        self.req_ns = 0                # when closed loop was last requested
        self.error, self.state = 0, 0
        self.hb_ns = self.enc_ns = 0   # now_ns of the poll that brought the last one (0 = never)
        self.hb_count = 0


class ODriveDrive(GatedFeedback, WheelDrive):
    """Left/right ODrive axes on ``bus``.

    Parameters
    ----------
    bus : CanBus
        Opened with :meth:`filters` (or wider; other frames are ignored and counted).
    nodes : (int, int)
        Left and right node ids, 0..63.
    wheel_rate_max : float
        Command bound [rad/s]; commands are clipped to it.
    directions : (float, float)
        +1/-1 per wheel: motor turns per wheel turn sign (a mirrored right motor is -1).
    heartbeat_timeout_s : float
        A heartbeat older than this is a fault [s] (ODrive sends one every 0.1 s).
    feedback_timeout_s : float
        Encoder estimates older than this are a fault once armed [s] (sent every 0.01 s).
    arm_timeout_s : float
        Both axes must reach CLOSED_LOOP within this after :meth:`arm` [s].
    input_mode : int
        ``INPUT_PASSTHROUGH`` (1) or ``INPUT_VEL_RAMP`` (2).
    allow_no_watchdog : bool
        Skip the watchdog probe and arm a drive whose own stop is not verified.
    watchdog_probe_s : float
        How long the probe waits for each axis to drop out [s] (> the configured
        ``watchdog_timeout`` + one heartbeat period).
    version_timeout_s : float
        How long to wait for the Get_Version replies [s].
    """

    name = "odrive"
    default_nodes = (0, 1)
    node_range = (0, 63)
    summary = "ODrive CAN Simple, firmware 0.6 (axis velocity control; watchdog verified at arming)"
    #: firmware (major, minor) this profile speaks; None: expects no Get_Version reply (0.5.x)
    firmware_line: tuple[int, int] | None = (0, 6)
    #: the axis error bit of an expired watchdog
    watchdog_error = p.WATCHDOG_TIMER_EXPIRED
    #: the profile verifies a drive-side stop at arming (``allow_no_watchdog`` skips it)
    checks_drive_side_stop = True

    def __init__(self, bus: CanBus, nodes=(0, 1), *, wheel_rate_max: float = 1.0, directions=(1.0, 1.0),
                 heartbeat_timeout_s: float = 0.5, feedback_timeout_s: float = 0.25,
                 arm_timeout_s: float = 3.0, input_mode: int = p.INPUT_PASSTHROUGH,
                 allow_no_watchdog: bool = False, watchdog_probe_s: float = 1.0,
                 version_timeout_s: float = 0.5) -> None:
        super().__init__()
        left, right = (int(n) for n in nodes)
        if left == right or not (0 <= left <= p.MAX_NODE and 0 <= right <= p.MAX_NODE):
            raise ParameterError(f"nodes={nodes!r}: need two distinct ODrive node ids in 0..{p.MAX_NODE}")
        if any(d not in (1.0, -1.0) for d in directions):
            raise ParameterError(f"directions={directions!r}: each must be +1 or -1")
        if input_mode not in (p.INPUT_PASSTHROUGH, p.INPUT_VEL_RAMP):
            raise ParameterError(f"input_mode={input_mode!r}: must be 1 (PASSTHROUGH) or 2 (VEL_RAMP)")
        self.bus = bus
        self.stats = bus.stats
        self.nodes = (left, right)
        self.wheel_rate_max = check_positive("wheel_rate_max", wheel_rate_max)
        self.hb_timeout_ns = int(check_positive("heartbeat_timeout_s", heartbeat_timeout_s) * 1e9)
        self.fb_timeout_ns = int(check_positive("feedback_timeout_s", feedback_timeout_s) * 1e9)
        self.arm_timeout_ns = int(check_positive("arm_timeout_s", arm_timeout_s) * 1e9)
        self.input_mode = int(input_mode)
        self.allow_no_watchdog = bool(allow_no_watchdog)
        self.probe_ns = int(check_positive("watchdog_probe_s", watchdog_probe_s) * 1e9)
        self.version_ns = int(check_positive("version_timeout_s", version_timeout_s) * 1e9)
        self._phase = 0
        self._phase_ns = 0
        self.drive_side_stop = "not checked yet"
        self._axes = (_Axis(left, float(directions[0])), _Axis(right, float(directions[1])))
        self._index = {left: 0, right: 1}
        self._vel = (_msg(left, p.SET_INPUT_VEL), _msg(right, p.SET_INPUT_VEL))
        self._arm_ns = 0
        self._arming = False
        self._armed = False
        self._fault: str | None = None
        self.gate = EncoderGate(self.wheel_rate_max)

    # -- configuration ----------------------------------------------------------------
    @staticmethod
    def filters(nodes) -> list[tuple[int, int]]:
        """Receive filters [(can_id, mask)] for the given node ids."""
        return [p.node_filter(int(n)) for n in nodes]

    # -- WheelDrive -------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    def _send(self, node: int, cmd: int, payload: bytes = b"") -> bool:
        msg = _msg(node, cmd)
        msg.data[: len(payload)] = payload
        return send_ok(self.bus, msg)

    def arm(self, now_ns: int) -> None:
        """Start the checked arming: firmware version, watchdog probe, closed loop (see the module doc)."""
        for ax in self._axes:
            ax.firmware, ax.tripped = None, False
            # a data frame with DLC 0, as ODrive's own examples send it (0.5.x: the ignored NMT slot)
            send_ok(self.bus, can.Message(arbitration_id=p.arb_id(ax.node, p.GET_VERSION), data=b"",
                                          is_extended_id=False))
        self._arm_ns = now_ns
        self._enter(_VERSION, now_ns)
        self._arming = True
        self._armed = False
        self._fault = None

    def _enter(self, phase: int, now_ns: int) -> None:
        self._phase, self._phase_ns = phase, now_ns
        if phase in (_PROBE, _CLOSING):
            for ax in self._axes:
                self._request_closed_loop(ax, now_ns)

    def _request_closed_loop(self, ax: _Axis, now_ns: int) -> None:
        self._send(ax.node, p.CLEAR_ERRORS, b"\x00")
        self._send(ax.node, p.SET_CONTROLLER_MODE, p.U32X2_FMT.pack(p.CONTROL_VELOCITY, self.input_mode))
        self._send(ax.node, p.SET_AXIS_STATE, p.U32_FMT.pack(p.AXIS_CLOSED_LOOP))
        ax.req_ns = now_ns

    def _retry(self, now_ns: int) -> None:
        """Ask again an axis whose heartbeat, 0.25 s after the request, is still not closed loop (a lost frame)."""
        for ax in self._axes:
            if (ax.state != p.AXIS_CLOSED_LOOP and not (self._phase == _PROBE and ax.tripped)
                    and ax.hb_ns > ax.req_ns and now_ns - ax.req_ns >= 250_000_000):
                self._request_closed_loop(ax, now_ns)

    def _advance(self, now_ns: int) -> None:
        """One step of the arming phases after a poll (faults go to ``_fault``)."""
        a, b = self._axes
        age = now_ns - self._phase_ns
        if self._phase == _VERSION:
            why = self._version_verdict(age >= self.version_ns)
            if why is not None:
                self._fault = why
            elif ((a.firmware and b.firmware) if self.firmware_line is not None
                  else age >= self.version_ns and a.hb_count and b.hb_count):
                if self.allow_no_watchdog:
                    self.drive_side_stop = ("NOT verified: --allow-no-drive-stop (the wheels keep turning if the "
                                            "loop dies)")
                    self._enter(_CLOSING, now_ns)
                else:
                    self._enter(_PROBE, now_ns)
        elif self._phase == _PROBE:
            bit = self.watchdog_error
            for ax in self._axes:
                # a trip counts once the axis had been asked (and had time) to close the loop
                if ax.hb_ns > ax.req_ns and ax.error & bit and ax.state != p.AXIS_CLOSED_LOOP:
                    ax.tripped = True
            self._retry(now_ns)
            if a.tripped and b.tripped:
                self.drive_side_stop = f"verified: both axes dropped out with error 0x{bit:08x} {age / 1e9:.2f} s " \
                                       "after the setpoints stopped"
                self._enter(_CLOSING, now_ns)
            elif age > self.probe_ns:
                nodes = ", ".join(str(ax.node) for ax in self._axes if not ax.tripped)
                self._fault = (f"node {nodes}: watchdog did not stop the axis {self.probe_ns / 1e9:g} s after the "
                               f"setpoints stopped (a stock ODrive has it off). {WATCHDOG_SETUP}; or arm without "
                               "it: ddr-pursuit run --allow-no-drive-stop (ODriveDrive(allow_no_watchdog=True)); "
                               "the wheels may then keep turning if this process dies")
        elif (a.state == p.AXIS_CLOSED_LOOP and b.state == p.AXIS_CLOSED_LOOP and a.error == 0 and b.error == 0
              and a.hb_ns > self._phase_ns and b.hb_ns > self._phase_ns):
            self._arming = False
            self._armed = True
        else:
            self._retry(now_ns)

    def _version_verdict(self, timed_out: bool) -> str | None:
        """Why the firmware is not the profile's, or None (yet)."""
        line = self.firmware_line
        for ax in self._axes:
            fw = ax.firmware
            if fw is not None:
                if line is None:
                    return (f"node {ax.node} answers Get_Version with firmware {fw[0]}.{fw[1]}.{fw[2]}: "
                            "not 0.5.x; choose the odrive profile")
                if fw[:2] != line:
                    return (f"node {ax.node} runs firmware {fw[0]}.{fw[1]}.{fw[2]}; this profile speaks "
                            f"{line[0]}.{line[1]}.x")
            if timed_out and fw is None and line is not None and ax.hb_count:
                return (f"node {ax.node} sends heartbeats but does not answer Get_Version: firmware 0.5.x or older "
                        "(ODrive v3.6)? Choose the odrive05 profile")
        return None

    def disarm(self, now_ns: int) -> None:
        """Zero velocity once, then IDLE both axes (also in the middle of the watchdog probe)."""
        self._phase = 0
        self.send_wheel_rates(0.0, 0.0)
        for ax in self._axes:
            self._send(ax.node, p.SET_AXIS_STATE, p.U32_FMT.pack(p.AXIS_IDLE))
        self._arming = self._armed = False
        self._phase = 0

    def estop(self) -> None:
        """Send Estop to both axes (they latch ESTOP_REQUESTED until Clear_Errors)."""
        for ax in self._axes:
            self._send(ax.node, p.ESTOP)
        self._arming = self._armed = False
        self._phase = 0
        self._fault = "estop sent by the host"

    def clear_faults(self, now_ns: int) -> None:
        """Re-arm; a firmware and watchdog verified at the first arming are not probed again."""
        if self.drive_side_stop.startswith(("verified", "NOT verified")):
            self._arm_ns = now_ns
            self._enter(_CLOSING, now_ns)
            self._arming, self._armed, self._fault = True, False, None
        else:
            self.arm(now_ns)

    def send_wheel_rates(self, left: float, right: float) -> bool:
        if self._phase == _PROBE:
            return True  # the probe withholds every setpoint: that is what must trip the watchdog
        m = self.wheel_rate_max
        ok = True
        for i, w in ((0, left), (1, right)):
            if not math.isfinite(w):
                w = 0.0
            elif w > m:
                w = m
            elif w < -m:
                w = -m
            msg = self._vel[i]
            p.FLOAT2_FMT.pack_into(msg.data, 0, w * self._axes[i].sign / TWO_PI, 0.0)
            ok = send_ok(self.bus, msg) and ok
        return ok

    def poll(self, now_ns: int) -> int:
        """Read every frame waiting at ``now_ns`` [ns]; returns how many. Hot path: one loop, no helpers."""
        stats = self.stats
        index = self._index
        axes = self._axes
        fb = self.feedback
        n = 0
        got_enc = False
        for msg in self.bus.drain():
            n += 1
            if msg.is_error_frame:
                continue  # counted by the bus
            arb = msg.arbitration_id
            i = index.get(arb >> 5)
            if i is None or msg.is_extended_id:
                stats.ignored_unknown += 1
                continue
            cmd = arb & 0x1F
            if msg.is_remote_frame:
                stats.ignored_unknown += 1  # someone else's request
                continue
            data = msg.data
            ax = axes[i]
            if cmd == p.GET_ENCODER_ESTIMATES:
                if len(data) != 8:
                    stats.ignored_malformed += 1
                    continue
                pos, vel = p.FLOAT2_FMT.unpack_from(data, 0)  # non-finite too: the gate says why it halts
                k = TWO_PI * ax.sign
                pos *= k
                vel *= k
                if self._gate(i, ax.node, "encoder estimate", pos, vel, now_ns):
                    fb.pos[i] = pos
                    fb.vel[i] = vel
                    ax.enc_ns = now_ns
                    got_enc = True
            elif cmd == p.HEARTBEAT:
                hb = p.decode_heartbeat(data)
                if hb is None:
                    stats.ignored_malformed += 1
                    continue
                ax.error, ax.state = hb[0], hb[1]
                ax.hb_ns = now_ns
                ax.hb_count += 1
                if self._armed and self._fault is None:
                    self._fault = self._axis_fault(ax)  # latched: a later "healthy" frame cannot undo it
                    self._armed = self._fault is None
            elif cmd == p.GET_VERSION:
                fw = p.decode_version(data)
                if fw is not None:
                    ax.firmware = fw
                # DLC 0: a Get_Version request (ours, or another host's)
            elif cmd in p.DLC:
                continue  # a command another host sent to this node: not ours to act on
            else:
                stats.ignored_unknown += 1
        if got_enc:
            fb.stamp_ns = now_ns
            fb.count += 1
        if self._arming and self._fault is None:
            self._advance(now_ns)
        return n

    @staticmethod
    def _axis_fault(ax: _Axis) -> str | None:
        """The fault an armed axis' last heartbeat shows, or None."""
        if ax.error:
            return f"node {ax.node} axis error 0x{ax.error:08x}"
        if ax.state != p.AXIS_CLOSED_LOOP:
            return f"node {ax.node} left closed loop (axis state {ax.state})"
        return None

    def health(self, now_ns: int) -> str | None:
        if self._fault is not None:
            return self._fault
        if self._arming:
            if now_ns - self._arm_ns > self.arm_timeout_ns:
                a, b = self._axes
                silent = [ax.node for ax in self._axes if ax.hb_count == 0]
                self._fault = (f"arming timed out after {self.arm_timeout_ns / 1e9:g} s: " + (
                    no_heartbeat(silent, self.bus) if silent else
                    f"node {a.node} state {a.state} error 0x{a.error:08x}, node {b.node} state {b.state} "
                    f"error 0x{b.error:08x}"))
            return self._fault
        if not self._armed:
            return "not armed"
        for ax in self._axes:
            if now_ns - ax.hb_ns > self.hb_timeout_ns:
                self._fault = f"node {ax.node} heartbeat missing for {(now_ns - ax.hb_ns) / 1e9:.3f} s"
            elif self._axis_fault(ax) is not None:
                self._fault = self._axis_fault(ax)
            elif now_ns - ax.enc_ns > self.fb_timeout_ns:
                self._fault = f"node {ax.node} encoder estimates missing for {(now_ns - ax.enc_ns) / 1e9:.3f} s"
            if self._fault is not None:
                self._armed = False
                return self._fault
        return None
