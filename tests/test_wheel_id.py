"""The wheel-response identifier (controller.wheel_id) against the simulator's plant (sim.plant.DDRPlant,
which has lag and an accel bound but no dead time: a delay line in front of it adds that), with named edge
cases: no motion, a wheel stuck, noise, NaN, hostile streams; and no allocation per sample."""
from __future__ import annotations

import math
import random
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.wheel_id import BOUND, CONFIDENT, NOT_SEEN, WheelResponseId, _tail_x, tail_time
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig

DT = 0.01    # [s] the loop's period
W = 20.0     # [rad/s] top wheel speed


def _schedule(levels, hold_s: float):
    """Commands [rad/s] per tick: each level (fraction of W) held ``hold_s`` [s]."""
    out = []
    for lv in levels:
        out += [lv * W] * int(round(hold_s / DT))
    return out


STEPS = (0, 0.05, 0, 0.2, 0, 0.6, 0, -0.2, 0, -0.6, 0, -0.05, 0)


def _run(cmds, *, tau: float, accel: float, dead_s: float = 0.0, noise: float = 0.0, seed: int = 0,
         stuck_right: bool = False, nan_every: int = 0) -> WheelResponseId:
    """Feed the identifier what the plant does with ``cmds`` after ``dead_s`` [s] of dead time."""
    plant = DDRPlant(PlantConfig(b=0.15, r=0.05, wheel_rate_max=W, tau=tau, accel_max=accel))
    ident = WheelResponseId(W, dt_s=DT)
    rng = random.Random(seed)
    lag = int(round(dead_s / DT))
    for k, c in enumerate(cmds):
        applied = cmds[k - lag] if k >= lag else 0.0
        plant.set_wheel_command(applied, applied)
        plant.step(DT)
        ml, mr = plant.wheel_speeds
        ml += rng.gauss(0.0, noise) if noise else 0.0
        mr = 0.0 if stuck_right else mr + (rng.gauss(0.0, noise) if noise else 0.0)
        if nan_every and k % nan_every == 0:
            ml = math.nan
        ident.update((k + 1) * DT, c, c, ml, mr)
    return ident


def _close(value: float, true: float, pct: float) -> bool:
    return abs(value - true) <= pct / 100.0 * true


def test_a_saturating_drive_gives_its_accel_bound_lag_and_dead_time():
    est = _run(_schedule(STEPS, 2.0), tau=0.05, accel=20.0, dead_s=0.03).estimate()
    assert est["max_wheel_accel_state"] == "confident" and _close(est["max_wheel_accel"], 20.0, 10)
    assert est["motor_lag_state"] == "confident" and _close(est["motor_lag"], 0.05, 20)
    # the plant steps after the command: the identified dead time is the delay line's, to about a tick
    assert est["dead_time_state"] == "confident" and abs(est["dead_time"] - 0.03 - DT) <= 1.5 * DT


def test_a_slow_drive_4_rad_s2_is_found_even_where_every_step_saturates():
    est = _run(_schedule(STEPS, 8.0), tau=0.05, accel=4.0).estimate()
    assert est["max_wheel_accel_state"] == "confident" and _close(est["max_wheel_accel"], 4.0, 5)
    assert est["motor_lag"] != est["motor_lag"] or _close(est["motor_lag"], 0.05, 30)


def test_a_pure_lag_gives_tau_and_only_a_lower_bound_on_the_accel():
    est = _run(_schedule(STEPS, 2.0), tau=0.1, accel=0.0).estimate()
    assert est["motor_lag_state"] == "confident" and _close(est["motor_lag"], 0.1, 10)
    assert est["max_wheel_accel_state"] == "bound" and math.isnan(est["max_wheel_accel"])
    assert 0.0 < est["max_wheel_accel_min"] <= 0.6 * W / 0.1  # never above the steepest slope the lag allows


def test_no_motion_identifies_nothing():
    ident = _run([0.0] * 1000, tau=0.05, accel=4.0)
    est = ident.estimate()
    assert est["episodes"] == 0 and ident.accel_state == NOT_SEEN
    for k in ("dead_time", "motor_lag", "max_wheel_accel"):
        assert math.isnan(est[k]) and est[f"{k}_state"] == "not seen"


def test_a_stuck_wheel_times_out_and_the_other_still_identifies():
    ident = _run(_schedule(STEPS, 4.0), tau=0.05, accel=20.0, stuck_right=True)
    right = ident.axes[1].rejected
    assert right["timeout"] >= 4 and ident.axes[1].ramp_big.n + ident.axes[1].ramp_mid.n > 0
    est = ident.estimate()
    # the stuck wheel's zero slopes never make a confident accel of 0: the steps of the turning wheel do
    assert _close(est["max_wheel_accel"], 20.0, 10)


def test_a_wheel_stuck_on_both_sides_is_never_called_identified():
    plant_free = WheelResponseId(W, dt_s=DT)
    cmds = _schedule(STEPS, 2.0)
    for k, c in enumerate(cmds):
        plant_free.update((k + 1) * DT, c, c, 0.0, 0.0)
    est = plant_free.estimate()
    rej = est["rejected"]
    assert est["episodes"] == 0 and rej["interrupted"] + rej["unsettled"] + rej["timeout"] >= 8
    assert est["max_wheel_accel_state"] in ("not seen", "bound") and math.isnan(est["max_wheel_accel"])


def test_a_wheel_that_turns_against_its_command_is_never_identified():
    ident = WheelResponseId(W, dt_s=DT)
    plant = DDRPlant(PlantConfig(b=0.15, r=0.05, wheel_rate_max=W, tau=0.05, accel_max=20.0))
    for k, c in enumerate(_schedule(STEPS, 4.0)):
        plant.set_wheel_command(-c, -c)  # a mirrored motor the file does not know of
        plant.step(DT)
        ml, mr = plant.wheel_speeds
        ident.update((k + 1) * DT, c, c, ml, mr)
    est = ident.estimate()
    assert est["episodes"] == 0 and est["rejected"]["timeout"] >= 8
    # back to 0 the wheel does ramp towards its command: a true lower bound on the accel, never above it
    assert math.isnan(est["max_wheel_accel"]) and est["max_wheel_accel_min"] <= 20.0 * 1.01


def test_noise_of_2_percent_of_the_small_step_still_identifies():
    est = _run(_schedule(STEPS, 2.0), tau=0.05, accel=20.0, noise=0.02, seed=3).estimate()
    assert _close(est["max_wheel_accel"], 20.0, 15)
    assert _close(est["motor_lag"], 0.05, 35)


def test_nan_samples_are_ignored_and_counted():
    ident = _run(_schedule(STEPS, 2.0), tau=0.05, accel=20.0, nan_every=7)
    est = ident.estimate()
    assert est["rejected"]["nan"] == ident.axes[0].rejected["nan"] > 300
    assert _close(est["max_wheel_accel"], 20.0, 10)


def test_repeated_or_backward_stamps_are_counted_not_used():
    ident = WheelResponseId(W)
    ident.update(1.0, 1.0, 1.0, 0.0, 0.0)
    ident.update(1.0, 1.0, 1.0, 0.0, 0.0)
    ident.update(0.5, 1.0, 1.0, 0.0, 0.0)
    assert ident.estimate()["rejected"]["time"] == 4


def test_the_tail_time_inverts():
    for x in (0.11, 0.15, 0.2, 0.35, 0.8):
        assert abs(_tail_x(tail_time(x)) - x) < 1e-6


def test_bad_configuration_is_refused_at_construction():
    from ddr_pursuit.controller.errors import ParameterError
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ParameterError):
            WheelResponseId(bad)


_finite = st.floats(-1e6, 1e6, allow_nan=False)
_any = st.one_of(_finite, st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e300, -1e300]))


@settings(max_examples=60)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3, allow_nan=False) | st.just(math.nan), _any, _any, _any, _any),
                max_size=300))
def test_any_stream_never_raises_and_reads_back_sane(rows):
    ident = WheelResponseId(W, dt_s=DT)
    for row in rows:
        ident.update(*row)
    est = ident.estimate()
    assert est["samples"] + sum(est["rejected"][k] for k in ("nan", "time")) == 2 * len(rows)
    assert est["max_wheel_accel_min"] >= 0.0 and est["motor_lag_max"] > 0.0
    for k in ("dead_time_state", "motor_lag_state", "max_wheel_accel_state"):
        assert est[k] in ("not seen", "bound", "estimated", "confident")


@settings(max_examples=15)
@given(st.floats(0.02, 0.2), st.floats(5.0, 60.0), st.integers(0, 4))
def test_any_saturating_drive_is_identified_within_20_percent(tau, accel, dead_ticks):
    """Steps of 60 % of W show the bound from its slope when the ramp covers half of them at least
    (a * tau < 0.5 x 0.6 W); these assert it where it covers 58 %."""
    ident = _run(_schedule((0, 0.6, 0, -0.6, 0, 0.6, 0), 2.5), tau=tau, accel=accel, dead_s=dead_ticks * DT)
    if accel * tau < 0.25 * W:
        assert ident.accel_state >= CONFIDENT - 1
        assert _close(ident.accel_max, accel, 20)
        assert abs(ident.estimate()["dead_time"] - (dead_ticks + 1) * DT) <= 1.5 * DT
    else:
        assert ident.accel_state in (NOT_SEEN, BOUND) or _close(ident.accel_max, accel, 20)


def test_steady_state_allocates_nothing():
    ident = WheelResponseId(W, dt_s=DT)
    cmds = _schedule(STEPS, 1.0)
    plant = DDRPlant(PlantConfig(b=0.15, r=0.05, wheel_rate_max=W, tau=0.05, accel_max=20.0))
    meas = []
    for c in cmds:
        plant.set_wheel_command(c, c)
        plant.step(DT)
        meas.append(plant.wheel_speeds[0])
    update = ident.update
    for k in range(len(cmds)):  # warm-up: the free lists fill, every branch runs once
        update((k + 1) * DT, cmds[k], cmds[k], meas[k], meas[k])
    n = len(cmds)
    before = sys.getallocatedblocks()
    for rep in range(1, 6):
        for k in range(n):
            update((rep * n + k + 1) * DT, cmds[k], cmds[k], meas[k], meas[k])
    after = sys.getallocatedblocks()
    assert ident.episodes >= 30
    assert after - before <= 2
