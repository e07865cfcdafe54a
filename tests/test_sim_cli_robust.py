"""``ddr-pursuit sim`` options of issue 16: --delay, --noise, --ve-true, --gain, --reverse, --policy."""
import json

import pytest

from ddr_pursuit.runtime.cli import main


def _sim(capsys, *args):
    assert main(["sim", *args, "--json", "--no-baselines"]) == 0
    return json.loads(capsys.readouterr().out)


def test_robust_default_captures_a_late_noisy_observation_on_limited_wheels(capsys):
    s = _sim(capsys, "fig6.13", "--delay", "0.05", "--noise", "0.02", "--accel-max", "10", "--tau", "0.05")
    assert s["outcome"] == "captured" and s["time"] <= 1.15 * s["predicted_time_to_capture"]


def test_exact_policy_is_selectable_and_suffers_from_the_delay(capsys):
    rob = _sim(capsys, "fig6.13", "--delay", "0.05", "--duration", "10")
    ex = _sim(capsys, "fig6.13", "--delay", "0.05", "--duration", "10", "--policy", "exact")
    assert rob["outcome"] == "captured"
    assert ex["outcome"] != "captured" or ex["time"] > rob["time"]  # measured: timeout


def test_faster_evader_than_assumed(capsys):
    s = _sim(capsys, "fig6.13", "--ve-true", "0.6")
    assert s["outcome"] == "captured" and s["time"] > s["predicted_time_to_capture"]  # a faster evader lasts longer


def test_pure_pursuit_gain_and_reverse_reach_the_baseline(capsys):
    slow = _sim(capsys, "capture-default", "--pursuer", "pure-pursuit", "--gain", "2")
    rev = _sim(capsys, "capture-default", "--pursuer", "pure-pursuit", "--gain", "30", "--reverse")
    assert slow["pursuer"] == rev["pursuer"] == "pure-pursuit"
    assert rev["time"] < slow["time"]  # measured 6.57 s vs 8.04 s
    assert any(m["mode"] == "reverse" for m in rev["modes"])


@pytest.mark.parametrize("args", [["--delay", "-0.1"], ["--noise", "-1"], ["--ve-true", "1.5"], ["--ve-true", "0"],
                                  ["--gain", "3"], ["--reverse"], ["--delay", "0.9"], ["--policy", "magic"],
                                  ["--delay", "nan"]])
def test_bad_values_exit_2_with_one_line(args, capsys):
    assert main(["sim", "fig6.13", "--no-baselines", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
