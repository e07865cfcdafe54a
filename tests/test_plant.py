"""The SIL DDR plant: exact bang-bang motion, limits, lag, quantisation, edge cases."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.errors import ParameterError, StateError
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig, arc_step


def test_straight_motion_is_exact():
    p = DDRPlant(PlantConfig(b=0.3, r=0.1, wheel_rate_max=10.0), (1.0, 2.0, 0.5))
    p.set_wheel_command(8.0, 8.0)
    for _ in range(7):
        p.step(0.3)
    x, y, th = p.pose
    s = 8.0 * 0.1 * 2.1
    assert x == pytest.approx(1.0 + s * math.cos(0.5), abs=1e-12)
    assert y == pytest.approx(2.0 + s * math.sin(0.5), abs=1e-12)
    assert th == pytest.approx(0.5, abs=1e-15)


def test_rotation_in_place_is_exact_and_ccw_for_right_wheel_forward():
    p = DDRPlant(PlantConfig(b=0.5, r=1.0, wheel_rate_max=1.0), (0.0, 0.0, 0.0))
    p.set_wheel_command(-1.0, 1.0)  # CCW
    p.step(0.25 * math.pi)  # omega = 2 rad/s -> pi/2
    x, y, th = p.pose
    assert (x, y) == (0.0, 0.0)
    assert th == pytest.approx(math.pi / 2, abs=1e-12)


def test_constant_arc_matches_circle_whatever_the_step():
    cfg = PlantConfig(b=1.0, r=1.0, wheel_rate_max=2.0)
    a, b = DDRPlant(cfg), DDRPlant(cfg)
    for p in (a, b):
        p.set_wheel_command(0.5, 1.5)  # v = 1, omega = 0.5 -> radius 2 around (0, 2)
    a.step(3.0)
    for _ in range(300):
        b.step(0.01)
    for p in (a, b):
        x, y, th = p.pose
        assert math.hypot(x, y - 2.0) == pytest.approx(2.0, abs=1e-9)
        assert th == pytest.approx(1.5, abs=1e-9)
    assert a.pose == pytest.approx(b.pose, abs=1e-9)


def test_wheel_command_saturates_at_the_bound():
    p = DDRPlant(PlantConfig(wheel_rate_max=2.0))
    p.set_wheel_command(5.0, -7.0)
    assert p.wheel_command == (2.0, -2.0)
    p.step(0.1)
    assert p.wheel_speeds == (2.0, -2.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_wheel_command_is_treated_as_zero(bad):
    p = DDRPlant(PlantConfig())
    p.set_wheel_command(1.0, 1.0)
    p.set_wheel_command(bad, 0.5)
    assert p.wheel_command == (0.0, 0.5)
    p.step(1.0)
    assert all(math.isfinite(v) for v in p.pose)


def test_zero_dt_holds_state():
    p = DDRPlant(PlantConfig(tau=0.1, accel_max=3.0), (1.0, -1.0, 0.3))
    p.set_wheel_command(1.0, 0.2)
    p.step(0.05)
    before = (p.pose, p.wheel_speeds, p.wheel_angles, p.encoder_ticks)
    p.step(0.0)
    assert (p.pose, p.wheel_speeds, p.wheel_angles, p.encoder_ticks) == before


@pytest.mark.parametrize("dt", [-0.1, math.nan, math.inf])
def test_bad_dt_is_rejected(dt):
    with pytest.raises(StateError):
        DDRPlant().step(dt)


def test_first_order_lag_matches_closed_form_straight_start():
    tau, w, r = 0.2, 3.0, 0.5
    p = DDRPlant(PlantConfig(r=r, wheel_rate_max=5.0, tau=tau, substep_s=1e-3))
    p.set_wheel_command(w, w)
    for _ in range(100):
        p.step(0.01)
    t = 1.0
    assert p.wheel_speeds[0] == pytest.approx(w * (1 - math.exp(-t / tau)), rel=1e-12)
    angle = w * (t - tau * (1 - math.exp(-t / tau)))
    assert p.wheel_angles[0] == pytest.approx(angle, abs=1e-12)
    assert p.pose[0] == pytest.approx(r * angle, abs=1e-12)
    assert p.pose[1] == 0.0


def test_lagged_turn_converges_with_substep_to_a_fine_reference():
    def final(h):
        p = DDRPlant(PlantConfig(b=0.5, wheel_rate_max=2.0, tau=0.3, substep_s=h))
        p.set_wheel_command(1.7, 0.3)
        p.step(0.2)
        p.set_wheel_command(0.3, 1.7)  # the curvature now varies along the lagged response
        for _ in range(50):
            p.step(0.02)
        return p.pose
    ref = final(1e-5)
    e1 = max(abs(a - b) for a, b in zip(final(1e-2), ref))
    e2 = max(abs(a - b) for a, b in zip(final(1e-3), ref))
    assert e2 < 1e-5
    assert e2 < e1 / 50  # second order: 10x smaller step, ~100x smaller error


def test_acceleration_limit_ramps_the_wheel_speed():
    p = DDRPlant(PlantConfig(wheel_rate_max=10.0, accel_max=2.0))
    p.set_wheel_command(4.0, -1.0)
    p.step(0.5)
    assert p.wheel_speeds == pytest.approx((1.0, -1.0))
    p.step(1.0)
    assert p.wheel_speeds == pytest.approx((3.0, -1.0))
    p.step(1.0)
    assert p.wheel_speeds == pytest.approx((4.0, -1.0))
    # the ramp is travelled exactly: 0.5*2*t^2 while ramping, then 4 rad/s
    assert p.wheel_angles[0] == pytest.approx(0.5 * 2.0 * 2.0 ** 2 + 4.0 * 0.5, abs=1e-9)


def test_encoder_quantisation_counts_whole_ticks():
    p = DDRPlant(PlantConfig(ticks_per_rev=100, wheel_rate_max=10.0))
    p.set_wheel_command(2 * math.pi, -2 * math.pi)  # one revolution per second
    p.step(0.0149)
    assert p.encoder_ticks == (1, -2)
    p.step(1.0 - 0.0149)
    assert p.encoder_ticks == (100, -100)
    assert p.encoder_angles[0] == pytest.approx(2 * math.pi)


def test_encoder_noise_is_seeded_and_repeatable():
    def ticks(seed):
        p = DDRPlant(PlantConfig(encoder_noise_ticks=3.0, seed=seed))
        p.set_wheel_command(1.0, 1.0)
        out = []
        for _ in range(20):
            p.step(0.01)
            out.append(p.encoder_ticks)
        return out
    assert ticks(1) == ticks(1)
    assert ticks(1) != ticks(2)
    p = DDRPlant(PlantConfig(encoder_noise_ticks=3.0, seed=4))
    p.step(0.01)
    assert p.encoder_ticks == p.encoder_ticks


@pytest.mark.parametrize("field,value", [("b", 0.0), ("r", -1.0), ("wheel_rate_max", math.nan), ("tau", -0.1),
                                         ("accel_max", math.inf), ("ticks_per_rev", 0), ("ticks_per_rev", 2.5)])
def test_bad_config_is_rejected(field, value):
    with pytest.raises(ParameterError):
        PlantConfig(**{field: value})


def test_pose_must_be_finite():
    with pytest.raises(StateError):
        DDRPlant(PlantConfig(), (0.0, math.nan, 0.0))


@settings(max_examples=60, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.01, 2.0))
def test_arc_step_matches_fine_numerical_integration(wl, wr, T):
    b = 0.7
    v, om = 0.5 * (wl + wr), (wr - wl) / (2 * b)
    x, y, th = arc_step(0.0, 0.0, 0.2, v, om, T)
    # RK4 reference on the unicycle ODE
    s = [0.0, 0.0, 0.2]
    n = 200
    h = T / n

    def f(q):
        return v * math.cos(q[2]), v * math.sin(q[2]), om
    for _ in range(n):
        k1 = f(s)
        k2 = f([s[i] + 0.5 * h * k1[i] for i in range(3)])
        k3 = f([s[i] + 0.5 * h * k2[i] for i in range(3)])
        k4 = f([s[i] + h * k3[i] for i in range(3)])
        s = [s[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3)]
    assert (x, y, th) == pytest.approx(tuple(s), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.001, 0.5))
def test_output_always_finite_and_within_bound(cl, cr, dt):
    p = DDRPlant(PlantConfig(wheel_rate_max=2.0, tau=0.05, accel_max=20.0))
    for _ in range(5):
        p.set_wheel_command(cl, cr)
        p.step(dt)
    assert all(abs(w) <= 2.0 + 1e-12 for w in p.wheel_speeds)
    assert all(math.isfinite(v) for v in p.pose + p.wheel_angles)
