"""Coarse version of the chapter-6 check: where the numerical game value confirms the thesis, and where not."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import BACKWARD, FORWARD
from tools.hji.refine import refine_capture
from tools.theory_check import (compare_capture, format_capture_report, numeric_decision,
                                plot_capture_difference)

HALF = CaptureParams(1.0, 0.5, 1.0, 1.0)   # the thesis's example: capture everywhere
FAST = CaptureParams(1.0, 0.787, 1.0, 1.0)  # barrier reaches the y-axis: escape beyond it


@pytest.fixture(scope="module")
def ref_half():
    return refine_capture(HALF, h0=0.2, n_levels=3)


@pytest.fixture(scope="module")
def ref_fast():
    return refine_capture(FAST, h0=0.2, n_levels=3)


class _DistanceBoundGame:
    """Stand-in analytic game: the distance lower bound, forward ahead, backward behind."""

    def __init__(self, p):
        self.p = p

    def value(self, x, y):
        return (math.hypot(x, y) - self.p.l) / (self.p.vp_max - self.p.ve_max)

    def classify(self, x, y):
        class C:
            region = "I" if y >= 0 else "II"
            surface = "US" if x == 0 and y > 0 else None
            control = FORWARD if y >= 0 else BACKWARD
        return C()


def test_value_on_the_y_axis_below_y_c_is_the_straight_chase(ref_half):
    # Region I on the axis (thesis 6.26 with s = 0): V = (d - l)/(Vp - Ve) for l < d <= y_c = 2.
    fine = ref_half.levels[-1]
    d = np.array([1.4, 1.6, 1.8, 2.0])
    v = fine.value(np.zeros_like(d), d)
    assert np.all(np.abs(v - (d - 1.0) / 0.5) < 0.08)


def test_value_on_the_universal_surface_exceeds_the_thesis_and_grows_with_refinement(ref_half):
    # Finding (docs/theory-check.md): above y_c the evader gains by leaving the axis, so the
    # game value exceeds (d - l)/(Vp - Ve); the excess grows as the grid is refined.
    vals = [float(s.value(0.0, 3.0)) for s in ref_half.levels]
    assert vals[0] < vals[1] < vals[2]
    assert vals[-1] - 4.0 > vals[-1] - vals[-2]


def test_decision_capture_everywhere_at_half_speed(ref_half):
    x = np.array([0.0, 0.0, 1.5, 2.0, 0.5, 2.5])
    y = np.array([2.0, 3.0, 1.5, 0.0, -2.5, -2.0])
    assert set(numeric_decision(ref_half, x, y)) == {"capture"}


def test_decision_escape_beyond_the_barrier_at_0787(ref_fast):
    x = np.array([0.0, 0.0, 1.5, 2.0])
    y = np.array([2.0, 3.0, 1.5, 0.0])
    assert set(numeric_decision(ref_fast, x, y)) == {"escape"}
    # Between the usable part and the barrier (y < y_c = 1.27) the DDR still captures.
    assert numeric_decision(ref_fast, np.array([0.3]), np.array([1.05]))[0] == "capture"


def test_comparison_statistics_and_controls(ref_half):
    cmp = compare_capture(HALF, ref_half, game=_DistanceBoundGame(HALF))
    stats = cmp.region_stats()
    assert set(stats) == {"I", "II", "all"}
    # The stand-in is a lower bound of the value: the numerical value is never far below it.
    assert np.nanmin(cmp.diff) > -0.3
    assert stats["all"]["n"] == cmp.x.size and stats["all"]["max_abs"] > 0.0
    on_axis = (cmp.x == 0.0) & ~cmp.tie
    assert np.all(cmp.ctrl_num[on_axis] == cmp.ctrl_ana[on_axis])  # forward ahead, backward behind
    assert "US" in cmp.surface_stats()
    text = format_capture_report(cmp)
    assert "region" in text and "decision" in text
    assert "nan" not in text.lower()  # an undefined share is '-', never 'nan%'


def test_an_undefined_share_prints_as_a_dash():
    from tools.theory_check import _pct
    assert _pct(float("nan"), 8, 1) == "        -" and _pct(0.5, 8, 1) == "    50.0%"


def test_difference_plot_is_written(ref_half, tmp_path):
    cmp = compare_capture(HALF, ref_half, game=_DistanceBoundGame(HALF))
    out = tmp_path / "diff.png"
    plot_capture_difference(cmp, str(out))
    assert out.stat().st_size > 10_000


def test_analytic_value_and_controls_agree_with_the_numerical_game(ref_half):
    cmp = compare_capture(HALF, ref_half)  # the real controller.capture.CaptureGame
    stats = cmp.region_stats()
    for region in ("I", "II", "III"):
        assert stats[region]["median_abs"] < 0.1, region  # coarse grids: error ~0.1 s
        assert stats[region]["control_agree"] >= 0.95, region
    assert abs(cmp.surface_stats()["US"]["median_signed"]) < 0.1
    assert cmp.decision_confusion()["capture->escape"] == 0


def test_check_capture_command_json(capsys):
    import json

    from tools.cli import main  # the product CLI plus the workshop's check

    argv = ["check", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--h", "0.25", "--refine", "2",
            "--json"]
    rc = main(argv)
    out = json.loads(capsys.readouterr().out)
    assert out["h"] == [0.25, 0.125] and "I" in out["regions"] and out["regions"]["all"]["n"] > 100
    # even this coarse pair of grids agrees: 95.2 % of the 332 points within the error estimate, every
    # capture/escape decision the same; exit 0 is that verdict
    share = out["regions"]["all"]["share_beyond_error"]
    assert rc == 0 and out["agree"] is True and 1.0 - share >= 0.9 and out["decision_agreement"] == 1.0
    # asked for more agreement than those grids have (99 %), the same figures are a disagreement: exit 1
    rc = main(argv + ["--agree", "0.99"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and out["agree"] is False and 1.0 - out["regions"]["all"]["share_beyond_error"] < 0.99


@pytest.mark.parametrize("argv", [["--ve", "1.5"], ["--refine", "9"], ["--h", "-1"]])
def test_check_capture_bad_input_is_one_line_exit_2(argv, capsys):
    from tools.cli import main  # the product CLI plus the workshop's check

    base = {"--vp": "1", "--ve": "0.5", "--b": "1", "--l": "1", "--h": "0.25", "--refine": "1"}
    for k, v in zip(argv[::2], argv[1::2]):
        base[k] = v
    args = ["check", "capture"] + [t for kv in base.items() for t in kv]
    assert main(args) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_numerical_value_on_the_us_is_closer_to_the_conjecture_than_to_the_thesis(ref_half):
    from tools.theory_check import us_value_conjecture

    v = float(ref_half.levels[-1].value(0.0, 3.0))
    conj = us_value_conjecture(HALF, 3.0)
    assert conj == pytest.approx(4.175, abs=2e-3)
    assert abs(v - conj) < abs(v - 4.0)
    assert us_value_conjecture(HALF, 1.8) == pytest.approx(1.6)
    assert math.isinf(us_value_conjecture(FAST, 2.0))  # closes nowhere beyond y_c: escape


def test_a_full_disk_leaves_no_partial_difference_plot(ref_half, tmp_path, monkeypatch):
    import errno

    from matplotlib.figure import Figure

    def full(self, fname, *a, **kw):
        with open(fname, "wb") as f:
            f.write(b"\x89PNG partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(Figure, "savefig", full)
    cmp = compare_capture(HALF, ref_half, game=_DistanceBoundGame(HALF))
    with pytest.raises(OSError):
        plot_capture_difference(cmp, str(tmp_path / "diff.png"))
    assert list(tmp_path.iterdir()) == []
