"""The robust capture law told nothing on the ideal robot next to the capture circle (issue 21, "ideal model: still
<= +1 % over the game value"): the braking of the assumed (default) wheel bound must not hold back, in its first
turn, wheels that showed at once they follow each command (controller.capture.robust_ident._first_answer).

Lockstep SIL runs through the loop (tools.bench_robust.play, the bench's own path), simulated time only.
"""
import math

import pytest

from ddr_pursuit.controller.capture import robust_ident as _ri
from ddr_pursuit.controller.capture.robust import build_capture_policy
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.runtime.games import capture_table
from tools import bench_robust as br

B = br.SETS["B"]
#: the --quick grid's start 2, (-0.8, -0.9) l: behind the robot, next to the circle (capture in about 0.5 s)
START = tuple(v * B[3] for v in br.STARTS[8])
_MS = 1_000_000


def _ratio(pursuer, row="ideal", evader="capture-optimal"):
    r, ratio = br.play(B, START, br.ROWS[row], pursuer, evader=evader, seed=2)
    assert r.outcome == "captured"
    return ratio


@pytest.mark.parametrize("pursuer", ["robust-none", "robust"])
def test_the_ideal_robot_is_caught_within_1_percent_of_the_value_next_to_the_circle(pursuer):
    # before: told nothing, the default 6 rad/s^2 bound braked the first three ticks (the prompt judgement comes with
    # the third pose): 1.0285 x the value, against 1.0092 told
    assert _ratio(pursuer) <= 1.01


def test_without_the_first_answer_the_default_bound_brakes_the_start_and_loses_2_percent(monkeypatch):
    # the mechanism, not luck: off (no command qualifies), the untold law is back to main's 1.0285
    monkeypatch.setattr(_ri, "FIRST_ANSWER", math.inf)
    assert _ratio("robust-none") > 1.02


@pytest.mark.parametrize("row", ["delay 20 ms", "delay 100 ms", "accel 4 rad/s2", "lag 50 ms"])
def test_a_robot_that_does_not_answer_at_once_keeps_the_braking_of_its_first_ticks(row, monkeypatch):
    # an age, a bound or a lag shows less than the command at the next pose: the run is the one without the mechanism
    on = br.play(B, START, br.ROWS[row], "robust-none", seed=2)[0]
    monkeypatch.setattr(_ri, "FIRST_ANSWER", math.inf)
    off = br.play(B, START, br.ROWS[row], "robust-none", seed=2)[0]
    assert on.outcome == off.outcome == "captured" and on.time == off.time


def _two_steps(pol, answer):
    """The policy's first two steps at 100 Hz, the evader behind-left as at START; the second pose turned by ``answer``
    times the first command's turn [-]. Returns the braking rate after the second step [rad/s^2]."""
    pol.step(0.0, 0.0, 0.0, -0.45, 0.4, math.nan, math.nan, 0)
    turn = 0.5 * (pol.right - pol.left) * pol._r_over_b * 0.01  # [rad]
    pol.step(0.0, 0.0, answer * turn, -0.45, 0.4, math.nan, math.nan, 10 * _MS)
    return pol._alpha_rot


def test_only_a_braked_first_command_followed_at_once_lifts_the_braking():
    p = CaptureParams(*B)
    opts = {"policy": "robust", "monitor": False}
    pol = build_capture_policy(capture_table(p), p, lambda x, y: math.hypot(x, y), opts)
    assert _two_steps(pol, 1.0) == math.inf  # followed: the first turn unbraked
    pol.reset()
    assert _two_steps(pol, 0.5) == pol._alpha_real  # half of it (a bound, a lag): the default's braking
    pol.reset()
    assert _two_steps(pol, 0.0) == pol._alpha_real  # nothing (an age)
    told = build_capture_policy(capture_table(p), p, lambda x, y: math.hypot(x, y), {**opts, "accel_max": 6.0})
    assert _two_steps(told, 1.0) == told._alpha_real  # a declared bound is the robot's: kept
