"""``ddr-pursuit sim``: list, named scenario, free-form start, bad input."""
import json

import pytest

from ddr_pursuit.runtime.cli import main


def test_list_names_every_scenario(capsys):
    assert main(["sim", "--list"]) == 0
    out = capsys.readouterr().out
    for n in ("fig3.5", "fig4.2", "fig6.10", "fig6.17", "capture-default"):
        assert n in out


def test_named_track_scenario_json(capsys):
    assert main(["sim", "fig3.9", "--json", "--dt", "0.02"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["scenario"] == "fig3.9" and s["outcome"] == "lost"
    assert s["capture_time"] is None and s["predicted_time_to_capture"] is None
    for k in ("time", "min_distance", "final_distance", "switches"):
        assert k in s


def test_free_form_track_start(capsys):
    assert main(["sim", "--game", "track", "--vp", "1", "--ve", "0.41", "--b", "1", "--L", "1",
                 "--theta", "40", "--phi", "180", "--json", "--dt", "0.02", "--duration", "8"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["outcome"] == "tracked" and s["time"] == 8.0


def test_plot_is_written(tmp_path, capsys):
    out = tmp_path / "f.png"
    assert main(["sim", "fig4.2", "--plot", str(out), "--dt", "0.02"]) == 0
    assert out.stat().st_size > 10_000


def test_bad_input_exits_2(capsys):
    assert main(["sim", "nope"]) == 2
    assert main(["sim"]) == 2
    assert main(["sim", "--game", "track", "--vp", "1"]) == 2
    assert main(["sim", "--game", "track", "--vp", "1", "--ve", "2", "--b", "1", "--L", "1"]) == 2  # ve >= vp
    assert main(["sim", "fig3.5", "--dt", "nan"]) == 2
    assert main(["sim", "fig3.5", "--dt", "-1"]) == 2
    assert main(["sim", "fig3.5", "--tau", "-1"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err


def test_capture_scenario_json_reports_baselines_side_by_side(capsys):
    assert main(["sim", "fig6.13", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["outcome"] == "captured"
    assert s["capture_time"] == pytest.approx(s["predicted_time_to_capture"], rel=0.01)
    assert set(s["baselines"]) == {"pure-pursuit", "rotate-then-go"}
    for b in s["baselines"].values():
        assert b["capture_time"] >= s["capture_time"]
        for k in ("outcome", "time", "capture_time", "min_distance", "final_distance", "switches"):
            assert k in b


def test_free_form_capture_start_with_a_baseline_pursuer(capsys):
    assert main(["sim", "--game", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "2",
                 "--y", "0.5", "--evader", "flee", "--pursuer", "rotate-then-go", "--json", "--no-baselines"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["pursuer"] == "rotate-then-go" and s["outcome"] == "captured" and "baselines" not in s


def test_plant_dynamics_options_reach_the_plant(capsys):
    assert main(["sim", "fig6.13", "--json", "--no-baselines"]) == 0
    ideal = json.loads(capsys.readouterr().out)
    assert main(["sim", "fig6.13", "--json", "--no-baselines", "--tau", "0.1"]) == 0
    lagged = json.loads(capsys.readouterr().out)
    assert lagged["outcome"] == "captured" and lagged["capture_time"] > ideal["capture_time"]
