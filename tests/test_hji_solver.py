"""The semi-Lagrangian HJI solver on cases with a known answer."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams
from tools.hji import ddr_far_bounds, ddr_motions, distance_lower_bound, holonomic_motions, solve_min_time
from tools.hji.refine import refine_capture, solve_capture

VP, L = 1.0, 1.0


def _holonomic(ve: float, h: float):
    return solve_min_time(holonomic_motions(VP, 32), ve, L, h, 4.0,
                          lambda r: distance_lower_bound(r, VP, ve, L), vp=VP)


def _holonomic_error(ve: float, h: float) -> tuple[float, float]:
    s = _holonomic(ve, h)
    X, Y = s.grid.mesh()
    r = np.hypot(X, Y)
    m = s.active & (r > L + 0.4) & (r < 3.5)
    e = np.abs(s.V - (r - L) / (VP - ve))[m]
    return float(e.max()), float(np.median(e))


@pytest.fixture(scope="module")
def ddr_half():
    """Vp = 1, Ve = 0.5, b = l = 1 on a coarse grid (the thesis's example)."""
    return solve_capture(CaptureParams(1.0, 0.5, 1.0, 1.0), h=0.1)


def test_holonomic_pursuer_matches_closed_form_pure_pursuit():
    emax, emed = _holonomic_error(0.3, 0.1)
    assert emax < 0.12 and emed < 0.03


def test_holonomic_error_halves_when_the_grid_is_refined():
    e1 = _holonomic_error(0.3, 0.2)[1]
    e2 = _holonomic_error(0.3, 0.1)[1]
    order = math.log2(e1 / e2)
    assert 0.7 < order < 1.5  # first-order scheme


def test_value_is_zero_inside_the_target_and_positive_outside(ddr_half):
    s = ddr_half
    X, Y = s.grid.mesh()
    r = np.hypot(X, Y)
    assert np.all(s.V[r <= 1.0] == 0.0)
    assert np.all(s.V[s.active] > 0.0)


def test_ddr_value_is_symmetric_in_x_and_in_y(ddr_half):
    W = ddr_half.W
    assert np.allclose(W, W[:, ::-1], atol=1e-12, rtol=0)  # x -> -x: mirror, cw <-> ccw
    assert np.allclose(W, W[::-1, :], atol=1e-12, rtol=0)  # y -> -y: forward <-> backward


def test_ddr_value_respects_the_distance_lower_bound(ddr_half):
    s = ddr_half
    X, Y = s.grid.mesh()
    lo = distance_lower_bound(np.hypot(X, Y), 1.0, 0.5, 1.0)
    # Numerical smearing of the target can cost at most about one cell of distance.
    assert np.all(s.V[s.active] >= lo[s.active] - 0.1 / 0.5)


def test_ddr_interior_value_does_not_depend_on_the_outflow_data():
    p = CaptureParams(1.0, 0.5, 1.0, 1.0)
    hi = solve_capture(p, h=0.2, far="upper")
    lo = solve_capture(p, h=0.2, far="lower")
    X, Y = hi.grid.mesh()
    inner = hi.active & (np.hypot(X, Y) <= 2.5)
    assert np.max(np.abs(hi.V[inner] - lo.V[inner])) < 5e-3  # << the O(h) error
    assert np.all(lo.V[hi.active] <= hi.V[hi.active] + 1e-9)  # monotone in the boundary data


@pytest.mark.slow  # three HJI grids down to h/4: a numerical study (~4-6 s)
def test_ddr_refinement_converges_with_shrinking_differences():
    ref = refine_capture(CaptureParams(1.0, 0.5, 1.0, 1.0), h0=0.2, n_levels=3)
    # First order: each halving of h roughly halves the change (measured ratio 0.49 and 0.57).
    assert ref.diffs_median[1] < 0.7 * ref.diffs_median[0]
    assert ref.diffs_max[1] < 0.7 * ref.diffs_max[0]
    assert 0.6 < ref.order < 1.6


def test_ddr_pursuer_drives_forward_ahead_and_backward_behind(ddr_half):
    s = ddr_half
    _, wheels = ddr_motions(1.0, 1.0)
    j_front = s.grid.n + 15  # (0, 1.5): ahead, inside the capture zone of the UP
    j_back = s.grid.n - 15
    i0 = s.grid.n
    assert tuple(wheels[s.policy[j_front, i0]]) == (1.0, 1.0)
    assert tuple(wheels[s.policy[j_back, i0]]) == (-1.0, -1.0)


def test_far_bounds_bracket_and_turn_infinite_when_pure_pursuit_fails():
    lo, hi = ddr_far_bounds(np.array([2.0, 3.0]), 1.0, 0.5, 1.0, 1.0)
    assert np.all(lo < hi) and np.all(np.isfinite(hi))
    _, hi = ddr_far_bounds(np.array([2.0]), 1.0, 0.75, 1.0, 1.0)
    assert np.isinf(hi[0])


@pytest.mark.parametrize("kw", [dict(ve=1.0), dict(ve=-0.1), dict(h=0.0), dict(R=1.1), dict(cfl=5.0)])
def test_bad_solver_input_is_a_value_error(kw):
    args = dict(ve=0.5, h=0.1, R=4.0, cfl=0.9)
    args.update(kw)
    with pytest.raises(ValueError):
        solve_min_time(holonomic_motions(VP, 8), args["ve"], L, args["h"], args["R"],
                       lambda r: r, vp=VP, cfl=args["cfl"])


def test_bad_motion_sample_is_a_value_error():
    with pytest.raises(ValueError):
        ddr_motions(1.0, 1.0, edge_fractions=(1.5,))
    with pytest.raises(ParameterError):
        ddr_motions(-1.0, 1.0)
