"""``ddr_pursuit.runtime.run`` over CAN: option checks before anything opens, the shared record."""
import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime import CanOptions, RunOptions, run


def test_a_run_records_the_sim_runners_columns(run_rig):
    from ddr_pursuit.runtime.record import COLUMNS
    s, result = run_rig("can", bus="virtual:cols", scenario="fig3.8", seconds=0.2)
    assert result.data.shape[1] == len(COLUMNS) and s["steps"] == len(result.data)


@pytest.mark.parametrize("kw", [
    dict(lockstep=True, sil=False),
    dict(can=CanOptions(drop_rate=0.1), sil=False),
    dict(can=CanOptions(drop_rate=1.0)),
    dict(rate_hz=0.5),
    dict(rate_hz=1e9),
    dict(seconds=-1.0),
    dict(seconds=1e308),
    dict(can=CanOptions(bus="vcan0")),
    dict(can=CanOptions(drive="nosuch")),
    dict(can=CanOptions(drive="odrive", nodes=(0, 64))),
    dict(scenario="nosuch"),
    dict(transport="nosuch"),
])
def test_bad_options_are_refused_before_anything_opens(kw):
    with pytest.raises(ParameterError):
        run(RunOptions(**kw))


def test_no_drive_answering_reports_a_finite_bus_load(run_rig):
    s, _ = run_rig("can", bus="virtual:nobody", sil=False, clock="wall", arm_timeout_s=0.2, seconds=1.0,
                   scenario="fig3.8")
    assert s["outcome"] == "halted" and s["exit_status"] == 1 and "arming timed out" in s["halt_reason"]
    assert 0.0 <= s["bus"]["bus_load"] < 0.05  # was 2 351 400 000 % (the load over 1 ns of game time)
