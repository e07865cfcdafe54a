"""The robust capture law's first fraction of a second (controller.capture.robust): what the start from rest tells
it about a wheel bound declared too loose, an age nobody declared, and the dispersal surface's coin.

Lockstep, simulated time only: each policy step is given its own ``now_ns``.
"""
import math

import pytest

from ddr_pursuit.controller.capture import robust as _rb
from ddr_pursuit.controller.capture.robust import build_capture_policy
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import CCW, CW
from ddr_pursuit.runtime.games import capture_table

A = CaptureParams(1.0, 0.5, 1.0, 1.0)
B6 = CaptureParams(1.0, 0.6, 0.25, 0.5)  # Ve/Vp 0.6: the undeclared robot plays the exact law everywhere
_MS = 1_000_000


def _policy(p, opts=None):
    return build_capture_policy(capture_table(p), p, lambda x, y: math.hypot(x, y),
                                {"policy": "robust", "monitor": False, **(opts or {})})


def _unicycle(pol, seconds, accel=math.inf, evader=(3.0, 3.0)):
    """The policy on a unicycle (A: b = r = 1) at 100 Hz whose wheels follow the commands within ``accel``
    [rad/s^2] (1 ms sub-steps), observed at once; the evader still at ``evader`` [m]. Returns the policy's
    wheel acceleration bound [rad/s^2] after each step."""
    x = y = th = wl = wr = 0.0
    amax = []
    for k in range(int(round(seconds * 100))):
        pol.step(x, y, th, evader[0], evader[1], math.nan, math.nan, k * 10 * _MS)
        amax.append(pol._amax)
        for _ in range(10):
            wl += max(-accel * 0.001, min(accel * 0.001, pol.left - wl))
            wr += max(-accel * 0.001, min(accel * 0.001, pol.right - wr))
            x += 0.5 * (wl + wr) * math.cos(th) * 0.001
            y += 0.5 * (wl + wr) * math.sin(th) * 0.001
            th += 0.5 * (wr - wl) * 0.001
    return amax


def test_a_bound_declared_4x_too_loose_is_lowered_to_the_robots_within_a_tenth_of_a_second():
    # told 16 rad/s^2, the wheels do 4: the first response window ends once the robot visibly turned for
    # RESP_FIRST (it ended after RESP_WINDOW, 0.2 s, and then lowered the bound to 6, not 4: the first sample
    # from rest spans 1.5 steps of the ramp); measured before: 1.076 x the tuned pure pursuit, B accel 4 rad/s^2
    pol = _policy(A, {"accel_max": 16.0})
    amax = _unicycle(pol, 0.3, accel=4.0)
    assert pol.accel_seen == pytest.approx(4.0, rel=0.05)  # the robot's bound, not 1.5 x it
    assert amax[0] == 16.0 and amax[10] == pytest.approx(4.0, rel=0.05)  # lowered by 0.1 s
    assert pol._amax == pytest.approx(4.0, rel=0.05) and pol._alpha_rot == pytest.approx(pol._amax / _rb.BRAKE)
    pol = _policy(A, {"accel_max": 4.0})  # told right: kept from the first window on
    assert set(_unicycle(pol, 0.3, accel=4.0)) == {4.0}


def test_a_first_move_straight_on_the_observed_pose_does_not_show_says_the_robot_is_not_ideal():
    pol = _policy(A)  # nothing declared, the evader dead ahead: the law drives straight, the heading never turns
    for k in range(15):  # the pose stays where it was: an age (or a drive) the ideal robot has not
        pol.step(0.0, 0.0, 0.0, 3.0, 0.0, math.nan, math.nan, k * 10 * _MS)
    assert not pol._ideal_ok and pol._st_mv[3] == 0.0  # judged after START_MOVE of the model's travel
    assert math.isnan(pol.delay_seen) and pol._delay == _rb.START_AGE
    pol = _policy(A)  # the same start on the ideal robot (the wheels jump to their commands): the pose moves
    _unicycle(pol, 0.15, evader=(3.0, 0.0))
    assert pol._ideal_ok and pol._st_mv[3] == 0.0 and pol._delay == 0.0


@pytest.mark.parametrize("x", [0.54, -0.54])
def test_on_the_dispersal_surface_the_first_coin_holds_while_the_observation_has_not_moved(x):
    # an evader on the robot's x axis (the DS) and a pose that does not move yet (an age nobody declared): the
    # exact law tossed the table's coin again each tick, CW / CCW, 3 wheel reversals in 0.05 s (B at 0.6)
    pol = _policy(B6)
    codes = []
    for k in range(8):
        pol.step(0.0, 0.0, 0.0, 0.0, -x, math.nan, math.nan, k * 10 * _MS)
        if pol.in_apex:  # the exact law's command (until the first turn's dead time says not ideal: START_DEAD)
            codes.append(pol.code)
    assert pol._exact_everywhere and len(codes) >= 3 and codes[0] in (CW, CCW) and set(codes) == {codes[0]}


@pytest.mark.parametrize("evader", [(3.0, 3.0), (-0.8, -0.9), (-2.0, 2.0)])
def test_a_bound_the_robot_visibly_beat_is_never_lowered(evader):
    # told 1 rad/s^2, the wheels do 4: raised towards what is seen, and then never lowered, though a model slower than
    # the robot still ramps where the robot is there already (a window of that read as a robot that fails to follow)
    pol = _policy(A, {"accel_max": 1.0})
    amax = _unicycle(pol, 3.0, accel=4.0, evader=evader)
    assert pol.accel_seen == pytest.approx(4.0, rel=0.05) and amax[-1] > 1.0
    assert all(b >= a for a, b in zip(amax, amax[1:]))
