"""The CAN bring-up sequence on a :class:`~.can_rig.CanRig`, wheels in the air.

1. **setup / identity / errors**: the profile's configure-time setup (CiA 402: PDOs,
   deadline, 0x6007 written and read back), the firmware (ODrive Get_Version, asked by
   the profile's arming) or identity (CiA 402 0x1000 / 0x1018), and any error the drives
   show before they are armed;
2. **each wheel in turn**: a ramp no steeper than ``robot.max_wheel_accel`` to a small
   wheel speed, held: the encoder's speed against the command (tracking), the other
   wheel still, then a step down to half the speed (latency to 63 % of it), then a ramp to
   zero; an observer (:mod:`.observers`) says which way and how far the wheel really turned
   (direction, gear ratio);
3. **wheel response** (:mod:`.step_response`, unless ``Settings.step_response`` is off): both wheels
   stepped, the dead time, lag and acceleration bound identified, the robot-file lines to paste;
4. **drive-side stop**: both wheels turning slowly, then no more setpoints; the drives must
   stop by themselves (ODrive watchdog, CiA 402 RPDO deadline) within their timeout;
5. **stop**: zero and disarm, the wheels must come to rest.

Every ending of the sequence (exception, signal) leaves it to the caller's ``finally`` to
put the stop on the wire (:meth:`CanRig.close`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ddr_pursuit.bridge.can.drive import DriveSetupError

from . import step_response
from .ages import jitter_check
from .checks import FAIL, PASS, SKIP, Check, mean, ratio_error, settle_latency
from .drive_state import errors_check, identity_check, running_nodes
from .observers import WHEELS, NoObserver

__all__ = ["Settings", "run_can", "CHECK_NAMES"]

#: every row the CAN sequence produces, in order
CHECK_NAMES = ("setup", "errors", "identity", "arming") + tuple(
    f"{w}.{c}" for w in WHEELS for c in ("tracking", "other_still", "latency", "direction", "gear")) + (
    "feedback.interval", "wheel_response", "drive_side_stop", "stop")


@dataclass(frozen=True)
class Settings:
    """How hard the bench pushes: test speed ``speed_fraction`` of the top wheel speed [-], ``hold_s`` [s] at it,
    ``tolerance_pct`` [%] on the encoder's and the wheel's speed ratio, ``latency_margin_s`` [s] over the
    latency the file's ``motor_lag`` / ``max_wheel_accel`` predict, ``still_fraction`` [-] of the test speed
    the other wheel may show, ``settle_s`` [s] of quiet before and after."""

    speed_fraction: float = 0.1
    hold_s: float = 1.0
    tolerance_pct: float = 10.0
    latency_margin_s: float = 0.1
    still_fraction: float = 0.05
    settle_s: float = 0.3
    step_response: bool = True  # the step-response test (:mod:`.step_response`) after the spins

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_fraction <= 0.5:
            raise ValueError(f"speed_fraction={self.speed_fraction!r}: must be in (0, 0.5]")
        for name in ("hold_s", "tolerance_pct", "latency_margin_s", "still_fraction", "settle_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}={v!r}: must be finite and > 0")


def _ticks(rig, seconds: float) -> int:
    return max(1, int(round(seconds * 1e9 / rig.dt_ns)))


def _idle(rig, seconds: float, send: bool = True) -> None:
    for _ in range(_ticks(rig, seconds)):
        rig.tick(send=send)


def _skip_rest(checks: list, why: str) -> list:
    done = {c.name for c in checks}
    return checks + [Check(n, "-", "-", SKIP, why) for n in CHECK_NAMES if n not in done]


def run_can(rig, settings: Settings = Settings(), observer=None, say=lambda text: None) -> list:
    """The whole sequence; returns one :class:`Check` per :data:`CHECK_NAMES`. ``say(text)``: progress."""
    observer = observer or NoObserver()
    checks: list = []
    say("drive setup")
    try:
        rig.prepare()
    except DriveSetupError as e:
        checks.append(Check("setup", str(e), "the profile's setup accepted", FAIL, _setup_hint(str(e))))
        return _skip_rest(checks, "not reached: setup failed")
    checks.append(Check("setup", _setup_text(rig), "accepted", PASS))
    _idle(rig, settings.settle_s)
    checks.append(errors_check(rig))
    v = settings.speed_fraction * rig.wheel_rate_max
    observer.intro([_expected_turn(rig, v, settings)] * 2)  # may block: nothing is armed yet
    free = settings.step_response and step_response.confirm(observer, rig)  # may block: nothing armed yet
    # CiA 402 identity by SDO now (blocking, nothing armed); ODrive's firmware comes with its arming
    early = None if rig.drive.name.startswith("odrive") else identity_check(rig, None)
    say("arming (ODrive: firmware version and watchdog probe)")
    reason, probe = _arm(rig)
    checks.append(early or identity_check(rig, reason))
    if reason is not None:
        if checks[-1].verdict != FAIL:
            checks.append(Check("arming", reason, "both drives armed", FAIL,
                                "see the reason; power, node ids (can.node_left / can.node_right), can.arm_timeout"))
        return _skip_rest(checks, "not reached: the drives did not arm")
    checks.append(Check("arming", f"armed at t = {rig.t:.2f} s", "both drives armed", PASS))
    spins = []
    for i in (0, 1):
        say(f"spinning the {WHEELS[i]} wheel at {v:.3g} rad/s")
        m = _spin(rig, i, v, settings, observer)
        spins.append(m)
        checks += _wheel_checks(rig, i, v, settings, m)
        if rig.supervisor.halted:  # a drive faulted while turning: that is a failure, whatever the rows say
            why = rig.supervisor.reason
            checks.append(Check(f"{WHEELS[i]}.halt", why, "armed through the spin", FAIL,
                                "a drive faulted while turning: its current / velocity limits, encoder, supply"))
            checks.append(_final_stop(rig, v, settings))
            return _skip_rest(checks, f"not reached: the drives halted ({why})")
    checks.append(jitter_check("feedback.interval", rig.arrivals))  # no stamp on CAN: the arrival intervals
    row, rig.wheel_response = step_response.run_steps(rig, free, say, enabled=settings.step_response)
    checks.append(row)
    if rig.supervisor.halted:
        checks.append(_final_stop(rig, v, settings))
        return _skip_rest(checks, f"not reached: the drives halted ({rig.supervisor.reason})")
    say("drive-side stop: no more setpoints")
    checks.append(_drive_side_stop(rig, v, settings, probe))
    say("stop")
    checks.append(_final_stop(rig, v, settings))
    for i in (0, 1):  # the questions come after the stop: nothing may wait on a person while armed
        spins[i]["real_turn"] = observer.report(i)
        checks += _wheel_side(rig, i, spins[i], settings, observer)
    order = {n: k for k, n in enumerate(CHECK_NAMES)}
    return sorted(checks, key=lambda ch: order[ch.name])


# -- setup, identity, errors, arming -------------------------------------------------------------------------------
def _setup_text(rig) -> str:
    text = str(getattr(rig.drive, "drive_side_stop", ""))
    if not text or text.startswith("not "):  # ODrive: nothing is configured over CAN, the watchdog is probed later
        return f"no configure-time setup ({rig.drive.name})"
    return text


def _setup_hint(why: str) -> str:
    if "0x6096" in why:
        return "set the drive's velocity factor 0x6096 to 1/1 (the bridge sends increments/s)"
    if "deadline" in why or "rpdo1" in why:
        return "the drive cannot monitor an RPDO deadline: set up the heartbeat consumer 0x1016 by hand (docs/bringup.md)"
    return "check power, wiring, can.bitrate, the node ids (can.node_left / can.node_right) and can.drive"


def _arm(rig) -> tuple:
    """Arm through the profile's own checks; (reason it did not arm or None, watchdog-probe note or None).

    An ODrive whose watchdog probe fails is armed anyway without it, so that the spinning test shows it."""
    sup, d = rig.supervisor, rig.drive
    probe = None
    sup.start(rig.now)
    limit = rig.t + rig.rf["can.arm_timeout"] + 2.0
    while rig.t < limit:
        rig.tick()
        if d.armed and not sup.halted:
            return None, probe
        if sup.halted:
            why = sup.reason or ""
            if probe is None and "watchdog did not stop" in why and hasattr(d, "allow_no_watchdog"):
                probe = why
                d.allow_no_watchdog = True
                sup.recover(rig.now)
                continue
            return why, probe
    return f"not armed {rig.rf['can.arm_timeout']:g} s after the request", probe


# -- one wheel ---------------------------------------------------------------------------------------------------------
def _command(i: int, w: float) -> tuple[float, float]:
    return (w, 0.0) if i == 0 else (0.0, w)


def _ramp(rig, i: int, w0: float, w1: float, seconds: float, rec) -> None:
    n = _ticks(rig, seconds)
    for k in range(1, n + 1):
        rig.tick(*_command(i, w0 + (w1 - w0) * k / n))
        rec()


def _spin(rig, i: int, v: float, s: Settings, observer) -> dict:
    """Ramp wheel ``i`` to ``v`` [rad/s], hold, step to v/2, ramp to 0; what the encoders and observer saw."""
    ramp_s = _ramp_s(rig, v)
    samples, other = [], [0.0]
    o = 1 - i

    def rec() -> None:
        sp = rig.wheel_speeds()
        samples.append((rig.t, sp[i]))
        if sp[o] == sp[o]:
            other[0] = max(other[0], abs(sp[o]))

    a0 = rig.wheel_angles()[i]
    observer.begin(rig, i)
    _ramp(rig, i, 0.0, v, ramp_s, rec)
    t_hold = rig.t
    for _ in range(_ticks(rig, s.hold_s)):
        rig.tick(*_command(i, v))
        rec()
    hold = mean(w for t, w in samples if t >= t_hold + 0.5 * s.hold_s)
    t_step = rig.t
    for _ in range(_ticks(rig, ramp_s)):
        rig.tick(*_command(i, 0.5 * v))
        rec()
    latency = settle_latency(samples, t_step, v, 0.5 * v)
    _ramp(rig, i, 0.5 * v, 0.0, 0.5 * ramp_s, rec)
    for _ in range(_ticks(rig, s.settle_s)):
        rig.tick()
        rec()
    observer.end(rig, i)
    return {"hold": hold, "latency": latency, "other": other[0], "encoder_turn": rig.wheel_angles()[i] - a0}


def _ramp_s(rig, v: float) -> float:
    """Ramp time to ``v`` [rad/s]: never steeper than the file's acceleration bound, at least 0.5 s [s]."""
    accel = rig.rf["robot.max_wheel_accel"]
    return max(0.5, v / accel) if accel > 0 else 0.5


def _expected_turn(rig, v: float, s: Settings) -> float:
    """How far a wheel turns in :func:`_spin` at ``v`` [rad/s] [rad]: ramps, hold, half speed, ramp down."""
    return v * (s.hold_s + 1.125 * _ramp_s(rig, v))


def _predicted_latency(rig, step: float) -> float:
    """63 % of a step of ``step`` [rad/s] as the robot file's motor_lag and max_wheel_accel predict it [s]."""
    lag, accel = rig.rf["robot.motor_lag"], rig.rf["robot.max_wheel_accel"]
    return lag + (0.63 * step / accel if accel > 0 else 0.0)


def _wheel_checks(rig, i: int, v: float, s: Settings, m: dict) -> list:
    """tracking, other_still and latency of wheel ``i`` from its spin ``m`` (:func:`_spin`)."""
    name = WHEELS[i]
    err = ratio_error(m["hold"], v)
    ok = abs(err) <= s.tolerance_pct
    if ok:
        hint = ""
    elif not err == err or err < -90.0:
        hint = ("the encoder saw (almost) no motion: drive not in velocity control, its velocity or current limit "
                "too low, or no encoder feedback on the bus")
    elif m["hold"] < 0:
        hint = "the encoder reads against the command: the drive's encoder / polarity setting (CiA 402: 0x607E)"
    else:
        hint = ("the drive reaches another speed than commanded: its velocity limit (below robot.max_motor_speed "
                "x the test fraction?) or its encoder scaling (ODrive cpr, CiA 402 units)")
    out = [Check(f"{name}.tracking", f"{m['hold']:.4g} rad/s ({err:+.1f} %)", f"{v:.4g} rad/s +-{s.tolerance_pct:g} %",
                 PASS if ok else FAIL, hint)]
    still = s.still_fraction * v
    out.append(Check(f"{name}.other_still", f"{m['other']:.3g} rad/s", f"<= {still:.3g} rad/s",
                     PASS if m["other"] <= still else FAIL,
                     "the other wheel turned too: the node ids are swapped or shared (can.node_left / node_right)"))
    bound = _predicted_latency(rig, 0.5 * v) + s.latency_margin_s
    lat = m["latency"]
    if not ok:  # a step from a speed never reached measures nothing
        out.append(Check(f"{name}.latency", "-", f"<= {bound * 1e3:.0f} ms", SKIP,
                         "not measurable: the wheel did not hold the test speed (see tracking)"))
        return out
    out.append(Check(f"{name}.latency", "never" if lat != lat else f"{lat * 1e3:.0f} ms", f"<= {bound * 1e3:.0f} ms",
                     PASS if lat <= bound else FAIL,
                     "slower than the file says: raise robot.motor_lag / lower robot.max_wheel_accel to what the "
                     "drive does, or check the drive's own ramp (ODrive input_mode, vel_ramp_rate) and the bus load"))
    return out


def _wheel_side(rig, i: int, m: dict, s: Settings, observer) -> list:
    """direction and gear from what the observer saw, against the encoder's turn through the file's map."""
    name, rf = WHEELS[i], rig.rf
    real, enc = m["real_turn"], m["encoder_turn"]
    key = f"robot.direction_{name}"
    if real is None or not enc == enc or enc == 0.0:
        why = observer.what if real is None else "the encoder saw no turn"
        return [Check(f"{name}.direction", "-", "forward", SKIP, f"not observed: {why}"),
                Check(f"{name}.gear", "-", "1.00 x the file's", SKIP, f"not observed: {why}")]
    turn = real / enc  # wheel turns seen per wheel turn the file predicts from the motor's
    small = abs(turn) < 0.05
    way = "no motion" if small else ("forward" if turn > 0 else "backward")
    out = [Check(f"{name}.direction", f"{way} ({real / (2 * math.pi):+.2f} turns)", "forward",
                 PASS if way == "forward" else FAIL,
                 f"the motor is mounted the other way: set {key} = {-rf[key]}" if way == "backward" else
                 "the wheel did not turn: is the wheel coupled (belt, key), or is another wheel on this node?")]
    tol = observer.tolerance_pct or s.tolerance_pct
    if small:
        out.append(Check(f"{name}.gear", "-", f"1.00 x +-{tol:g} %", SKIP, "not measurable: the wheel did not turn"))
        return out
    k, g = abs(turn), rf["robot.gear_ratio"]
    gear_ok = abs(k - 1.0) * 100.0 <= tol
    out.append(Check(f"{name}.gear", f"{k:.3f} x the file's", f"1.00 x +-{tol:g} %", PASS if gear_ok else FAIL,
                     f"the wheel turned {k:.3g} x what robot.gear_ratio = {g:g} predicts: robot.gear_ratio = "
                     f"{g / k:.4g}?"))
    return out


# -- drive-side stop, final stop ------------------------------------------------------------------------------------
def _drive_side_limit(rig, w: float) -> tuple[float, str]:
    """How long the drives may take to stop by themselves from ``w`` [rad/s] [s], and where that comes from:
    their timeout, then the slow-down the file predicts (3 motor lags + w / max_wheel_accel), + 150 ms."""
    d, rf = rig.drive, rig.rf
    accel = rf["robot.max_wheel_accel"]
    slow = 3.0 * rf["robot.motor_lag"] + (w / accel if accel > 0 else 0.0)
    if hasattr(d, "deadline_ms"):
        timeout, source = d.deadline_ms / 1e3, f"RPDO deadline {d.deadline_ms} ms"
    else:
        timeout = getattr(d, "probe_ns", 1_000_000_000) / 1e9
        source = f"the profile's watchdog probe time {timeout:g} s"
    return timeout + slow + 0.15, f"{source} + {slow * 1e3:.0f} ms to slow down + 150 ms"


def _drive_side_stop(rig, v: float, s: Settings, probe) -> Check:
    """Both wheels at ``v / 2`` [rad/s], then no setpoints: the drives must stop by themselves."""
    w = 0.5 * v
    n = _ticks(rig, 0.5)
    for k in range(1, n + 1):
        rig.tick(w * k / n, w * k / n)
    _idle_at(rig, w, 0.3)
    limit, source = _drive_side_limit(rig, w)
    t_last, still = rig.t, s.still_fraction * v
    stopped_at = None
    while rig.t - t_last < limit + 0.5:
        rig.tick(send=False)
        sp = rig.wheel_speeds()
        if not rig.drive.armed and abs(sp[0]) <= still and abs(sp[1]) <= still:
            stopped_at = rig.t
            break
    why = rig.drive.health(rig.now) or ""
    if stopped_at is None:
        rig.stop()  # the drives did not stop by themselves: the host stops them now
    dt = None if stopped_at is None else stopped_at - t_last
    ok = dt is not None and dt <= limit
    if dt is None:
        measured = f"still turning {limit + 0.5:.2f} s after the last setpoint"
    else:
        measured = f"stopped {dt * 1e3:.0f} ms after the last setpoint" + (f" ({why})" if why else "")
    return Check("drive_side_stop", measured, f"<= {limit * 1e3:.0f} ms ({source})", PASS if ok else FAIL,
                 "" if ok else _stop_hint(rig, probe))


def _idle_at(rig, w: float, seconds: float) -> None:
    for _ in range(_ticks(rig, seconds)):
        rig.tick(w, w)


def _stop_hint(rig, probe) -> str:
    d = rig.drive
    if d.name.startswith("odrive"):
        from ddr_pursuit.bridge.can.odrive import WATCHDOG_SETUP
        return ("the ODrive watchdog is off or too long: " + WATCHDOG_SETUP
                + (" (arming's zero-speed probe saw no trip either)" if probe else ""))
    return (f"the drive reads back the RPDO deadline ({getattr(d, 'deadline_ms', '?')} ms, 0x1400 sub 5) but does not "
            "act on it: check 0x6007 (abort connection option) and use the heartbeat consumer 0x1016 instead")


def _final_stop(rig, v: float, s: Settings) -> Check:
    """Zero and disarm (idempotent after a failed drive-side stop); the wheels must come to rest."""
    rig.stop()
    _idle(rig, max(s.settle_s, 0.5), send=False)
    sp = rig.wheel_speeds()
    still = s.still_fraction * v
    running = running_nodes(rig)
    ok = not rig.drive.armed and not running and all(abs(w) <= still for w in sp if w == w)
    state = f"node {', '.join(map(str, running))} still enabled" if running else "disarmed"
    return Check("stop", f"{max(abs(sp[0]), abs(sp[1])):.3g} rad/s, {state}",
                 f"<= {still:.3g} rad/s, disarmed", PASS if ok else FAIL,
                 "" if ok else "the drives did not stop on zero + idle: cut the power and check the drive setup")
