"""The partition table next to region I's boundary: the exact test decides there, not a cell's centre."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.capture.table import EDGE_CELLS, edge_flags
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import FORWARD

_SETS = ((0.5, 1.0), (0.7, 1.0), (0.9, 0.5), (0.95, 0.25))
_TABLES = {}


def _table(ve: float, b: float):
    if (ve, b) not in _TABLES:
        g = CaptureGame(CaptureParams(1.0, ve, b, 1.0))
        _TABLES[ve, b] = (g, CapturePolicyTable.build(g, value_resolution=0))
    return _TABLES[ve, b]


@pytest.mark.parametrize("ve, b, x, y", [
    # (1, 0.7, 1, 1) from (0.3, 1.15): the optimal path runs along the transition surface within a
    # cell of it; the centre-sampled cells said CW here (+1.94 % of the value through the loop at 100 Hz)
    (0.7, 1.0, 0.1437, 1.2800), (0.7, 1.0, 0.1481, 1.2754), (0.7, 1.0, 0.1607, 1.2603),
    # thesis-notes finding 21: the tip of region I at (1, 0.9, 0.5, 1), where the table said CCW
    (0.9, 0.5, -0.0317, 1.0951),
])
def test_states_the_centre_rule_put_outside_region_one_drive_straight(ve, b, x, y):
    g, t = _table(ve, b)
    assert g.classify(x, y).region == "I"
    assert t.control(x, y) == g.control(x, y) == FORWARD


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_SETS), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_table_equals_the_exact_classifier_everywhere(ab, u, w):
    """Oracle: ``CaptureGame.control`` (closed-form region-I test), including next to every surface."""
    g, t = _table(*ab)
    x, y = u * 1.05 * t.half_width, w * 1.05 * t.half_width
    if x * x + y * y <= 1.0 or y == 0.0:  # captured; the DS draws a coin
        return
    assert t.control(x, y) == g.control(x, y)


def test_dense_band_along_the_boundary_agrees():
    # every state on a 1 mm grid around the (1, 0.7, 1, 1) switch region, where the path runs
    g, t = _table(0.7, 1.0)
    bad = [(x, y) for x in np.arange(0.0, 0.3, 0.001) for y in np.arange(1.15, 1.45, 0.001)
           if x * x + y * y > 1.0 and t.control(x, y) != g.control(x, y)]
    assert bad == []


def test_edge_flags_mark_the_band_around_a_change_and_nothing_else():
    cells = np.zeros((12, 12), dtype=np.uint8)
    cells[:, :6] = 1  # a vertical boundary between columns 5 and 6
    f = edge_flags(cells)
    cols = sorted({int(i) for i in np.nonzero(f)[1]})
    assert cols == list(range(6 - EDGE_CELLS, 6 + EDGE_CELLS))
    assert not edge_flags(np.ones((5, 5), dtype=np.uint8)).any()  # the table's border is no boundary
    assert not edge_flags(np.zeros((5, 5), dtype=np.uint8)).any()


def test_the_evaders_search_finds_no_standoff_against_the_table_pursuer_at_the_tip():
    """Thesis-notes finding 21: at (1, 0.9, 0.5, 1) from (0, 1.45) the evader's best response held
    the 200 Hz table pursuer off until the time limit (44.3 s against V = 12.77 s) through the cells
    at region I's tip; with the exact test there it finds nothing beyond the value."""
    import tools.best_response as br
    p = CaptureParams(1.0, 0.9, 0.5, 1.0)
    g = CaptureGame(p)
    v = g.value(0.0, 1.45)
    base = br.simulate(p, 0.0, 1.45, br.library_pursuer(p, 0.005, g, source="table"),
                       br.library_evader(p, g, period=0.005), h=0.005, t_max=3 * v + 5, seg=v / 12)
    assert base.time == pytest.approx(v, rel=0.005)
    te, _ = br.evader_best_response(p, 0.0, 1.45, base, h=0.005, seg=v / 12, budget=120, game=g, source="table")
    assert te < 1.005 * v
