"""The record's ``/ddr/game``: the game the run actually played, after the vehicle fit at connect.

A robot file that turns faster than a stock Rover (Vp 1.95 m/s, b 0.19 m: a 10.3 rad/s pivot against
ATC_STR_RAT_MAX 120 deg/s) is run against the simulated autopilot with the stock limits (wall clock, loopback):
the law is rebuilt for b' = Vp / 2.09 rad/s at connect, after ``/ddr/config`` was written. The record says so
(``/ddr/game``), ``replay`` summarises and draws with the played game, and the record still opens, every
channel, in Foxglove Studio's own MCAP loader and the ``mcap`` reader."""
from __future__ import annotations

import json
import math

import pytest
from test_record_foxglove import CHANNELS, foxglove_open, node_modules  # noqa: F401  (the oracle's fixture)

from ddr_pursuit.runtime.commands import replay
from ddr_pursuit.runtime.record_format import SCHEMAS, TOPICS
from ddr_pursuit.runtime.record_read import Record, read_record

VP, B, W = 1.95, 0.19, math.radians(120.0)   # the file's speed [m/s], half track [m]; stock ATC_STR_RAT_MAX [rad/s]

FILE = f"""[robot]
wheel_radius = 0.1
track_width = {2 * B}
max_motor_speed = {VP / 0.1:g}

[game]
mode = "capture"
evader_speed = 0.5
capture_radius = 1.0
seconds = 30

[output]
transport = "mavlink"

[mavlink]
url = "udpin:127.0.0.1:0"
connect_timeout = 20.0
"""


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """``run --record`` of the fast-turning file against the SIL Rover with its stock limits (2 s)."""
    from ddr_pursuit.runtime.cli import main
    from ddr_pursuit.runtime.mavlink import MavlinkTransport
    d = tmp_path_factory.mktemp("game")
    (d / "rover.toml").write_text(FILE)
    path = d / "run.mcap"
    mp = pytest.MonkeyPatch()
    mp.setattr(MavlinkTransport, "sil_extra_args", ("--stock-limits",))
    try:
        rc = main(["run", "--config", str(d / "rover.toml"), "--sil", "--seconds", "2", "--no-plot",
                   "--record", str(path)])
    finally:
        mp.undo()
    assert rc == 0
    return path


def test_the_record_says_which_game_was_played_after_the_vehicle_fit(fitted):
    rec = read_record(fitted)
    g = rec.game
    assert rec.channels[TOPICS["game"]] == 1
    assert rec.config["options"]["scenario"]["params"]["b"] == pytest.approx(B)   # the file's, written before connect
    assert g["mode"] == "capture" and g["b"] == pytest.approx(VP / W, rel=1e-6)   # the vehicle's: 0.931 m
    assert g["vp_max"] == pytest.approx(VP) and g["ve_max"] == 0.5 and g["l"] == 1.0 and g["r"] == 0.1
    assert g["track_width"] == pytest.approx(2 * VP / W) and g["wheel_rate_max"] == pytest.approx(VP / 0.1)
    fit = g["fit"]
    assert fit["rebuilt"] is True and fit["file_b"] == pytest.approx(B) and fit["vehicle_accel_max"] == 10.0
    assert len(fit["why"]) == 1 and fit["why"][0].startswith("ATC_STR_RAT_MAX = 120 deg/s")
    assert g["robot"]["undeclared"] == sorted(g["robot"]["undeclared"])          # the robust law's model
    ev = [e["event"] for e in rec.events]
    assert ev[:2] == ["start", "arm"] and g["t"] == next(e["t"] for e in rec.events if e["event"] == "arm")


def test_the_game_message_conforms_to_its_schema(fitted):
    jsonschema = pytest.importorskip("jsonschema")
    v = jsonschema.Draft202012Validator(SCHEMAS["game"])
    jsonschema.Draft202012Validator.check_schema(SCHEMAS["game"])
    v.validate(read_record(fitted).game)
    declared = set(SCHEMAS["game"]["properties"]["fit"]["properties"])
    assert set(read_record(fitted).game["fit"]) <= declared   # a plot panel offers every field written


def test_replay_summarises_and_draws_with_the_game_played(fitted, tmp_path):
    s = replay.summarize(read_record(fitted))
    g = s["game"]
    assert g["source"] == "played" and g["rebuilt"] and g["b"] == pytest.approx(VP / W, rel=1e-6)
    text = replay.text(s)
    assert "game played: Vp 1.95 m/s, b 0.9311 m, Ve 0.5 m/s, l 1 m (the law rebuilt for the vehicle" in text
    assert "changed at connect: ATC_STR_RAT_MAX = 120 deg/s" in text
    from ddr_pursuit.runtime.report import plotting_available
    if plotting_available():
        replay.plot_record(read_record(fitted), str(tmp_path / "p.png"))
        assert (tmp_path / "p.png").stat().st_size > 0


def test_a_record_without_the_game_falls_back_to_the_robot_files_and_says_so():
    rec = Record(config={"options": {"scenario": {"params": {"vp_max": 1.5, "b": 0.7, "ve_max": 0.5, "l": 1.0}}}})
    g = replay._game(rec)
    assert g["source"].startswith("robot file") and g["b"] == 0.7 and not g["rebuilt"] and g["changed"] == []
    assert "the record has no /ddr/game" in replay._game_line(g)


def test_a_plant_run_records_the_scenarios_game_with_no_fit(tmp_path):
    from ddr_pursuit.runtime.cli import main
    from ddr_pursuit.runtime.scenario import named
    path = tmp_path / "plant.mcap"
    assert main(["run", "--transport", "plant", "--sim-time", "--scenario", "capture-default", "--no-plot",
                 "--record", str(path)]) == 0
    g, p = read_record(path).game, named("capture-default").params
    assert "fit" not in g and (g["vp_max"], g["b"], g["ve_max"], g["l"]) == (p.vp_max, p.b, p.ve_max, p.l)


def test_foxglove_studio_loads_every_channel_of_a_fitted_mavlink_record(node_modules, fitted):  # noqa: F811
    out = foxglove_open(node_modules, fitted)
    rec = read_record(fitted)
    assert out["problems"] == [] and out["decode_problems"] == []
    assert {t["name"]: t["schemaName"] for t in out["topics"]} == CHANNELS and TOPICS["game"] in CHANNELS
    assert out["messages"] == rec.channels
    assert out["first"][TOPICS["game"]] == json.loads(json.dumps(rec.game))
    for name in ("ddr_pursuit.Game", "ddr_pursuit.Game.fit", "ddr_pursuit.Game.robot"):
        assert name in out["datatypes"]  # a plot panel offers /ddr/game.b, /ddr/game.fit.vehicle_accel_max


def test_a_wp_speed_below_the_files_vp_is_said_on_every_status_line_and_in_the_summary(tmp_path, capsys, caplog):
    """A file of Vp 3.5 m/s against the SIL Rover's stock WP_SPEED = 3 m/s: the law plays Vp 3, and the user is
    told so at connect (a warning with the reason), on each status line and in the plain summary (stdout)."""
    import logging

    from ddr_pursuit.runtime.cli import main
    from ddr_pursuit.runtime.mavlink import MavlinkTransport
    text = FILE.replace("max_motor_speed = 19.5", "max_motor_speed = 35").replace(
        f"track_width = {2 * B}", "track_width = 2.9").replace("capture_radius = 1.0", "capture_radius = 1.5")
    (tmp_path / "wp.toml").write_text(text)
    caplog.set_level(logging.INFO)
    mp = pytest.MonkeyPatch()
    mp.setattr(MavlinkTransport, "sil_extra_args", ("--stock-limits",))
    try:
        assert main(["run", "--config", str(tmp_path / "wp.toml"), "--sil", "--seconds", "1.5", "--no-plot"]) == 0
    finally:
        mp.undo()
    out = capsys.readouterr().out
    assert "game played: the vehicle's, not the robot file's: Vp 3 m/s (file 3.5)" in out
    assert "    because WP_SPEED = 3 m/s: the law plans with Vp = 3 m/s, not the robot file's 3.5" in out
    status = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.status"]
    assert status and all(line.endswith(" game=vehicle:Vp=3,b=1.45") for line in status)
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("WP_SPEED = 3 m/s" in w for w in warned)


def test_the_runs_plot_is_given_the_game_played(tmp_path, monkeypatch):
    """``run --plot`` draws the partition of the result's scenario: after the fit it is the vehicle's game."""
    from ddr_pursuit.runtime import report
    from ddr_pursuit.runtime.cli import main
    from ddr_pursuit.runtime.mavlink import MavlinkTransport
    (tmp_path / "rover.toml").write_text(FILE)
    drawn = []
    monkeypatch.setattr(report, "write_plot", lambda result, path: drawn.append(result) or 0)
    monkeypatch.setattr(MavlinkTransport, "sil_extra_args", ("--stock-limits",))
    assert main(["run", "--config", str(tmp_path / "rover.toml"), "--sil", "--seconds", "1", "--plot",
                 str(tmp_path / "p.png")]) == 0
    p = drawn[0].scenario.params
    assert p.b == pytest.approx(VP / W, rel=1e-6) and p.vp_max == pytest.approx(VP) and p.l == 1.0
