"""MAVLink transport: :class:`bridge.mavlink.bridge.MavlinkBridge` to an autopilot, optionally simulated.

Per tick: :meth:`MavlinkTransport.receive` drains the link into the
controller's pose and evader boxes; :meth:`send` sends one
SET_POSITION_TARGET_LOCAL_NED (the bridge's safety gates apply), the 1 Hz
HEARTBEAT and the telemetry. :meth:`open` waits for heartbeat, pose and evader
(``connect_timeout_s``). :meth:`stop` sends the stop setpoint and keeps stop
setpoints flowing for ``linger_s`` so a lost datagram cannot leave the robot
moving.

Never a silent run against a vehicle that will not move: at connect a disarmed
vehicle, or one not in GUIDED, is refused with the reason (:class:`TransportError`,
exit 1) unless ``arm`` asks us to switch it to GUIDED and arm it (bounded
retries, the autopilot's pre-arm text in the refusal when it will not). During
the run, disarming or leaving GUIDED (a pilot taking over) ends it
(:meth:`MavlinkTransport.fault`: "halted: autopilot disarmed"), and so does any
other halt that lasts ``halt_limit_s``: a run that cannot drive exits non-zero.
The vehicle's limits are read at connect (:mod:`ddr_pursuit.bridge.mavlink.limits`).

With ``sil`` the simulated autopilot (``python -m ddr_pursuit.sim.autopilot``) is a
child process on UDP loopback, pointed at our ``udpin`` port; :meth:`close`
reaps it, and its death ends the run (:meth:`fault`).
"""
from __future__ import annotations

import json
import logging
import math
import os
import select
import subprocess
import sys
import time

from ddr_pursuit import package_root
from ddr_pursuit.bridge.mavlink.bridge import HALT_DISARMED, HALT_NAMES, HALT_NONE, HALT_NOT_GUIDED, MavlinkBridge
from ddr_pursuit.bridge.mavlink.link import MavlinkLink, check_url
from ddr_pursuit.bridge.mavlink.signing import load_key
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import Transport, TransportError

from .options import MavlinkOptions

__all__ = ["MavlinkTransport", "connect_wait", "refuse_autopilot", "fit_law_to_vehicle"]

_log = logging.getLogger("ddr_pursuit.mavlink")


def connect_wait(bridge: MavlinkBridge, timeout_s: float, clock=time.monotonic_ns, sleep=time.sleep,
                 alive=lambda: True, origin=None) -> bool:
    """Receive (and send heartbeats) until heartbeat, pose and evader are in and the vehicle's limits are
    read (or given up on); False on timeout or ``not alive()``. ``origin`` (lat, lon) [deg]: set the EKF
    origin (SET_GPS_GLOBAL_ORIGIN, once a second) while the autopilot has none."""
    end = clock() + int(timeout_s * 1e9)
    inp, lim = bridge.inputs, bridge.limits
    set_origin, next_origin = _origin_message(inp, origin), 0
    while clock() < end and alive():
        now = clock()
        bridge.receive(now)
        bridge.housekeeping(now)
        if set_origin is not None and inp.lat0 is None and inp.hb_ns >= 0 and now >= next_origin:
            next_origin = now + 1_000_000_000
            bridge.link.send(set_origin)
        if (inp.hb_ns >= 0 and inp.pose_ns >= 0 and (inp.ev_ns >= 0 or inp.evader_system == 0)
                and (lim is None or lim.settled(now))):
            return True
        sleep(0.01)
    return False


def _origin_message(inputs, origin):
    """SET_GPS_GLOBAL_ORIGIN for the autopilot of ``inputs`` at ``origin`` (lat, lon) [deg], or None."""
    if origin is None:
        return None
    from ddr_pursuit.bridge.mavlink.dialect import mavlink
    lat, lon = origin
    return mavlink.MAVLink_set_gps_global_origin_message(inputs.target_system, int(round(lat * 1e7)),
                                                         int(round(lon * 1e7)), 0, 0)


def missing_at_connect(inputs) -> str:
    """What of heartbeat, EKF origin, pose and target had not arrived (the connect timeout's reason)."""
    if inputs.hb_ns < 0:
        return "no autopilot heartbeat"
    if inputs.lat0 is None:
        return ("no EKF origin (Rover sends no local position and drops setpoints without one: wait for a GPS "
                "fix, or set it: --mavlink-origin LAT,LON)")
    if inputs.pose_ns < 0:
        return "no pose (LOCAL_POSITION_NED + ATTITUDE)"
    return f"no target position from system {inputs.evader_system}"


def connect_failure(inputs, o) -> str:
    """The connect timeout's message: what was missing after ``o.connect_timeout_s`` [s], and for a silent link
    where to look (the URL and its port: the usual cause is a router or autopilot sending elsewhere)."""
    why = f"{missing_at_connect(inputs)} within {o.connect_timeout_s:g} s"
    if inputs.hb_ns >= 0:
        return why
    return (f"{why} on {o.url}: is that the port the autopilot or mavlink-router sends to (mavlink.url, --mavlink; "
            f"udpin:0.0.0.0:PORT listens, udpout:HOST:PORT sends first), and system {o.target_sysid} its id "
            f"(mavlink.target_sysid)?")


def accel_words(accel_max: float | None) -> str:
    """The wheel acceleration bound ``accel_max`` [rad/s^2] the vehicle's limits give, for the log: "unknown" when
    the vehicle reported none (ATC_ACCEL_MAX unread or 0)."""
    return "unknown" if accel_max is None else f"{accel_max:.3g} rad/s^2"


def not_drivable(inputs, require_guided: bool) -> str | None:
    """Why the vehicle of ``inputs`` (its last heartbeat) will not follow setpoints, or None."""
    from ddr_pursuit.bridge.mavlink.heartbeat import is_guided, mode_name
    if not inputs.armed:
        return "the vehicle is disarmed"
    if require_guided and not is_guided(inputs.autopilot, inputs.custom_mode):
        mode = mode_name(inputs.autopilot, inputs.vehicle_type, inputs.base_mode, inputs.custom_mode)
        return f"the vehicle is in {mode}, not GUIDED"
    return None


def arm_guided(bridge: MavlinkBridge, timeout_s: float, clock=time.monotonic_ns, sleep=time.sleep,
               alive=lambda: True) -> str | None:
    """Switch the autopilot to GUIDED and arm it (each asked at most once a second); None when its heartbeat
    says so within ``timeout_s`` [s], else why not (with its last STATUSTEXT: the pre-arm check that failed)."""
    from ddr_pursuit.bridge.mavlink.dialect import mavlink
    from ddr_pursuit.bridge.mavlink.heartbeat import ROVER_GUIDED, is_guided
    inp = bridge.inputs
    sysid, compid = inp.target_system, inp.target_component
    mode = mavlink.MAVLink_command_long_message(sysid, compid, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ROVER_GUIDED, 0, 0, 0, 0, 0)
    arm = mavlink.MAVLink_command_long_message(sysid, compid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                               1, 0, 0, 0, 0, 0, 0)
    end = clock() + int(timeout_s * 1e9)
    next_ask = 0
    while alive():
        now = clock()
        bridge.receive(now)
        bridge.housekeeping(now)
        guided = is_guided(inp.autopilot, inp.custom_mode)
        if guided and inp.armed:
            return None
        if now >= end:
            break
        if now >= next_ask:
            next_ask = now + 1_000_000_000
            bridge.link.send(mode if not guided else arm)
            if not guided:
                bridge.link.send(arm)
        sleep(0.01)
    last = f" (the autopilot said: {inp.texts[-1]!r})" if inp.texts else ""
    return f"{not_drivable(inp, True) or 'the vehicle did not answer'} after {timeout_s:g} s of asking{last}"


def refuse_autopilot(autopilot: int) -> str | None:
    """Why we cannot drive behind the autopilot type of its HEARTBEAT, or None (ArduPilot)."""
    from ddr_pursuit.bridge.mavlink.dialect import mavlink
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return None
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return ("PX4 autopilot: not supported. Its differential-rover offboard mode turns a velocity setpoint "
                "into speed |v| + heading atan2(vy, vx), ignores the yaw rate and U-turns on a negative vx; "
                "there is no PX4 profile (see docs/notes/mavlink.md)")
    return f"autopilot type {autopilot} (HEARTBEAT.autopilot): only ArduPilot Rover is supported"


class MavlinkTransport(Transport):
    """The controller's side of a MAVLink link for ``scenario``'s robot.

    ``sil`` starts the simulated autopilot (needs a loopback ``udpin`` URL);
    ``lockstep`` makes it step once per setpoint (needs ``sil``).
    """

    #: more ``python -m ddr_pursuit.sim.autopilot`` options for the SIL child (the bring-up's tests: ``--no-origin`` ...)
    sil_extra_args: tuple = ()

    def __init__(self, opts: MavlinkOptions, scenario, *, sil: bool, lockstep: bool, rate_hz: float,
                 seconds: float, seed: int = 0, evader: str | None = None, clock=time.monotonic_ns) -> None:
        self.url = check_url(opts.url)
        if sil and not self.url.startswith(("udpin:127.0.0.1:", "udp:127.0.0.1:")):
            raise ParameterError(f"--sil needs a loopback listening URL (udpin:127.0.0.1:PORT), got {self.url!r}")
        if lockstep and not sil:
            raise ParameterError("lockstep needs --sil (a real autopilot does not wait for us)")
        self.key = load_key(opts.signing_key_file) if opts.signing_key_file else None
        if (opts.require_signed_inputs or opts.allow_unsigned_inputs) and self.key is None:
            raise ParameterError("--require-signed-inputs / --allow-unsigned-inputs need --signing-key-file")
        if opts.require_signed_inputs and opts.allow_unsigned_inputs:
            raise ParameterError("--require-signed-inputs and --allow-unsigned-inputs contradict each other")
        self.signed_inputs = self.key is not None and not opts.allow_unsigned_inputs
        # the SIL is one world (one EKF origin): its evader's float local position, not GLOBAL_POSITION_INT's
        # 1.1 cm steps, which let the controller judge a capture the world missed (issue 23 item 9)
        self.evader_local = bool(opts.evader_local_position or sil)
        self.opts, self.scenario, self.sil, self.lockstep = opts, scenario, sil, lockstep
        self.rate_hz, self.seconds, self.seed, self.evader_name = rate_hz, seconds, seed, evader
        self.clock = clock
        self.proc: subprocess.Popen | None = None
        self._halt_since: int | None = None  # when the current halt began [ns]
        self.armed_by_us = False
        self.law_model: dict | None = None  # what fit_law_to_vehicle did at connect
        self.sil_summary: dict | None = None
        self.lock_timeouts = 0
        self._stopped = self._closed = False
        self.link = MavlinkLink(self.url, source_system=opts.target_sysid, key=self.key,
                                require_signed_inputs=self.signed_inputs, peer=opts.peer)

    # -- Transport ------------------------------------------------------------------------
    def open(self, controller, m_value=None) -> None:
        """Bridge the controller, start the SIL child if asked, wait for heartbeat + pose + evader.

        Raises :class:`controller.session.TransportError` when they do not arrive in time.
        """
        super().open(controller)
        o = self.opts
        self.bridge = MavlinkBridge(self.link, controller, self.scenario.params.robot, target_system=o.target_sysid,
                                    target_component=o.target_compid, evader_system=o.evader_sysid,
                                    heartbeat_timeout_s=o.heartbeat_timeout_s, pose_timeout_s=o.pose_timeout_s,
                                    require_guided=not o.allow_not_guided,
                                    require_signed_inputs=self.signed_inputs, m_value=m_value,
                                    boot_ns=self.clock(), stream_rate_hz=0.0 if o.no_stream_requests else self.rate_hz,
                                    evader_local=self.evader_local,
                                    read_limits=not o.ignore_vehicle_limits,
                                    require_armed=not o.allow_disarmed)
        if self.sil:
            self.proc = self._start_sil()
        if not connect_wait(self.bridge, o.connect_timeout_s, self.clock, alive=lambda: self.fault(0) is None,
                            origin=o.origin):
            why = self.fault(0) or connect_failure(self.bridge.inputs, o)
            raise TransportError(why)
        refused = refuse_autopilot(self.bridge.inputs.autopilot)
        if refused:
            raise TransportError(refused)
        self._drivable()

    def _drivable(self) -> None:
        """Refuse a vehicle that will not follow (disarmed, not GUIDED), or make it follow with ``arm``."""
        o, inp = self.opts, self.bridge.inputs
        why = None if o.allow_disarmed and o.allow_not_guided else not_drivable(inp, not o.allow_not_guided)
        if why is None or (o.allow_disarmed and why == "the vehicle is disarmed"):
            return
        if not o.arm:
            raise TransportError(f"{why}: switch it to GUIDED and arm it (RC or ground station), or run with "
                                 "--mavlink-arm to let this program do it")
        failed = arm_guided(self.bridge, o.arm_timeout_s, self.clock, alive=lambda: self.fault(0) is None)
        if failed:
            raise TransportError(f"--mavlink-arm: {failed}")
        self.armed_by_us = True

    def receive(self, now_ns: int) -> None:
        self.bridge.receive(now_ns)

    def send(self, now_ns: int, left: float, right: float) -> None:
        self.bridge.last_now_ns = now_ns
        self.bridge.write_outputs(now_ns, left, right)

    def sync(self, now_ns: int) -> None:
        """Wait (``lockstep_wait_s`` of wall time at most) for pose and evader the peer sent after our setpoint, and
        the answer to a TIMESYNC request sent with it (:meth:`TimeSync.awaiting`)."""
        bridge, inp = self.bridge, self.bridge.inputs
        need_ev = inp.evader_system != 0
        sent = bridge.last_now_ns
        sock = getattr(self.link.conn, "port", None)
        limit = time.monotonic() + self.opts.lockstep_wait_s
        while True:
            bridge.receive(now_ns)
            # arrival times: once TIMESYNC has synced the clocks the pose's stamps are its capture times
            if (inp.pos_rx_ns == now_ns and inp.att_rx_ns == now_ns and (inp.ev_ns == now_ns or not need_ev)
                    and not inp.timesync.awaiting(sent)):
                return
            if time.monotonic() > limit:
                self.lock_timeouts += 1
                return
            if sock is None:  # no socket to wait on (a serial link): poll
                time.sleep(0.001)
                continue
            try:
                select.select([sock], [], [], 0.005)
            except (OSError, ValueError, TypeError):
                time.sleep(0.001)

    def fault(self, now_ns: int) -> str | None:
        """A dead SIL child; a pilot's take-over (disarmed, out of GUIDED); any halt that lasted ``halt_limit_s``."""
        p = self.proc
        if p is not None and p.poll() is not None:
            return f"the simulated autopilot exited with status {p.returncode}"
        b = getattr(self, "bridge", None)
        if b is None or now_ns == 0:
            return None
        halt = b.halt
        if halt == HALT_NONE:
            self._halt_since = None
            return None
        if halt in (HALT_DISARMED, HALT_NOT_GUIDED):
            return f"{HALT_NAMES[halt]} ({b.autopilot_mode}): the vehicle follows no setpoint"
        if self._halt_since is None:
            self._halt_since = now_ns
        elif now_ns - self._halt_since >= int(self.opts.halt_limit_s * 1e9):
            return f"{HALT_NAMES[halt]} for {self.opts.halt_limit_s:g} s"
        return None

    def truth(self) -> tuple | None:
        return None  # the record is what the bridge saw

    def stop(self, now_ns: int) -> None:
        """The stop edge (one setpoint + STATUSTEXT), then stop setpoints for ``linger_s``. Once; never raises."""
        if self._stopped or not hasattr(self, "bridge"):
            self._stopped = True
            return
        self._stopped = True
        self.bridge.inputs.ages_frozen = True  # the run's ages: a lockstep run lingers on the wall clock
        try:
            self.bridge.stop(self.clock())
            self._linger(self.opts.linger_s)
        except Exception:  # the socket may be gone; the autopilot's own setpoint timeout stops it then
            pass

    def _linger(self, seconds: float) -> None:
        bridge, clock = self.bridge, self.clock
        end = clock() + int(seconds * 1e9)
        while clock() < end:
            now = clock()
            bridge.receive(now)
            bridge.link.send(bridge.setpoint.fill_stop((now - bridge.boot_ns) // 1_000_000))
            bridge.stats.setpoints_out += 1
            bridge.stats.stops_out += 1
            hb = bridge.heartbeat.due(now)
            if hb is not None:
                bridge.link.send(hb)
                bridge.stats.heartbeats_out += 1
            time.sleep(0.02)

    def close(self) -> None:
        """Reap the SIL child (terminate, then kill after 10 s) and close the link. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.sil_summary = _stop_child(self.proc)
        finally:
            self.proc = None
            _remove(getattr(self, "_scenario_file", None))
            try:
                self.link.close()
            except Exception:
                pass

    def report(self, run_s: float = 0.0) -> dict:
        st, b = self.link.stats, getattr(self, "bridge", None)
        out = {
            "transport": "mavlink",
            "url": self.url,
            "halt_reason": HALT_NAMES[b.halt] if b is not None else None,
            "halts": b.halts if b is not None else 0,
            "autopilot_mode": b.autopilot_mode if b is not None else None,
            "link": dict(st.as_dict(), signed=self.key is not None,
                         msgs_in_per_s=round(st.msgs_in / run_s, 1) if run_s > 0 else None,
                         msgs_out_per_s=round(st.msgs_out / run_s, 1) if run_s > 0 else None),
            "lockstep_timeouts": self.lock_timeouts if self.lockstep else None,
            "streams": b.streams.as_dict() if b is not None and b.streams is not None else None,
            "vehicle_limits": b.limits.as_dict() if b is not None and b.limits is not None else None,
            "setpoints_clipped": dict(b.setpoint.clipped) if b is not None else None,
            "armed_by_us": self.armed_by_us,
            "law_model": self.law_model,
            **_ages_report(b),
        }
        if self.sil_summary is not None:
            out["sil"] = self.sil_summary
        return out

    # -- the SIL child --------------------------------------------------------------------
    def _start_sil(self) -> subprocess.Popen:
        o = self.opts
        factor = 20.0 if self.lockstep else 1.0
        from .scenario import handoff
        scenario_arg, self._scenario_file = handoff(self.scenario)
        cmd = [sys.executable, "-m", "ddr_pursuit.sim.autopilot", "--connect", f"udpout:127.0.0.1:{self.link.local_port}",
               "--scenario", scenario_arg, "--seconds", repr(self.seconds * factor + 30.0),
               "--sysid", str(o.target_sysid), "--evader-sysid", str(o.evader_sysid), "--seed", str(int(self.seed))]
        if self.lockstep:
            cmd += ["--lockstep", "--rate", repr(self.rate_hz), "--stream-rate", repr(self.rate_hz)]
        if o.signing_key_file:
            cmd += ["--signing-key-file", o.signing_key_file]
        if self.evader_name:
            cmd += ["--evader", self.evader_name]
        cmd += list(self.sil_extra_args)
        root = package_root()
        env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)


def fit_law_to_vehicle(transport: MavlinkTransport, controller, scenario, games, clock=time.monotonic_ns) -> dict | None:
    """Make the capture law plan with the vehicle's own wheel model (at connect, before the first tick).

    From the limits read at connect (:func:`ddr_pursuit.bridge.mavlink.limits.law_model`): where WP_SPEED
    or ATC_STR_RAT_MAX make the vehicle slower or its turns wider than the robot file's model, the capture
    table and the law are rebuilt for the vehicle's (Vp, b) while the link is kept alive (heartbeats,
    inputs), the games dict's capture game is replaced (the summary's regions), and the bridge maps wheels
    to setpoints with the same model. Measured on Rover SITL (docs/notes/mavlink.md): the same capture time
    as the clipped file model, twice the achieved / commanded yaw rate, no turn-rate clip; the build took
    1-3 s. The vehicle's wheel acceleration bound [rad/s^2] is reported, not handed to the law
    (``tell_robot``): told, today's law plays as a real robot and captured 8-35 % (once 65 %) later on SITL; a robot
    file that declares robot.max_wheel_accel has it used as declared.
    Returns what was done (the summary's ``law_model``; logged), None when there is nothing to fit (not
    the capture game, limits not read). A game the vehicle cannot play (the target as fast as WP_SPEED,
    the capture circle inside the wider track) is refused (:class:`TransportError`)."""
    bridge = transport.bridge
    lim = bridge.limits
    if scenario.game != "capture" or lim is None or not lim.values:
        return None
    from dataclasses import replace

    from ddr_pursuit.bridge.mavlink.limits import law_model
    from ddr_pursuit.controller.params import RobotParams
    p = scenario.params
    m = law_model(lim, p.vp_max, p.b, p.r)
    declared = ((scenario.pursuer_options or {}).get("capture_options") or {}).get("accel_max")
    out: dict = {"vp": m.vp, "b": m.b, "track_width": 2.0 * m.b, "file_vp": p.vp_max, "file_b": p.b,
                 "rebuilt": False, "why": list(m.why), "vehicle_accel_max": m.accel_max,
                 "accel_max": declared, "accel_source": "robot file" if declared is not None else "undeclared"}
    if m.changes(p.vp_max, p.b):
        if not p.ve_max < m.vp:
            raise TransportError(f"WP_SPEED = {m.vp:g} m/s is not above the target's {p.ve_max:g} m/s: no capture "
                                 f"is possible; set WP_SPEED = {p.vp_max:g} (the robot file's Vp)")
        if not p.l >= m.b:
            raise TransportError(f"{m.why[-1]}; the capture circle ({p.l:g} m) is then inside the robot: set "
                                 f"ATC_STR_RAT_MAX >= {math.ceil(math.degrees(m.vp / p.l)):g} deg/s")
        new = replace(p, vp_max=m.vp, b=m.b)
        t0 = clock()
        _pumping(bridge, lambda: _replan(controller, scenario, new, transport.seed), clock,
                 lambda: transport.fault(0) is None)
        out.update(rebuilt=True, build_s=round((clock() - t0) * 1e-9, 2))
        from .games import _capture_game
        games["capture"] = _capture_game(new)
        bridge.robot = bridge.setpoint.robot = RobotParams(m.vp, m.b, p.r)
    for line in out["why"]:
        _log.warning("vehicle limits: %s", line)
    _log.info("vehicle limits: the law plans with Vp %.3g m/s, track_width %.3f m; wheel acceleration %s "
              "(the vehicle's: %s)", m.vp, 2 * m.b, "undeclared" if declared is None else
              f"{declared:g} rad/s^2 from the robot file", accel_words(m.accel_max))
    return out


def _replan(controller, scenario, params, seed: int) -> None:
    """Reconfigure ``controller`` (inactive) for capture ``params``: the table built (or cached) for them.
    The controller keeps its boxes across a reconfigure, so the bridge feeding them meanwhile is safe."""
    from .games import capture_table
    res = (scenario.pursuer_options or {}).get("table_resolution")
    table = capture_table(params, seed, res)
    controller.reconfigure(capture=params, capture_table=table)


def _pumping(bridge, work, clock, alive) -> None:
    """Run ``work()`` in a thread while this one receives and sends the heartbeat and requests, so the
    autopilot (and its GCS failsafe) sees us alive; its exception is raised here."""
    import threading
    box: dict = {}

    def run() -> None:
        try:
            work()
        except BaseException as e:  # handed to the caller
            box["error"] = e

    th = threading.Thread(target=run, name="ddr-replan", daemon=True)
    th.start()
    while True:  # at least once: a link that died meanwhile fails the connect even after a quick build
        now = clock()
        bridge.receive(now)
        bridge.housekeeping(now)
        if not alive():
            raise TransportError("the link failed while the capture table was rebuilt")
        if not th.is_alive():
            break
        th.join(0.01)
    if "error" in box:
        raise box["error"]


def _stop_child(proc: subprocess.Popen | None) -> dict | None:
    """Terminate and reap ``proc``; its last JSON line (its ground-truth summary), or what went wrong."""
    if proc is None:
        return None
    if proc.poll() is None:
        proc.terminate()
    try:
        out, err = proc.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    for line in reversed((out or "").splitlines()):
        try:
            return json.loads(line)
        except ValueError:
            continue
    return {"error": (err or "").strip().splitlines()[-1:] or ["no output"], "returncode": proc.returncode}


def _ages_report(bridge) -> dict:
    """The summary's ``ages``: the rover's pose (time_boot_ms through TIMESYNC) and the target's (its own
    clock: the jitter only) (:meth:`ddr_pursuit.controller.clock_offset.ClockOffset.summary`, [s]), and
    ``timesync``: requests, answers, the offset [s] and the answers refused by reason
    (:meth:`ddr_pursuit.bridge.mavlink.timesync.TimeSync.counters`); None before the bridge exists."""
    inp = getattr(bridge, "inputs", None)
    if inp is None:
        return {"ages": None, "timesync": None}
    return {"ages": {"pose": inp.pose_ages.summary(), "target": inp.target_ages.summary(),
                     "odometry_epoch": inp.odometry_epoch, "clock_restarts": inp.clock_restarts},
            "timesync": inp.timesync.counters()}


# -- the composition hooks (ddr_pursuit.runtime.TRANSPORTS) ---------------------------------------
def make(opts, scenario, games, seconds: float, rate_hz: float) -> MavlinkTransport:
    """The MAVLink transport of run options ``opts`` (:class:`ddr_pursuit.runtime.options.RunOptions`)."""
    return MavlinkTransport(opts.mavlink, scenario, sil=opts.sil, lockstep=opts.lockstep, rate_hz=rate_hz,
                            seconds=seconds, seed=opts.seed, evader=opts.evader)


def open(transport: MavlinkTransport, controller, scenario, games) -> None:  # noqa: A001 - the hook's name
    from ddr_pursuit.runtime.games import spec
    transport.open(controller, m_value=spec(scenario.game).m_value(scenario, games))
    transport.law_model = fit_law_to_vehicle(transport, controller, scenario, games)


#: a real autopilot on UDP/TCP: ArduPilot Rover streams at most 40 Hz (0.8 x its 50 Hz loop) [Hz]
AUTOPILOT_RATE_HZ = 40.0


def default_rate(opts) -> float:
    """The loop rate [Hz]: 100 against the simulated autopilot; 40 against a real one on UDP/TCP (what a stock
    Rover streams; a 100 Hz loop once chattered on Rover SITL and now drives and captures there, 3-5 %
    sooner, docs/notes/mavlink.md: the default is unchanged so far); 25 on a serial radio (57600 baud
    carries ~5.7 kB/s)."""
    if not opts.mavlink.url.startswith(("udp", "tcp")):
        return 25.0
    return 100.0 if opts.sil else AUTOPILOT_RATE_HZ


def ready_seconds(opts) -> float:
    return 0.0  # connected in open()


def _remove(path: str | None) -> None:
    """Delete the scenario hand-off file of a SIL child, if any (idempotent, never raises)."""
    if path:
        try:
            os.unlink(path)
        except OSError:
            pass
