"""sim.sensing.Sensing: the whole observation late by whole periods, Gaussian evader noise."""
import math
import statistics

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.sim.evader import Observation
from ddr_pursuit.sim.sensing import Sensing


def _obs(t, k):
    o = Observation()
    o.t, o.xp, o.yp, o.thp, o.xe, o.ye = t, k, 2.0 * k, 0.1 * k, 10.0 + k, -k
    return o


@given(st.integers(0, 12), st.lists(st.floats(-100, 100), min_size=1, max_size=40))
@settings(max_examples=60, deadline=None)
def test_observation_is_the_one_delay_periods_ago_and_the_start_before(steps, xs):
    s = Sensing(delay=steps * 0.01, dt=0.01)
    assert s.steps == steps
    for n, x in enumerate(xs):
        o = Observation()
        o.t, o.xe, o.xp = n * 0.01, x, -x
        out = s.observe(o)
        src = xs[n - steps] if n >= steps else xs[0]
        assert out.xe == src and out.xp == -src
        assert out.t == o.t  # it reaches the pursuer now


def test_zero_delay_and_noise_is_the_identity():
    s = Sensing()
    o = _obs(0.3, 3.0)
    out = s.observe(o)
    assert (out.xp, out.yp, out.thp, out.xe, out.ye) == (o.xp, o.yp, o.thp, o.xe, o.ye)


def test_delay_rounds_to_whole_periods():
    assert Sensing(delay=0.024, dt=0.01).steps == 2
    assert Sensing(delay=0.026, dt=0.01).steps == 3


def test_noise_has_the_given_sigma_on_the_evader_only_and_is_seeded():
    s = Sensing(noise=0.05, seed=3)
    ex, px = [], []
    for k in range(4000):
        out = s.observe(_obs(0.01 * k, 1.0))
        ex.append(out.xe - 11.0)
        px.append(out.xp)
    assert statistics.pstdev(ex) == pytest.approx(0.05, rel=0.08)
    assert abs(statistics.fmean(ex)) < 0.005
    assert set(px) == {1.0}  # the pose is not noisy
    a, b = Sensing(noise=0.05, seed=3), Sensing(noise=0.05, seed=3)
    assert [a.observe(_obs(0, 1)).xe for _ in range(5)] == [b.observe(_obs(0, 1)).xe for _ in range(5)]


def test_reset_restarts_the_delay_line_and_the_noise():
    s = Sensing(delay=0.02, noise=0.01, seed=1)
    first = [s.observe(_obs(0.01 * k, k)).xe for k in range(5)]
    s.reset()
    assert [s.observe(_obs(0.01 * k, k)).xe for k in range(5)] == first


@pytest.mark.parametrize("kw", [{"delay": -0.01}, {"noise": -1.0}, {"delay": math.nan}, {"noise": math.inf},
                                {"dt": 0.0}, {"dt": math.nan}])
def test_bad_values_are_parameter_errors(kw):
    with pytest.raises(ParameterError):
        Sensing(**kw)
