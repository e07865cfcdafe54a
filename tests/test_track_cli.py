"""``ddr-pursuit decide track`` / ``decide band`` through the real dispatcher."""
from __future__ import annotations

import json

import pytest

import ddr_pursuit.runtime.commands.decide as decide
from ddr_pursuit.runtime.cli import main


@pytest.fixture(autouse=True)
def _only_my_games(monkeypatch):
    # decide imports every game's module to build its sub-parsers; keep this test to track/band
    monkeypatch.delitem(decide._GAMES, "capture", raising=False)


def run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_track_json_fig_3_8(capsys):
    rc, out, _ = run(["decide", "track", "--vp", "1", "--ve", "0.41", "--b", "1", "--L", "1",
                      "--theta", "40", "--phi", "180", "--json"], capsys)
    assert rc == 0
    d = json.loads(out)
    assert d["pursuer_wins"] is True and d["M"] < 0
    assert d["critical_ratio"] == pytest.approx(0.4226, abs=5e-5)
    assert isinstance(d["u2_star_deg"], float)
    assert abs(d["wheel_left"]) <= 1 and abs(d["wheel_right"]) <= 1


def test_track_evader_wins_and_perpendicular_is_valid_json(capsys):
    rc, out, _ = run(["decide", "track", "--vp", "1", "--ve", "0.43", "--b", "1", "--L", "1",
                      "--theta", "40", "--phi", "180", "--json"], capsys)
    assert rc == 0 and json.loads(out)["pursuer_wins"] is False
    rc, out, _ = run(["decide", "track", "--vp", "1", "--ve", "0.2", "--b", "1", "--L", "1",
                      "--theta", "90", "--phi", "0", "--json"], capsys)
    d = json.loads(out)
    assert rc == 0 and d["critical_ratio"] == 0.0 and d["min_pursuer_speed"] is None and d["M"] > 0


def test_band_json_fig_4_2(capsys):
    rc, out, _ = run(["decide", "band", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "2",
                      "--delta", "40", "--json"], capsys)
    assert rc == 0
    d = json.loads(out)
    assert d["pursuer_controls"] is True and d["M"] < 0
    assert d["L_o_star"] == 1.0 and d["L_o_star_unclamped"] == pytest.approx(0.57735, abs=1e-5)
    assert 40 < d["delta_star_deg"] < 60 and d["T_star"] == pytest.approx(0.1)


def test_human_output_is_text(capsys):
    rc, out, _ = run(["decide", "band", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "2", "--delta", "40"], capsys)
    assert rc == 0 and "delta*(L)" in out


@pytest.mark.parametrize("argv", [
    ["decide", "track", "--vp", "1", "--ve", "1", "--b", "1", "--L", "1", "--theta", "0", "--phi", "0"],
    ["decide", "track", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "0.5", "--theta", "0", "--phi", "0"],
    ["decide", "track", "--vp", "nan", "--ve", "0.5", "--b", "1", "--L", "1", "--theta", "0", "--phi", "0"],
    ["decide", "band", "--vp", "0.4", "--ve", "0.5", "--b", "1", "--L", "2", "--delta", "0"],
    ["decide", "band", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "0.9", "--delta", "0"],
    ["decide", "band", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "2", "--delta", "inf"],
    ["decide", "band", "--vp", "1", "--ve", "0.5", "--b", "1", "--L", "2", "--delta", "0", "--eps", "0"],
])
def test_bad_input_is_one_line_exit_2(argv, capsys):
    rc, out, err = run(argv, capsys)
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err and out == ""
