"""A measured robot value handed to the capture law after it is built (``PursuitController.tell_robot``):
what the autopilot's parameters or a bring-up step response say replaces the undeclared default."""
import pytest

from ddr_pursuit.controller.errors import LifecycleError, ParameterError
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.status import MODE_CAPTURE, MODE_TRACK
from ddr_pursuit.runtime.games import build_controller
from ddr_pursuit.runtime.robotfile import loads
from ddr_pursuit.runtime.session_run import _at_rate

_CAPTURE = '[game]\nmode = "capture"\nevader_speed = 0.5\n'


def _controller(text: str = _CAPTURE):
    sc = loads(text).scenario()
    return build_controller(sc, options=_at_rate(sc, 100.0))


def test_a_told_bound_replaces_the_undeclared_default_and_survives_a_reset():
    c = _controller()
    law = c.policies[MODE_CAPTURE]
    assert "accel_max" in law.imp.undeclared and law.imp.accel_max == 6.0
    assert c.tell_robot(accel_max=2.5) == ("capture",)
    assert law.imp.accel_max == 2.5 and "accel_max" not in law.imp.undeclared
    law.reset()
    assert law._amax == 2.5 and law._accel_told


def test_a_told_delay_becomes_the_prediction_horizon():
    c = _controller()
    law = c.policies[MODE_CAPTURE]
    c.tell_robot(delay=0.04)
    assert law.imp.delay == 0.04 and law._delay == 0.04 and "delay" not in law.imp.undeclared
    assert law._handover is False  # a robot with a declared delay is not the ideal one


def test_none_leaves_a_value_as_it_was():
    c = _controller()
    law = c.policies[MODE_CAPTURE]
    c.tell_robot(accel_max=3.0)
    c.tell_robot(delay=None, accel_max=None)
    assert law.imp.accel_max == 3.0 and "delay" in law.imp.undeclared


@pytest.mark.parametrize("bad", [float("nan"), -1.0, float("inf")])
def test_a_bad_value_is_refused_and_changes_nothing(bad):
    c = _controller()
    law = c.policies[MODE_CAPTURE]
    with pytest.raises(ParameterError):
        c.tell_robot(accel_max=bad)
    assert law.imp.accel_max == 6.0 and "accel_max" in law.imp.undeclared


def test_a_delay_beyond_the_built_history_is_refused():
    with pytest.raises(ParameterError, match="at most"):
        _controller().tell_robot(delay=0.4)


def test_the_tracking_game_takes_nothing():
    c = _controller('[game]\nmode = "track"\nevader_speed = 0.3\n')
    assert c.policies[MODE_TRACK] is not None
    assert c.tell_robot(accel_max=2.0) == ()


def test_before_configure_it_is_a_lifecycle_error():
    with pytest.raises(LifecycleError):
        PursuitController().tell_robot(accel_max=1.0)


def test_reconfigure_changes_the_capture_game_and_keeps_the_boxes():
    from dataclasses import replace

    from ddr_pursuit.runtime.games import capture_table
    c = _controller()
    box = c.pose_box
    wider = replace(c.params, b=c.params.b * 2.0)
    c.reconfigure(capture=wider, capture_table=capture_table(wider, 0))
    assert c.params.b == wider.b and c.pose_box is box


def test_reconfigure_refuses_an_unknown_name_and_keeps_the_old_configuration():
    c = _controller()
    b = c.params.b
    with pytest.raises(ParameterError, match="unknown"):
        c.reconfigure(wheel_base=1.0)
    assert c.params.b == b


def test_a_failed_reconfigure_keeps_the_old_configuration():
    c = _controller()
    with pytest.raises(ParameterError):
        c.reconfigure(mode="nonsense")
    assert c._cfg["mode"] == "capture"
    c.configure()  # still configurable as before
