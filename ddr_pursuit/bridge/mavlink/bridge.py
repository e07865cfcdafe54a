"""The MAVLink bridge: link inputs -> PursuitController -> Guided-mode setpoints.

One cycle (the :class:`controller.rate.RateRunner` stages):

1. :meth:`MavlinkBridge.receive` drains the link, decodes into
   :class:`~.inputs.InputState` and puts new pose / evader samples (with their
   receive stamps [ns]) into the controller's boxes;
2. :meth:`MavlinkBridge.compute` runs the controller for ``now_ns``;
3. :meth:`MavlinkBridge.write_outputs` sends one SET_POSITION_TARGET_LOCAL_NED
   (every tick), the 1 Hz HEARTBEAT and the telemetry.

Safety gate (on top of the controller's own input timeout): no autopilot
heartbeat for ``heartbeat_timeout_s``, an autopilot that is not ArduPilot (PX4's
differential offboard mode does not follow a turn rate), no EKF origin (Rover's
Guided drops every setpoint without one), no pose for ``pose_timeout_s`` or (with
``require_guided``) the autopilot not in GUIDED -> the setpoint is
zero velocity and zero yaw rate, with one STATUSTEXT on each halt and resume
edge; so is a disarmed vehicle (HEARTBEAT base_mode), which follows nothing.
:meth:`stop` sends the stop setpoint once (the deactivate edge).

The vehicle's limits (:mod:`.limits`) are read at connect with PARAM_REQUEST_READ
(``read_limits``); the setpoint writer clips to them and the stream requests
respect the autopilot's loop rate once it is known.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import RobotParams
from ddr_pursuit.controller.policies import CODE_CAPTURED, CODE_NONE
from ddr_pursuit.controller.wheels import CONTROL_NAMES

from .dialect import mavlink
from .heartbeat import HeartbeatSender, is_guided, mode_name
from .inputs import NEVER, InputState
from .limits import VehicleLimits
from .link import check_id
from .setpoint import SetpointWriter
from .streams import StreamRequests
from .telemetry import SEV_CRITICAL, SEV_NOTICE, Telemetry

__all__ = ["MavlinkBridge", "HALT_NONE", "HALT_NO_HEARTBEAT", "HALT_NO_POSE", "HALT_NOT_GUIDED", "HALT_NO_ORIGIN",
           "HALT_NOT_ARDUPILOT", "HALT_DISARMED", "HALT_NAMES"]

HALT_NONE, HALT_NO_HEARTBEAT, HALT_NO_POSE, HALT_NOT_GUIDED, HALT_NO_ORIGIN, HALT_NOT_ARDUPILOT = 0, 1, 2, 3, 4, 5
HALT_DISARMED = 6
HALT_NAMES = ("none", "autopilot heartbeat lost", "pose lost", "autopilot not in guided",
              "no EKF origin (Guided drops setpoints without one)",
              "not ArduPilot (no profile for this autopilot; PX4 turns velocity into speed + heading)",
              "autopilot disarmed")
_REGION_TEXT_MIN_NS = 1_000_000_000  # bang-bang regions can chatter: at most 1 text/s


def _region_name(mode: str, code: int) -> str:
    if code == CODE_NONE:
        return "none"
    if code == CODE_CAPTURED:
        return "captured"
    if mode == "capture" and 0 <= code < len(CONTROL_NAMES):
        return CONTROL_NAMES[code]
    return str(code)


def _check_timeout(name: str, v: float) -> int:
    v = float(v)
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name}={v!r}: must be finite and > 0 [s]")
    return int(v * 1e9)


class MavlinkBridge:
    """Glue between one :class:`~.link.MavlinkLink` and one active PursuitController.

    Parameters
    ----------
    link : MavlinkLink
    controller : controller.loop.PursuitController
        Configured and activated (no sink needed: we read ``wheel_cmd``).
    robot : RobotParams
        ``vp_max`` [m/s], ``b`` [m], ``r`` [m]: the wheel -> body mapping.
    target_system, target_component : int
        The autopilot [-].
    evader_system : int
        System id publishing the evader's position [-] (0: none).
    heartbeat_timeout_s, pose_timeout_s : float
        Halt after this long without an autopilot heartbeat / a pose [s].
    require_guided : bool
        Halt unless the autopilot reports GUIDED (ArduPilot) or OFFBOARD (PX4).
    require_signed_inputs : bool
        Ignore unsigned pose/evader samples (with signing on).
    telemetry_period_s : float
        Period of the NAMED_VALUE_FLOAT burst [s].
    m_value : callable ``(xp, yp, th, xe, ye) -> float``, optional
        The game's M for telemetry (NaN when not given).
    boot_ns : int
        Our "boot" instant [ns] for ``time_boot_ms`` fields.
    stream_rate_hz : float
        Rate asked of the autopilot for LOCAL_POSITION_NED, ATTITUDE and the
        evader's GLOBAL_POSITION_INT with SET_MESSAGE_INTERVAL [Hz] (0: ask nothing).
    evader_local : bool
        Also take the evader's LOCAL_POSITION_NED (only if both share one EKF origin).
    read_limits : bool
        Read the vehicle's limits (WP_SPEED, ATC_*, SCHED_LOOP_RATE) and clip setpoints to them.
    require_armed : bool
        Halt while the autopilot's heartbeat says disarmed.
    """

    def __init__(self, link, controller, robot: RobotParams, *, target_system: int = 1,
                 target_component: int = 1, evader_system: int = 2, heartbeat_timeout_s: float = 3.0,
                 pose_timeout_s: float = 0.5, require_guided: bool = True,
                 require_signed_inputs: bool = False, telemetry_period_s: float = 0.5,
                 m_value=None, boot_ns: int = 0, stream_rate_hz: float = 50.0, evader_local: bool = False,
                 read_limits: bool = True, require_armed: bool = True) -> None:
        # every id checked here, so neither a setpoint nor the stop can fail to pack later
        target_system = check_id("target_system", target_system, 1)
        target_component = check_id("target_component", target_component)
        evader_system = check_id("evader_system", evader_system)
        if evader_system == target_system:
            raise ParameterError(f"evader_system={evader_system!r}: must differ from target_system")
        self.link = link
        self.controller = controller
        self.robot = robot
        self.stats = link.stats
        self.hb_timeout_ns = _check_timeout("heartbeat_timeout_s", heartbeat_timeout_s)
        self.pose_timeout_ns = _check_timeout("pose_timeout_s", pose_timeout_s)
        self.require_guided = bool(require_guided)
        self.require_armed = bool(require_armed)
        self.limits = VehicleLimits(target_system, target_component) if read_limits else None
        self._loop_rate_told = False
        self.streams = None
        if stream_rate_hz:
            rate = float(stream_rate_hz)
            if not (math.isfinite(rate) and 0.0 < rate <= 1000.0):
                raise ParameterError(f"stream_rate_hz={stream_rate_hz!r}: must be in (0, 1000] [Hz]")
            want = [(target_system, target_component, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
                    (target_system, target_component, mavlink.MAVLINK_MSG_ID_ATTITUDE)]
            if evader_system:
                want.append((evader_system, 1, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT))
                if evader_local:  # taken first when it comes: ask for it at the rate too
                    want.append((evader_system, 1, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED))
            self.streams = StreamRequests(want, rate)
        self.inputs = InputState(target_system, evader_system, self.stats, require_signed_inputs,
                                 parser=link.mav, policy=link.policy, target_component=target_component,
                                 streams=self.streams, evader_local=evader_local, limits=self.limits)
        self.setpoint = SetpointWriter(robot, int(target_system), int(target_component), limits=self.limits)
        self.heartbeat = HeartbeatSender()
        self.telemetry = Telemetry(link.send, _check_timeout("telemetry_period_s", telemetry_period_s))
        self.m_value = m_value
        self.boot_ns = int(boot_ns)
        self.halt = HALT_NO_HEARTBEAT
        self.halts = 0                 # halt edges [-]
        self._sp_due_ns: int | None = None  # next setpoint at the autopilot's rate [ns]
        self._halt_texted = -1
        self._put_pose_ns = NEVER
        self._put_ev_ns = NEVER
        self._region = None
        self._region_text_ns: int | None = None  # last region STATUSTEXT [ns]
        self.last_now_ns = 0

    # -- stage 1 --------------------------------------------------------------------------
    def receive(self, now_ns: int) -> int:
        """Drain the link and hand new samples to the controller; returns messages applied."""
        inp = self.inputs
        n = 0
        dgram = self.link.datagram
        st = self.stats
        for chunk in self.link.read_chunks():
            hb = st.heartbeats_in
            n += inp.feed(chunk, now_ns, dgram)
            if st.heartbeats_in != hb:
                self.link.confirm_peer()  # a listening link answers the autopilot only
        c = self.controller
        pns = inp.pose_ns
        if pns != NEVER and pns != self._put_pose_ns:
            self._put_pose_ns = pns
            c.pose_box.put(inp.x, inp.y, inp.theta, pns)
        if inp.ev_ns != NEVER and inp.ev_ns != self._put_ev_ns:
            self._put_ev_ns = inp.ev_ns
            c.evader_box.put(inp.ex, inp.ey, 0.0, inp.ev_ns)
        return n

    # -- stage 2 --------------------------------------------------------------------------
    def compute(self, now_ns: int) -> None:
        """Run the controller for ``now_ns`` [ns] (it never raises once active)."""
        c = self.controller
        c.read_inputs()
        c.update(now_ns)
        self.last_now_ns = now_ns

    # -- stage 3 --------------------------------------------------------------------------
    def halt_reason(self, now_ns: int) -> int:
        """Which safety gate holds at ``now_ns`` [ns] (HALT_NONE if none)."""
        inp = self.inputs
        if inp.hb_ns == NEVER or now_ns - inp.hb_ns > self.hb_timeout_ns:
            return HALT_NO_HEARTBEAT
        if inp.autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return HALT_NOT_ARDUPILOT
        if inp.lat0 is None:
            return HALT_NO_ORIGIN  # before the pose: Rover sends no local position without one either
        p = inp.pose_ns
        if p == NEVER or now_ns - p > self.pose_timeout_ns:
            return HALT_NO_POSE
        if self.require_armed and not inp.armed:
            return HALT_DISARMED
        if self.require_guided and not is_guided(inp.autopilot, inp.custom_mode):
            return HALT_NOT_GUIDED
        return HALT_NONE

    def write_outputs(self, now_ns: int | None = None, left: float | None = None, right: float | None = None) -> None:
        """Send this tick's setpoint, and the heartbeat / telemetry when due.

        The setpoint carries the wheel command ``left, right`` [rad/s] (default: the
        controller's ``wheel_cmd``), or the stop while a safety gate holds.
        """
        now = self.last_now_ns if now_ns is None else now_ns
        st = self.stats
        t_ms = (now - self.boot_ns) // 1_000_000
        halt = self.halt_reason(now)
        edge = halt != self.halt
        if edge:
            self._halt_edge(halt)
        if not edge and not self._setpoint_due(now):
            st.setpoints_held += 1
        else:
            if halt != HALT_NONE:
                msg = self.setpoint.fill_stop(t_ms)
                st.stops_out += 1
            else:
                if left is None or right is None:
                    w = self.controller.wheel_cmd
                    left, right = w[0], w[1]
                msg = self.setpoint.fill(left, right, t_ms)
            self.link.send(msg)
            st.setpoints_out += 1
        self.housekeeping(now)
        self._telemetry(now, t_ms)

    def _setpoint_due(self, now_ns: int) -> bool:
        """At most one setpoint per period of the autopilot's stream limit (0.8 x its loop rate, once read):
        ArduPilot reads its links once per loop, so setpoints faster than that queue up and arrive late."""
        lim = self.limits
        hz = lim.loop_hz if lim is not None else None
        if hz is None:
            return True
        period = int(1e9 / (0.8 * hz))
        due = self._sp_due_ns
        if due is not None and now_ns < due - period // 4:  # a quarter period early is on time (tick jitter)
            return False
        self._sp_due_ns = due + period if due is not None and now_ns - due < period else now_ns + period
        return True

    def housekeeping(self, now_ns: int) -> None:
        """The heartbeat and the next stream / origin request, when due at ``now_ns`` [ns]."""
        st = self.stats
        hb = self.heartbeat.due(now_ns)
        if hb is not None:
            self.link.send(hb)
            st.heartbeats_out += 1
        lim = self.limits
        if lim is not None and self.inputs.hb_ns != NEVER:  # after the first heartbeat: a udpin link has a peer
            req = lim.due(now_ns)
            if req is not None:
                self.link.send(req)
            if not self._loop_rate_told and lim.loop_hz is not None and self.streams is not None:
                self._loop_rate_told = True
                self.streams.set_loop_rate(lim.loop_hz)
        if self.inputs.hb_ns != NEVER:  # the autopilot's clock offset, for the pose's age (bridge.mavlink.timesync)
            req = self.inputs.timesync.due(now_ns)
            if req is not None:
                self.link.send(req)
        if self.streams is not None and self.inputs.hb_ns != NEVER:  # before it, a request could go nowhere
            req = self.streams.due(now_ns, need_origin=self.inputs.lat0 is None)
            if req is not None:
                self.link.send(req)

    def tick(self, now_ns: int) -> None:
        """All three stages for ``now_ns`` [ns] (tests and simple runners)."""
        self.receive(now_ns)
        self.compute(now_ns)
        self.write_outputs(now_ns)
        after = getattr(self.controller, "after_update", None)  # the law's measurements, once the setpoint is out
        if after is not None:
            after()

    def stop(self, now_ns: int) -> None:
        """The deactivate edge: one stop setpoint and a STATUSTEXT."""
        t_ms = (now_ns - self.boot_ns) // 1_000_000
        self.telemetry.text(SEV_NOTICE, "ddr: stopped")  # first: a SIL peer freezes its world on it
        self.stats.statustext_out = self.telemetry.sent_texts
        self.link.send(self.setpoint.fill_stop(t_ms))
        self.stats.stops_out += 1
        self.stats.setpoints_out += 1

    # -- internals ------------------------------------------------------------------------
    def _halt_edge(self, halt: int) -> None:
        prev = self.halt
        self.halt = halt
        if halt != HALT_NONE:
            self.halts += 1
            self.telemetry.text(SEV_CRITICAL, f"ddr: halt: {HALT_NAMES[halt]}")
            self.heartbeat.set_state(mavlink.MAV_STATE_CRITICAL)
        elif prev != HALT_NONE:
            self.telemetry.text(SEV_NOTICE, "ddr: resumed")
            self.heartbeat.set_state(mavlink.MAV_STATE_ACTIVE)

    def _telemetry(self, now: int, t_ms: int) -> None:
        st = self.controller.status
        tel = self.telemetry
        mode = st.mode
        tel.mode_changed(mode)
        if self._region_text_ns is None or now - self._region_text_ns >= _REGION_TEXT_MIN_NS:
            if tel.region_changed(_region_name(mode, st.code)):
                self._region_text_ns = now
        if tel.values(now, t_ms, st.mode_index, st.code, st.time_to_capture, self._m(st)):
            self.stats.telemetry_out = tel.sent_values
        self.stats.statustext_out = tel.sent_texts

    def _m(self, st) -> float:
        f = self.m_value
        if f is None or not st.has_inputs:
            return math.nan
        try:
            return float(f(*st.pursuer, *st.evader))
        except (ArithmeticError, ValueError):
            return math.nan

    @property
    def autopilot_mode(self) -> str:
        """The autopilot's mode name from its last heartbeat."""
        i = self.inputs
        return mode_name(i.autopilot, i.vehicle_type, i.base_mode, i.custom_mode)
