"""The capture law's prediction across the observation's age: the running sums give the pose the plain walk over
the modelled periods gives (the step's cost: one difference of sums, not one sine and cosine per period).

The reference here is the straightforward walk the law used before (oldest period in part, then each one in
turn), written out again in this test; the law's wheel model, ring and sums run as in a real step."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st
from rigs import default_params

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.capture.robust import RobustCapturePolicy
from ddr_pursuit.controller.capture.robust_model import RobotImperfections

_PARAMS = default_params()["capture"]
_TABLE = CapturePolicyTable.build(CaptureGame(_PARAMS), resolution=0.05)


def _walk(pol: RobustCapturePolicy, xp: float, yp: float, th: float, left: float) -> tuple[float, float, float]:
    """The pose [m, m, rad] ``left`` [s] of modelled motion after ``(xp, yp, th)``: period by period."""
    ring, cap, h, n = pol._ring, pol._cap, pol._head, 0
    while n < pol._count and left > 1e-12:
        left -= ring[3 * h]
        n += 1
        h = (h - 1) % cap
    frac = 1.0 if left >= -1e-12 else 1.0 + left / ring[3 * ((h + 1) % cap)]
    for _ in range(n):
        h = (h + 1) % cap
        ds, dth = ring[3 * h + 1] * frac, ring[3 * h + 2] * frac
        frac = 1.0
        xp += ds * math.cos(th + 0.5 * dth)
        yp += ds * math.sin(th + 0.5 * dth)
        th += dth
    return xp, yp, th


def _policy(delay: float, accel: float, tau: float) -> RobustCapturePolicy:
    pol = RobustCapturePolicy(_TABLE, _PARAMS, None, RobotImperfections(delay=delay, accel_max=accel, tau=tau))
    pol.reset()
    return pol


_PERIODS = st.lists(st.tuples(st.sampled_from([1_000_000, 3_333_333, 10_000_000, 9_000_000, 20_000_000, 150_000_000]),
                              st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=250)


@settings(max_examples=60, deadline=None)
@given(_PERIODS, st.sampled_from([0.0, 0.013, 0.05, 0.08, 0.15]), st.sampled_from([0.0, 4.0]),
       st.sampled_from([0.0, 0.05]), st.floats(0.0, 2.0), st.floats(-3.0, 3.0))
def test_prediction_is_the_walk_over_the_modelled_periods(periods, delay, accel, tau, age, th):
    pol = _policy(delay, accel, tau)
    t = 0
    for dt_ns, left, right in periods:  # the model advanced period by period, the commands held between steps
        pol.left = left * pol.wmax
        pol.right = right * pol.wmax
        t += dt_ns
        pol._advance_model(min(dt_ns * 1e-9, 0.1))
        pol._predict_pose(0.3, -0.2, th, age)  # (every step predicts: the window's search starts from the last)
    want = _walk(pol, 0.3, -0.2, th, delay + age)
    got = (pol._px, pol._py, pol._pth)
    # within the window edge's tolerance (1 ns of a period) of the walk
    assert all(abs(g - w) <= 1e-7 for g, w in zip(got, want)), (got, want)


def test_no_age_no_delay_is_the_observed_pose():
    pol = _policy(0.0, 4.0, 0.0)
    pol.left, pol.right = -pol.wmax, pol.wmax
    for _ in range(20):
        pol._advance_model(0.01)
    pol._predict_pose(1.0, 2.0, 0.5, 0.0)
    assert (pol._px, pol._py, pol._pth) == (1.0, 2.0, 0.5)


def test_an_age_longer_than_the_history_predicts_over_all_of_it():
    pol = _policy(0.05, 0.0, 0.0)
    pol.left = pol.right = pol.wmax  # straight on at full speed
    for _ in range(3):
        pol._advance_model(0.01)
    pol._predict_pose(0.0, 0.0, 0.0, 10.0)  # 10 s old: only the 30 ms modelled can be predicted
    assert math.isclose(pol._px, 0.03 * pol.umax, rel_tol=1e-9) and abs(pol._py) < 1e-12


def test_a_window_that_shrinks_and_grows_again_follows_the_walk():
    # the search starts from the last prediction's periods: one more, one fewer, many fewer, many more
    pol = _policy(0.0, 0.0, 0.0)
    pol.left, pol.right = 0.2 * pol.wmax, pol.wmax
    for _ in range(40):
        pol._advance_model(0.01)
    for age in (0.2, 0.21, 0.195, 0.2031, 0.1979, 0.015, 0.3, 0.0049, 0.39, 0.4, 1.0):
        pol._predict_pose(0.0, 0.0, 0.0, age)
        want = _walk(pol, 0.0, 0.0, 0.0, age)
        assert all(abs(g - w) <= 1e-9 for g, w in zip((pol._px, pol._py, pol._pth), want)), age
