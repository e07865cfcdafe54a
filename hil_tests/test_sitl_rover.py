"""The project against ArduPilot Rover's real firmware (SITL, skid-steer, stock parameters; hil_tests/sitl.py).

Ground truth is the simulator's own SIMSTATE (position, yaw rate) read by a ground station on SERIAL0;
the controller meets the autopilot on SERIAL1 over UDP as on a robot, and the target is a second vehicle
(system 2) whose GLOBAL_POSITION_INT ArduPilot routes to it. Runs are ``ddr-pursuit run`` processes at
the default rate (what a stock Rover must be driven with: 40 Hz against a real autopilot). The controller
runs on the wall clock (an autopilot does not wait), SITL at real time; what is asserted is what the clock
cannot break: granted
rates, counts, verdicts, errors measured on the vehicle's own clock, with bounds stated and measured
numbers printed (``-s``).
"""
import json
import math
import os
import signal
import subprocess
import sys

import pytest

from hil_tests.sitl import ROOT, drive_steps, mavlink

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]

VP, VE, L = 1.5, 0.5, 1.0          # the robot file's speed [m/s], the target's [m/s], capture radius [m]
TURN_MAX = math.radians(120.0)     # stock ATC_STR_RAT_MAX [rad/s]


def first_still(sitl, t_sig: float):
    """The first ground-truth sample after vehicle time ``t_sig`` [s] where the rover's speed over five samples
    is below 0.05 m/s (it has stopped), or None."""
    after = sitl.truth_since(t_sig)
    return next((x for i, x in enumerate(after[4:], 4) if _speed(after[i - 4:i + 1]) < 0.05), None)


def stop_figures(still, t_sig: float, tr) -> tuple[float, float]:
    """Time [s] and distance [m] from the signal (vehicle time ``t_sig``, ground truth ``tr``) to ``still``."""
    return still.t - t_sig, math.hypot(still.north - tr.north, still.east - tr.east)


def robot_file(tmp_path, port: int, seconds: float = 25.0, vp: float = VP, b: float | None = None,
               name: str = "rover.toml") -> str:
    """A Rover robot file: speed ``vp`` [m/s], half track ``b`` [m] (default Vp / ATC_STR_RAT_MAX: the
    vehicle's own wheel model), wheel radius 0.1 m, a capture of a target at VE."""
    b = vp / TURN_MAX if b is None else b
    text = f"""[robot]
wheel_radius = 0.1
track_width = {2 * b:.4f}
gear_ratio = 1.0
max_motor_speed = {vp / 0.1:g}

[game]
mode = "capture"
evader_speed = {VE}
capture_radius = {L}
seconds = {seconds}

[output]
transport = "mavlink"

[mavlink]
url = "udpin:127.0.0.1:{port}"
connect_timeout = 20.0
"""
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def start_run(path: str, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "ddr_pursuit", "run", "--config", path, "--json", "--no-plot",
                             *extra], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(p: subprocess.Popen, timeout: float = 120.0):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
    lines = out.strip().splitlines()
    try:
        summary = json.loads(lines[-1]) if lines else {}
    except ValueError:
        summary = {}
    return p.returncode, summary, err


class Fleeing:
    """A target ``dist`` [m] from the rover at ``bearing`` [rad, NED] off its heading, still until the rover moves,
    then going straight away from where the rover started at ``speed`` [m/s] (from the instant it first moved or
    turned: when the game started). Pure in the vehicle's time [s]."""

    def __init__(self, sitl, dist: float, bearing: float, speed: float) -> None:
        tr = sitl.truth[-1]
        a = tr.yaw + bearing
        self.sitl, self.speed = sitl, speed
        self.n0, self.e0 = tr.north + dist * math.cos(a), tr.east + dist * math.sin(a)
        self.dn, self.de = math.cos(a), math.sin(a)
        self.t_go = None

    def __call__(self, t: float):
        if self.t_go is None and (self.sitl.speed(4) > 0.1 or abs(self.sitl.truth[-1].yaw_rate) > 0.2):
            self.t_go = t
        return self.at(t)

    def at(self, t: float):
        d = 0.0 if self.t_go is None else max(t - self.t_go, 0.0) * self.speed
        return self.n0 + d * self.dn, self.e0 + d * self.de


def true_capture(sitl, target: Fleeing):
    """(the vehicle's time of the first true capture [s] or None, least true distance [m]) from SIMSTATE."""
    best, t_cap = math.inf, None
    for x in sitl.truth_since(target.t_go if target.t_go is not None else math.inf):
        n, e = target.at(x.t)
        d = math.hypot(x.north - n, x.east - e)
        best = min(best, d)
        if d <= L and t_cap is None:
            t_cap = x.t
    return t_cap, best


# -- streams: the default rate drives a stock Rover -------------------------------------------------------
@pytest.mark.parametrize("rate", [None, 100.0])
def test_streams_are_granted_at_the_rovers_limit_without_a_request_storm(sitl, tmp_path, rate):
    """The default (40 Hz against an autopilot) is granted as asked; 100 Hz is refused once per stream and
    falls back to what Rover grants, 0.8 x SCHED_LOOP_RATE = 40 Hz."""
    sitl.target = Fleeing(sitl, 30.0, 0.0, 0.0)              # far and still: nothing decides the run early
    texts_before = sum("too fast" in t for _, t in sitl.texts)
    extra = () if rate is None else ("--mavlink-rate", repr(rate))
    rc, s, err = finish(start_run(robot_file(tmp_path, sitl.udp_port, seconds=6.0), *extra))
    assert rc == 0, (s, err[-2000:])
    st = {(x["system"], x["message"]): x for x in s["streams"]["streams"]}
    print("streams:", json.dumps(s["streams"]), "limits:", json.dumps(s["vehicle_limits"]))
    for key in ((1, "LOCAL_POSITION_NED"), (1, "ATTITUDE")):
        x = st[key]
        assert x["wanted_hz"] == (rate or 40.0) and x["requested_hz"] == 40.0   # 0.8 x SCHED_LOOP_RATE
        assert x["ack"] == mavlink.MAV_RESULT_ACCEPTED and x["verified"]
        assert x["measured_hz"] >= 32.0                               # what arrives is what was granted
        assert (x["requests"], x["refusals"]) == ((1, 0) if rate is None else (2, 1))   # one refusal at most
    ev = st[(2, "GLOBAL_POSITION_INT")]
    assert ev["verified"] and ev["requests"] <= 2                     # no ACK from a target: arrivals verify it
    assert s["streams"]["requests"] <= 6                              # the whole run, all streams
    assert sum("too fast" in t for _, t in sitl.texts) - texts_before <= 3   # not a flood on the ground station
    lim = s["vehicle_limits"]
    assert lim["missing"] == [] and lim["loop_hz"] == 50.0
    assert lim["turn_rate_max"] == pytest.approx(TURN_MAX, rel=1e-6) and lim["accel_max"] == 1.0
    assert s["halts"] == 0, s["halt_reason"]


# -- setpoints: commanded vs achieved, from the simulator's truth -------------------------------------------
def _follow(sitl, steps, rate_hz: float = 40.0):
    """``steps`` through the bridge's setpoint writer to the SITL; returns [(commanded vx, commanded yaw rate
    NED, truth samples of the last half of the step)] (see :func:`hil_tests.sitl.drive_steps`)."""
    from ddr_pursuit.bridge.mavlink.link import MavlinkLink

    out = []
    with MavlinkLink(f"udpin:127.0.0.1:{sitl.udp_port}") as link:
        marks = []
        _, commanded = drive_steps(link, steps, rate_hz, on_step=lambda: marks.append(sitl.boot_s))
        marks.append(sitl.boot_s)
    for (vx, yr), t0, t1 in zip(commanded, marks, marks[1:]):
        out.append((vx, yr, [x for x in sitl.truth_since(t0 + 0.5 * (t1 - t0)) if x.t < t1]))
    return out


def _speed(samples) -> float:
    """Mean ground speed along the path (not the chord: turns) [m/s], from every 5th sample (SIMSTATE positions
    are whole 1e-7 deg, 1.1 cm: summed over 25 ms steps their rounding would add up)."""
    pts = samples[::5] + ([samples[-1]] if (len(samples) - 1) % 5 else [])
    path = sum(math.hypot(b.north - a.north, b.east - a.east) for a, b in zip(pts, pts[1:]))
    return path / (pts[-1].t - pts[0].t)


def test_setpoints_are_followed_within_bounds_and_never_beyond_the_vehicles_limits(sitl):
    steps = [(1.0, 0.0, 4.0), (1.0, 1.0, 4.0), (0.0, 3.0, 4.0), (1.5, -0.5, 4.0), (0.0, 0.0, 3.0)]
    res = _follow(sitl, steps)
    rows = []
    for (v, omega, _), (vx, yr, half) in zip(steps, res):
        got_v = _speed(half)
        got_r = sum(x.yaw_rate for x in half) / len(half)
        rows.append((v, omega, vx, -yr, got_v, -got_r))
    print("v, omega wanted | commanded | achieved:", [tuple(round(x, 3) for x in r) for r in rows])
    for _v, _omega, vx, cmd_omega, got_v, got_omega in rows:
        assert abs(cmd_omega) <= TURN_MAX + 1e-9                      # clipped by us, not by the vehicle
        assert abs(got_v - abs(vx)) <= 0.15                           # speed error, steady state [m/s]
        assert abs(got_omega - cmd_omega) <= 0.15                     # yaw-rate error, steady state [rad/s]
    assert rows[2][3] == pytest.approx(TURN_MAX)                      # the 3 rad/s pivot went out as 2.09


# -- capture of a moving target, judged by the simulator ---------------------------------------------------------
def test_a_fleeing_target_is_captured_and_the_simulator_agrees(sitl, tmp_path):
    target = Fleeing(sitl, 6.0, math.radians(50.0), VE)
    sitl.target = target
    n_texts = len(sitl.controller_texts)
    rc, s, err = finish(start_run(robot_file(tmp_path, sitl.udp_port, seconds=45.0)))
    t_true, d_min = true_capture(sitl, target)
    # the controller's decision on the vehicle's clock: its stop text, sent on the decided tick, routed to us
    t_ctrl = next((t for t, text in sitl.controller_texts[n_texts:] if text == "ddr: stopped"), None)
    print(f"capture: controller {s.get('capture_time')} s ({s.get('outcome')}), truth "
          f"{None if t_true is None else round(t_true - target.t_go, 2)} s after the rover moved; decided at "
          f"vehicle time {t_ctrl}, true capture at {t_true}; least true distance {d_min:.2f} m, clipped "
          f"{s.get('setpoints_clipped')}, halts {s.get('halts')}")
    assert rc == 0 and s["outcome"] == "captured", (s, err[-2000:])
    assert t_true is not None and d_min <= L                        # the simulator saw the capture too ...
    assert t_ctrl is not None and abs(t_ctrl - t_true) <= 0.5       # ... when the controller did [s]
    assert s["halts"] == 0 and s["streams"]["verified"]


# -- SIGTERM at speed ------------------------------------------------------------------------------------------------
def test_sigterm_at_speed_stops_the_rover_at_its_deceleration_limit(sitl, tmp_path):
    target = Fleeing(sitl, 12.0, 0.0, 1.4)                          # fast and far: the rover runs at full speed
    sitl.target = target
    p = start_run(robot_file(tmp_path, sitl.udp_port, seconds=90.0))
    try:
        sitl.wait(lambda: sitl.speed(4) >= 1.2, 80.0, "the rover at speed")
        t_sig, v_sig = sitl.boot_s, sitl.speed(4)
        tr = sitl.truth[-1]
        p.send_signal(signal.SIGTERM)
        rc, s, err = finish(p, 30.0)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    sitl.wait(lambda: sitl.boot_s > t_sig + 4.0, 20.0, "4 s of vehicle time after the signal")
    still = first_still(sitl, t_sig)
    assert rc == 128 + signal.SIGTERM, (rc, err[-2000:])
    assert still is not None
    stop_s, dist = stop_figures(still, t_sig, tr)
    print(f"SIGTERM at {v_sig:.2f} m/s: stopped after {stop_s:.2f} s and {dist:.2f} m (vehicle time)")
    # decelerating at ATC_DECEL_MAX (= ATC_ACCEL_MAX = 1 m/s^2) takes v / 1 s; plus the speed loop's settling
    assert stop_s <= v_sig / 1.0 + 1.0
    assert stop_s < 3.0                                             # well before GUIDED's own 3 s timeout


def test_after_sigkill_only_the_vehicles_own_guided_timeout_stops_it(sitl, tmp_path):
    """Nothing of ours is left to send the stop: Rover coasts on its last setpoint for its fixed 3 s Guided
    timeout, then brakes at ATC_DECEL_MAX (docs/notes/mavlink.md, SIGKILL)."""
    sitl.target = Fleeing(sitl, 12.0, 0.0, 1.4)
    n_texts = len(sitl.texts)
    p = start_run(robot_file(tmp_path, sitl.udp_port, seconds=90.0))
    try:
        sitl.wait(lambda: sitl.speed(4) >= 1.2, 80.0, "the rover at speed")
        t_sig, v_sig = sitl.boot_s, sitl.speed(4)
        tr = sitl.truth[-1]
        p.kill()
        p.wait()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    sitl.wait(lambda: sitl.boot_s > t_sig + 7.0, 20.0, "7 s of vehicle time after the kill")
    still = first_still(sitl, t_sig)
    timeout_text = next((t for t, text in sitl.texts[n_texts:] if "target not received" in text), None)
    assert still is not None and timeout_text is not None
    stop_s, dist = stop_figures(still, t_sig, tr)
    print(f"SIGKILL at {v_sig:.2f} m/s: Guided timeout after {timeout_text - t_sig:.2f} s, stopped after "
          f"{stop_s:.2f} s and {dist:.2f} m (vehicle time)")
    assert 2.5 <= timeout_text - t_sig <= 3.5                       # the 3 s timeout, nothing earlier
    assert stop_s <= 3.0 + v_sig / 1.0 + 1.0


# -- a vehicle that will not drive -------------------------------------------------------------------------------
def test_a_disarmed_rover_is_refused_and_armed_on_request(sitl, tmp_path):
    sitl.target = Fleeing(sitl, 30.0, 0.0, 0.0)
    sitl.disarm()
    path = robot_file(tmp_path, sitl.udp_port, seconds=3.0)
    rc, s, err = finish(start_run(path))
    print("refused:", s.get("error"))
    assert rc == 1 and "disarmed" in s["error"] and "--mavlink-arm" in s["error"]
    assert not sitl.armed
    rc, s, err = finish(start_run(path, "--mavlink-arm"))
    assert rc == 0 and s["armed_by_us"] is True, (s, err[-2000:])
    assert sitl.armed and sitl.mode == mavlink.ROVER_MODE_GUIDED


def test_disarming_during_the_run_ends_it_with_the_reason(sitl, tmp_path):
    sitl.target = Fleeing(sitl, 25.0, 0.0, 0.8)
    p = start_run(robot_file(tmp_path, sitl.udp_port, seconds=90.0))
    try:
        sitl.wait(lambda: sitl.speed(4) >= 0.5, 80.0, "the rover moving")
        sitl.disarm()
        rc, s, err = finish(p, 30.0)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    print("ended:", s.get("end"), s.get("halt_reason"))
    assert rc == 1 and "disarmed" in json.dumps(s), (s, err[-2000:])
