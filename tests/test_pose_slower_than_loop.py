"""A loop faster than its poses: ticks that repeat the last pose are no new observation.

Rover SITL streams the pose at 40 Hz; a 100 Hz loop sees each pose on two or three ticks (and the
evader's position likewise). The robust capture law took every tick for a new observation: it fused the
repeated evader position at the new tick's time (a zero velocity, then a jump: the residuals read as
2.5 mm of noise, near NOISE_IDEAL, where the matched-rate run measures 0.03 mm), differenced the heading
over ticks where it had not changed and over ticks where it jumped by 2.5 periods' worth (a wheel
acceleration of about 300 rad/s^2 "seen", raising the braking bound 200-fold; the delay measurement never
settled) and predicted a repeated pose over the declared delay only, as if it were fresh (the robot's
motion since it arrived missing). docs/notes/mavlink.md, "The loop rate".

Lockstep, simulated time (no wall clock): a unicycle under Rover's stock ATC limits (turn rate and its
slew 120 deg/s, 120 deg/s^2; speed slew 1 m/s^2) at 1 kHz physics, the robot of the SITL run (Vp 1.5,
b 0.716, Ve 0.5, l 1), an evader fleeing radially, poses and evader at 40 Hz, the loop at 40 or 100 Hz.
"""
import math

import pytest

from ddr_pursuit.controller.capture.robust import NOISE_IDEAL
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import CaptureParams

P = CaptureParams(1.5, 0.5, 0.716, 1.0)
RATE_MAX = math.radians(120.0)  # ATC_STR_RAT_MAX [rad/s]
RATE_ACC = math.radians(120.0)  # ATC_STR_ACC_MAX [rad/s^2]
ACCEL = 1.0                     # ATC_ACCEL_MAX [m/s^2]


def run(loop_hz: float, pose_hz: float, seconds: float = 20.0, start=(-2.0, -3.0), physics_hz: float = 1000.0):
    """Capture time [s] (inf: none within ``seconds``) and the capture policy after the run."""
    c = PursuitController(mode="capture", capture=P, capture_options={"period": 1.0 / loop_hz})
    c.configure().activate()
    dt = 1.0 / physics_hz
    x = y = th = 0.0
    v_out = w_out = 0.0
    ex, ey = start
    wl = wr = 0.0
    next_loop = next_pose = 0.0
    for k in range(int(seconds * physics_hz)):
        t_ns = k * int(round(dt * 1e9))
        if k >= next_pose - 1e-9:
            next_pose += physics_hz / pose_hz
            c.pose_box.put(x, y, th, t_ns)
            c.evader_box.put(ex, ey, 0.0, t_ns)
        if k >= next_loop - 1e-9:
            next_loop += physics_hz / loop_hz
            c.read_inputs()
            c.update(t_ns)
            c.after_update()  # the command is out (the session's order: update, send, after_update)
            if c.captured:
                return k * dt, c.policies[c.mode]
            wl, wr = c.wheel_cmd
        v = 0.5 * P.r * (wl + wr)
        w = max(-RATE_MAX, min(RATE_MAX, P.r * (wr - wl) / (2.0 * P.b)))
        v_out += max(-ACCEL * dt, min(ACCEL * dt, v - v_out))
        w_out += max(-RATE_ACC * dt, min(RATE_ACC * dt, w - w_out))
        x += v_out * math.cos(th) * dt
        y += v_out * math.sin(th) * dt
        th += w_out * dt
        dx, dy = ex - x, ey - y
        d = math.hypot(dx, dy)
        ex += P.ve_max * dx / d * dt
        ey += P.ve_max * dy / d * dt
    return math.inf, c.policies[c.mode]


@pytest.fixture(scope="module")
def matched():
    return run(40.0, 40.0)


@pytest.fixture(scope="module")
def faster():
    return run(100.0, 40.0)


def test_repeated_poses_are_not_measured_as_noise_or_acceleration(matched, faster):
    """The evader noise and the wheel acceleration the policy measures are the same whether the loop runs
    at the pose rate or 2.5 times faster (before the fix at 100 Hz: 2.5 mm and about 300 rad/s^2). The
    evader curves away, so a straight-line filter sees about 0.1 mm at either rate: the bound is a tenth of
    what the law takes for an ideal sensor (NOISE_IDEAL, 3 mm), eight times below the 2.5 mm misreading."""
    _, m = matched
    _, f = faster
    assert m.noise_seen < NOISE_IDEAL / 10.0 and m.accel_seen < 2.0 * RATE_ACC * P.b / P.r
    assert f.noise_seen < NOISE_IDEAL / 10.0, f.noise_seen
    assert f.noise_seen == pytest.approx(m.noise_seen, rel=0.2), (f.noise_seen, m.noise_seen)
    assert f.accel_seen < 2.0 * RATE_ACC * P.b / P.r, f.accel_seen


def test_a_faster_loop_captures_and_is_not_misled_by_the_repeated_poses(matched, faster):
    """Capture at both rates, the 100 Hz loop no later than the 40 Hz one (+ one 100 Hz tick), and the same
    age measured at both: the one pose period the heading lags the commands. Before the fix the age
    comparison counted its samples in loop steps, not poses: at 2.5 steps a pose it compared ages up to 0.36 s
    (not 0.15 s) and believed one after 0.5 s (not 0.2 s), read Rover's turn-rate slew as 0.36 s of age,
    zigzagged and handed over to the pursuit once: 5.43 s against 4.50 s at 40 Hz (docs/benchmarks.md)."""
    t40, m = matched
    t100, f = faster
    assert math.isfinite(t40) and math.isfinite(t100), (t40, t100)
    assert t100 <= t40 + 0.01, (t40, t100)
    assert f.fallbacks == 0 and m.fallbacks == 0, (f.fallbacks, m.fallbacks)
    assert m.delay_seen == pytest.approx(0.025, abs=0.0051), m.delay_seen
    assert f.delay_seen == pytest.approx(m.delay_seen, abs=0.0051), (f.delay_seen, m.delay_seen)
