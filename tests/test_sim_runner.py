"""Lockstep runner, evader body, strategies and baseline pursuers (no game needed)."""
import math

import numpy as np
import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.sim import runner
from ddr_pursuit.sim.evader import Evader, Observation, to_reduced
from ddr_pursuit.sim.evaders import EvaderContext, evader_names, make_evader
from ddr_pursuit.sim.pursuers import PurePursuit, RotateThenGo, make_pursuer
from ddr_pursuit.sim.scenarios import Scenario

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
NO_GAME = {"capture": None}  # baselines and simple evaders need no game


def capture_setup(evader_xy, evader="still", **kw):
    return Scenario(name="t", title="t", game="capture", params=P, pursuer_pose=(0.0, 0.0, math.pi / 2),
                    evader_xy=evader_xy, evader=evader, duration=kw.pop("duration", 20.0), expected="", **kw)


class _NoValue:
    """Stands in for the capture game where only the prediction is asked."""

    def value(self, x, y):
        return math.inf


GAMES = {"capture": _NoValue()}


def test_to_reduced_matches_thesis_frame():
    # pursuer heading +y: reduced frame = world frame; heading +x: evader ahead is +y, right is -y world
    assert to_reduced(0, 0, math.pi / 2, 1.0, 2.0) == pytest.approx((1.0, 2.0))
    assert to_reduced(0, 0, 0.0, 2.0, -1.0) == pytest.approx((1.0, 2.0))


def test_evader_body_clips_speed_and_rejects_nan():
    e = Evader(0.5, (0.0, 0.0))
    assert e.set_velocity(3.0, 4.0) == pytest.approx((0.3, 0.4))
    assert e.set_velocity(math.nan, 1.0) == (0.0, 0.0)
    e.set_velocity(0.1, 0.0)
    e.step(2.0)
    assert (e.x, e.y) == pytest.approx((0.2, 0.0))


def test_capture_time_of_straight_approach_is_exact_with_interpolation():
    # still evader 3 m ahead, l = 1, vp = 1: capture at exactly 2 s even with a coarse dt
    r = runner.run(capture_setup((0.0, 3.0)), pursuer="rotate-then-go", dt=0.07, games=GAMES)
    assert r.outcome == "captured"
    assert r.capture_time == pytest.approx(2.0, abs=1e-9)


def test_rotate_then_go_time_is_rotation_plus_straight():
    r = runner.run(capture_setup((3.0, 0.0)), pursuer="rotate-then-go", dt=0.001, games=GAMES)
    # rotate pi/2 at vp/b = 1 rad/s (to within the 1 deg alignment tolerance), then 2 m at 1 m/s
    assert r.capture_time == pytest.approx(math.pi / 2 + 2.0, abs=0.03)
    assert r.switches == 1


def test_pure_pursuit_catches_a_still_evader_and_commands_stay_bounded():
    r = runner.run(capture_setup((-2.0, -2.0)), pursuer="pure-pursuit", dt=0.01, games=GAMES)
    assert r.outcome == "captured"
    w = r.data[:, 6:8]
    assert np.isfinite(w).all() and np.abs(w).max() <= 1.0 + 1e-12


def test_runs_are_deterministic_and_seeded():
    sc = capture_setup((4.0, 4.0), evader="random", duration=5.0)
    a = runner.run(sc, pursuer="pure-pursuit", seed=3, games=GAMES)
    b = runner.run(sc, pursuer="pure-pursuit", seed=3, games=GAMES)
    c = runner.run(sc, pursuer="pure-pursuit", seed=4, games=GAMES)
    assert np.array_equal(a.data, b.data)
    assert not np.array_equal(a.data, c.data)


def test_evader_never_exceeds_its_speed_bound():
    for name in ("straight", "sinusoidal", "random", "flee", "greedy", "escape"):
        r = runner.run(capture_setup((3.0, 3.0), evader=name, duration=4.0), pursuer="pure-pursuit",
                       dt=0.02, games=GAMES)
        v = np.hypot(np.diff(r.col("xe")), np.diff(r.col("ye"))) / r.dt
        assert v.max() <= P.ve_max + 1e-9, name


def test_timeout_when_never_captured_and_game_predicts_capture():
    class Finite:
        def value(self, x, y):
            return 1.0
    r = runner.run(capture_setup((0.0, 5.0), evader="flee", duration=1.0), pursuer="pure-pursuit",
                   games={"capture": Finite()})
    assert r.outcome == "timeout" and r.capture_time is None
    assert r.time == pytest.approx(1.0)


def test_summary_has_the_documented_fields():
    sc = capture_setup((0.0, 3.0))
    main = runner.run(sc, pursuer="rotate-then-go", games=GAMES)
    base = {"pure-pursuit": runner.run(sc, pursuer="pure-pursuit", games=GAMES)}
    s = runner.summarize(main, base)
    for k in ("scenario", "outcome", "time", "capture_time", "predicted_time_to_capture", "min_distance",
              "final_distance", "switches", "baselines"):
        assert k in s
    # a still evader 3 m dead ahead (heading +y), capture radius 1 m, vp 1 m/s: 2 m of straight driving, 2 s;
    # the outcome is what the run did, whatever the (stand-in) game predicted
    assert s["outcome"] == "captured" and s["capture_time"] == pytest.approx(2.0, abs=s["dt"])
    assert s["predicted_outcome"] == "escaped" and s["predicted_time_to_capture"] is None
    assert s["baselines"]["pure-pursuit"]["outcome"] == "captured"


def test_greedy_flees_the_predicted_pursuer_position():
    ctx = EvaderContext(0.5, 1.0, 1.0, 1.0)
    o = Observation()
    o.xe, o.ye = 0.0, 2.0
    o.v, o.omega, o.thp = 1.0, 0.0, 0.0  # pursuer at origin driving +x
    vx, vy = make_evader("greedy", ctx, horizon=2.0).velocity(o)
    assert vx < 0 and vy > 0  # away from (2, 0), not just from (0, 0)
    assert math.hypot(vx, vy) == pytest.approx(0.5)
    assert make_evader("flee", ctx).velocity(o) == pytest.approx((0.0, 0.5))


def test_escape_keeps_off_the_circle_against_a_straight_pursuer():
    # the T2 leg is a straight relative path tangent to the circle l' = 1.03 l (docs/notes/sim.md)
    fast = CaptureParams(1.0, 0.787, 1.0, 1.0)
    sc = Scenario(name="t", title="t", game="capture", params=fast, pursuer_pose=(0.0, 0.0, math.pi / 2),
                  evader_xy=(0.0, 3.0), evader="escape", duration=20.0, expected="")
    class Forward(PurePursuit):
        def rims(self, obs):
            return self.vp, self.vp
    import ddr_pursuit.sim.pursuers as sp
    sp.PURSUERS["forward-test"] = Forward
    try:
        r = runner.run(sc, pursuer="forward-test", dt=0.001, games=GAMES)
    finally:
        del sp.PURSUERS["forward-test"]
    assert r.outcome != "captured"
    assert r.col("d").min() == pytest.approx(1.03, abs=2e-3)
    assert [m for t, w, m in r.events if w == "evader"][:3] == ["T1", "T2", "T3"]


def test_unknown_names_are_parameter_errors():
    with pytest.raises(ParameterError):
        make_evader("nope", EvaderContext(0.5, 1.0, 1.0, 1.0))
    with pytest.raises(ParameterError):
        make_pursuer("nope", 1.0, 1.0)
    with pytest.raises(ParameterError):
        make_evader("capture-optimal", EvaderContext(0.5, 1.0, 1.0, 1.0))  # needs the game
    with pytest.raises(ParameterError):
        runner.run(capture_setup((0.0, 3.0)), dt=0.0, games=GAMES)
    assert "escape" in evader_names()


from hypothesis import given, settings, strategies as st

_f = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=80, deadline=None)
@given(_f, _f, st.floats(-7, 7), _f, _f, st.floats(-1, 1), st.floats(-1, 1))
def test_baseline_and_tracking_pursuers_always_command_finite_bounded_wheels(xp, yp, th, xe, ye, evx, evy):
    from ddr_pursuit.controller.params import TrackParams
    from ddr_pursuit.controller.track import TrackingGame
    from ddr_pursuit.sim.pursuers import TrackPursuer, TrackStraight
    o = Observation()
    o.xp, o.yp, o.thp, o.xe, o.ye, o.evx, o.evy = xp, yp, th, xe, ye, evx, evy
    tg = TrackingGame(TrackParams(1.0, 0.5, 0.5, 1.0))
    for p in (PurePursuit(1.0, 0.5, 0.2), RotateThenGo(1.0, 0.5, 0.2), TrackStraight(1.0, 0.5, 0.2),
              TrackPursuer(1.0, 0.5, 0.2, game=tg)):
        wl, wr = p.command(o)
        assert math.isfinite(wl) and math.isfinite(wr)
        assert abs(wl) <= 5.0 + 1e-9 and abs(wr) <= 5.0 + 1e-9  # vp / r


def test_runner_drives_a_non_ideal_plant_and_lag_makes_bang_bang_overshoot():
    from ddr_pursuit.sim.plant import PlantConfig
    sc = capture_setup((3.0, 0.0))
    ideal = runner.run(sc, pursuer="rotate-then-go", games=GAMES)
    lagged = runner.run(sc, pursuer="rotate-then-go", games=GAMES,
                        plant_config=PlantConfig(b=1.0, wheel_rate_max=1.0, tau=0.1, accel_max=5.0,
                                                 ticks_per_rev=1024, encoder_noise_ticks=1.0))
    assert lagged.outcome == ideal.outcome == "captured"
    assert ideal.capture_time < lagged.capture_time < 2.0 * ideal.capture_time
    assert ideal.switches == 1 < lagged.switches  # lagged wheels overshoot the alignment: re-rotations
