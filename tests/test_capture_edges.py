"""Named edge cases and properties of the exact classifier (CaptureGame)."""
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.capture import CaptureDecision, CaptureGame
from ddr_pursuit.controller.errors import ParameterError, StateError
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import BACKWARD, CCW, CW, FORWARD, STOP

P = CaptureParams(1.0, 0.5, 1.0, 1.0)
G = CaptureGame(P)
SPLIT = CaptureGame(CaptureParams(1.0, 0.787, 1.0, 1.0))
TABLE = G.table()


def test_state_exactly_on_the_capture_circle_is_captured():
    for k in range(8):
        a = k * math.pi / 4
        x, y = P.l * math.sin(a), P.l * math.cos(a)
        x, y = x * (1 - 1e-15), y * (1 - 1e-15)
        d = G.classify(x, y)
        assert d == CaptureDecision("captured", None, None, STOP, 0.0, True)
        assert G.value(x, y) == 0.0
    assert G.classify(0.0, 1.0).region == "captured"
    assert G.value(0.0, 0.0) == 0.0


def test_on_the_y_axis():
    d = G.classify(0.0, 1.5)
    assert (d.region, d.control, d.quadrant) == ("I", FORWARD, 1)
    d = G.classify(0.0, 3.0)
    assert (d.region, d.surface, d.control) == ("III", "US", FORWARD)
    d = G.classify(0.0, -3.0)
    assert (d.region, d.surface, d.control, d.quadrant) == ("III", "US", BACKWARD, 4)
    # singular US: the evader leaves the axis at atan(b/y); below y_c it runs straight away
    assert G.evader_heading(0.0, 3.0) == pytest.approx(math.atan2(P.b, 3.0))
    assert G.evader_heading(0.0, 1.5) == 0.0
    assert abs(G.evader_heading(0.0, -3.0)) == pytest.approx(math.pi - math.atan2(P.b, 3.0))
    # splitting barrier: beyond y_c on the axis the evader escapes
    assert SPLIT.classify(0.0, 1.2).region == "I"
    assert SPLIT.classify(0.0, 1.3).region == "escape" and SPLIT.value(0.0, 1.3) == math.inf


def test_on_the_x_axis_dispersal_surface_is_a_seeded_coin():
    def draws(seed):
        g = CaptureGame(P, seed=seed)
        return [g.classify(1.5, 0.0).control for _ in range(64)]
    a, b = draws(1), draws(1)
    assert a == b  # reproducible from the seed
    assert set(a) == {CW, CCW}  # both senses are played
    assert 16 < a.count(CW) < 48
    d = G.classify(-1.5, 0.0)
    assert d.surface == "DS" and d.region in ("II", "III") and d.quadrant == 2
    assert G.classify(1.2, 0.0).region == "II"
    v = G.value(1.5, 0.0)
    assert G.value(-1.5, 0.0) == v
    assert G.value(1.5, 1e-9) == pytest.approx(v) and G.value(1.5, -1e-9) == pytest.approx(v)


def test_very_far_away_turns_towards_the_evader_with_finite_value():
    for x, y, c in ((1e4, 1e4, CW), (-1e4, 1e4, CCW), (1e4, -1e4, CCW), (-1e4, -1e4, CW)):
        d = G.classify(x, y)
        assert d.control == c and d.region == "III" and d.pursuer_wins
        assert math.isfinite(d.time_to_capture) and d.time_to_capture > 1e4 / (P.vp_max - P.ve_max) * 0.99
    assert G.classify(1e4, 0.0).surface == "DS"


def test_nan_and_inf_raise_state_error():
    for bad in (float("nan"), float("inf")):
        with pytest.raises(StateError):
            G.classify(bad, 1.0)
        with pytest.raises(StateError):
            G.value(1.0, bad)
        with pytest.raises(StateError):
            G.evader_heading(bad, bad)
    assert issubclass(StateError, ValueError)


def test_bad_parameters_raise():
    with pytest.raises(ParameterError):
        CaptureParams(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ParameterError):
        CaptureParams(1.0, 0.5, 1.0, 0.5)
    with pytest.raises(ParameterError):
        CaptureGame(P, us_band=float("nan"))


def test_splitting_barrier_region_one_and_escape():
    d = SPLIT.classify(0.05, 1.15)
    assert d.region == "I" and d.pursuer_wins and d.control == FORWARD
    d = SPLIT.classify(2.0, 2.0)
    assert d.region == "escape" and not d.pursuer_wins and d.time_to_capture is None and d.control == CW


REGIONS = {"I", "II", "III", "captured", "escape"}


@settings(max_examples=120, deadline=None)
@given(st.floats(-6, 6, allow_nan=False), st.floats(-6, 6, allow_nan=False),
       st.sampled_from([(1.0, 0.5, 1.0, 1.0), (1.0, 0.3, 1.0, 1.0), (1.3, 0.4, 0.6, 1.1), (1.0, 0.787, 1.0, 1.0),
                        (2.0, 1.2, 0.3, 0.8)]))
def test_every_finite_state_has_a_region_a_control_and_no_nan(x, y, prm):
    g = CaptureGame(CaptureParams(*prm))
    d = g.classify(x, y)
    assert d.region in REGIONS
    assert d.control in (FORWARD, BACKWARD, CW, CCW, STOP)
    assert (d.control == STOP) == (d.region == "captured")
    assert (d.quadrant is None) == (d.region == "captured")
    v = g.value(x, y)
    assert not math.isnan(v) and v >= 0.0
    assert (v == math.inf) == (d.region == "escape") == (not d.pursuer_wins)
    if d.time_to_capture is not None:
        assert math.isfinite(d.time_to_capture) and d.time_to_capture == pytest.approx(v)
    h = g.evader_heading(x, y)
    assert math.isfinite(h) and -math.pi <= h <= math.pi


def _cli(capsys, *args):
    from ddr_pursuit.runtime.cli import main
    rc = main(["decide", "capture", *args])
    return rc, capsys.readouterr()


def test_cli_decide_capture_json(capsys):
    rc, out = _cli(capsys, "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "1.2", "--y", "1.2", "--json")
    assert rc == 0
    d = json.loads(out.out)
    assert d["region"] == "III" and d["quadrant"] == 1 and d["surface"] is None
    assert d["control"] == "cw" and d["pursuer_wins"] is True and d["barrier_splits_space"] is False
    assert d["time_to_capture"] == pytest.approx(3.1073, abs=1e-3)
    rc, out = _cli(capsys, "--vp", "1", "--ve", "0.787", "--b", "1", "--l", "1", "--x", "2", "--y", "2", "--json")
    d = json.loads(out.out)
    assert rc == 0 and d["time_to_capture"] is None and d["pursuer_wins"] is False and d["barrier_splits_space"]


def test_cli_decide_capture_human(capsys):
    rc, out = _cli(capsys, "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "0", "--y", "-3")
    assert rc == 0 and "backward" in out.out and "pursuer wins" in out.out


@pytest.mark.parametrize("args", [
    ("--vp", "1", "--ve", "1", "--b", "1", "--l", "1", "--x", "2", "--y", "2"),
    ("--vp", "1", "--ve", "0.5", "--b", "1", "--l", "0.5", "--x", "2", "--y", "2"),
    ("--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "nan", "--y", "2"),
    ("--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "0.5", "--y", "0.5"),
])
def test_cli_decide_capture_bad_input_exits_2_with_one_line(capsys, args):
    rc, out = _cli(capsys, *args)
    assert rc == 2 and out.out == "" and out.err.count("\n") == 1


@settings(max_examples=100, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False), st.floats(allow_nan=False, allow_infinity=False))
def test_any_finite_float_state_is_answered_without_nan_or_exception(x, y):
    d = G.classify(x, y)
    assert d.region in REGIONS and d.control in (FORWARD, BACKWARD, CW, CCW, STOP)
    assert d.time_to_capture is not None and math.isfinite(d.time_to_capture)
    assert math.isfinite(G.evader_heading(x, y))


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
def test_table_lookup_never_raises_and_returns_a_code(x, y):
    t = TABLE
    c = t.control(x, y)
    assert c in (FORWARD, BACKWARD, CW, CCW, STOP)
    if not (math.isfinite(x) and math.isfinite(y)):
        assert c == STOP


def test_far_field_form_joins_the_arc_solution():
    from ddr_pursuit.controller.capture.quadrant1 import FAR_FIELD
    r0 = FAR_FIELD * (P.l + P.b)
    for phi in (0.3, 0.8, 1.4):
        a = G.value(0.999999 * r0 * math.sin(phi), 0.999999 * r0 * math.cos(phi))
        b = G.value(1.000001 * r0 * math.sin(phi), 1.000001 * r0 * math.cos(phi))
        assert b == pytest.approx(a, rel=1e-5)
