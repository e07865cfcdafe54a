"""The robust law next to y_c at Ve/Vp = 0.9 (issue 21): a robot told its exact imperfections must capture.

Set B (b = 0.25, l = 0.5) at Ve/Vp = 0.9 with 50 ms of delay and a 4 rad/s^2 wheel bound, both declared: the
law's axis-zone pursuit held the capture-optimal evader 1.7 deg off the axis at 1.1 l (just below y_c, outside
region I's apex) for the whole run, 0 of 11 starts captured, where the same law told nothing captured 9. The feed
forward of part of the bearing-holding turn rate (``FF_SHARE``) and a held side and offset (``FF_BIAS``) remove that stall. Lockstep simulated time.
"""
import math

import pytest

from ddr_pursuit.controller.capture import robust as _rb
from ddr_pursuit.controller.capture.robust import RobotImperfections, RobustCapturePolicy
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.runtime.games import capture_table
from tools import bench_robust as br

B09 = br.set_params("B0.9")
ROW = br.ROWS["delay 50 ms + accel 4"]


@pytest.mark.parametrize("start", [(0.0, 2.1), (1.08, 0.0), (0.0, -3.0)], ids=["ahead-on-axis", "on-DS", "behind"])
def test_told_exactly_the_fast_evader_is_captured_next_to_y_c(start):
    l = B09[3]
    r, ratio = br.play(B09, (start[0] * l, start[1] * l), ROW, "robust", seed=7)
    assert r.outcome == "captured", (start, r.time)
    assert ratio <= 2.0, (start, ratio)  # measured 1.14-1.70 over the bench's 11 starts (mean 1.38)
    # never closer than the circle's edge while the evader sat at 1.1 l: the capture is the last sample
    assert r.col("d")[-1] <= l + 1e-9


def test_without_the_feed_forward_the_told_robot_is_held_at_y_c(monkeypatch):
    """The failure the feed forward fixes, kept visible: without it the same run times out at about 1.1 l."""
    monkeypatch.setattr(_rb, "FF_SHARE", 0.0)
    l = B09[3]
    r, _ = br.play(B09, (0.0, 2.1 * l), ROW, "robust", seed=7)
    assert r.outcome != "captured"
    assert 1.05 * l < r.col("d")[-1] < 1.15 * l


def test_the_feed_forward_is_the_rate_that_holds_the_bearing():
    """``_bearing_ff`` [rad/s]: turning at it keeps the evader's bearing still (finite difference of the bearing
    of an evader moving at its velocity seen from a robot driving at its modelled speed and that rate)."""
    p = CaptureParams(*B09)
    pol = RobustCapturePolicy(capture_table(p), p, None, RobotImperfections(delay=0.05, accel_max=4.0))
    pol._wl = pol._wr = 0.9  # modelled wheels [rad/s]: forward at 0.9 r [m/s]
    th = 0.3  # world heading [rad]
    xp, yp, xe, ye, vx, vy = 0.0, 0.0, 0.4, 0.45, -0.5, 0.7
    s, c = math.sin(th), math.cos(th)

    def bearing(xp, yp, th, xe, ye):
        dx, dy = xe - xp, ye - yp
        return math.atan2(dx * math.sin(th) - dy * math.cos(th), dx * math.cos(th) + dy * math.sin(th))

    x, y = (xe - xp) * s - (ye - yp) * c, (xe - xp) * c + (ye - yp) * s
    w = pol._bearing_ff(x, y, vx, vy, s, c)
    assert math.isfinite(w) and abs(w) > 0.1
    h = 1e-6
    v = 0.9 * p.r
    after = bearing(xp + v * math.cos(th) * h, yp + v * math.sin(th) * h, th + w * h, xe + vx * h, ye + vy * h)
    assert abs(after - bearing(xp, yp, th, xe, ye)) < 1e-9
    assert pol._bearing_ff(x, y, math.nan, vy, s, c) == 0.0  # no velocity yet: no feed forward


def test_the_feed_forward_runs_only_where_the_us_barely_closes_at_y_c():
    """On at B0.9 (the US closes at 0.011 Vp at y_c), off at B0.8 and A0.7 (0.14-0.15 Vp), where it cost 1-3 %."""
    on = {}
    for name in ("B0.9", "B0.8", "A0.7", "B"):
        p = CaptureParams(*br.set_params(name))
        pol = RobustCapturePolicy(capture_table(p), p, None, RobotImperfections(delay=0.05, accel_max=4.0))
        on[name] = pol._ff_on
    assert on == {"B0.9": True, "B0.8": False, "A0.7": False, "B": False}
