"""Chapter 6 scenarios (Figs. 6.10-6.17, capture-default) and optimal-vs-optimal exactness."""
import math

import pytest

from ddr_pursuit.controller.capture import CaptureGame
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.scenarios import Scenario

CAPTURE = [n for n in scenarios.names() if scenarios.get(n).game == "capture"]


@pytest.mark.parametrize("name", CAPTURE)
def test_capture_scenario_ends_with_the_thesis_outcome(name):
    sc = scenarios.get(name)
    r = runner.run(sc, dt=0.01)
    assert r.outcome == sc.expected
    assert r.predicted_outcome == ("escaped" if sc.expected == "escaped" else "captured")
    if r.outcome == "escaped":
        assert r.col("d").min() > sc.params.l


def test_fig6_17_deviating_evader_is_caught_sooner_than_the_value():
    opt = runner.run(scenarios.get("fig6.13"), dt=0.005)
    dev = runner.run(scenarios.get("fig6.17"), dt=0.005)
    assert dev.outcome == "captured"
    assert dev.capture_time < opt.capture_time
    assert opt.capture_time == pytest.approx(3.71, rel=0.01)  # the thesis's time-optimal 3.71 s


#: one start per region of the first quadrant (Vp = 1, Ve = 0.5, b = l = 1), mirrored to all four
Q1_STARTS = {"I": (0.3, 1.3), "II": (1.2, 0.5), "III": (2.5, 1.0)}
P = CaptureParams(1.0, 0.5, 1.0, 1.0)


def _start(x, y, evader="capture-optimal", pursuer="optimal"):
    return Scenario(name="t", title="t", game="capture", params=P, pursuer_pose=(0.0, 0.0, math.pi / 2),
                    evader_xy=(x, y), evader=evader, pursuer=pursuer, duration=15.0, expected="captured")


@pytest.mark.parametrize("region", sorted(Q1_STARTS))
@pytest.mark.parametrize("quadrant", [1, 2, 3, 4])
def test_both_optimal_capture_time_equals_the_value(region, quadrant):
    sx, sy = {1: (1, 1), 2: (-1, 1), 3: (-1, -1), 4: (1, -1)}[quadrant]
    x, y = Q1_STARTS[region]
    x, y = sx * x, sy * y
    game = CaptureGame(P)
    c = game.classify(x, y)
    assert (c.region, c.quadrant) == (region, quadrant)
    r = runner.run(_start(x, y), dt=0.01)  # through controller.loop (policy table)
    assert r.outcome == "captured"
    assert r.capture_time == pytest.approx(c.time_to_capture, rel=0.01)


def test_fig6_12_thesis_pursuer_shows_the_T1_T2_T3_cycle_and_never_captures():
    r = runner.run(scenarios.get("fig6.12"), dt=0.01)
    assert r.outcome == "escaped"
    assert r.col("d").min() > 1.0
    modes = [m for t, w, m in r.events if w == "evader"]
    assert modes[:4] == ["T1", "T2", "T3", "T1"]
    assert modes.count("T2") >= 3  # the cycle repeats


def test_fig6_15_goes_region_III_then_universal_surface_then_region_I():
    from ddr_pursuit.sim.runner import games_for, summarize
    sc = scenarios.get("fig6.15")
    # the thesis's bang-bang law (the robust default's continuous turn brushes region II on the way)
    r = runner.run(sc, dt=0.01, pursuer_options={"capture_options": {"policy": "exact"}})
    s = summarize(r, games=games_for(sc))
    regions = [e["region"] for e in s["regions"]]
    assert regions[0] == "III/DS" and regions[-2:] == ["I", "captured"]  # from the x-axis to region I
    assert "III/US" in regions and set(regions) <= {"III/DS", "III", "III/US", "I", "captured"}
    assert regions.index("III/US") < regions.index("I")
    modes = [e[2] for e in r.events if e[1] == "pursuer"]
    assert modes[:2] in (["cw", "forward"], ["ccw", "backward"])
    assert r.capture_time == pytest.approx(r.predicted_time, rel=0.005)


def test_dispersal_surface_start_is_seeded_mixed_and_symmetric():
    import numpy as np
    sc = scenarios.get("fig6.13")
    a = runner.run(sc, seed=5)
    runner.run(sc, seed=6)  # another run in between must not change the next one
    b = runner.run(sc, seed=5)
    assert np.array_equal(a.data, b.data)
    by_sense: dict[str, set[float]] = {"cw": set(), "ccw": set()}
    for seed in range(8):
        r = runner.run(sc, seed=seed)
        by_sense[r.events[0][2]].add(round(r.capture_time, 9))
    assert by_sense["cw"] and by_sense["ccw"]  # both rotation senses are optimal on the DS (thesis 6.6.3)
    assert by_sense["cw"] == by_sense["ccw"]  # mirror images: the same capture times either way
    times = by_sense["cw"]
    # the seeds differ by the evader's own mixed choice, a tick or two of the 10 ms lockstep at most
    assert max(times) - min(times) <= 2.5 * sc.dt
