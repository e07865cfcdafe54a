"""The robust capture law against an evader faster than the assumed Ve that nobody declared (issue 21, "evader +20 %").

Lockstep simulated time only (tools.bench_robust.play), never wall-clock.
"""
from __future__ import annotations

import numpy as np

from ddr_pursuit.controller.capture import robust as _rb
from tools import bench_robust as br

A = br.set_params("A")


def _bearings(r, t0: float, t1: float) -> np.ndarray:
    """The evader's bearing from the robot's front [rad] over ``t0 <= t <= t1`` [s] of run ``r``."""
    t, xp, yp, th, xe, ye = (r.col(c) for c in ("t", "xp", "yp", "thp", "xe", "ye"))
    dx, dy = xe - xp, ye - yp
    x = dx * np.sin(th) - dy * np.cos(th)
    y = dx * np.cos(th) + dy * np.sin(th)
    on = (t >= t0) & (t <= t1)
    return np.abs(np.arctan2(x[on], y[on]))


def _play():
    # A told nothing, the capture-optimal evader 20 % faster than assumed from (0, 2.1) l: it plays the assumed
    # game, which beyond that game's y_c drifts it off the axis while the robot keeps it at a bearing
    return br.play(A, (0.0, 2.1 * A[3]), br.ROWS["evader +20 %"], "robust-none", seed=9)


def test_an_evader_seen_faster_is_held_inside_the_us_layer():
    r, ratio = _play()
    assert r.outcome == "captured" and ratio is not None
    # once the speed is seen (level 1.2) the law aims at the middle of the US layer (0.01 rad) while the robot is
    # beyond that game's y_c (0.8-1.2 s): measured 0.0054-0.0058 rad, the slow wheel >= 0.95 of full speed
    assert _bearings(r, 0.8, 1.2).max() < 0.8 * 0.01
    assert 0.0 < _rb.FASTER_US_SHARE < 1.0


def test_at_the_layer_edge_the_faster_evader_drifts_and_the_robot_turns_after_it(monkeypatch):
    monkeypatch.setattr(_rb, "FASTER_ON_US", False)
    r, _ = _play()
    assert r.outcome == "captured"
    # (main before FASTER_ON_US: 0.0108-0.0118 rad past the layer's edge, the slow wheel down to 0.89: speed lost)
    assert _bearings(r, 0.8, 1.2).min() > 0.01


def test_the_assumed_speed_and_a_noisy_evader_keep_the_us_layer():
    # level 0 (the evader no faster than assumed), off the US, or a boundary layer wider than the US layer (a
    # noisy evader: its dead band stays): the US layer's half-width stays the law's target
    pol = _rb.RobustCapturePolicy.__new__(_rb.RobustCapturePolicy)
    pol._band = 0.010001
    for lev, w, eps, want in ((0, 0.01, 0.0, False), (2, 0.01, 0.0, True), (2, 0.0, 0.0, False),
                              (2, 0.05, 0.0, False), (2, 0.01, 0.05, False), (2, 0.01, 0.005, True)):
        pol._lev = lev
        pol._eps = eps
        assert pol._faster_on_us(w, 1.0) is want, (lev, w, eps)
