"""The MAVLink bring-up: an autopilot owns the motors, so what a run needs of it is checked instead.

Through the run's own :class:`ddr_pursuit.runtime.mavlink.MavlinkTransport` (``--sil``: the
simulated Rover as a child process on loopback): a heartbeat from the autopilot, an
ArduPilot (PX4 refused as the run refuses it), a Rover vehicle type, GUIDED mode, armed,
an EKF origin, the streams the loop reads at its rate after SET_MESSAGE_INTERVAL
(measured), the target's position if a target system is configured, the vehicle's
own limits (WP_SPEED, ATC_*, SCHED_LOOP_RATE: :func:`limit_warnings` names each that
costs capture time against the robot file's model, with the value to set; they
are warnings, the run clips its setpoints to them) and the stop setpoints at the
end. Wall-clock time: an autopilot does not wait for us.
"""
from __future__ import annotations

import math
import time

from ddr_pursuit.bridge.mavlink.dialect import mavlink
from ddr_pursuit.bridge.mavlink.heartbeat import is_guided
from ddr_pursuit.bridge.mavlink.inputs import NEVER
from ddr_pursuit.controller.session import TransportError
from ddr_pursuit.runtime.mavlink import MavlinkTransport, arm_guided, refuse_autopilot
from ddr_pursuit.runtime.options import MavlinkOptions

from . import step_response_mavlink
from .ages import mavlink_age_checks
from .checks import FAIL, PASS, SKIP, Check

__all__ = ["run_mavlink", "CHECK_NAMES", "ROVER_TYPES", "limit_warnings"]

CHECK_NAMES = ("heartbeat", "autopilot", "vehicle_type", "mode", "armed", "ekf_origin", "streams", "target", "limits",
               "age.pose", "age.target", "step_response", "stop")
#: the vehicle types ArduPilot Rover reports
ROVER_TYPES = (mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT)


class _Box:
    def put(self, *sample) -> None:
        return None


class _NoController:
    """The bridge hands samples to a controller's boxes; the bring-up only reads the bridge's inputs."""

    pose_box = evader_box = _Box()


def _options(rf, sil: bool) -> MavlinkOptions:
    v = rf.values
    return MavlinkOptions(url="udpin:127.0.0.1:0" if sil else v["mavlink.url"], target_sysid=v["mavlink.target_sysid"],
                          target_compid=v["mavlink.target_compid"], evader_sysid=v["mavlink.evader_sysid"],
                          signing_key_file=v["mavlink.signing_key_file"] or None,
                          allow_unsigned_inputs=v["mavlink.allow_unsigned_inputs"], peer=v["mavlink.peer"] or None,
                          heartbeat_timeout_s=v["mavlink.heartbeat_timeout"], pose_timeout_s=v["mavlink.pose_timeout"],
                          connect_timeout_s=v["mavlink.connect_timeout"], allow_not_guided=True,
                          allow_disarmed=True)


def _transport(rf, sil: bool, sim_args) -> MavlinkTransport:
    opts = _options(rf, sil)
    rate = rf["game.rate"] or ((100.0 if sil else 40.0) if opts.url.startswith(("udp", "tcp")) else 25.0)  # run's
    t = MavlinkTransport(opts, rf.scenario(), sil=sil, lockstep=False, rate_hz=rate, seconds=120.0)
    t.sil_extra_args = tuple(sim_args)
    t.evader_local = False  # the target as a real one is read (GLOBAL_POSITION_INT), also against the SIL
    return t


def run_mavlink(rf, *, sil: bool, say=lambda text: None, sim_args=(), settle_s: float = 8.0, steps=None,
                out=None, arm_s: float | None = None) -> list:
    """The MAVLink check list of robot file ``rf``; one :class:`Check` per :data:`CHECK_NAMES`.

    ``settle_s`` [s]: how long to wait for the requested stream rates and the origin after connecting.
    ``sim_args``: extra options of the simulated autopilot (tests). ``steps``: run the step-response test
    (None: :func:`.step_response_mavlink.confirm` asks); ``out`` (a dict) receives what it measured
    (``vehicle_response``) and the robot-file lines (``paste``). ``arm_s`` [s]: switch to GUIDED and arm
    (``--mavlink-arm``, as a run does) for at most this long after settling; None: leave both to the operator.
    Stops on every ending.
    """
    steps = step_response_mavlink.confirm(sil) if steps is None else steps  # before anything moves
    say("connecting to the autopilot")
    t = _transport(rf, sil, sim_args)
    try:
        try:
            t.open(_NoController())
            why = None
        except TransportError as e:
            why = str(e)
        if not hasattr(t, "bridge"):
            raise TransportError(why or "the MAVLink bridge did not start")
        say("waiting for the stream rates and the EKF origin")
        _settle(t, settle_s)
        armed = _arm(t, arm_s, say)
        return _verdicts(t, rf, why, say, steps=steps, extra=out, arm_failed=armed)
    finally:
        t.stop(0)
        t.close()


def _settle(t, seconds: float) -> None:
    """Receive and send housekeeping (heartbeat, stream and origin requests) until every stream rate is
    verified and an origin is known, or ``seconds`` [s] of wall time."""
    b = t.bridge
    end = time.monotonic() + seconds
    while time.monotonic() < end and t.fault(0) is None:
        now = t.clock()
        b.receive(now)
        b.housekeeping(now)
        inp = b.inputs
        if (inp.hb_ns != NEVER and inp.lat0 is not None and (b.streams is None or b.streams.verified)
                and (b.limits is None or b.limits.settled(now))):
            return
        time.sleep(0.01)


def _arm(t, arm_s: float | None, say) -> str | None:
    """``--mavlink-arm``: GUIDED and armed within ``arm_s`` [s] (the run's :func:`arm_guided`); why not, or None."""
    if arm_s is None or t.bridge.inputs.hb_ns == NEVER:
        return None
    say("switching to GUIDED and arming (--mavlink-arm)")
    return arm_guided(t.bridge, arm_s, t.clock, alive=lambda: t.fault(0) is None)


def _verdicts(t, rf, connect_error, say=lambda text: None, steps: bool = False, extra=None,
              arm_failed: str | None = None) -> list:
    b = t.bridge
    inp = b.inputs
    sysid = rf["mavlink.target_sysid"]
    if inp.hb_ns == NEVER:
        return [Check("heartbeat", connect_error or "none", f"HEARTBEAT from system {sysid}", FAIL,
                      "mavlink.url (udpin: is it the port the router forwards to?), mavlink.target_sysid / "
                      "target_compid, the link's baud rate")] + [
            Check(n, "-", "-", SKIP, "not reached: no heartbeat") for n in CHECK_NAMES[1:-1]] + [_stop(t)]
    out = [Check("heartbeat", f"system {sysid}, {b.stats.heartbeats_in} received", f"HEARTBEAT from system {sysid}",
                 PASS)]
    refused = refuse_autopilot(inp.autopilot)
    out.append(Check("autopilot", "ArduPilot" if refused is None else f"HEARTBEAT.autopilot = {inp.autopilot}",
                     "ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA)", PASS if refused is None else FAIL, refused or ""))
    rover = inp.vehicle_type in ROVER_TYPES
    out.append(Check("vehicle_type", f"MAV_TYPE {inp.vehicle_type}", "a Rover (GROUND_ROVER 10 or SURFACE_BOAT 11)",
                     PASS if rover else FAIL, "" if rover else "this is not Rover firmware: flash ArduPilot Rover"))
    guided = is_guided(inp.autopilot, inp.custom_mode)
    out.append(Check("mode", b.autopilot_mode, "GUIDED", PASS if guided else FAIL,
                     "" if guided else "switch the vehicle to GUIDED (RC mode switch or GCS): the run halts otherwise"))
    armed = bool(inp.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    out.append(Check("armed", "armed" if armed else "disarmed", "armed", PASS if armed else FAIL,
                     "" if armed else _arm_hint(arm_failed)))
    origin = inp.lat0 is not None
    out.append(Check("ekf_origin", f"lat {inp.lat0 / 1e7:.6f}, lon {inp.lon0 / 1e7:.6f}" if origin else "none",
                     "an EKF origin", PASS if origin else FAIL,
                     "" if origin else "Rover ignores setpoints until it has one: wait for a GPS fix, or set the "
                                       "origin from the GCS (SET_GPS_GLOBAL_ORIGIN) indoors"))
    if origin:
        out += [_streams(b), _target(b, rf)]
    else:  # Rover sends no local position, and no target can be placed, without an origin
        out += [Check(n, "-", "-", SKIP, "not measurable without an EKF origin") for n in ("streams", "target")]
    out.append(_limits(b, rf, say))
    out += mavlink_age_checks(b, rf["mavlink.evader_sysid"])  # how old the pose and the target arrive
    row, measured = step_response_mavlink.run_steps(t, rf, steps, say)
    out.append(row)
    if extra is not None and measured is not None:
        extra["vehicle_response"] = measured
        extra["paste"] = step_response_mavlink.robot_file_lines(measured, rf)
    out.append(_stop(t))
    return out


def _arm_hint(arm_failed: str | None) -> str:
    """What to do about a disarmed vehicle (``arm_failed``: why ``--mavlink-arm`` did not arm it, if asked)."""
    if arm_failed:
        return (f"--mavlink-arm: {arm_failed}; clear the pre-arm check it names (GCS messages), or arm it from the "
                "RC or the GCS")
    return ("arm it from the RC or the GCS, or pass --mavlink-arm (bringup and run switch it to GUIDED and arm it); "
            "a pre-arm check that fails (GCS messages) stops both")


def limit_warnings(lim, vp: float, b: float, rate_hz: float, r: float = 1.0,
                   declared_accel: float | None = None, sysid: int = 1) -> list[str]:
    """One sentence per vehicle limit that costs capture time against a robot of speed ``vp`` [m/s], half
    track ``b`` [m] and wheel radius ``r`` [m] (the law's turn rate ``vp / b``) run at ``rate_hz`` [Hz], with
    the parameter value to set and what the run's law plans with instead
    (:func:`ddr_pursuit.bridge.mavlink.limits.law_model`); ``declared_accel`` [rad/s^2] the robot file's
    max_wheel_accel (it wins over the vehicle's); ``sysid`` ours (the GCS failsafe's MAV_GCS_SYSID)."""
    from ddr_pursuit.bridge.mavlink.limits import law_model
    m = law_model(lim, vp, b, r)
    out = []
    if lim.speed_max is not None and lim.speed_max < vp:
        out.append(f"WP_SPEED = {lim.speed_max:g} m/s: Guided clamps the speed below the robot file's "
                   f"{vp:g} m/s (the law plans with Vp = {m.vp:g}: a faster target for its size); set WP_SPEED = "
                   f"{vp:g}")
    w = m.vp / b
    if lim.turn_rate_max is not None and lim.turn_rate_max < w - 1e-9:
        out.append(f"ATC_STR_RAT_MAX {math.degrees(lim.turn_rate_max):g} deg/s caps the pivot at "
                   f"{lim.turn_rate_max:.2f} rad/s of the {w:.2f} the law plans: set ATC_STR_RAT_MAX = "
                   f"{math.ceil(math.degrees(w)):g} if the vehicle can; the run plans with track_width = "
                   f"{2 * m.b:.3f} m (the wheel model the vehicle has), rebuilding the capture table at connect")
    if lim.accel_max is not None and vp / lim.accel_max > 0.5:
        used = (f"the law uses the robot file's max_wheel_accel = {declared_accel:g} rad/s^2"
                if declared_accel is not None else
                f"the law is not told: as robot.max_wheel_accel that is {m.accel_max:.3g} rad/s^2, which costs "
                f"capture time with today's law, docs/notes/mavlink.md")
        out.append(f"ATC_ACCEL_MAX = {lim.accel_max:g} m/s^2: {vp / lim.accel_max:.2f} s to reach {vp:g} m/s "
                   f"({used}); set ATC_ACCEL_MAX = {math.ceil(2 * vp):g} if the motors allow")
    if lim.decel_max is not None and vp / lim.decel_max > 0.5:
        d = lim.values.get("ATC_DECEL_MAX", 0.0)
        out.append(f"ATC_DECEL_MAX = {d:g}{' (= ATC_ACCEL_MAX)' if not d else ''}: a stop from {vp:g} m/s takes "
                   f"{vp / lim.decel_max:.2f} s and {vp * vp / (2 * lim.decel_max):.2f} m; set ATC_DECEL_MAX = "
                   f"{math.ceil(2 * vp):g}")
    if lim.loop_hz is not None and 0.8 * lim.loop_hz < rate_hz - 1e-9:
        out.append(f"SCHED_LOOP_RATE = {lim.loop_hz:g} Hz: streams at most {0.8 * lim.loop_hz:g} Hz, under the "
                   f"{rate_hz:g} Hz loop; set SCHED_LOOP_RATE = {math.ceil(rate_hz / 0.8):g} or game.rate = "
                   f"{0.8 * lim.loop_hz:g}")
    out += _failsafe_warning(lim, sysid)
    return out


#: the ground-station failsafe that stops a Rover soon after a SIGKILL of this program (docs/notes/mavlink.md):
#: Hold 2 s after our last 1 Hz heartbeat (one heartbeat 0.5 s late is tolerated, a lost one is not)
GCS_FAILSAFE = {"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": 1.5, "FS_TIMEOUT": 0.5, "FS_ACTION": 2}


def _failsafe_warning(lim, sysid: int) -> list[str]:
    """The GCS-failsafe advice: off (or slower than Guided's own 3 s timeout) costs the stop after a SIGKILL."""
    if "FS_GCS_ENABLE" not in lim.values:
        return []  # not read (a simulated autopilot): nothing to say
    fs = lim.gcs_failsafe
    want = ", ".join(f"{k} = {v:g}" for k, v in GCS_FAILSAFE.items())
    if fs is None:
        return [f"FS_GCS_ENABLE = 0: after a SIGKILL of this program only Guided's fixed 3 s timeout stops the "
                f"vehicle; set {want} (Hold) and MAV_GCS_SYSID (SYSID_MYGCS before 4.7) = {sysid}, this "
                f"program's system id: it holds {GCS_FAILSAFE['FS_GCS_TIMEOUT'] + GCS_FAILSAFE['FS_TIMEOUT']:g} s "
                f"after our last heartbeat"]
    gcs_s, fs_s, action = fs
    if gcs_s + fs_s >= 3.0 or action != 2:
        return [f"FS_GCS_TIMEOUT = {gcs_s:g} s + FS_TIMEOUT = {fs_s:g} s, FS_ACTION = {action:g}: set {want} "
                f"(Hold {GCS_FAILSAFE['FS_GCS_TIMEOUT'] + GCS_FAILSAFE['FS_TIMEOUT']:g} s after our last "
                f"heartbeat, before Guided's 3 s timeout)"]
    return []


def _limits(b, rf, say) -> Check:
    lim = getattr(b, "limits", None)
    if lim is None or not lim.values:
        return Check("limits", "none read", "PARAM_VALUE of WP_SPEED, ATC_*, SCHED_LOOP_RATE", SKIP,
                     "the autopilot answered no PARAM_REQUEST_READ: the run cannot clip to its limits")
    prm = rf.scenario().params
    warn = limit_warnings(lim, prm.vp_max, prm.b, b.streams.streams[0].wanted_hz if b.streams else 40.0, r=prm.r,
                          declared_accel=rf.imperfections().get("accel_max"), sysid=rf["mavlink.target_sysid"])
    for w in warn:
        say(f"warning: {w}")
    shown = ", ".join(f"{k} {v:g}" for k, v in lim.values.items())
    missing = f"; not answered: {', '.join(lim.missing)}" if lim.missing else ""
    return Check("limits", shown + missing, "read back (the run clips its setpoints to them)", PASS,
                 " | ".join(warn), warnings=tuple(warn))


def _streams(b) -> Check:
    s = b.streams
    if s is None:
        return Check("streams", "-", "-", SKIP, "no stream requests asked")
    shown = ", ".join(f"{x.name}({x.system}) {max(x.measured_hz, 0.0):.0f} Hz" for x in s.streams)
    want = f">= {s.min_fraction * s.streams[0].rate_hz:g} Hz each after SET_MESSAGE_INTERVAL"
    if s.verified:
        return Check("streams", shown, want, PASS)
    why = "; ".join(s.problems()) or "rates not reached"
    return Check("streams", shown, want, FAIL, why + ": a slow link (serial radio: lower game.rate) or a GCS "
                 "resetting the rates (SRn_POSITION, SRn_EXTRA1 on the autopilot)")


def _target(b, rf) -> Check:
    ev = rf["mavlink.evader_sysid"]
    if ev == 0:
        return Check("target", "-", "no target system configured", SKIP, "mavlink.evader_sysid = 0")
    ok = b.inputs.ev_ns != NEVER
    return Check("target", f"system {ev}: {'position received' if ok else 'nothing'}",
                 f"GLOBAL_POSITION_INT / FOLLOW_TARGET from system {ev}", PASS if ok else FAIL,
                 "" if ok else f"nothing publishes the target as system {ev} (mavlink.evader_sysid); it needs an "
                               "EKF origin to be placed, too")


def _stop(t) -> Check:
    """The stop edge and its linger (what every ending of a run sends)."""
    t.stop(0)
    n = t.bridge.stats.stops_out
    return Check("stop", f"{n} stop setpoints sent", ">= 1 stop setpoint", PASS if n else FAIL,
                 "" if n else "the link could not send: check mavlink.url")
