"""Simulated autopilot peer: an ArduPilot-Rover-like MAVLink 2 endpoint around the SIL plant.

Behaviour copied from ArduPilot Rover (``GCS_MAVLink_Rover.cpp``, ``mode_guided.cpp``):

* HEARTBEAT 1 Hz as MAV_TYPE_GROUND_ROVER / MAV_AUTOPILOT_ARDUPILOTMEGA, armed (unless started
  ``--disarmed``; COMPONENT_ARM_DISARM arms and disarms it, DO_SET_MODE sets the custom mode), in
  GUIDED (custom_mode 15) unless started in another mode; setpoints are taken only armed;
* accepts SET_POSITION_TARGET_LOCAL_NED for its system id in MAV_FRAME_BODY_NED /
  LOCAL_NED with ``type_mask`` 0x05E7 (vx + yaw rate) or 0x05FF (yaw rate only, pivot);
  only in GUIDED; stops (zero speed and turn rate) 3 s after the last setpoint;
* publishes LOCAL_POSITION_NED + ATTITUDE of the rover and GLOBAL_POSITION_INT,
  GPS_GLOBAL_ORIGIN; the evader is published as a second system
  (``evader_sysid``) with LOCAL_POSITION_NED and GLOBAL_POSITION_INT, as a
  FOLLOW-mode target would be;
* SIL only: the controller's STATUSTEXT "ddr: stopped" (its stop edge) freezes the
  world, so the ground-truth summary covers exactly the controlled run;
* SET_MESSAGE_INTERVAL above 80 % of the loop rate (``loop_hz``; Rover 50 Hz) is DENIED with
  ArduPilot's STATUSTEXT; PARAM_REQUEST_READ of the limits the bridge reads
  (WP_SPEED, CRUISE_SPEED, ATC_*, SCHED_LOOP_RATE) is answered with PARAM_VALUE;
* signing like ArduPilot's ``GCS_MAVLINK::accept_unsigned_callback``: with a key,
  every unsigned (or badly signed) message is dropped except RADIO_STATUS,
  and the drops are counted;
* TIMESYNC like ArduPilot's ``GCS_MAVLINK::handle_timesync``: a request (``tc1`` 0)
  is answered at once with ``tc1`` = its boot clock in nanoseconds when it handled
  the request (the clock its ``time_boot_ms`` counts) and ``ts1`` echoed; a message
  whose ``tc1`` is set (an answer) is not answered.

``delay_s`` (``--delay``) makes every position and attitude it publishes that much
older than when it is sent, each stamped with the time it was taken (honest stamps,
as from an estimator whose output waits in a queue; none is sent in the first
``delay_s`` after boot): the age a controller measures through TIMESYNC is then
``delay_s`` plus the link's own.

(vx, yaw_rate) drive the plant through the skid-steer mix ``omega = -yaw_rate``,
``(u1, u2) = (v - omega b, v + omega b)``. Runs the plant and the evader in real time
at ``rate_hz``; ``python -m ddr_pursuit.sim.autopilot`` runs it as a separate process and prints
one JSON object (ground-truth summary + link counters) when done.
Loopback only in tests: ``udpout:127.0.0.1:PORT``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported (see bridge/mavlink/dialect.py)
from pymavlink import mavutil  # noqa: E402

from ddr_pursuit.controller.wheels import unicycle_to_rims  # noqa: E402

from .evader import Evader, Observation  # noqa: E402
from .plant import DDRPlant, PlantConfig  # noqa: E402

mavlink = mavutil.mavlink

__all__ = ["SimAutopilot", "main", "rover_setpoint", "DEFAULT_ORIGIN", "GUIDED_TIMEOUT_S", "WP_SPEED",
           "STOCK_STREAM_HZ", "STOCK_LIMITS"]

#: EKF origin of the simulated world [1e-7 deg] (ArduPilot SITL's default CMAC field).
DEFAULT_ORIGIN = (-353632620, 1491652370)
GUIDED_TIMEOUT_S = 3.0
_M_PER_E7 = 0.011131884502145034
#: Rover's default WP_SPEED [m/s] (AR_WPNAV_SPEED_DEFAULT): Guided clamps |v| to it
WP_SPEED = 2.0
#: Rover's default stream rate of SRn_POSITION / SRn_EXTRA1 [Hz]
STOCK_STREAM_HZ = 1.0
#: a stock Rover's attitude-control limits and loop rate (the skid-steer autotest parameters, as read from
#: ArduPilot Rover SITL: hil_tests/test_sitl_calibration.py compares this model with it)
STOCK_LIMITS = {"SCHED_LOOP_RATE": 50.0, "WP_SPEED": 3.0, "CRUISE_SPEED": 3.0, "ATC_STR_RAT_MAX": 120.0,
                "ATC_STR_ACC_MAX": 120.0, "ATC_ACCEL_MAX": 1.0, "ATC_DECEL_MAX": 0.0}
_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, mavlink.MAV_FRAME_BODY_NED,
           mavlink.MAV_FRAME_BODY_OFFSET_NED)
_BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
_LPN, _ATT, _GPI = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
#: REQUEST_DATA_STREAM stream id -> the messages it carries here (Rover STREAM_POSITION / STREAM_EXTRA1)
_DATA_STREAMS = {mavlink.MAV_DATA_STREAM_ALL: (_LPN, _ATT, _GPI), mavlink.MAV_DATA_STREAM_POSITION: (_LPN, _GPI),
                 mavlink.MAV_DATA_STREAM_EXTRA1: (_ATT,)}


def rover_setpoint(m, yaw_ned: float, wp_speed: float = WP_SPEED):
    """Rover's reading of a SET_POSITION_TARGET_LOCAL_NED: (speed [m/s], yaw_rate [rad/s], heading) or None.

    ``heading`` [rad, NED] is None for a turn-rate command; a heading command has
    ``yaw_rate`` 0 and is steered to by :meth:`SimAutopilot.step`. Follows
    ``GCS_MAVLINK_Rover::handle_set_position_target_local_ned`` (Rover/defines.h masks:
    a flag is set if any of its bits is): frames 1/7/8/9 only, acceleration must be
    ignored, position targets are not modelled (None), velocity with neither yaw nor
    yaw rate is heading atan2(vy, vx) at +|v| (never reverse), velocity + yaw rate is
    a turn rate at +-|v| (sign of vx), velocity + yaw is heading ``yaw`` at +-|v|, yaw
    rate alone pivots, and velocity + yaw + yaw rate is dropped. |v| is clamped to
    ``wp_speed`` [m/s]. ``yaw_ned`` [rad]: the vehicle's yaw, for the body frames.
    """
    mask = m.type_mask
    if m.coordinate_frame not in _FRAMES or not (mask & 0x00C0):
        return None
    if not all(math.isfinite(v) for v in (m.vx, m.vy, m.yaw, m.yaw_rate)):
        return None
    pos, vel, yaw, rate = not (mask & 0x0003), not (mask & 0x0018), not (mask & 0x0400), not (mask & 0x0800)
    if pos:
        return None
    body = yaw_ned if m.coordinate_frame in _BODY_FRAMES else 0.0
    speed = min(math.hypot(m.vx, m.vy), wp_speed)
    signed = -speed if m.vx < 0.0 else speed
    if vel and not yaw and not rate:
        return speed, 0.0, math.remainder(math.atan2(m.vy, m.vx) + body, 2.0 * math.pi)
    if vel and rate and not yaw:
        return signed, float(m.yaw_rate), None
    if vel and yaw and not rate:
        return signed, 0.0, math.remainder(m.yaw + body, 2.0 * math.pi)
    if not vel and yaw and not rate:
        return 0.0, 0.0, math.remainder(m.yaw + body, 2.0 * math.pi)
    if not vel and rate and not yaw:
        return 0.0, float(m.yaw_rate), None
    return None  # vel + yaw + yaw rate (no branch in Rover), or nothing used


class _ArduSigning:
    """ArduPilot's unsigned-message policy: RADIO_STATUS and RADIO pass (all of it on channel 0); counts the rest."""

    __slots__ = ("rejected", "channel0")

    def __init__(self, channel0: bool = False) -> None:
        self.rejected = 0
        self.channel0 = channel0

    def __call__(self, mav, msg_id: int) -> bool:
        if self.channel0 or msg_id in (mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO):
            return True
        self.rejected += 1
        return False


class SimAutopilot:
    """One simulated rover + evader behind a MAVLink link.

    Parameters
    ----------
    url : str
        pymavlink URL, e.g. ``udpout:127.0.0.1:14550``.
    scenario : sim.scenarios.Scenario
        Parameters, initial poses and evader strategy.
    sysid, evader_sysid : int
        System ids of the rover's autopilot and of the evader [-].
    key : bytes or None
        32-byte signing key.
    seed : int
        Seed of random evaders [-].
    rate_hz, stream_hz : float
        Physics rate and default stream rate [Hz] (stock Rover: 1 Hz; raised per message by
        SET_MESSAGE_INTERVAL, reset by REQUEST_DATA_STREAM).
    origin : (lat, lon) [1e-7 deg] or None
        EKF origin; None: none yet (no local position is published and every setpoint is
        dropped, as on Rover) until SET_GPS_GLOBAL_ORIGIN sets one.
    wp_speed : float
        Rover's WP_SPEED [m/s]: Guided clamps the speed to it.
    secure_channel : bool
        With a key: accept all unsigned traffic (ArduPilot's channel 0, USB).
    mode : int
        Initial ArduPilot Rover custom mode (15 = GUIDED).
    limits : dict, optional
        Rover parameters (as :data:`STOCK_LIMITS`) to behave by: the speed slews at ATC_ACCEL_MAX /
        ATC_DECEL_MAX (0: the accel limit), the turn rate is clipped to ATC_STR_RAT_MAX and slews at
        ATC_STR_ACC_MAX [deg/s, deg/s^2], streams at most 0.8 x SCHED_LOOP_RATE, |v| <= WP_SPEED; and
        PARAM_REQUEST_READ answers them. None: an ideal vehicle (no ATC limits, a loop fast enough for
        the physics rate).
    wait_first_command : bool
        Hold the world (rover and evader) still until the first accepted setpoint
        that commands motion, so the game starts when the controller does (after
        its estimator has its samples), not when the process does.
    """

    def __init__(self, url: str, scenario, *, sysid: int = 1, evader_sysid: int = 2, key: bytes | None = None,
                 seed: int = 0, rate_hz: float = 100.0, stream_hz: float = STOCK_STREAM_HZ,
                 mode: int = mavlink.ROVER_MODE_GUIDED, armed: bool = True, origin=DEFAULT_ORIGIN,
                 wait_first_command: bool = True, wp_speed: float = WP_SPEED,
                 secure_channel: bool = False, loop_hz: float | None = None, limits: dict | None = None,
                 delay_s: float = 0.0) -> None:
        """Configure-time: the link, the stock-Rover settings and the evader (a flat list of the
        state the message handlers share, hence its length)."""
        from ddr_pursuit.runtime.record import Recorder

        from .evaders import make_evader
        from .runner import evader_context, games_for

        self.scenario = scenario
        prm = scenario.params
        self.prm = prm
        self._open_link(url, sysid, evader_sysid, key, secure_channel)
        self.sysid = sysid
        self.evader_sysid = evader_sysid
        self.mode = int(mode)
        self.armed = bool(armed)  # MAV_CMD_COMPONENT_ARM_DISARM changes it (no pre-arm checks to fail here)
        self.origin = origin
        self.dt = 1.0 / float(rate_hz)
        self.stream_hz = float(stream_hz)
        # ArduPilot streams at most at 0.8 x its loop rate; by default the loop is fast enough for the physics rate
        self._set_params(float(loop_hz) if loop_hz else 1.25 * float(rate_hz), wp_speed, limits)
        self._v_out = self._w_out = 0.0   # the speed / turn rate the attitude control puts out [m/s, rad/s]
        every = self._every(stream_hz)
        # ticks between two sends of each (system, message); 0: not sent
        self.intervals = {(sysid, _LPN): every, (sysid, _ATT): every, (sysid, _GPI): every,
                          (evader_sysid, _LPN): every, (evader_sysid, _GPI): every}
        self.commands: dict = {}  # COMMAND_LONG received, by command [-]
        self.heading = None       # accepted heading target [rad, NED] or None (turn-rate command)
        self.ignored_no_origin = 0
        self.strategy = make_evader(scenario.evader, evader_context(scenario, games_for(scenario), seed),
                                    **scenario.evader_options)
        self.strategy.reset()
        self.plant = DDRPlant(PlantConfig.ideal(prm.vp_max, prm.b, prm.r, seed=seed), scenario.pursuer_pose)
        self.body = Evader(prm.ve_max, scenario.evader_xy)
        self.obs = Observation()
        self.vx = 0.0            # accepted forward speed [m/s]
        self.yaw_rate = 0.0      # accepted NED yaw rate [rad/s]
        self.last_cmd_t = -math.inf
        self.t = 0.0             # simulated game time [s] (runs once started)
        self.k = 0
        self.tick = 0            # loop iterations since boot: time_boot_ms and stream cadence
        self.accepted = 0        # setpoints applied [-]
        self.ignored = 0         # setpoints refused (mode, target, frame, mask, non-finite) [-]
        self.timeouts = 0        # 3 s command-timeout stops [-]
        self.bad_data = 0
        self.msgs_in = 0
        self.msgs_out = 0
        self.setpoint_sources: dict = {}
        self.capture_time: float | None = None  # game time of the capture (ground truth) [s], or None
        n = int(math.ceil(scenario.duration / self.dt)) + 2
        self.record = Recorder(scenario, min(n, 1_000_000))  # ground truth; decides the game like every runner
        self._timed_out = True
        self.started = not wait_first_command
        self.ended = False       # set by the controller's "ddr: stopped": the world freezes
        self.timesyncs = 0       # TIMESYNC requests answered [-]
        self.lockstep = False    # set by run_lockstep: simulated time advances per setpoint
        self._period_tick: int | None = None  # lockstep: the tick the last setpoint arrived at
        if not (math.isfinite(delay_s) and 0.0 <= delay_s <= 10.0):
            raise ValueError(f"delay_s={delay_s!r}: must be in [0, 10] s")
        # what publish sends: the state of `delay_s` ago, one snapshot per loop iteration (oldest first)
        from collections import deque
        self._seen: deque = deque(maxlen=int(round(delay_s / self.dt)) + 1)

    def _open_link(self, url: str, sysid: int, evader_sysid: int, key: bytes | None, secure_channel: bool) -> None:
        """The autopilot's end of the link ``url``, the evader as a second system on it, and signing with ``key``."""
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=1)
        self.mav = self.conn.mav
        self.mav.robust_parsing = True
        # the evader is a second system on the same wire
        self.evmav = mavlink.MAVLink(self.conn, srcSystem=evader_sysid, srcComponent=1)
        self.policy = None
        if key is not None:
            self.policy = _ArduSigning(secure_channel)
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=self.policy, link_id=0)
            s = self.evmav.signing
            s.secret_key, s.sign_outgoing, s.link_id = key, True, 0
            s.timestamp = self.mav.signing.timestamp

    def _set_params(self, loop_hz: float, wp_speed: float, limits: dict | None) -> None:
        """The parameters PARAM_REQUEST_READ answers (``loop_hz`` [Hz] as SCHED_LOOP_RATE, ``wp_speed`` [m/s], the
        ATC_* ``limits``: 0 on a limit is none, as in ArduPilot) and the attitude control's limits from them."""
        self.loop_hz = loop_hz
        self.params = {"SCHED_LOOP_RATE": self.loop_hz, "WP_SPEED": float(wp_speed), "CRUISE_SPEED": float(wp_speed),
                       "ATC_STR_RAT_MAX": 0.0, "ATC_STR_ACC_MAX": 0.0, "ATC_ACCEL_MAX": 0.0, "ATC_DECEL_MAX": 0.0}
        if limits:
            self.params.update({k: float(v) for k, v in limits.items()})
            self.loop_hz = self.params["SCHED_LOOP_RATE"]
        self.wp_speed = self.params["WP_SPEED"]
        p = self.params
        self._acc, self._dec = p["ATC_ACCEL_MAX"], p["ATC_DECEL_MAX"] or p["ATC_ACCEL_MAX"]
        self._rate_max, self._rate_acc = math.radians(p["ATC_STR_RAT_MAX"]), math.radians(p["ATC_STR_ACC_MAX"])

    # -- link in --------------------------------------------------------------------------

    def poll(self) -> int:
        """Drain the socket and apply every message; returns setpoints received (any verdict)."""
        before = self.accepted + self.ignored
        for _ in range(64):
            try:
                data = self.conn.recv(4096)
            except OSError:
                break
            if not data:
                break
            try:
                msgs = self.mav.parse_buffer(data)
            except Exception:  # robust parsing should not raise; a peer never dies of input
                self.bad_data += 1
                continue
            while msgs:
                for m in msgs:
                    self._handle(m)
                msgs = self.mav.parse_buffer(b"")
        return self.accepted + self.ignored - before

    def _handle(self, m) -> None:
        mid = m.get_msgId()
        if mid == mavlink.MAVLINK_MSG_ID_BAD_DATA:
            if m.reason != "Invalid signature":
                self.bad_data += 1
            return
        self.msgs_in += 1
        if mid == mavlink.MAVLINK_MSG_ID_STATUSTEXT and m.text == "ddr: stopped":
            # SIL convention: the controller's stop edge ends the game; record the last state
            if self.started and not self.ended and self.capture_time is None:
                self.step(final=True)
            self.ended = True
            return
        if mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
            self._command(m)
            return
        if mid == mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM:
            self._request_data_stream(m)
            return
        if mid == mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            self._param_read(m)
            return
        if mid == mavlink.MAVLINK_MSG_ID_TIMESYNC:
            self._timesync(m)
            return
        if mid == mavlink.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN:
            if m.target_system in (0, self.sysid):
                self.origin = (m.latitude, m.longitude)
            return
        if mid != mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            return
        self._period_tick = self.tick  # lockstep: a setpoint begins the controller's period
        if self.mode != mavlink.ROVER_MODE_GUIDED or not self.armed or m.target_system not in (0, self.sysid):
            self.ignored += 1
            return
        if self.origin is None:
            self.ignored_no_origin += 1   # Rover: "need ekf origin", silently
            self.ignored += 1
            return
        target = rover_setpoint(m, self._yaw_ned(), self.wp_speed)
        if target is None:
            self.ignored += 1
            return
        key = (m.get_srcSystem(), m.get_srcComponent())
        self.setpoint_sources[key] = self.setpoint_sources.get(key, 0) + 1
        self.vx, self.yaw_rate, self.heading = target
        self.last_cmd_t = self.tick * self.dt
        self._timed_out = False
        if self.vx != 0.0 or self.yaw_rate != 0.0 or self.heading is not None:
            self.started = True
        self.accepted += 1

    def _command(self, m) -> None:
        """COMMAND_LONG: SET_MESSAGE_INTERVAL / REQUEST_MESSAGE like ArduPilot's GCS_Common.cpp, with an ACK."""
        if m.target_system == self.sysid:
            mav, sysid = self.mav, self.sysid
        elif m.target_system == self.evader_sysid:
            mav, sysid = self.evmav, self.evader_sysid
        else:
            return
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            key = (sysid, int(m.param1))
            us = int(m.param2)
            # faster than 0.8 x the loop rate (GCS_Common.cpp): too fast
            if sysid == self.sysid and us > 0 and us * self.loop_hz * 4.0 < 5e6:
                self._text(f"Requested rate for message ID {int(m.param1)} too fast. Increase SCHED_LOOP_RATE")
                result = mavlink.MAV_RESULT_DENIED
            elif key in self.intervals:
                # 0: default rate; -1: stop; else at least 1 ms (ArduPilot set_message_interval)
                every = (self._every(self.stream_hz) if us == 0 else 0 if us == -1
                         else max(1, int(round(max(us, 1000) * 1e-6 / self.dt))))
                self.intervals[key] = every
                result = mavlink.MAV_RESULT_ACCEPTED
            else:
                result = mavlink.MAV_RESULT_FAILED
        elif m.command in (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE) and sysid == self.sysid:
            result = self._arm_or_mode(m)
        elif m.command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(m.param1) == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            result = mavlink.MAV_RESULT_FAILED
            if self.origin is not None and sysid == self.sysid:
                self._send_origin()
                result = mavlink.MAV_RESULT_ACCEPTED
        self.commands[m.command] = self.commands.get(m.command, 0) + 1
        self._send(mav, mavlink.MAVLink_command_ack_message(m.command, result, 0, 0, m.get_srcSystem(),
                                                            m.get_srcComponent()))

    def _arm_or_mode(self, m) -> int:
        """ARM_DISARM (param1 1 arm, 0 disarm) / DO_SET_MODE (param2 the custom mode): the MAV_RESULT."""
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 == 1.0
            if not self.armed:
                self.vx = self.yaw_rate = 0.0
                self.heading = None
            return mavlink.MAV_RESULT_ACCEPTED
        if not int(m.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED
        self.mode = int(m.param2)
        return mavlink.MAV_RESULT_ACCEPTED

    def _param_read(self, m) -> None:
        """PARAM_REQUEST_READ by name: one PARAM_VALUE; an unknown name is not answered (as ArduPilot)."""
        name = str(m.param_id)
        if m.target_system != self.sysid or name not in self.params:
            return
        names = list(self.params)
        self._send(self.mav, mavlink.MAVLink_param_value_message(
            name.encode(), float(self.params[name]), mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name)))

    def _timesync(self, m) -> None:
        """Answer a TIMESYNC request (``tc1`` 0) with ``tc1`` = the boot clock [ns] now and ``ts1`` echoed, as
        ArduPilot does; its answers to requests it never sent are not answered."""
        if m.tc1 != 0:
            return
        self.timesyncs += 1
        self._send(self.mav, mavlink.MAVLink_timesync_message(self._boot_ns(), m.ts1))

    def _boot_ns(self) -> int:
        """The boot clock [ns] when a request is handled (the loop's iterations x its period: what
        ``time_boot_ms`` counts). In lockstep no time passes inside a period, and a request the controller
        sends after its setpoint belongs to the period that setpoint began, whichever poll reads it: the
        clock is read at the middle of that period (any instant inside it is as true; the middle is where
        the round trip's midpoint puts it, so the offset comes out exact and a lockstep pose's age is the
        injected delay alone)."""
        k = self.tick
        if self.lockstep and self._period_tick is not None:
            return int(round((self._period_tick + 0.5) * self.dt * 1e9))
        return int(round(k * self.dt * 1e9))

    def _text(self, text: str) -> None:
        self._send(self.mav, mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text[:50].encode(), 0, 0))

    def _request_data_stream(self, m) -> None:
        """REQUEST_DATA_STREAM resets the stream's messages to its rate (how a GCS undoes SET_MESSAGE_INTERVAL)."""
        if m.target_system not in (0, self.sysid):
            return
        ids = _DATA_STREAMS.get(m.req_stream_id)
        if ids is None:
            return
        every = self._every(m.req_message_rate) if m.start_stop and m.req_message_rate > 0 else 0
        for mid in ids:
            self.intervals[(self.sysid, mid)] = every

    def _every(self, hz: float) -> int:
        return max(1, int(round(1.0 / (float(hz) * self.dt))))

    def _yaw_ned(self) -> float:
        return math.remainder(0.5 * math.pi - self.plant.pose[2], 2.0 * math.pi)

    # -- physics --------------------------------------------------------------------------
    def _drive(self) -> None:
        """The rim command of this period from the last setpoint (Rover's GUIDED semantics, its timeout)."""
        dt, prm = self.dt, self.prm
        if not self._timed_out and self.tick * dt - self.last_cmd_t > GUIDED_TIMEOUT_S:
            self._timed_out = True
            self.timeouts += 1
        if self._timed_out or self.mode != mavlink.ROVER_MODE_GUIDED or not self.armed:
            v = omega = 0.0
        elif self.heading is not None:  # heading hold: a P steering loop, turn rate limited by the wheels
            err = math.remainder(self.heading - self._yaw_ned(), 2.0 * math.pi)
            lim = prm.vp_max / prm.b
            v, omega = self.vx, -max(-lim, min(lim, 4.0 * err))
        else:
            v, omega = self.vx, -self.yaw_rate
        v, omega = self._attitude_control(v, omega, dt)
        u1, u2 = unicycle_to_rims(v, omega, prm.b)
        self.plant.set_rim_command(u1, u2)

    def _attitude_control(self, v: float, omega: float, dt: float) -> tuple[float, float]:
        """Rover's ATC limits on the target (v [m/s], omega [rad/s]): the turn rate clipped, both slewed
        (a limit of 0 is none, as in ArduPilot)."""
        if self._rate_max > 0.0:
            omega = max(-self._rate_max, min(self._rate_max, omega))
        last = self._v_out
        a = self._dec if abs(v) < abs(last) or v * last < 0.0 else self._acc
        if a > 0.0:
            v = last + max(-a * dt, min(a * dt, v - last))
        if self._rate_acc > 0.0:
            omega = self._w_out + max(-self._rate_acc * dt, min(self._rate_acc * dt, omega - self._w_out))
        self._v_out, self._w_out = v, omega
        return v, omega

    def coast(self) -> None:
        """One period of the world after the game was decided: the robot follows its setpoints and the
        evader its strategy, unrecorded (the record keeps the ground-truth decision). A frozen world would
        leave a controller that judged the capture a moment later (its positions one period old and
        quantized to 1e-7 deg, about 1 cm) steering forever at a target that no longer moves."""
        self._drive()
        body, obs, prm = self.body, self.obs, self.prm
        wl, wr = self.plant.wheel_command
        obs.t = self.t
        obs.xp, obs.yp, obs.thp = self.plant.pose
        obs.v, obs.omega = 0.5 * prm.r * (wl + wr), prm.r * (wr - wl) / (2.0 * prm.b)
        obs.xe, obs.ye = body.x, body.y
        obs.evx, obs.evy = body.set_velocity(*self.strategy.velocity(obs))
        self.plant.step(self.dt)
        body.step(self.dt)
        self.k += 1
        self.t = self.k * self.dt

    def step(self, final: bool = False) -> bool:
        """Advance plant and evader by one period; False once the game is decided or over.

        ``final``: only observe and record the current state (the game ends here).
        """
        t, dt, prm = self.t, self.dt, self.prm
        self._drive()
        xp, yp, th = self.plant.pose
        obs, body = self.obs, self.body
        wl, wr = self.plant.wheel_command
        obs.t, obs.xp, obs.yp, obs.thp = t, xp, yp, th
        obs.v = 0.5 * prm.r * (wl + wr)
        obs.omega = prm.r * (wr - wl) / (2.0 * prm.b)
        obs.xe, obs.ye = body.x, body.y
        self.record.add(t, xp, yp, th, body.x, body.y, wl, wr)  # a full record: the world plays on unrecorded
        self.capture_time = self.record.capture_time
        if self.record.outcome is not None or final:
            return False
        obs.evx, obs.evy = body.set_velocity(*self.strategy.velocity(obs))
        self.plant.step(dt)
        body.step(dt)
        self.k += 1
        self.t = self.k * dt
        return True

    # -- link out -------------------------------------------------------------------------
    def _heartbeats(self) -> None:
        """The vehicle's and the evader's HEARTBEAT, and the EKF origin once there is one."""
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self._send(self.mav, mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.mode,
            mavlink.MAV_STATE_ACTIVE, 3))
        self._send(self.evmav, mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3))
        if self.origin is not None:
            self._send_origin()

    def _send(self, mav, msg) -> None:
        try:
            mav.send(msg)
        except OSError:
            return
        self.msgs_out += 1

    def publish(self, heartbeat: bool = False) -> None:
        """Heartbeat/origin at 1 Hz of simulated time (and whenever ``heartbeat``: the idle publishes of a
        lockstep run, where simulated time stands still), positions at the stream rate (every physics step)."""
        k = self.tick
        t_ms = int(k * self.dt * 1000.0)
        per_s = int(round(1.0 / self.dt))
        if heartbeat or k % per_s == 0:
            self._heartbeats()
        body = self.body
        wl, wr = self.plant.wheel_command
        r, b = self.prm.r, self.prm.b
        self._seen.append((t_ms, *self.plant.pose, 0.5 * r * (wl + wr), r * (wr - wl) / (2.0 * b), body.x, body.y,
                           body.vx, body.vy))
        if self.origin is None or len(self._seen) < (self._seen.maxlen or 1):
            # no EKF origin: no local position (and nothing to project a global one about); nothing is older
            # than delay_s yet: no position either (a repeated one would carry a stale stamp)
            return
        # the state of delay_s ago (the oldest kept), stamped when it was taken
        t_ms, xp, yp, th, v, omega, bx, by, bvx, bvy = self._seen[0]
        # controller frame (x east, y north, theta CCW from east) -> NED
        yaw = math.remainder(0.5 * math.pi - th, 2.0 * math.pi)
        vn, ve = v * math.sin(th), v * math.cos(th)
        iv, me, ev = self.intervals, self.sysid, self.evader_sysid
        if self._due(iv[(me, _LPN)], k):
            self._send(self.mav, mavlink.MAVLink_local_position_ned_message(t_ms, yp, xp, 0.0, vn, ve, 0.0))
        if self._due(iv[(me, _ATT)], k):
            self._send(self.mav, mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, yaw, 0.0, 0.0, -omega))
        if self._due(iv[(me, _GPI)], k):
            lat, lon = self._global(yp, xp)
            self._send(self.mav, mavlink.MAVLink_global_position_int_message(
                t_ms, lat, lon, 0, 0, int(vn * 100), int(ve * 100), 0, int(math.degrees(yaw) % 360 * 100)))
        if self._due(iv[(ev, _LPN)], k):
            self._send(self.evmav, mavlink.MAVLink_local_position_ned_message(t_ms, by, bx, 0.0, bvy, bvx, 0.0))
        if self._due(iv[(ev, _GPI)], k):
            lat, lon = self._global(by, bx)
            self._send(self.evmav, mavlink.MAVLink_global_position_int_message(
                t_ms, lat, lon, 0, 0, int(bvy * 100), int(bvx * 100), 0, 65535))

    @staticmethod
    def _due(every: int, k: int) -> bool:
        return every > 0 and k % every == 0

    def _send_origin(self) -> None:
        t_us = int(self.tick * self.dt * 1e6)
        self._send(self.mav, mavlink.MAVLink_gps_global_origin_message(self.origin[0], self.origin[1], 0, t_us))

    def _global(self, north: float, east: float) -> tuple[int, int]:
        lat0, lon0 = self.origin
        return (int(round(lat0 + north / _M_PER_E7)),
                int(round(lon0 + east / (_M_PER_E7 * math.cos(math.radians(lat0 * 1e-7))))))

    # -- running --------------------------------------------------------------------------
    def run(self, seconds: float, clock=time.monotonic_ns, sleep=time.sleep, linger_s: float = 0.5) -> None:
        """Real-time loop for ``seconds`` [s] (wall) or until the game is decided.

        After a capture it keeps publishing, the world coasting (:meth:`coast`), for ``linger_s`` [s]
        or until the controller's stop, so the bridge sees the end too.
        """
        period = int(self.dt * 1e9)
        due = clock()
        end = due + int(seconds * 1e9)
        running = True
        linger_end = None
        while True:
            now = clock()
            if now >= end or (linger_end is not None and now >= linger_end):
                break
            self.poll()
            if running and self.started and not self.ended:
                running = self.step()
                if not running:
                    linger_end = now + int(linger_s * 1e9)
            elif not running and self.started and not self.ended:
                self.coast()
            self.publish()
            self.tick += 1
            due += period
            wait = due - clock()
            if wait > 0:
                sleep(wait * 1e-9)
            elif -wait > 10 * period:
                due = clock()  # fell far behind (CPU starved): re-phase, do not burst

    def run_lockstep(self, seconds: float, clock=time.monotonic_ns, idle_s: float = 0.05) -> None:
        """Lockstep loop: one physics step (and one publish) per received setpoint.

        Simulated time then advances only as fast as the controller answers, so the
        result does not depend on CPU load (ArduPilot SITL's lockstep idea). A step's
        state goes out stamped with the boot clock at its end (honest stamps; the
        real-time loop stamps the send time, as ArduPilot does). Before
        the first setpoint the state is published every ``idle_s`` [s] of wall time
        so the controller can connect. Stops after ``seconds`` [s] of wall time, or
        ``linger`` idle publishes after a decided game.
        """
        import select

        self.lockstep = True
        self._idle_hb_ns = 0
        end = clock() + int(seconds * 1e9)
        next_idle = 0
        running = True
        while clock() < end:
            n = self.poll()
            if n == 0:
                now = clock()
                if (self.accepted + self.ignored == 0 or not running or self.ended) and now >= next_idle:
                    self.tick += 1  # as after a step: the clock moves on, then the state goes out
                    # (a heartbeat on each idle publish: simulated time stands still, its 1 Hz would never come)
                    self.publish(heartbeat=now >= self._idle_hb_ns)
                    if now >= self._idle_hb_ns:
                        self._idle_hb_ns = now + 1_000_000_000  # at 1 Hz of wall time
                    next_idle = now + int(idle_s * 1e9)
                try:
                    select.select([self.conn.port], [], [], 0.005)
                except (OSError, ValueError, AttributeError):
                    time.sleep(0.005)
                continue
            for _ in range(n):
                if running and self.started and not self.ended:
                    running = self.step()
                # the world is now one period on: its state is stamped with the time it shows (a TIMESYNC
                # answered before the step read the period's start), so a lockstep pose's age is exactly
                # the injected delay
                self.tick += 1
                self.publish()

    def result(self):
        """The run as a :class:`ddr_pursuit.runtime.record.SimResult` (ground truth)."""
        return self.record.result(pursuer="mavlink", dt=self.dt)

    def counters(self) -> dict:
        return {"setpoints_accepted": self.accepted, "setpoints_ignored": self.ignored,
                "setpoints_ignored_no_origin": self.ignored_no_origin,
                "commands": {str(c): n for c, n in sorted(self.commands.items())},
                "stream_intervals_ticks": {f"{s}/{m}": e for (s, m), e in sorted(self.intervals.items())},
                "command_timeouts": self.timeouts, "msgs_in": self.msgs_in, "msgs_out": self.msgs_out,
                "timesyncs_answered": self.timesyncs,
                "bad_data": self.bad_data,
                "rejected_unsigned": self.policy.rejected if self.policy is not None else 0,
                "setpoint_sources": {f"{s}/{c}": n for (s, c), n in sorted(self.setpoint_sources.items())}}

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass


def _read_key(path: str) -> bytes:
    with open(path, "rb") as f:
        data = f.read(200)
    if len(data) == 32:
        return data
    return bytes.fromhex(data.strip().decode("ascii"))


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """``python -m ddr_pursuit.sim.autopilot --connect URL --scenario NAME --seconds S``: prints one JSON object."""
    from .runner import summarize
    from .scenarios import from_arg

    ap = argparse.ArgumentParser(prog="python -m ddr_pursuit.sim.autopilot", description=__doc__.split("\n")[0])
    ap.add_argument("--connect", required=True, help="pymavlink URL, e.g. udpout:127.0.0.1:14550")
    ap.add_argument("--scenario", default="capture-default")
    ap.add_argument("--seconds", type=float, default=None, help="wall-clock limit [s] (default: scenario duration)")
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--evader-sysid", type=int, default=2)
    ap.add_argument("--signing-key-file", default=None)
    ap.add_argument("--rate", type=float, default=100.0, help="physics rate [Hz]")
    ap.add_argument("--stream-rate", type=float, default=STOCK_STREAM_HZ,
                    help="default stream rate [Hz] (stock Rover: 1; SET_MESSAGE_INTERVAL raises it)")
    ap.add_argument("--no-origin", action="store_true", help="start without an EKF origin")
    ap.add_argument("--mode", type=int, default=mavlink.ROVER_MODE_GUIDED, help="Rover custom mode (15 GUIDED)")
    ap.add_argument("--disarmed", action="store_true", help="start disarmed (MAV_CMD_COMPONENT_ARM_DISARM arms it)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--evader", default=None, help="evader strategy (overrides the scenario's)")
    ap.add_argument("--stock-limits", action="store_true",
                    help="behave by a stock Rover's limits (ATC_*, 50 Hz loop: streams at most 40 Hz; STOCK_LIMITS)")
    ap.add_argument("--loop-rate", type=float, default=None,
                    help="SCHED_LOOP_RATE [Hz]: streams at most 0.8 x it (default: 1.25 x --rate; --stock-limits: 50)")
    ap.add_argument("--delay", type=float, default=0.0,
                    help="publish positions and attitude this much older than sent, stamped when taken [s]")
    ap.add_argument("--lockstep", action="store_true",
                    help="one physics step of 1/--rate per received setpoint (load-independent)")
    a = ap.parse_args(argv)
    if not a.connect.startswith(("udpout:127.0.0.1:", "udpin:127.0.0.1:", "tcp:127.0.0.1:")):
        sys.stderr.write("ddr_pursuit.sim.autopilot: loopback (127.0.0.1) URLs only\n")
        return 2
    sc = from_arg(a.scenario)
    if a.evader:
        sc = sc.with_(evader=a.evader, evader_options={})
    signal.signal(signal.SIGTERM, _interrupt)  # terminate -> still print the summary
    key = _read_key(a.signing_key_file) if a.signing_key_file else None
    ap_ = SimAutopilot(a.connect, sc, sysid=a.sysid, evader_sysid=a.evader_sysid, key=key, seed=a.seed,
                       rate_hz=a.rate, stream_hz=a.stream_rate, mode=a.mode, armed=not a.disarmed,
                       origin=None if a.no_origin else DEFAULT_ORIGIN, loop_hz=a.loop_rate,
                       limits=(dict(STOCK_LIMITS, **({"SCHED_LOOP_RATE": a.loop_rate} if a.loop_rate else {}))
                               if a.stock_limits else None), delay_s=a.delay)
    try:
        limit = sc.duration if a.seconds is None else a.seconds
        ap_.run_lockstep(limit) if a.lockstep else ap_.run(limit)
    except KeyboardInterrupt:
        pass
    finally:
        ap_.close()
    out = summarize(ap_.result())
    out["autopilot"] = ap_.counters()
    sys.stdout.write(json.dumps(out) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
