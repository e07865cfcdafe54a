"""Self-play through the loop: the real controller (PursuitController, lockstep plant) against the
library's optimal evader, within 1 % of the value (tools/loop_self_play.py, docs/theory-check.md section 12)."""
import math

import pytest

from ddr_pursuit.controller.params import CaptureParams
from tools.loop_self_play import format_worst, play, sweep, sweep_starts, worst_per_set


@pytest.mark.parametrize("ve, b, x, y, hz, before", [
    # region II next to the transition surface: the table's centre-sampled cells said CW in region I
    (0.7, 1.0, 0.3, 1.15, 100.0, 0.0194),
    (0.7, 1.0, -0.3, -1.15, 100.0, 0.0194),
    # on the US at 500 Hz: the evader switched sides at every replan (bearing held on the far side)
    (0.7, 1.0, 0.0, 1.73, 500.0, 0.036),
    (0.9, 0.5, 0.25, 1.41, 500.0, 0.29),
    # behind at 50 Hz, Ve/Vp = 0.9: the estimate's lag held 1.3 mm off the axis with the 3-period gain (+1.0 %, borderline)
    (0.9, 0.5, 0.3, -1.41, 50.0, 0.010),
    # the robust law's continuous turn where its sampled play cost more than 1 % (the ideal robot now plays the
    # exact law everywhere there: controller.capture.robust, _exact_everywhere)
    (0.7, 1.0, 0.3, 1.15, 50.0, 0.3775),
    (0.9, 0.5, 0.0, 1.41, 100.0, 0.2572),
    (0.5, 0.25, 1.2, 1.2, 50.0, 0.0130),
])
def test_loop_self_play_is_within_one_percent_of_the_value(ve, b, x, y, hz, before):
    r = play(CaptureParams(1.0, ve, b, 1.0), x, y, hz)
    assert math.isfinite(r["T"])
    assert abs(r["excess"]) <= 0.01, (r, f"before the fix: {100 * before:+.2f} %")


def test_sweep_rows_and_worst_table():
    p = CaptureParams(1.0, 0.7, 0.5, 1.0)
    starts = sweep_starts(p)
    labels = [s[2] for s in starts]
    assert labels[:2] == ["US", "III near US"] and labels[-1] == "II by the TS"
    rows = sweep([(1.0, 0.7, 0.5, 1.0)], (100.0,), starts=starts[:2])
    assert len(rows) == 2 and all(r["rate"] == 100.0 for r in rows)
    w = worst_per_set(rows)
    assert len(w) == 1 and w[0]["states"] == 2 and w[0][100.0][0] == max((r["excess"] for r in rows), key=abs)
    text = format_worst(w)
    assert "| 0.7 | 0.5 | 2 |" in text and "100 Hz" in text


def test_check_self_play_command(capsys):
    import json

    from tools.cli import main  # the product CLI plus the workshop's check

    assert main(["check", "self-play", "--ve", "0.7", "--b", "0.25", "--rates", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["runs"]) == 6 and out["worst"][0]["states"] == 6
    assert all(abs(r["excess"]) <= 0.01 for r in out["runs"])
    # the exit status follows the tolerance: no game lands exactly on the value
    assert main(["check", "self-play", "--ve", "0.7", "--b", "0.25", "--rates", "100", "--tol", "0"]) == 1
    capsys.readouterr()
    assert main(["check", "self-play", "--ve", "0.787", "--b", "1", "--rates", "100"]) == 1  # no capture state
    assert main(["check", "self-play", "--rates", "0"]) == 2
    assert main(["check", "self-play", "--tol", "1.5"]) == 2
