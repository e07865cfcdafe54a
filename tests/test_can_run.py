"""run_can option checks and the recorded columns."""
import pytest

from bridge.run_can import COLUMNS, CanRunOptions, run_can
from controller.errors import ParameterError


def test_recorded_columns_are_the_sim_runners():
    from sim.runner import COLUMNS as SIM_COLUMNS
    assert COLUMNS == SIM_COLUMNS


@pytest.mark.parametrize("kw", [
    dict(clock="sim", sil=False),
    dict(drop_rate=0.1, sil=False),
    dict(drop_rate=1.0),
    dict(clock="later"),
    dict(rate_hz=0.5),
    dict(seconds=-1.0),
    dict(bus="vcan0"),
    dict(drive="nosuch"),
    dict(scenario="nosuch"),
])
def test_bad_options_are_refused_before_anything_opens(kw):
    with pytest.raises(ParameterError):
        run_can(CanRunOptions(**kw))
