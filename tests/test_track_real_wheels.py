"""Chapter-3 tracking on real wheels (issue 21): refuse at configure time what cannot be held, naming
why; a noisy target no longer throws the rod off in the first second (the estimator's start)."""
import math
import random

import numpy as np
import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.estimator import AlphaBetaEstimator
from ddr_pursuit.controller.track import TrackingGame
from ddr_pursuit.controller.track_check import real_wheel_play, real_wheel_refusal
from ddr_pursuit.sim import runner, scenarios


def _start(name):
    sc = scenarios.get(name)
    xp, yp, th = sc.pursuer_pose
    return sc, TrackingGame(sc.params), th, math.atan2(yp - sc.evader_xy[1], xp - sc.evader_xy[0])


def _run_dev(name, dt=0.01, delay=0.0, **plant):
    """The largest |d - L| / L [-] of the scenario's own 20 s run on these wheels (told nothing)."""
    from ddr_pursuit.sim.plant import PlantConfig
    from ddr_pursuit.sim.sensing import Sensing
    sc = scenarios.get(name).with_(track_tol=1e6, duration=20.0)
    p = sc.params
    r = runner.run(sc, dt=dt, plant_config=PlantConfig.ideal(p.vp_max, p.b, p.r, **plant),
                   sensing=Sensing(delay, 0.0, dt) if delay else None)
    return float((np.abs(r.col("d") - p.L) / p.L).max())


def test_the_play_is_the_run_in_small():
    # the configure-time play (its own wheel model, evader and delay ring) against the product's sim
    # (plant, evader library, lockstep loop): the same policy and estimator, so the same excursion
    _, g, th, phi = _start("fig3.10")
    for plant in ({"tau": 0.05}, {"accel_max": 10.0}, {}):
        play, _ = real_wheel_play(g, th, phi, duration=20.0, **plant)
        assert play == pytest.approx(_run_dev("fig3.10", **plant), abs=0.005), plant


def test_slow_wheels_on_a_two_percent_margin_are_refused_with_the_reason():
    _, g, th, phi = _start("fig3.10")  # Ve/Vp 0.49 against the critical 0.5054
    why = real_wheel_refusal(g, th, phi, accel_max=4.0)
    for words in ("configure-time play", "acceleration bound 4 rad/s^2", "speed margin of 3.1 %",
                  "cannot be held within +-10 % of L"):
        assert words in why, why
    assert _run_dev("fig3.10", accel_max=4.0) > 0.1  # and the run does lose it (measured 0.48 L)
    assert real_wheel_refusal(g, th, phi) == ""  # the ideal robot: the thesis's game is won


def test_the_reason_names_the_imperfection_that_alone_loses_it():
    _, g, th, phi = _start("fig3.10")
    why = real_wheel_refusal(g, th, phi, delay=0.02, accel_max=4.0)
    assert "delay 20 ms, acceleration bound 4 rad/s^2" in why
    assert "acceleration bound 4 rad/s^2 alone" in why and "delay 20 ms alone" not in why, why


@pytest.mark.parametrize("name, kw", [("fig3.8", {"tau": 0.05}), ("fig3.8", {"delay": 0.05}),
                                      ("fig3.10", {"delay": 0.03}), ("fig3.6", {"delay": 0.05, "tau": 0.05})])
def test_what_the_old_margin_rule_refused_is_accepted_where_the_run_holds(name, kw):
    # the old rule asked a 3 % margin to cover (Vp / b)(delay + lag + wmax / accel): 5 % for a 50 ms lag
    _, g, th, phi = _start(name)
    assert real_wheel_refusal(g, th, phi, **kw) == ""
    assert _run_dev(name, **kw) < 0.1


def test_an_evader_turning_around_is_what_loses_slow_wheels_on_a_wide_margin():
    _, g, th, phi = _start("fig3.6")  # 29 % margin: the optimal evader alone never comes near the band
    straight, _ = real_wheel_play(g, th, phi, accel_max=4.0, duration=10.0)
    turning, _ = real_wheel_play(g, th, phi, accel_max=4.0, duration=10.0, turn_every=1.0)
    assert straight < 0.075 < 0.1 < turning  # measured 0.040 and 0.144
    assert "turning around every" in real_wheel_refusal(g, th, phi, accel_max=4.0)
    assert real_wheel_refusal(g, th, phi, accel_max=40.0) == ""


def test_noise_beyond_half_the_tolerance_is_refused_whatever_the_margin():
    _, g, th, phi = _start("fig3.6")
    why = real_wheel_refusal(g, th, phi, noise=0.06)  # L = 1 m, +-10 %: at most 5 cm
    assert "more than half the tolerance" in why


def test_the_check_plays_every_seed_and_stops_at_the_first_loss():
    from ddr_pursuit.controller import track_check as track
    _, g, th, phi = _start("fig3.8")
    calls = []
    real = track.real_wheel_play

    def spy(*a, **k):
        calls.append((k["seed"], k["turn_every"]))
        return real(*a, **k)
    track.real_wheel_play = spy
    track._REFUSALS.clear()
    try:
        real_wheel_refusal(g, th, phi, noise=0.001)  # 1 mm: held, so every play runs
        assert len(calls) == 2 * len(track.CHECK_SEEDS)
        calls.clear()
        assert real_wheel_refusal(g, th, phi, noise=0.02)  # a thin margin under 2 cm: lost on some draw
        assert 1 <= len(calls) <= 2 * len(track.CHECK_SEEDS)
        calls.clear()
        real_wheel_refusal(TrackingGame(g.params), th, phi, noise=0.001)  # the same question again
        assert calls == []  # answered from the first play (a robot file's load, then the run's build)
    finally:
        track.real_wheel_play = real
        track._REFUSALS.clear()


def test_the_track_game_refuses_through_the_run_with_the_reason():
    with pytest.raises(ParameterError, match=r"track: a configure-time play .* speed margin of 3\.1 %"):
        runner.run(scenarios.get("fig3.10").with_(duration=0.5), pursuer_options={"robot": {"accel_max": 4.0}})
    r = runner.run(scenarios.get("fig3.8").with_(duration=0.5), pursuer_options={"robot": {"tau": 0.05}})
    assert r.outcome == "tracked"


def test_the_estimator_starts_by_least_squares_not_from_a_two_point_velocity():
    rng = random.Random(2)
    est = AlphaBetaEstimator(alpha=0.05, beta=0.0013)  # Kalata's gains for 5 cm at 100 Hz
    errs = []
    for k in range(60):
        t = k * 0.01
        est.update(0.5 * t + rng.gauss(0, 0.05), rng.gauss(0, 0.05), int(round(t * 1e9)))
        if est.ready:
            errs.append(math.hypot(est.vx - 0.5, est.vy))
    # a two-point start is metres per second off (5 cm / 10 ms) and a small beta keeps that for
    # seconds; the least-squares start is within a fraction of that after 0.6 s
    assert errs[0] > 2.0 and errs[-1] < 0.6, (errs[0], errs[-1])
    assert est.alpha == 0.05 and est.beta == 0.0013  # the configured gains stay the steady state


def test_noisy_target_tracking_stays_near_L_after_the_start():
    from ddr_pursuit.controller.capture.robust import kalata_gains
    from ddr_pursuit.sim.sensing import Sensing
    sc = scenarios.get("fig3.6").with_(track_tol=1e6, duration=10.0)
    a, b = kalata_gains(0.05, 0.01)
    r = runner.run(sc, dt=0.01, sensing=Sensing(0.0, 0.05, 0.01, seed=3),
                   pursuer_options={"estimator": {"estimator_alpha": a, "estimator_beta": b}})
    dev = np.abs(r.col("d") - sc.params.L) / sc.params.L
    assert dev.max() < 0.1  # measured 0.051 (0.263 with the two-point start)


def test_the_drift_correction_only_takes_what_the_hold_and_the_turn_leave():
    from ddr_pursuit.controller.track import HOLD_FIRST, tracking_unicycle
    th, phi, vx, vy = 2.0, math.pi, 0.3, 0.25  # heading 65 deg off the rod: the turn wants the whole bound
    hold, _ = tracking_unicycle(th, phi, vx, vy, 1.0, 1.0, 1.0, 5.0)  # no correction asked
    small = 0.5 * HOLD_FIRST
    u3, _ = tracking_unicycle(th, phi, vx, vy, 1.0 + small, 1.0, 1.0, 5.0, 1.0, 2.0)
    assert u3 == hold  # within HOLD_FIRST of L: the turn comes first
    u3, _ = tracking_unicycle(th, phi, vx, vy, 1.0 + 2 * HOLD_FIRST, 1.0, 1.0, 5.0, 1.0, 2.0)
    assert u3 != hold  # beyond it the correction comes back
    # aligned, slow evader: room to spare, the full correction as before (3.23 minus the gain's pull)
    u3, _ = tracking_unicycle(math.pi, math.pi, 0.1, 0.0, 1.0 + small, 1.0, 1.0, 5.0, 1.0, 2.0)
    assert u3 == pytest.approx(-0.1 - 2.0 * small)


def test_a_reserve_keeps_part_of_the_bound_for_turning_only_where_the_wheels_cannot_follow_the_rod():
    from ddr_pursuit.controller.track import tracking_unicycle
    # rod rotating faster than the wheels can follow at the hold speed: full speed, no turn without a reserve
    th, phi, vx, vy = 1.2, math.pi, 0.9, 0.8
    u3, u4 = tracking_unicycle(th, phi, vx, vy, 1.0, 1.0, 1.0, 5.0)
    assert abs(u3) == 1.0 and u4 == 0.0
    u3, u4 = tracking_unicycle(th, phi, vx, vy, 1.0, 1.0, 1.0, 5.0, reserve=0.5)
    assert abs(u3) == 0.5 and abs(u4) == pytest.approx(0.5)
    # where the hold leaves room the reserve changes nothing
    assert tracking_unicycle(math.pi, math.pi, 0.1, 0.0, 1.0, 1.0, 1.0, 5.0, reserve=0.5) == \
        tracking_unicycle(math.pi, math.pi, 0.1, 0.0, 1.0, 1.0, 1.0, 5.0)


def test_the_bound_a_silent_file_is_told_to_declare_is_the_least_the_check_accepts():
    from ddr_pursuit.runtime.robotfile import loads
    rf = loads('[game]\nmode = "track"\nevader_speed = 0.3\n')
    need = rf._track_accel_needed(6.0)
    assert need is not None and rf._track_refusal(need) == ""
    assert rf._track_refusal(need / 1.1) != ""  # to the bisection's 10 %
    assert f"from about {need:.3g} rad/s^2" in rf.undeclared()["robot.max_wheel_accel"]


def test_config_check_warns_a_silent_track_file_with_the_bound_it_needs(tmp_path, capsys):
    from ddr_pursuit.runtime.cli import main as cli
    f = tmp_path / "robot.toml"
    f.write_text('[game]\nmode = "track"\nevader_speed = 0.3\n')
    assert cli(["config", "check", str(f)]) == 0  # valid: the robot may be faster than the default
    out = capsys.readouterr().out
    assert "robot.max_wheel_accel" in out and "WARNING: at the conservative 6 rad/s^2" in out
    assert "declare it: the check holds this start from about" in out
    f.write_text('[game]\nmode = "track"\nevader_speed = 0.3\n[robot]\nmax_wheel_accel = 200.0\n')
    assert cli(["config", "check", str(f)]) == 0
    assert "WARNING" not in capsys.readouterr().out  # declared, and held
