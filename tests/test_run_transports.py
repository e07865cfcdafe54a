"""Every game over every transport for one simulated second, from the one runtime.

Virtual CAN with each drive profile, MAVLink over loopback (simulated autopilot in
lockstep), the in-process plant. Each run must start, play and end with the game's
own verdict (this would have caught the ``goal_L`` keyword that crashed the band
game on both bridges at configure).
"""
import pytest

from ddr_pursuit.bridge.can.drive import drive_names
from ddr_pursuit.runtime.games import names as game_names
from ddr_pursuit.sim import scenarios

#: one scenario per game: its verdict after 1 s on every transport, from the lockstep sim
GAME_SCENARIO = {"capture": "capture-default", "track": "fig3.8", "band": "fig4.2"}
TRANSPORTS = [("can", d) for d in drive_names()] + [("mavlink", None), ("plant", None)]


def test_every_game_has_a_scenario_here():
    assert set(GAME_SCENARIO) == set(game_names())


@pytest.fixture(scope="module")
def reference():
    from ddr_pursuit.sim import runner
    return {g: runner.run(scenarios.get(n), duration=1.0) for g, n in GAME_SCENARIO.items()}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("game", sorted(GAME_SCENARIO))
@pytest.mark.parametrize("transport, drive", TRANSPORTS, ids=[f"{t}-{d}" if d else t for t, d in TRANSPORTS])
def test_one_simulated_second_of_every_game_over_every_transport(run_rig, reference, game, transport, drive):
    kw = {"drive": drive, "bus": f"virtual:every-{game}-{drive}"} if drive else {}
    s, result = run_rig(transport, scenario=GAME_SCENARIO[game], seconds=1.0, **kw)
    ref = reference[game]
    assert s["exit_status"] == 0 and s["end"] == "time limit", s
    assert s["game"] == game and s["outcome"] == ref.outcome
    assert s["steps"] >= 95 and result.data[-1, 0] == pytest.approx(1.0, abs=0.03)
    # the same game on the same start: the trajectories agree within the feedback delay
    assert s["final_distance"] == pytest.approx(float(ref.col("d")[-1]), abs=0.05)
    if transport == "mavlink":
        assert s["sil"]["outcome"] == ref.outcome and s["lockstep_timeouts"] == 0
