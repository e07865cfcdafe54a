"""Chapter-3 tracking on real wheels (issue 21): refuse at configure time what cannot be held, naming
why; a noisy target no longer throws the rod off in the first second (the estimator's start)."""
import math
import random

import numpy as np
import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.estimator import AlphaBetaEstimator
from ddr_pursuit.controller.track import TrackingGame, real_wheel_refusal
from ddr_pursuit.sim import runner, scenarios


def _start(name):
    sc = scenarios.get(name)
    xp, yp, th = sc.pursuer_pose
    return sc, TrackingGame(sc.params), th, math.atan2(yp - sc.evader_xy[1], xp - sc.evader_xy[0])


@pytest.mark.parametrize("kw, words", [({"accel_max": 4.0}, ("3.0 %", "4 rad/s^2", "250 ms")),
                                       ({"tau": 0.05}, ("3.0 %", "lag 50 ms")),
                                       ({"noise": 0.05}, ("3.0 %", "5 cm"))])
def test_a_three_percent_margin_is_refused_on_real_wheels_with_the_reason(kw, words):
    _, g, th, phi = _start("fig3.8")  # Ve/Vp 0.41 against the critical 0.4226
    why = real_wheel_refusal(g, th, phi, **kw)
    assert why and all(w in why for w in words), why
    assert real_wheel_refusal(g, th, phi) == ""  # the ideal robot: the thesis's game is won


@pytest.mark.parametrize("kw", [{"accel_max": 4.0}, {"tau": 0.05}, {"noise": 0.05},
                                {"delay": 0.05, "tau": 0.05, "accel_max": 10.0, "noise": 0.02}])
def test_a_wide_margin_is_accepted(kw):
    _, g, th, phi = _start("fig3.6")  # Ve/Vp 0.5 against 0.7071: 29 %
    assert real_wheel_refusal(g, th, phi, **kw) == ""


def test_noise_beyond_half_the_tolerance_is_refused_whatever_the_margin():
    _, g, th, phi = _start("fig3.6")
    why = real_wheel_refusal(g, th, phi, noise=0.06)  # L = 1 m, +-10 %: at most 5 cm
    assert "more than half the tolerance" in why


def test_the_track_game_refuses_through_the_run_with_the_reason():
    with pytest.raises(ParameterError, match=r"track: the game is won .* speed margin of 3\.0 %"):
        runner.run(scenarios.get("fig3.8").with_(duration=0.5), pursuer_options={"robot": {"accel_max": 4.0}})
    r = runner.run(scenarios.get("fig3.6").with_(duration=0.5), pursuer_options={"robot": {"accel_max": 4.0}})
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
