"""Saddle-point checks of the chapter-6 solution in lockstep simulation.

Against the optimal pursuer no evader in the library (nor seeded random deviations)
survives longer than the value; against the optimal evader no baseline pursuer captures
sooner than the value. Tolerance: 1 % of the value plus two control periods.
"""
import math

import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.sim import runner
from ddr_pursuit.sim.pursuers import BASELINES
from ddr_pursuit.sim.scenarios import Scenario

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
DT = 0.01
STARTS = [(1.08, 0.0), (1.2, 0.5), (-2.5, 1.0), (0.3, -1.3), (-1.5, -2.5)]
GAME = CaptureGame(P)


def _sc(xy):
    return Scenario(name="saddle", title="", game="capture", params=P, pursuer_pose=(0.0, 0.0, math.pi / 2),
                    evader_xy=xy, evader="capture-optimal", duration=30.0, expected="captured")


def _tol(v):
    return 0.01 * v + 2 * DT


EVADERS = [("still", {}), ("flee", {}), ("greedy", {}), ("greedy", {"horizon": 2.0}), ("deviate", {}),
           ("sinusoidal", {"heading": 0.3}), ("escape", {})]
EVADERS += [("straight", {"heading": h}) for h in (0.0, math.pi / 2, math.pi, -math.pi / 2, 2.5)]
EVADERS += [("random", {"hold": hold}) for hold in (0.2, 1.0)]


def _cases():
    for xy in STARTS:
        for name, opts in EVADERS:
            for seed in ((0, 1, 2) if name == "random" else (0,)):
                yield pytest.param(xy, name, opts, seed, id=f"{xy}-{name}-{opts}-{seed}")


@pytest.mark.parametrize("xy", STARTS)
def test_both_optimal_meet_the_value(xy):
    opt = runner.run(_sc(xy), dt=DT)
    assert opt.capture_time == pytest.approx(GAME.value(*xy), rel=0.01)


@pytest.mark.parametrize("xy,name,opts,seed", list(_cases()))
def test_no_library_evader_outlives_the_value_against_the_optimal_pursuer(xy, name, opts, seed):
    v = GAME.value(*xy)
    r = runner.run(_sc(xy), dt=DT, evader=name, evader_options=opts, seed=seed)
    assert r.outcome == "captured"
    assert r.capture_time <= v + _tol(v), (r.capture_time, v)


@pytest.mark.parametrize("xy", STARTS)
def test_no_baseline_pursuer_beats_the_value_against_the_optimal_evader(xy):
    v = GAME.value(*xy)
    for name in BASELINES:
        r = runner.run(_sc(xy), dt=DT, pursuer=name)
        if r.capture_time is not None:
            assert r.capture_time >= v - _tol(v), (name, r.capture_time, v)


def test_random_deviations_from_the_optimal_evader_never_help_it():
    """N seeded evaders mixing the optimal heading with random detours (the value is the max)."""
    import random

    from ddr_pursuit.sim import evaders

    class Mixed(evaders.CaptureOptimal):
        name = "mixed-test"

        def __init__(self, ctx, p_random=0.3, hold=0.3):
            super().__init__(ctx)
            self.p, self.hold = p_random, hold

        def reset(self):
            super().reset()
            self._rng = random.Random(self.ctx.seed)
            self._until, self._h = -1.0, None

        def velocity(self, obs):
            if obs.t >= self._until:
                self._until = obs.t + self.hold
                self._h = self._rng.uniform(-math.pi, math.pi) if self._rng.random() < self.p else None
            return self._at(self._h) if self._h is not None else super().velocity(obs)

    evaders.EVADERS["mixed-test"] = Mixed
    try:
        for xy in STARTS[:3]:
            v = GAME.value(*xy)
            for seed in range(6):
                r = runner.run(_sc(xy), dt=DT, evader="mixed-test", seed=seed)
                assert r.outcome == "captured"
                assert r.capture_time <= v + _tol(v), (xy, seed, r.capture_time, v)
    finally:
        del evaders.EVADERS["mixed-test"]
