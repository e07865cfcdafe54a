"""The MAVLink step-response analysis on vehicle traces with known limits (the SITL test checks the firmware),
the plan's bounds and direction, and the operator's confirmation; the simulated Rover with ArduPilot's stock
limits end to end."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ddr_pursuit.runtime.bringup import step_response_mavlink as sm
from ddr_pursuit.runtime.robotfile import load

HZ = 40.0


def _trace(accel: float, decel: float, turn_max: float, plan, hz: float = HZ, quantum: float = 0.0):
    """A vehicle that slews its speed at ``accel`` / ``decel`` [m/s^2] (0: at once) and clips its yaw rate to
    ``turn_max`` [rad/s], its pose sampled at ``hz`` (positions rounded to ``quantum`` [m])."""
    out, t, x, y, th, v = [], 0.0, 0.0, 0.0, 0.0, 0.0
    dt = 1.0 / hz
    for vc, wc, secs in plan:
        for _ in range(int(round(secs * hz))):
            a = accel if abs(vc) > abs(v) else decel
            v = vc if a == 0 else v + max(-a * dt, min(a * dt, vc - v))
            w = max(-turn_max, min(turn_max, wc))
            th += w * dt
            x += v * math.cos(th) * dt
            y += v * math.sin(th) * dt
            t += dt
            q = (lambda z: round(z / quantum) * quantum) if quantum else (lambda z: z)
            out.append((t, q(x), q(y), th, vc, wc))
    return out


PLAN = [(0.0, 0.0, 1.5), (1.125, 0.0, 3.1), (0.0, 0.0, 3.1), (0.0, 3.14, 3.0), (0.0, 0.0, 2.0)]


def test_a_stock_rover_gives_its_accel_decel_and_turn_rate():
    m = sm.analyse(_trace(1.0, 2.0, math.radians(120), PLAN, quantum=0.001))
    assert abs(m["accel"] - 1.0) <= 0.1 and abs(m["decel"] - 2.0) <= 0.2
    assert m["turn_limited"] and abs(math.degrees(m["turn_rate"]) - 120.0) <= 3.0


def test_an_unlimited_vehicle_gives_only_lower_bounds_and_no_line_to_paste():
    m = sm.analyse(_trace(0.0, 0.0, 10.0, PLAN))
    assert math.isnan(m["accel"]) and math.isnan(m["decel"]) and m["accel_min"] > 2.0
    assert not m["turn_limited"]
    lines = sm.robot_file_lines(m, load("examples/ardupilot-rover.toml"))
    assert not any(x.startswith("max_wheel_accel =") for x in lines) and "no acceleration limit" in lines[-1]


def test_the_lines_name_the_wheel_bound_and_the_track_width_the_turn_limit_implies():
    rf = load("examples/ardupilot-rover.toml")
    m = sm.analyse(_trace(1.0, 1.0, 1.0, PLAN))
    lines = sm.robot_file_lines(m, rf)
    assert lines[1].startswith("max_wheel_accel = 20 ")  # 1 m/s^2 / 0.05 m
    assert f"track_width = {2 * rf.vp / 1.0:.3f}" in lines[2]


@pytest.mark.parametrize("trace", [[], [(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * 5,
                                   [(k * 0.025, math.nan, 0.0, 0.0, 1.0, 0.0) for k in range(200)]])
def test_no_motion_or_garbage_never_raises(trace):
    m = sm.analyse(trace)
    assert math.isnan(m["accel"]) and not m["turn_limited"]


def _bridge(ex: float, ey: float, limits=None):
    robot = SimpleNamespace(vp_max=1.5, b=0.72, r=0.05)
    inp = SimpleNamespace(x=0.0, y=0.0, theta=0.0, ex=ex, ey=ey)
    return SimpleNamespace(limits=limits, setpoint=SimpleNamespace(robot=robot), inputs=inp)


def test_the_plan_is_bounded_and_drives_away_from_a_target_ahead():
    lim = SimpleNamespace(speed_max=3.0, accel_max=1.0, decel_max=1.0, turn_rate_max=math.radians(120))
    plan = sm._plan(_bridge(math.nan, math.nan, lim))
    assert plan[1][0] == pytest.approx(1.125) and plan[3][1] == pytest.approx(1.5 * math.radians(120))
    assert sum(p[2] for p in plan) < 20.0
    assert sm._plan(_bridge(5.0, 0.0, lim))[1][0] < 0  # a target ahead: backward
    assert sm._plan(_bridge(-5.0, 0.0, None))[1][0] > 0


def test_only_a_yes_drives_a_real_vehicle():
    assert sm.confirm(True) is True
    assert sm.confirm(False, ask=lambda q: "y") is True
    assert sm.confirm(False, ask=lambda q: "") is False


def test_the_simulated_rover_with_stock_limits_end_to_end():
    from ddr_pursuit.runtime.bringup.checks import PASS
    from ddr_pursuit.runtime.bringup.mavlink_steps import run_mavlink
    out: dict = {}
    checks = {c.name: c for c in run_mavlink(load("examples/ardupilot-rover.toml"), sil=True, steps=True,
                                             sim_args=["--stock-limits"], out=out)}
    m = out["vehicle_response"]
    assert checks["step_response"].verdict == PASS
    assert abs(m["accel"] - 1.0) <= 0.25 and m["turn_limited"]
    assert abs(math.degrees(m["turn_rate"]) - 120.0) <= 30.0


def test_sigterm_on_the_speed_step_stops_the_vehicle_at_once_and_reaps_the_simulator(monkeypatch):
    import signal

    import ddr_pursuit.runtime.bringup.mavlink_steps as ms
    from ddr_pursuit.controller.session import Terminated
    from ddr_pursuit.runtime.bringup.session import run_bringup
    made, sent = [], []
    real = ms._transport
    monkeypatch.setattr(ms, "_transport", lambda *a: made.append(real(*a)) or made[-1])

    def say(text):
        if text.startswith("step response: speed") and not text.startswith("step response: speed 0.00"):
            sent.append(made[0].bridge.setpoint.last_vx)
            signal.raise_signal(signal.SIGTERM)  # as the speed step begins
    with pytest.raises(Terminated):
        run_bringup(load("examples/ardupilot-rover.toml"), sil=True, say=say)
    t = made[0]
    assert sent == [0.0]                        # it came before the vehicle moved off
    assert t.bridge.setpoint.last_vx == 0.0 and t.bridge.setpoint.last_yaw_rate == 0.0  # the stop went out last
    assert t.bridge.stats.stops_out >= 1
    assert t.proc is None and t.sil_summary and "error" not in t.sil_summary
    assert t.bridge.setpoint.limits is not None  # the bridge's own clipping is given back
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_backward_step_is_held_as_long_as_a_forward_one():
    lim = SimpleNamespace(speed_max=3.0, accel_max=1.0, decel_max=1.0, turn_rate_max=1.0)
    fwd, back = sm._plan(_bridge(-5.0, 0.0, lim)), sm._plan(_bridge(5.0, 0.0, lim))
    assert back[1][0] == -fwd[1][0] and [p[2] for p in back] == [p[2] for p in fwd]
    assert back[1][2] == pytest.approx(1.125 + 2.0)


def test_a_row_that_measured_no_ramp_never_passes_as_not_limited():
    from ddr_pursuit.runtime.bringup.checks import SKIP
    m = sm.analyse(_trace(1.0, 1.0, 10.0, [(0.0, 0.0, 1.5), (0.0, 3.0, 3.0), (0.0, 0.0, 2.0)]))
    assert math.isnan(m["accel"]) and m["accel_min"] == 0.0 and m["decel_min"] == 0.0
    row = sm._verdict(None, load("examples/ardupilot-rover.toml"), m)
    assert row.verdict == SKIP and "not measured" in row.measured and "not limited" not in row.measured
    assert "leave max_wheel_accel out" not in row.hint


def test_the_simulated_rover_steps_backward_from_a_target_ahead_and_measures_its_accel(tmp_path):
    from ddr_pursuit.runtime.bringup.checks import PASS
    from ddr_pursuit.runtime.bringup.mavlink_steps import run_mavlink
    out: dict = {}
    said: list = []
    f = tmp_path / "ahead.toml"  # the target 3 m straight ahead: the speed step goes backward
    f.write_text(open("examples/ardupilot-rover.toml").read() + "\n[target]\nstart_ahead = 3.0\nstart_left = 0.0\n")
    checks = {c.name: c for c in run_mavlink(load(str(f)), sil=True, steps=True, sim_args=["--stock-limits"],
                                             out=out, say=said.append)}
    assert any(x.startswith("step response: speed -") for x in said)
    m = out["vehicle_response"]
    assert checks["step_response"].verdict == PASS, checks["step_response"]
    assert abs(m["accel"] - 1.0) <= 0.25, m
