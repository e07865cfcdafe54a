"""The MAVLink bring-up's step-response test: an autopilot reports no wheels, so the vehicle's achieved
speed and yaw rate are measured instead.

With the vehicle armed in GUIDED and room to drive (the operator confirms before anything is
connected; the simulated Rover always has room), a speed step (to 75 % of the lower of the
robot's Vp, the vehicle's WP_SPEED and 2 m/s, held, then back to 0; backward when a target is
seen ahead) and a pivot (a yaw-rate
step to 1.5 x the vehicle's ATC_STR_RAT_MAX, or to the law's Vp / b, then 0) are sent as
setpoints *without* the bridge's own slewing and clipping (so the vehicle's limits show, not
ours), each held a bounded time. The vehicle's own view of its pose (LOCAL_POSITION_NED,
ATTITUDE, on its boot clock) gives the speed along its heading and the yaw rate; the speed goes
through the same identifier as the wheels (:class:`ddr_pursuit.controller.wheel_id.WheelAxisId`,
in m/s: the ramp's slope is the acceleration limit, the way down the deceleration limit); the
yaw rate's plateau below the command is the turn-rate limit. Both are compared with the
parameters read back, and the robot-file lines printed (``robot.max_wheel_accel`` = the
acceleration limit / wheel radius; a turn-rate limit below Vp / b as a comment with the
track width it implies). Every ending sends the stop setpoint (the caller's ``finally``).
"""
from __future__ import annotations

import math
import sys
import time

from ddr_pursuit.bridge.mavlink.bridge import HALT_NAMES, HALT_NONE
from ddr_pursuit.bridge.mavlink.dialect import mavlink
from ddr_pursuit.bridge.mavlink.heartbeat import is_guided
from ddr_pursuit.bridge.mavlink.inputs import NEVER
from ddr_pursuit.controller.wheel_id import WheelAxisId

from .checks import FAIL, PASS, SKIP, Check

__all__ = ["confirm", "run_steps", "analyse", "robot_file_lines", "RATE_HZ"]

RATE_HZ = 40.0        # [Hz] setpoints when the transport names no rate (a run's on a real link)
_LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_SPAN_S = 0.1         # [s] pose differences over about this span (the stream's 40 Hz positions, quantised)


def confirm(sil: bool, ask=None) -> bool:
    """Before connecting: may the vehicle drive? The simulated Rover yes; a person at a terminal says so."""
    if sil:
        return True
    if ask is None:
        if not sys.stdin.isatty():
            return False
        ask = _ask_stderr
    answer = ask("Step-response test: once armed in GUIDED, the vehicle will drive a few metres (up to 2 m/s; "
                 "backward if a target is ahead), stop and pivot in place. Is there room and is someone at the RC to take over? [y/N] ")
    return answer.strip().lower()[:1] == "y"


def _ask_stderr(prompt: str) -> str:
    sys.stderr.write(prompt)
    sys.stderr.flush()
    return sys.stdin.readline()


def _plan(b) -> list:
    """[(v [m/s], yaw rate CCW [rad/s], seconds [s])]: bounded by the limits read back (or assumed); the
    speed step backward when a target is seen ahead (never drive into it)."""
    lim, robot, inp = b.limits, b.setpoint.robot, b.inputs
    v = 0.75 * min(robot.vp_max, (lim.speed_max if lim and lim.speed_max else math.inf), 2.0)
    ahead = (inp.ex - inp.x) * math.cos(inp.theta) + (inp.ey - inp.y) * math.sin(inp.theta)
    if ahead > 0.0:  # NaN (no target) compares False: forward
        v = -v
    a = (lim.accel_max if lim and lim.accel_max else None) or 1.0
    d = (lim.decel_max if lim and lim.decel_max else None) or a
    r_lim = lim.turn_rate_max if lim and lim.turn_rate_max else None
    w = min(1.5 * r_lim if r_lim else robot.vp_max / robot.b, 2.0 * math.pi)
    # each step held for its ramp plus 2 s to settle: the ramp's length is |v| / a (a backward step is as long)
    return [(0.0, 0.0, 1.5), (v, 0.0, abs(v) / a + 2.0), (0.0, 0.0, abs(v) / d + 2.0), (0.0, w, 3.0),
            (0.0, 0.0, 2.0)]


def _drive(t, plan, say) -> list:
    """Send the plan at the run's rate (the streams were asked at it: a slower loop falls behind them);
    the pose trace [(vehicle time [s], x, y, theta, v cmd, w cmd)]."""
    b = t.bridge
    inp, sp, robot = b.inputs, b.setpoint, b.setpoint.robot
    period = 1.0 / (getattr(t, "rate_hz", None) or RATE_HZ)
    trace: list = []
    saved, sp.limits = sp.limits, None  # the vehicle's own limits are what is measured
    try:
        for v, w, secs in plan:
            say(f"step response: speed {v:.2f} m/s, yaw rate {w:.2f} rad/s for {secs:.1f} s")
            wl, wr = (v - w * robot.b) / robot.r, (v + w * robot.b) / robot.r
            due = time.monotonic()
            end = due + secs
            while time.monotonic() < end:
                now = t.clock()
                b.receive(now)
                b.link.send(sp.fill(wl, wr, (now - b.boot_ns) // 1_000_000))
                b.housekeeping(now)
                t_ms = inp._last_ms.get((inp.target_system, inp.target_component, _LPN))
                if inp.pos_ns != NEVER and t_ms is not None and (not trace or t_ms * 1e-3 > trace[-1][0]):
                    trace.append((t_ms * 1e-3, inp.x, inp.y, inp.theta, v, w))
                why = _gate(t, now)
                if why:  # the pilot took over, the link or the pose went: stop here (the finally)
                    say(f"step response stopped: {why}")
                    return trace
                due += period  # absolute deadlines: no drift
                time.sleep(max(0.0, due - time.monotonic()))
    finally:
        sp.limits = saved
        b.link.send(sp.fill_stop((t.clock() - b.boot_ns) // 1_000_000))
    return trace


def _gate(t, now: int) -> str:
    """Why the test must stop now ("" to go on): the SIL child gone, the bridge's safety gates (heartbeat,
    pose, origin), disarmed or out of GUIDED (the bring-up's transport lets both through otherwise)."""
    p = getattr(t, "proc", None)
    if p is not None and p.poll() is not None:
        return f"the simulated autopilot exited with status {p.returncode}"
    b = t.bridge
    halt = b.halt_reason(now)
    if halt != HALT_NONE:
        return HALT_NAMES[halt]
    inp = b.inputs
    if not inp.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
        return "disarmed"
    if not is_guided(inp.autopilot, inp.custom_mode):
        return f"not in GUIDED ({b.autopilot_mode})"
    return ""


def analyse(trace) -> dict:
    """The limits the trace shows: ``accel``, ``decel`` [m/s^2] (NaN: not seen; ``accel_min``, ``decel_min``
    the lower bound a ramp faster than the speed's resolution gives), ``turn_rate`` [rad/s] (the plateau of
    the pivot), ``turn_cmd`` [rad/s], ``turn_limited`` (plateau under 90 % of the command)."""
    out = {"accel": math.nan, "decel": math.nan, "accel_min": 0.0, "decel_min": 0.0, "turn_rate": math.nan,
           "turn_cmd": math.nan, "turn_limited": False, "samples": len(trace)}
    if len(trace) < 10:
        return out
    ax = WheelAxisId(0.05, 0.2, settle_s=0.5, timeout_s=8.0, window=2, dt_s=_SPAN_S)
    yaw: list = []
    j = 0
    for i in range(1, len(trace)):
        t1 = trace[i]
        while trace[j + 1][0] <= t1[0] - _SPAN_S:
            j += 1
        t0 = trace[j]
        dt = t1[0] - t0[0]
        if dt < 0.5 * _SPAN_S:
            continue
        th = t0[3] + 0.5 * math.remainder(t1[3] - t0[3], 2 * math.pi)  # the heading halfway
        v = ((t1[1] - t0[1]) * math.cos(th) + (t1[2] - t0[2]) * math.sin(th)) / dt
        if ax.update(t1[0], t1[4], v):
            res = ax.results
            if res[0] == 1:  # a ramp: the vehicle's limit (up from rest, or down to it) ...
                key = "accel" if t1[4] != 0.0 else "decel"
                if 0.4 * abs(ax.S) / res[3] >= 2.0 * _SPAN_S:  # the 10 -> 50 % time [s]
                    out[key] = res[3]
                else:  # ... unless the ramp was shorter than the speed's resolution: only a lower bound
                    out[key + "_min"] = res[3]
        if t1[5] != 0.0:
            yaw.append((t1[0], math.remainder(t1[3] - t0[3], 2 * math.pi) / dt, t1[5]))
    if yaw:
        t_end = yaw[-1][0]
        late = [w for tt, w, _ in yaw if tt >= t_end - 1.0]
        out["turn_cmd"] = yaw[-1][2]
        out["turn_rate"] = sum(late) / len(late)
        out["turn_limited"] = abs(out["turn_rate"]) < 0.9 * abs(out["turn_cmd"])
    return out


def run_steps(t, rf, free: bool, say=lambda text: None) -> tuple[Check, dict | None]:
    """The test on a connected transport ``t`` (its ``bridge``): the ``step_response`` row and what it measured."""
    if not free:
        return Check("step_response", "-", "the vehicle's limits measured", SKIP,
                     "not run: nobody confirmed there is room to drive (run bringup from a terminal, answer y)"), None
    inp = t.bridge.inputs
    armed = bool(inp.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    if not (armed and is_guided(inp.autopilot, inp.custom_mode) and inp.lat0 is not None):
        return Check("step_response", "-", "the vehicle's limits measured", SKIP,
                     "not run: needs the vehicle armed, in GUIDED, with an EKF origin (see those rows)"), None
    trace = _drive(t, _plan(t.bridge), say)
    m = analyse(trace)
    return _verdict(t.bridge.limits, rf, m), m


def _verdict(lim, rf, m: dict) -> Check:
    params = lim.values if lim is not None else {}
    shown = [_shown(m, k) for k in ("accel", "decel")] + [
             f"turn {math.degrees(m['turn_rate']):.0f} deg/s" + (" (limited)" if m["turn_limited"] else "")]
    measured = ", ".join(shown)
    expected = "the vehicle follows; " + ", ".join(f"{k} {v:g}" for k, v in params.items()
                                                     if k in ("ATC_ACCEL_MAX", "ATC_STR_RAT_MAX"))
    if m["turn_rate"] != m["turn_rate"] or m["samples"] < 10:
        return Check("step_response", measured, expected, FAIL,
                     "the vehicle did not move or its pose stopped: GUIDED accepts setpoints only when armed, with "
                     "an origin; check the streams row")
    paste = " | ".join(robot_file_lines(m, rf))
    if not _speed_measured(m):  # no ramp at all: "not limited" would be a guess, not a measurement
        return Check("step_response", measured, expected, SKIP,
                     "the speed step gave no usable ramp, so the acceleration was not measured (the step too short, "
                     "the vehicle stopped early or its pose too coarse): rerun; " + paste)
    return Check("step_response", measured, expected, PASS, paste)


def _shown(m: dict, k: str) -> str:
    """``accel`` / ``decel`` of the measurement ``m`` as the row shows it [m/s^2]."""
    if m[k] == m[k]:
        return f"{k} {m[k]:.2f} m/s^2"
    if m[k + "_min"] > 0.0:
        return f"{k} >= {m[k + '_min']:.2g} m/s^2 (not limited)"
    return f"{k} not measured"


def _speed_measured(m: dict) -> bool:
    """Whether the speed step gave a limit or a lower bound on it (a ramp faster than the pose shows)."""
    return any(m[k] == m[k] or m[k + "_min"] > 0.0 for k in ("accel", "decel"))


def robot_file_lines(m: dict, rf) -> list[str]:
    """The ``[robot]`` lines the measured limits ``m`` (:func:`analyse`) support for robot file ``rf``."""
    r, vp, b = rf["robot.wheel_radius"], rf.vp, rf.b
    out = ["[robot]"]
    a = min(x for x in (m["accel"], m["decel"], math.inf) if x == x)
    if a < math.inf:
        out.append(f"max_wheel_accel = {a / r:.3g}    # [rad/s^2] the vehicle's {a:.2f} m/s^2 / wheel_radius "
                   "(identified by bringup)")
    elif _speed_measured(m):
        lo = max(m["accel_min"], m["decel_min"])
        out.append(f"# no acceleration limit seen (faster than {lo:.2g} m/s^2): leave max_wheel_accel out")
    else:
        out.append("# acceleration not measured: no max_wheel_accel line (rerun the step-response test)")
    if m["turn_limited"]:
        w = abs(m["turn_rate"])
        out.append(f"# the vehicle turns at most {math.degrees(w):.0f} deg/s (ATC_STR_RAT_MAX), the law up to "
                   f"{vp / b:.2f} rad/s: raise it, or track_width = {2 * vp / w:.3f}")
    return out
