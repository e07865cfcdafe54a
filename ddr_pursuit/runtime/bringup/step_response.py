"""The bring-up's step-response test: both wheels stepped, the wheel response identified, the robot-file
lines printed.

With the wheels free (the operator confirms before anything is armed; the SIL's emulated wheels
always are), both wheels are stepped together from standstill to a fraction of the top wheel speed
and back, forward then backward: 60 % and 20 % (the acceleration bound shows as a ramp), then 5 %
and 2 % (small enough that the lag shows before the bound does). Each level is held until the
encoders settle (at least :data:`HOLD_MIN_S`, at most :data:`HOLD_MAX_S`), so the test is bounded
in time. The commanded and measured wheel speeds feed :class:`ddr_pursuit.controller.wheel_id.WheelResponseId`
(the same identifier a run uses on line); its estimate becomes the ``wheel_response`` row and
the lines to paste into the robot file (``robot.max_wheel_accel``, ``robot.motor_lag``; the dead
time has no key: it is printed as a comment). A halt, an exception or a signal ends the test at
once: the caller's ``finally`` puts the stop on the wire.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.wheel_id import WheelResponseId

from .checks import FAIL, PASS, SKIP, Check

__all__ = ["FRACTIONS", "confirm", "run_steps", "robot_file_lines", "HOLD_MIN_S", "HOLD_MAX_S", "AGREE_PCT"]

#: step sizes as fractions of the top wheel speed, each stepped forward and backward [-]
FRACTIONS = (0.6, 0.2, 0.05, 0.02)
#: how long a level is held at least / at most [s] (a wheel not settled by then ends the test: FAIL)
HOLD_MIN_S, HOLD_MAX_S = 0.5, 8.0
#: a declared value within this of the identified one passes [%]
AGREE_PCT = 25.0
_SETTLED_S = 0.3   # [s] of encoders within the band before the next level


def confirm(observer, rig) -> bool:
    """Before arming: may the wheels be stepped? The SIL's emulated wheels yes, a person asked says so
    (an observer with ``ask``), nobody watching (``--json``, ``--no-ask``): no."""
    if rig.sil:
        return True
    ask = getattr(observer, "ask", None)
    if ask is None:
        return False
    top = max(FRACTIONS) * rig.wheel_rate_max
    answer = ask(f"Step-response test: both wheels will be stepped up to {top:.3g} rad/s forward and backward, "
                 "about 30 s. Are both wheels off the ground and free to turn? [y/N] ")
    return answer.strip().lower()[:1] == "y"


def _hold(rig, ident, w: float) -> str:
    """Hold both wheels at ``w`` [rad/s] until settled: "" then, else why not (halted, not settled)."""
    band = max(0.02 * abs(w), 0.005 * rig.wheel_rate_max)
    t_start, t_in = rig.t, math.nan
    while rig.t - t_start < HOLD_MAX_S:
        rig.tick(w, w)
        left, right = rig.wheel_speeds()
        ident.update(rig.t, w, w, left, right)
        if rig.supervisor.halted:
            return f"halted: {rig.supervisor.reason}"
        inside = abs(left - w) <= band and abs(right - w) <= band
        if not inside:
            t_in = math.nan
        elif t_in != t_in:
            t_in = rig.t
        if rig.t - t_start >= HOLD_MIN_S and t_in == t_in and rig.t - t_in >= _SETTLED_S:
            return ""
    left, right = rig.wheel_speeds()
    return f"not settled at {w:+.3g} rad/s within {HOLD_MAX_S:g} s (left {left:+.3g}, right {right:+.3g} rad/s)"


def run_steps(rig, free: bool, say=lambda text: None, enabled: bool = True) -> tuple[Check, dict | None]:
    """The test on an armed rig (:class:`.can_rig.CanRig`): the ``wheel_response`` row and the identifier's
    estimate (None when not run). ``free``: what :func:`confirm` said; ``enabled`` False: SKIP (turned off)."""
    if not enabled:
        return Check("wheel_response", "-", "identified", SKIP, "not run: turned off (--no-step-response)"), None
    if not free:
        return Check("wheel_response", "-", "identified", SKIP,
                     "not run: nobody confirmed that the wheels are free (run bringup from a terminal and answer y)"
                     ), None
    dt = rig.dt_ns * 1e-9
    ident = WheelResponseId(rig.wheel_rate_max, dt_s=dt, step_min_fraction=0.01, min_episodes=3,
                            timeout_s=HOLD_MAX_S + 1.0)
    for f in FRACTIONS:
        w = f * rig.wheel_rate_max
        say(f"step response: both wheels 0 -> {w:+.3g} -> 0 -> {-w:+.3g} -> 0 rad/s")
        for level in (0.0, w, 0.0, -w, 0.0):
            why = _hold(rig, ident, level)
            if why:
                hint = ("a drive faulted on a step: its current or velocity limit, the supply" if why[0] == "h" else
                        "a wheel stuck, braked or far slower than asked: the drive's velocity / current limit, its "
                        "own ramp (the test stopped there)")
                return Check("wheel_response", why, "both wheels follow every step", FAIL, hint), ident.estimate()
    est = ident.estimate()
    return _verdict(rig.rf, est), est


def _fmt(est: dict) -> str:
    a, tau, d = est["max_wheel_accel"], est["motor_lag"], est["dead_time"]
    parts = [f"accel {a:.3g} rad/s^2" if a == a else
             (f"accel >= {est['max_wheel_accel_min']:.3g} rad/s^2" if est["max_wheel_accel_min"] > 0 else "accel ?")]
    parts.append(f"lag {tau * 1e3:.0f} ms" if tau == tau else
                 (f"lag <= {est['motor_lag_max'] * 1e3:.0f} ms" if est["motor_lag_max"] < math.inf else "lag ?"))
    parts.append(f"dead time {d * 1e3:.0f} ms" if d == d else "dead time ?")
    return ", ".join(parts) + f" ({est['episodes']} steps)"


def _verdict(rf, est: dict) -> Check:
    measured = _fmt(est)
    paste = " | ".join(robot_file_lines(est))
    rej = est["rejected"]
    if rej["timeout"]:
        return Check("wheel_response", measured, "both wheels follow every step", FAIL,
                     f"{rej['timeout']} step(s) not followed within the test: a wheel stuck, braked or far slower "
                     "than asked (drive's velocity / current limit, its own ramp)")
    unresolved = est["max_wheel_accel"] != est["max_wheel_accel"] and est["motor_lag"] != est["motor_lag"]
    if unresolved and est["episodes"] and est["max_wheel_accel_min"] > 0.0:
        # every step followed faster than the encoders resolve (an ideal drive, the SIL's): nothing to declare
        return Check("wheel_response", measured, "identified, or faster than the test resolves", PASS,
                     f"no acceleration limit or lag seen up to {est['max_wheel_accel_min']:.3g} rad/s^2: leave "
                     "max_wheel_accel and motor_lag out")
    if unresolved:
        return Check("wheel_response", measured, "identified", FAIL,
                     "no step gave a usable response: noisy encoders or a drive ramp that changes with the step")
    wrong = []
    for key, name in (("robot.max_wheel_accel", "max_wheel_accel"), ("robot.motor_lag", "motor_lag")):
        v = est[name]
        if key in rf.given and v == v and abs(rf[key] - v) > AGREE_PCT / 100.0 * v:
            wrong.append(f"{key} = {rf[key]:g} (identified {v:.3g})")
    expected = "identified" + (f", the file's within {AGREE_PCT:g} %" if wrong or _declared(rf) else "")
    if wrong:
        return Check("wheel_response", measured, expected, FAIL, "the file says " + "; ".join(wrong) + " (if the gear "
                     "check fails too, fix robot.gear_ratio first: a wrong gear scales every wheel value): " + paste)
    return Check("wheel_response", measured, expected, PASS, paste)


def _declared(rf) -> bool:
    return "robot.max_wheel_accel" in rf.given or "robot.motor_lag" in rf.given


def robot_file_lines(est: dict) -> list[str]:
    """The ``[robot]`` lines the estimate ``est`` (:meth:`WheelResponseId.estimate`) supports, to paste."""
    out = ["[robot]"]
    a, st = est["max_wheel_accel"], est["max_wheel_accel_state"]
    if a == a:
        out.append(f"max_wheel_accel = {a:.3g}    # [rad/s^2] identified by bringup ({st}, {est['episodes']} steps)")
    elif est["max_wheel_accel_min"] > 0:
        out.append(f"# max_wheel_accel: not reached; at least {est['max_wheel_accel_min']:.3g} rad/s^2 (leave it out)")
    tau = est["motor_lag"]
    if tau == tau:
        out.append(f"motor_lag = {tau:.3g}    # [s] identified by bringup ({est['motor_lag_state']})")
    elif est["motor_lag_max"] < math.inf:
        out.append(f"# motor_lag: at most {est['motor_lag_max']:.2g} s, not resolved (the accel bound hides it, or it "
                   "is under one sample period): leave it out, or 0 if the drive is known to be fast")
    d = est["dead_time"]
    if d == d:
        out.append(f"# dead time {max(d, 0.0) * 1e3:.0f} ms from command to encoder (no key: part of the loop's "
                   "latency)")
    return out
