"""The default capture law on a real robot (controller.capture.robust), against tuned pure pursuit.

Few starts, generous margins, outcomes and time ratios only (never wall-clock). The full
24-start study is ``python -m tools.bench_robust`` (docs/benchmarks.md).
"""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.capture import robust as _rb
from ddr_pursuit.controller.capture.robust import (
    CAPTURE_POLICIES,
    RobotImperfections,
    RobustCapturePolicy,
    build_capture_policy,
    kalata_gains,
    region1_halfwidths,
)
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.policies import CODE_CAPTURED, CapturePolicy
from ddr_pursuit.controller.wheels import BACKWARD as _BACKWARD
from ddr_pursuit.controller.wheels import FORWARD as _FORWARD
from ddr_pursuit.runtime.games import capture_table
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig
from tools import bench_robust as br

A = CaptureParams(1.0, 0.5, 1.0, 1.0)
B = CaptureParams(1.0, 0.5, 0.25, 0.5)
STARTS = ((2.0, 2.0), (-2.0, -3.0), (1.08, 0.0))  # in units of l: ahead-right, behind-left, on the DS
ROWS = ("delay 100 ms", "delay 20 ms", "noise 5 cm", "accel 4 rad/s2", "accel 10 rad/s2", "lag 50 ms",
        "evader +20 %", "realistic")
IDEAL = br.ROWS["ideal"]


def _table(p):
    return capture_table(p)


def _run(p, start, row, pursuer="robust", gain=0.0, evader="capture-optimal"):
    """(SimResult, time / value) from ``start`` in units of l (tools.bench_robust.play, seed 7)."""
    return br.play((p.vp_max, p.ve_max, p.b, p.l), (start[0] * p.l, start[1] * p.l), row, pursuer, gain, evader, 7)


@pytest.mark.parametrize("p", [A, B], ids=["b=l=1", "b=0.25,l=0.5"])
@pytest.mark.parametrize("start", [(1.08, 0.0), (0.0, -3.0), (-2.0, 2.0), (-0.8, -0.9), (4.0, 1.0)])
def test_ideal_robot_is_within_one_percent_of_the_game_value(p, start):
    r, ratio = _run(p, start, IDEAL)
    assert r.outcome == "captured"
    assert 0.99 <= ratio <= 1.01


@pytest.mark.parametrize("row", ROWS)
def test_captures_under_each_imperfection_no_slower_than_tuned_pure_pursuit(row):
    ratios = []
    for s in STARTS:
        r, ratio = _run(A, s, br.ROWS[row])
        assert r.outcome == "captured", (row, s)
        ratios.append(ratio)
    mean = sum(ratios) / len(ratios)
    assert mean <= 1.25  # measured 1.00 .. 1.05
    best_pp = math.inf
    for g in (5.0, 8.0, 20.0):  # the gains the 24-start sweep picks (docs/benchmarks.md)
        pp = [_run(A, s, br.ROWS[row], "pp-rev", g) for s in STARTS]
        if all(r.outcome == "captured" for r, _ in pp):
            best_pp = min(best_pp, sum(q for _, q in pp) / len(pp))
    assert mean <= 1.02 * best_pp, (row, mean, best_pp)


@pytest.mark.parametrize("row", ["realistic", "accel 4 rad/s2"])
def test_best_response_evader_is_caught_under_imperfections(row):
    for s in STARTS[:2]:
        r, ratio = _run(A, s, br.ROWS[row], evader="best-response")
        assert r.outcome == "captured" and ratio <= 1.3


def test_unmodelled_pose_latency_does_not_chatter():
    # a pose two periods old that the policy was not told about (bus feedback): still damped
    sc = scenarios.get("capture-default")
    r = runner.run(sc, dt=0.01, latency=2, odometry=True)
    assert r.outcome == "captured" and r.switches <= 10
    assert r.capture_time <= 1.06 * r.predicted_time  # measured 1.051 (with the exact law's issue-12 layer)


def test_acceleration_bound_known_beats_the_exact_law_with_its_steering_option():
    sc = scenarios.get("fig6.15")
    cfg = PlantConfig.ideal(1.0, 1.0, 1.0, accel_max=4.0)
    rob = runner.run(sc, plant_config=cfg, pursuer_options={"capture_options": {"accel_max": 4.0}})
    ste = runner.run(sc, plant_config=cfg, pursuer_options={"capture_options": {"policy": "exact", "steer_band": 0.3}})
    assert rob.outcome == ste.outcome == "captured"
    assert rob.capture_time < ste.capture_time  # measured 7.71 s vs 7.79 s (value 7.46 s)


def test_delay_prediction_matches_the_plant():
    """The policy's wheel model and arc composition against the SIL plant (another implementation)."""
    imp = RobotImperfections(delay=0.05, accel_max=6.0, tau=0.03)
    pol = RobustCapturePolicy(_table(A), A, None, imp)
    plant = DDRPlant(PlantConfig.ideal(1.0, 1.0, 1.0, tau=0.03, accel_max=6.0), (0.0, 0.0, 0.3))
    poses = []
    for k in range(60):
        poses.append(plant.pose)
        obs = poses[max(0, k - 5)]  # 50 ms old
        pol.step(*obs, 3.0, 2.0 + 0.01 * k, math.nan, math.nan, k * 10_000_000)
        if k >= 5:
            pol._predict_pose(*obs)
            px, py, pth = pol._px, pol._py, pol._pth
            x, y, th = plant.pose
            assert abs(px - x) < 2e-4 and abs(py - y) < 2e-4 and abs(math.remainder(pth - th, 2 * math.pi)) < 2e-4
        plant.set_wheel_command(pol.left, pol.right)
        plant.step(0.01)


@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-4, 4),
                          st.one_of(st.floats(-20, 20), st.just(math.nan)), st.floats(-20, 20)),
                min_size=1, max_size=30),
       st.sampled_from([RobotImperfections(), RobotImperfections(0.1, 4.0, 0.05, 0.05)]))
@settings(max_examples=60, deadline=None)
def test_commands_are_always_finite_and_within_the_wheel_bound(states, imp):
    pol = RobustCapturePolicy(_table(A), A, _table(A).time_to_capture, imp)
    for k, (xp, yp, th, xe, ye) in enumerate(states):
        try:
            pol.step(xp, yp, th, xe, ye, math.nan, math.nan, k * 10_000_000)
        except Exception as e:  # pragma: no cover - the assertion below names it
            pytest.fail(f"step raised {e!r}")
        assert math.isfinite(pol.left) and math.isfinite(pol.right)
        assert abs(pol.left) <= 1.0 + 1e-12 and abs(pol.right) <= 1.0 + 1e-12


def test_no_valid_evader_yet_is_a_stop():
    pol = RobustCapturePolicy(_table(A), A, None)
    pol.step(0.0, 0.0, 0.0, math.nan, 1.0, math.nan, math.nan, 0)
    assert (pol.left, pol.right) == (0.0, 0.0) and math.isnan(pol.ttc)


def test_inside_the_circle_is_a_stop_with_code_captured():
    pol = RobustCapturePolicy(_table(A), A, None)
    pol.step(0.0, 0.0, 0.0, 0.5, 0.2, math.nan, math.nan, 0)
    assert (pol.left, pol.right, pol.code, pol.ttc) == (0.0, 0.0, CODE_CAPTURED, 0.0)


def test_uncertain_estimate_at_the_edge_keeps_driving():
    # an estimate 1 cm inside the circle with 5 cm noise is no capture: stopping there lets the
    # evader wait at the edge for ever (measured before the margin: 3 of 24 runs timed out)
    pol = RobustCapturePolicy(_table(A), A, None, RobotImperfections(noise=0.05))
    pol.step(0.0, 0.0, 0.0, 0.99, 0.0, math.nan, math.nan, 0)
    assert pol.code != CODE_CAPTURED and (pol.left, pol.right) != (0.0, 0.0)


def test_kalata_gains_satisfy_the_steady_state_kalman_relation():
    # the Kalman-optimal alpha-beta pair satisfies beta = 2 (2 - alpha) - 4 sqrt(1 - alpha)
    for noise in (0.005, 0.02, 0.05, 0.2):
        a, b = kalata_gains(noise, 0.01)
        assert 0.0 < a < 1.0
        assert b == pytest.approx(2.0 * (2.0 - a) - 4.0 * math.sqrt(1.0 - a), rel=1e-6)
    assert kalata_gains(0.0, 0.01) == (1.0, 1.0)


def test_region1_halfwidths_agree_with_the_exact_classifier():
    g = CaptureGame(A, us_band=0.0)
    hw = region1_halfwidths(A, 2.4, 0.0, n=24, n_angle=720)
    checked = 0
    for i, w in enumerate(hw):
        rho = (i + 0.5) * 2.4 / 24
        if rho <= A.l * 1.02 or w <= 0.01:
            continue
        inside = g.classify(rho * math.sin(w - 0.01), rho * math.cos(w - 0.01)).region
        outside = g.classify(rho * math.sin(w + 0.01), rho * math.cos(w + 0.01)).region
        assert inside == "I" and outside != "I", (rho, w)
        checked += 1
    assert checked >= 5


def test_registry_names_the_laws_and_refuses_unknown_ones():
    t = _table(A)
    assert set(CAPTURE_POLICIES) == {"robust", "exact"}
    assert isinstance(build_capture_policy(t, A), RobustCapturePolicy)  # the default
    assert isinstance(build_capture_policy(t, A, None, {"policy": "exact", "latency": 0.01}), CapturePolicy)
    with pytest.raises(ParameterError, match="unknown"):
        build_capture_policy(t, A, None, {"policy": "magic"})
    with pytest.raises(ParameterError, match="steer_band"):
        build_capture_policy(t, A, None, {"steer_band": 0.3})  # an exact-law option on the robust law


@pytest.mark.parametrize("kw", [{"delay": -0.1}, {"delay": 0.6}, {"accel_max": math.inf}, {"tau": math.nan},
                                {"noise": -1.0}, {"delay": True}])
def test_bad_robot_imperfections_are_parameter_errors(kw):
    with pytest.raises(ParameterError):
        RobotImperfections(**kw)


@pytest.mark.parametrize("ve, law", [(0.3, "robust"), (0.5, "robust"), (0.7, "robust"), (0.9, "robust"),
                                     (0.95, "exact")])
def test_the_default_law_is_the_robust_one_where_it_is_verified(ve, law):
    from ddr_pursuit.controller.capture.robust import build_capture_policy, default_capture_policy
    p = CaptureParams(1.0, ve, 0.25, 1.0)
    assert default_capture_policy(p) == law
    # a robot file's imperfections never make the default fail to configure
    for delay in (0.05, 0.5):  # 0.5 s: beyond what the exact law's latency hysteresis models
        pol = build_capture_policy(_table(p), p, None, {"delay": delay, "noise": 0.02, "accel_max": 10.0, "tau": 0.05})
        assert isinstance(pol, RobustCapturePolicy if law == "robust" else CapturePolicy)


@pytest.mark.parametrize("ve, b", [(0.7, 1.0), (0.9, 0.5)])
def test_a_fast_evader_is_caught_by_the_default_within_one_percent_of_the_value(ve, b):
    p = CaptureParams(1.0, ve, b, 1.0)
    x, y = 0.25, p.y_c + 0.3
    v = CaptureGame(p).value(x, y)
    sc = scenarios.custom("capture", vp=1.0, ve=ve, b=b, l=1.0, x=x, y=y, evader="capture-optimal", duration=2 * v)
    r = runner.run(sc)
    assert r.outcome == "captured" and r.capture_time == pytest.approx(v, rel=0.01)


def test_the_bin_that_holds_the_capture_circle_is_straight_on():
    # the stall at Ve/Vp >= 0.6: that bin's centre lies inside the circle, and a half-width of 0
    # there turned the robot away 2 mm before capture (then the evader escaped, for ever)
    p = CaptureParams(1.0, 0.7, 1.0, 1.0)
    n, rho_max = 256, 1.575
    hw = region1_halfwidths(p, rho_max, 0.0, n)
    i = int(p.l / rho_max * n)  # the bin of rho = l
    assert (i + 0.5) * rho_max / n < p.l * 1.01
    assert hw[i] >= hw[i + 1] > 0.5  # [rad]: region I widens towards the circle's usable part


def test_the_fast_evader_rows_that_no_pursuer_can_win_are_the_barrier_ones():
    """Set A (b = l = 1) at Ve/Vp = 0.8, 0.9: the barrier splits (thesis Theorem 6.19), the game's
    value is infinite at every start of the bench's grid: no pursuer captures the optimal evader."""
    from ddr_pursuit.controller.capture.primary import barrier_splits
    for ve, splits in ((0.7, False), (0.8, True), (0.9, True)):
        p = CaptureParams(1.0, ve, 1.0, 1.0)
        assert barrier_splits(p) == splits
        if splits:
            assert all(math.isinf(br._value(1.0, ve, 1.0, 1.0, x, y)) for x, y in br.STARTS)
    assert not barrier_splits(CaptureParams(1.0, 0.9, 0.25, 0.5))  # set B: every start is won


#: (set, Ve/Vp) -> imperfection rows, each captured from every start below (measured with
#: tools.bench_robust --quick; the rows that are not here: docs/benchmarks.md)
FAST_ROWS = {
    ("B", 0.7): ("ideal", "delay 100 ms", "noise 5 cm", "accel 4 rad/s2", "lag 50 ms", "evader +20 %", "realistic"),
    ("A", 0.7): ("delay 100 ms", "noise 5 cm", "accel 4 rad/s2", "lag 50 ms", "realistic"),
    ("B", 0.9): ("ideal", "delay 50 ms", "accel 4 rad/s2", "accel 10 rad/s2", "lag 50 ms"),
}


@pytest.mark.slow  # 34 runs of 1-20 simulated seconds
@pytest.mark.parametrize("key", list(FAST_ROWS), ids=[f"{k[0]}-{k[1]}" for k in FAST_ROWS])
def test_a_fast_evader_is_captured_under_each_imperfection(key):
    sname, ve = key
    vp, _, b, l = br.SETS[sname]
    for row in FAST_ROWS[key]:
        for start in ((2.0, 2.0), (0.0, -3.0)):
            r, ratio = br.play((vp, ve, b, l), (start[0] * l, start[1] * l), br.ROWS[row], seed=3)
            assert r.outcome == "captured", (key, row, start)
            assert ratio <= (1.02 if row == "ideal" else 2.0), (key, row, start, ratio)  # measured <= 1.8


def test_a_robot_files_noise_sets_the_track_modes_estimator_gains():
    from ddr_pursuit.controller.status import MODE_TRACK
    from ddr_pursuit.runtime.games import build_controller
    from ddr_pursuit.runtime.robotfile import loads
    from ddr_pursuit.runtime.session_run import _at_rate
    # (1 cm: the track game's real-wheel check refuses 5 cm on this start, 8 % of L in its first 0.14 s)
    sc = loads('[robot]\nsensing_noise = 0.01\n[game]\nmode = "track"\nevader_speed = 0.3\nrate = 50\n').scenario()
    c = build_controller(sc, options=_at_rate(sc, 50.0))
    a, b = kalata_gains(0.01, 0.02)
    assert (c.estimator.alpha, c.estimator.beta) == pytest.approx((a, b)) and a < 0.5
    assert c.policies[MODE_TRACK] is not None
    quiet = loads('[game]\nmode = "track"\nevader_speed = 0.3\n').scenario()
    assert build_controller(quiet, options=_at_rate(quiet, 50.0)).estimator.alpha == 1.0  # exact positions


# -- issue 21: what nobody declared (progress monitor, measured noise, defaults) --------------------


_MS = 1_000_000


def _dist_policy(opts=None):
    """Robust law for A whose time to capture is the distance over Vp [s] (monitor logic only)."""
    t = _table(A)
    return build_capture_policy(t, A, lambda x, y: math.hypot(x, y), {"policy": "robust", **(opts or {})})


def _play(pol, seconds, evader, t0_ms=0, period_ms=10):
    """Step ``pol`` with the robot at the origin facing +x and the evader at ``evader(t)`` [m];
    returns the times [s] at which ``fallback`` changed."""
    changes = []
    was = pol.fallback
    for k in range(int(seconds * 1000 / period_ms)):
        t = (t0_ms + k * period_ms) * 1e-3
        xe, ye = evader(t)
        pol.step(0.0, 0.0, 0.0, xe, ye, math.nan, math.nan, (t0_ms + k * period_ms) * _MS)
        if pol.fallback != was:
            changes.append(round(t, 2))
            was = pol.fallback
    return changes


def test_a_stalled_prediction_hands_over_to_the_pursuit_and_back_after_the_hold():
    pol = _dist_policy()
    # the evader stays 3 m ahead-left: the predicted time to capture does not fall
    ch = _play(pol, 3.5, lambda t: (3.0, 1.0))
    # first window (1 s) passes, the second finds no progress: hand-over at 2 s, back 1 s later
    assert ch == [2.0, 3.0] and pol.fallbacks == 1 and pol._fb_hold == _rb.FALLBACK_HOLD
    # a stall soon after the return doubles the hold (2 s): no chatter between the two laws
    ch = _play(pol, 3.5, lambda t: (3.0, 1.0), t0_ms=3500)
    assert ch == [4.0, 6.0] and pol.fallbacks == 2 and pol._fb_hold == 2.0 * _rb.FALLBACK_HOLD
    assert not pol._ideal_ok  # a stall says the robot is not the ideal one


def test_progress_keeps_the_law_and_the_pursuit_closes_in():
    pol = _dist_policy()
    assert _play(pol, 3.0, lambda t: (4.0 - 0.9 * t, 0.5)) == [] and pol.fallbacks == 0
    pol.reset()
    _play(pol, 2.05, lambda t: (3.0, 0.1))
    assert pol.fallback and pol.code == _FORWARD and pol.right > pol.left > 0.0  # ahead, a little left
    pol.reset()
    _play(pol, 2.05, lambda t: (-3.0, 0.2))
    assert pol.fallback and pol.code == _BACKWARD and pol.left < 0.0 and pol.right < 0.0  # behind: reverse


def test_the_pursuit_changes_ends_only_past_a_right_angle_and_its_hysteresis():
    pol = _dist_policy()
    pol._pp_side = 1.0
    for deg in (80.0, 95.0, 105.0):  # bearing from the front [deg], ccw: within 90 + 20 deg it keeps the front
        a = math.radians(deg)
        pol._pursue(-3.0 * math.sin(a), 3.0 * math.cos(a))
        assert pol._pp_side == 1.0
    a = math.radians(115.0)
    pol._pursue(-3.0 * math.sin(a), 3.0 * math.cos(a))
    assert pol._pp_side == -1.0 and pol.left + pol.right < 0.0  # now the back end: reversing


def test_next_to_the_circle_the_monitor_judges_over_three_windows():
    pol = _dist_policy()
    # 1.1 l: the table's value is not the time left there; the first window passes (3 s), the second
    # finds no progress
    assert _play(pol, 6.5, lambda t: (1.1, 0.0)) == [6.0]


def test_a_predicted_capture_that_is_not_seen_keeps_closing_in():
    pol = _dist_policy({"delay": 0.4})  # told 0.4 s: the prediction runs far ahead of what is seen
    for k in range(100):  # driving at the evader 1.15 m ahead (the pose as seen stays): 0.4 m predicted
        pol.step(0.0, 0.0, 0.0, 1.15, 0.0, math.nan, math.nan, k * 10 * _MS)
    assert pol.x * pol.x + pol.y * pol.y <= pol.l2 and pol.code != CODE_CAPTURED
    assert pol.left > 0.0 and pol.right > 0.0  # on at the evader that is seen


def test_no_monitor_where_the_pursuit_is_no_rescue():
    p = CaptureParams(1.0, 0.9, 0.25, 0.5)
    pol = build_capture_policy(_table(p), p, None, {"policy": "robust"})
    assert not pol.monitor and _dist_policy().monitor


def test_the_pursuit_is_allocation_free():
    import gc
    import sys
    pol = _dist_policy({"delay": 0.05, "noise": 0.02, "accel_max": 10.0, "tau": 0.05})
    _play(pol, 2.5, lambda t: (3.0, 1.0))
    assert pol.fallback
    pol._fb_until = 1 << 62  # hold the pursuit for the measurement
    ev = lambda t: (3.0 + 0.001 * math.sin(t), 1.0)  # noqa: E731
    gc.collect()  # (a full collection empties the float free list: warm up after it)
    gc.disable()
    try:
        _play(pol, 30.0, ev, t0_ms=2500)  # warm-up: free lists at their working level
        n0 = sys.getallocatedblocks()
        _play(pol, 60.0, ev, t0_ms=32500)
        grown = sys.getallocatedblocks() - n0
    finally:
        gc.enable()
    assert pol.fallback and abs(grown) <= 2, grown


def test_undeclared_keys_get_the_conservative_defaults_and_declared_zeros_stay_ideal():
    t = _table(A)
    pol = build_capture_policy(t, A, None, {"policy": "robust"})
    assert pol.imp.undeclared == frozenset(_rb.UNDECLARED) and pol.imp.accel_max == _rb.UNDECLARED["accel_max"]
    assert pol._handover  # played as ideal until the robot shows otherwise
    pol = build_capture_policy(t, A, None, {"policy": "robust", "delay": 0.0, "noise": 0.0, "tau": 0.0,
                                            "accel_max": 0.0})
    assert pol.imp.undeclared == frozenset() and pol.imp.accel_max == 0.0 and pol._handover
    with pytest.raises(ParameterError, match="monitor"):
        build_capture_policy(t, A, None, {"policy": "robust", "monitor": 1})


def test_the_evader_noise_is_measured_from_the_residuals():
    import random
    rng = random.Random(5)
    pol = _dist_policy({"monitor": False})
    for k in range(300):  # 3 s of an evader at 0.4 m/s seen with 5 cm of noise, nothing declared
        pol.step(0.0, 0.0, 0.0, 3.0 + 0.004 * k + rng.gauss(0, 0.05), 1.0 + rng.gauss(0, 0.05), math.nan, math.nan,
                 k * 10 * _MS)
    assert 0.035 < pol.noise_seen < 0.07 and not pol._ideal_ok
    assert pol._fa < 0.5 and pol._gate > 0.2  # the filter and its gate follow the measurement
    pol = _dist_policy({"monitor": False})
    pol._st_on = False  # (a pose that never turns is no ideal robot: the first-turn test's, not this one's)
    for k in range(300):
        pol.step(0.0, 0.0, 0.0, 3.0 + 0.004 * k, 1.0, math.nan, math.nan, k * 10 * _MS)
    assert pol.noise_seen < 1e-3 and pol._ideal_ok and pol._fa == 1.0


def test_a_first_turn_the_observed_heading_does_not_show_says_the_robot_is_not_ideal():
    pol = _dist_policy({"monitor": False})
    _lagged_unicycle(pol, seconds=0.3)  # ideal wheels, the pose observed at once: the heading follows
    assert pol._ideal_ok and not pol._st_on  # judged, and found ideal
    pol = _dist_policy({"monitor": False})
    ideal = []
    for k in range(30):  # the law turns; the observed heading stays (an age, a drive the model lacks)
        pol.step(0.0, 0.0, 0.0, 1.0, 3.0, math.nan, math.nan, k * 10 * _MS)
        ideal.append((pol._ideal_ok, pol._st_on))
    assert not pol._ideal_ok and (True, True) in ideal and not pol._st_on
    assert math.isnan(pol.delay_seen) and pol._delay == _rb.START_AGE  # before any age was measured


def test_wheel_reversals_say_the_robot_is_not_ideal():
    pol = _dist_policy()
    for k in range(6):  # command reversals at 10 Hz
        pol.left = pol.wmax if k % 2 else -pol.wmax
        pol.right = pol.left
        pol._watch(0.1)
    assert not pol._ideal_ok
    pol = _dist_policy()
    for k in range(50):  # one reversal a second: an ideal robot's rate
        pol.left = pol.wmax if (k // 10) % 2 else -pol.wmax
        pol._watch(0.1)
    assert pol._ideal_ok


def _closed_loop(pol, lag_ticks, seconds=3.0, evader=lambda t: (3.0 * math.cos(0.5 * t), 3.0 * math.sin(0.5 * t))):
    """The policy on an ideal unicycle (A: b = r = 1) at 100 Hz, the whole observation ``lag_ticks``
    periods late, stamped on arrival (the policy cannot see the age)."""
    x = y = th = 0.0
    hist = []
    for k in range(int(seconds * 100)):
        t = k * 0.01
        hist.append((x, y, th) + evader(t))
        xo, yo, tho, xe, ye = hist[max(0, len(hist) - 1 - lag_ticks)]
        pol.step(xo, yo, tho, xe, ye, math.nan, math.nan, k * 10 * _MS)
        v = 0.5 * (pol.left + pol.right)
        w = 0.5 * (pol.right - pol.left)
        x += v * math.cos(th + 0.005 * w) * 0.01
        y += v * math.sin(th + 0.005 * w) * 0.01
        th += w * 0.01


@pytest.mark.parametrize("told", [None, 0.2, 0.0125], ids=["undeclared", "told-x4", "told-x0.25"])
def test_the_observation_age_is_measured_and_replaces_a_wrong_or_missing_declaration(told):
    # the ideal wheels declared (the age is measured against the wheel model: with the undeclared
    # default bound of 6 rad/s^2 the model itself lags these ideal wheels by about the delay)
    opts = {"monitor": False, "accel_max": 0.0}
    pol = _dist_policy(opts if told is None else {**opts, "delay": told})
    _closed_loop(pol, 5)
    assert pol.delay_seen == pytest.approx(0.05, abs=0.011)
    assert pol._delay == pol.delay_seen and pol._ve_delay == pytest.approx(A.ve_max * pol._delay)


def test_a_right_declaration_is_kept_and_no_turning_believes_nothing():
    pol = _dist_policy({"monitor": False, "delay": 0.05, "accel_max": 0.0})
    _closed_loop(pol, 5)
    assert abs(pol.delay_seen - 0.05) <= 0.011 and pol._delay == 0.05
    pol = _dist_policy({"monitor": False, "accel_max": 0.0})
    pol._st_mv[3] = 0.0  # (a first move the pose does not show is an age: tests/test_robust_start.py's, not this one's)
    _closed_loop(pol, 5, evader=lambda t: (3.0 + 0.9 * t, 0.0))  # dead ahead: the robot never turns
    assert math.isnan(pol.delay_seen) and pol._delay == 0.0


def test_a_bound_the_robot_visibly_beats_is_raised_never_lowered():
    pol = _dist_policy({"monitor": False, "accel_max": 1.0})  # told 1 rad/s^2
    _closed_loop(pol, 0)  # ideal wheels: the heading's turn rate jumps
    assert pol.accel_seen > 4.0 and pol._amax > 1.0 and pol._alpha_rot == pytest.approx(pol._amax / _rb.BRAKE)
    pol = _dist_policy({"monitor": False, "accel_max": 100.0})
    _closed_loop(pol, 0)
    assert pol._amax == 100.0  # a looser bound than seen stays
    pol.reset()
    assert pol._amax == 100.0 and pol.accel_seen == 0.0


def test_the_undeclared_default_bound_is_not_raised():
    pol = _dist_policy({"monitor": False})
    _closed_loop(pol, 0)
    assert pol.accel_seen > 6.0 and pol._amax == _rb.UNDECLARED["accel_max"]


def _wheel_by_sub_steps(w, cmd, n, h, decay, lag_int, amax):
    """The wheel model's sub-steps written out (the plant's order: the lag's exponential, then the clip)."""
    ang = 0.0
    for _ in range(n):
        nw = cmd + (w - cmd) * decay
        d = nw - w
        if d > amax or d < -amax:
            nw = w + (amax if d > 0.0 else -amax)
            ang += 0.5 * (w + nw) * h
        else:
            ang += cmd * h + (w - cmd) * lag_int
        w = nw
    return w, ang


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([0.0, 0.02, 0.05, 0.2]), st.sampled_from([0.0, 4.0, 6.0, 10.0]),
       st.floats(0.001, 0.05), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.booleans())
def test_the_wheel_models_closed_forms_are_its_sub_steps(tau, accel, dt, w, cmd, at_cmd):
    # at the command, an exponential within the clip, a ramp without a lag: one expression each
    n = int(dt / _rb.MODEL_SUBSTEP) + 1
    h = dt / n
    amax = accel * h if accel > 0.0 else math.inf
    decay = math.exp(-h / tau) if tau > 0.0 else 0.0
    lag_int = tau * (1.0 - decay)
    cmd = w if at_cmd else cmd
    got = _rb._wheel(w, cmd, n, h, decay, lag_int, amax)
    want = _wheel_by_sub_steps(w, cmd, n, h, decay, lag_int, amax)
    assert got[0] == pytest.approx(want[0], abs=1e-9)
    # (the angle to a trapezoid of one sub-step: which side of the clip a step that lands on the command
    # within rounding falls, the loop's running sums and the closed form may disagree)
    assert got[1] == pytest.approx(want[1], abs=1e-9 + accel * h * h)


def test_the_age_comparison_spread_over_its_cycle_is_the_whole_comparison_on_one_sample():
    pol = _dist_policy({"monitor": False})
    K = pol._id_k
    n_ring = len(pol._id_mod)
    assert n_ring == K + 1 + _rb.DELAY_ID_EVERY  # the cycle's later samples must not overwrite its ages
    for j in range(n_ring):
        pol._id_mod[j] = 0.001 * ((7 * j) % 11)
    for k in range(K + 1):
        pol._id_err[k] = 1e-6 * k
    err0 = list(pol._id_err)
    pol._id_span = 1.0
    pol._id_n = 3 * 100  # a cycle's first sample, well past the minimum
    h, o = 4, 0.004
    w = _rb.DELAY_ID_EVERY * pol._period / _rb.DELAY_ID_TC
    want = [err0[k] + ((o - pol._id_mod[(h - k) % n_ring]) ** 2 - err0[k]) * w for k in range(K + 1)]
    pol._id_pow = 1.0  # the robot turns
    done = []
    for g in range(_rb.DELAY_ID_EVERY):
        # the later samples' own increments and slots are not what the cycle compares
        done.append(pol._compare(o if g == 0 else 9.0, h if g == 0 else 0, K))
        pol._id_n += 1
    assert list(pol._id_err) == pytest.approx(want)
    assert done == [False] * (_rb.DELAY_ID_EVERY - 1) + [True]  # decided once, at the cycle's end
    assert pol._id_best == min(range(K + 1), key=lambda k: want[k])
    assert pol._id_tot == pytest.approx(sum(want))


def test_the_front_back_choice_is_held_for_the_wheels_reversal_time():
    pol = _dist_policy({"monitor": False})  # the undeclared 6 rad/s^2: 2 wmax / 6 = 1/3 s
    assert pol._flip_hold == pytest.approx(2.0 * pol.wmax / _rb.UNDECLARED["accel_max"])
    sides = []
    for k in range(40):  # an evader on the x axis seen 1 cm either side of it every 10 ms, no noise known
        pol._law(1.5, 0.01 if k % 2 else -0.01, 0.01)
        sides.append(pol._side)
    flips = [k for k in range(1, 40) if sides[k] != sides[k - 1]]
    assert flips and all(b - a >= 33 for a, b in zip(flips, flips[1:]))  # at most one flip per 1/3 s
    ideal = _dist_policy({"monitor": False, "accel_max": 0.0})  # wheels that reverse at once: no hold
    for k in range(6):
        ideal._law(1.5, 0.01 if k % 2 else -0.01, 0.01)
        assert ideal._side == (1.0 if k % 2 else -1.0)


def test_the_exact_law_waits_for_the_noise_measurement():
    pol = _dist_policy({"monitor": False})  # nothing declared: played as ideal once shown so
    pol._st_mv[3] = 0.0  # (a pose that never moves is no ideal robot: tests/test_robust_start.py's, not this one's)
    seen = []
    for k in range(2 * _rb.NOISE_MIN_N):  # ahead: on the reduced +y axis, in the exact law's zone, no noise
        pol.step(0.0, 0.0, 0.0, 2.0 + 0.004 * k, 0.002, math.nan, math.nan, k * 10 * _MS)
        seen.append((pol._r2_n, pol.in_apex))
    assert all(not apex for n, apex in seen if n < _rb.NOISE_MIN_N)
    assert any(apex for n, apex in seen if n >= _rb.NOISE_MIN_N) and pol._ideal_ok


def _lagged_unicycle(pol, seconds=2.0, accel=math.inf, tau=0.0,
                     evader=lambda t: (3.0 * math.cos(0.5 * t), 3.0 * math.sin(0.5 * t))):
    """The policy on a unicycle (A: b = r = 1) at 100 Hz whose wheels follow the commands with the
    acceleration bound ``accel`` [rad/s^2] and the lag ``tau`` [s] (1 ms sub-steps), observed at once."""
    x = y = th = wl = wr = 0.0
    for k in range(int(seconds * 100)):
        xe, ye = evader(k * 0.01)
        pol.step(x, y, th, xe, ye, math.nan, math.nan, k * 10 * _MS)
        for _ in range(10):
            out = []
            for w, c in ((wl, pol.left), (wr, pol.right)):
                nw = c + (w - c) * math.exp(-0.001 / tau) if tau > 0.0 else c
                d = max(-accel * 0.001, min(accel * 0.001, nw - w))
                out.append(w + d)
            wl, wr = out
            v = 0.5 * (wl + wr)
            om = 0.5 * (wr - wl)
            x += v * math.cos(th) * 0.001
            y += v * math.sin(th) * 0.001
            th += om * 0.001


def test_a_declared_bound_the_robot_visibly_fails_to_reach_is_lowered_to_what_it_shows():
    pol = _dist_policy({"monitor": False, "accel_max": 16.0})  # told 4x the robot's 4 rad/s^2
    _lagged_unicycle(pol, accel=4.0)
    assert 3.0 <= pol._amax <= 6.0 and pol._alpha_rot == pytest.approx(pol._amax / _rb.BRAKE)
    pol = _dist_policy({"monitor": False, "accel_max": 4.0})  # told right: kept
    _lagged_unicycle(pol, accel=4.0)
    assert pol._amax == 4.0
    pol = _dist_policy({"monitor": False})  # the undeclared default is not the robot file's: not judged
    _lagged_unicycle(pol, accel=2.0)
    assert pol._amax == _rb.UNDECLARED["accel_max"]


def test_a_declared_lag_the_robot_visibly_beats_is_shortened_and_a_right_one_kept():
    jump = lambda t: (2.0, 2.0 if int(t) % 2 else -2.0)  # noqa: E731  (left / right each second: steps)
    pol = _dist_policy({"monitor": False, "accel_max": 0.0, "tau": 0.2})  # told 4x the robot's 50 ms
    _lagged_unicycle(pol, tau=0.05, evader=jump)
    assert 0.025 <= pol._tau <= 0.1 and pol._k_tau == max(1.0 / (_rb.LAG_K * pol._tau), _rb.PP_GAIN)
    pol.reset()
    assert pol._tau == 0.2  # a reset starts from the declaration again
    pol = _dist_policy({"monitor": False, "accel_max": 0.0, "tau": 0.05})
    _lagged_unicycle(pol, tau=0.05, evader=jump)
    assert pol._tau == 0.05


def test_a_new_wheel_model_voids_the_measured_age():
    pol = _dist_policy({"monitor": False, "accel_max": 0.0})
    _closed_loop(pol, 5)
    assert pol._delay == pytest.approx(0.05, abs=0.011)
    pol._restart_age()
    assert pol._delay == 0.0 and math.isnan(pol.delay_seen) and pol._id_n == 0 and max(pol._id_err) == 0.0


def test_an_undeclared_robot_that_cannot_follow_the_defaults_full_change_is_not_the_ideal_one():
    pol = _dist_policy({"monitor": False})  # nothing declared: the 6 rad/s^2 default, played as ideal
    _lagged_unicycle(pol, seconds=0.25, accel=2.0)  # (before the age measurement could say so: 0.3 s)
    assert not pol._ideal_ok and pol._amax == _rb.UNDECLARED["accel_max"]  # judged, the default kept
    pol = _dist_policy({"monitor": False})
    _lagged_unicycle(pol, seconds=2.0)  # ideal wheels: faster than the default, still ideal
    assert pol._ideal_ok


def test_an_undeclared_bound_brakes_as_seen_only_while_the_heading_follows_each_command_at_once():
    default = _rb.UNDECLARED["accel_max"] * A.r / (_rb.BRAKE * A.b)  # the default's braking [rad/s^2]
    pol = _dist_policy({"monitor": False})  # nothing declared
    _closed_loop(pol, 0, seconds=0.5)  # ideal wheels, no age: the heading's turn rate jumps with the command
    assert pol._ideal_ok and pol.accel_seen > 1.5 * _rb.UNDECLARED["accel_max"]
    shown = pol.accel_seen * A.r / (_rb.BRAKE * A.b)
    assert pol._alpha_rot == pytest.approx(min(shown, _rb.PROMPT_MAX * default))  # braking as it showed, capped
    assert pol._amax == _rb.UNDECLARED["accel_max"] and pol._alpha_real == default  # the model and default kept
    assert pol._delay == 0.0 and not pol.delay_seen > 0.0  # no age, whatever the default's model makes of it
    pol._not_ideal()
    assert pol._alpha_rot == default  # shown not ideal: the default's braking again
    pol = _dist_policy({"monitor": False})
    _closed_loop(pol, 0, seconds=0.5)
    pol.reset()
    assert pol._alpha_rot == default  # a new run proves it again
    for lag_ticks in (1, 2, 5):  # the same wheels seen late: the turn rate jumps as much, but not at once
        pol = _dist_policy({"monitor": False})
        _closed_loop(pol, lag_ticks, seconds=0.5)
        assert pol.accel_seen > 1.5 * _rb.UNDECLARED["accel_max"] and pol._alpha_rot == default, lag_ticks
    for accel, tau in ((10.0, 0.0), (math.inf, 0.05)):  # better than the default, but not at once
        pol = _dist_policy({"monitor": False})
        _lagged_unicycle(pol, seconds=0.5, accel=accel, tau=tau)
        assert pol._alpha_rot == default, (accel, tau)
