"""A robot file that leaves out an imperfection key is undeclared, not a declared 0 (issue 21).

The capture law (controller.capture.robust) measures or assumes conservatively what nobody declared,
and plays a declared 0 as ideal; the track game refuses, at configure time, a start whose speed margin
the declared imperfections eat (controller.track_check.real_wheel_refusal). Both must be reached from the
robot file as they are from the law's own options.
"""
import json

import pytest

from ddr_pursuit.controller.capture import robust as _rb
from ddr_pursuit.controller.status import MODE_CAPTURE
from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.games import build_controller
from ddr_pursuit.runtime.robotfile import loads
from ddr_pursuit.runtime.robotfile.schema import IMPERFECTIONS, RobotFileError
from ddr_pursuit.runtime.session_run import _at_rate

ZEROS = "[robot]\nsensing_delay = 0\nsensing_noise = 0.0\nmax_wheel_accel = 0\nmotor_lag = 0.0\n"
#: Ve/Vp = 0.3 / 3.14, L = 1 m: a margin of about 90 % at the aligned start
TRACK = '[game]\nmode = "track"\nevader_speed = 0.3\n'


def _law(text: str):
    sc = loads(text + "[game]\ntable_resolution = 0.02\n").scenario()
    return build_controller(sc, options=_at_rate(sc, 100.0)).policies[MODE_CAPTURE]


def test_a_silent_robot_file_gives_the_capture_law_every_imperfection_undeclared():
    rf = loads("")
    assert rf.imperfections() == {"delay": None, "noise": None, "accel_max": None, "tau": None}
    assert rf.scenario().pursuer_options["capture_options"] == {}  # nothing told: none is a declared 0
    pol = _law("")
    assert pol.imp.undeclared == frozenset(_rb.UNDECLARED)
    assert pol.imp.accel_max == _rb.UNDECLARED["accel_max"] > 0.0  # the conservative bound, not "unlimited"


def test_zeros_written_in_the_file_stay_declared_zeros():
    rf = loads(ZEROS)
    assert rf.imperfections() == {"delay": 0.0, "noise": 0.0, "accel_max": 0.0, "tau": 0.0}
    pol = _law(ZEROS)
    assert pol.imp.undeclared == frozenset()
    assert (pol.imp.delay, pol.imp.noise, pol.imp.accel_max, pol.imp.tau) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("path", sorted(IMPERFECTIONS))
def test_each_key_left_out_alone_is_the_one_undeclared(path):
    section, name = path.split(".")
    others = "".join(f"{p.split('.')[1]} = 0.0\n" for p in IMPERFECTIONS if p != path)
    pol = _law(f"[{section}]\n{others}")
    assert pol.imp.undeclared == {IMPERFECTIONS[path]}
    assert loads(f"[{section}]\n{others}").undeclared().keys() == {path}


def test_config_check_says_which_keys_are_undeclared_and_what_the_law_does(tmp_path, capsys):
    f = tmp_path / "robot.toml"
    f.write_text("[robot]\nmotor_lag = 0.0\nsensing_delay = 0.03\n")
    assert cli(["config", "check", str(f)]) == 0
    out = capsys.readouterr().out
    tail = out[out.index("  undeclared"):]
    assert "2 keys" in tail and "robot.max_wheel_accel" in tail and "robot.sensing_noise" in tail
    assert "robot.motor_lag" not in tail and "robot.sensing_delay" not in tail  # declared (one as 0)
    assert f"conservative {_rb.UNDECLARED['accel_max']:g} rad/s^2" in tail and "measures" in tail
    assert "max_wheel_accel undeclared" in out and "max_wheel_accel = 0.0" not in out  # not shown as a 0
    assert cli(["config", "check", "--json", str(f)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert sorted(d["undeclared"]) == ["robot.max_wheel_accel", "robot.sensing_noise"]
    f.write_text(ZEROS)
    assert cli(["config", "check", str(f)]) == 0
    assert "undeclared: none" in capsys.readouterr().out


def test_a_track_robot_file_with_a_thin_margin_is_refused_with_the_reason(tmp_path, capsys):
    text = TRACK + "[robot]\nmotor_lag = 0.05\nmax_wheel_accel = 4.0\n"
    with pytest.raises(RobotFileError, match=r"robot\.max_wheel_accel = 4\.0, robot\.motor_lag = 0\.05: track: .*"
                                             r"speed margin of 90\.\d % .*cannot be held within \+-10 % of L"):
        loads(text)
    f = tmp_path / "robot.toml"
    f.write_text(text)
    for argv in (["config", "check", str(f)], ["run", "--config", str(f), "--sil", "--transport", "plant"]):
        assert cli(argv) == 2
        err = capsys.readouterr().err
        assert "speed margin" in err and "lag 50 ms, acceleration bound 4 rad/s^2" in err


def test_a_track_robot_file_whose_margin_holds_is_valid_and_its_controller_is_told():
    # (2 cm is refused now: on this 3.1 m/s robot the young estimator's first 0.1 s under 2 cm of noise
    # throws the distance 6-8 % off, in the check's plays and in the plant's runs alike)
    rf = loads(TRACK + "[robot]\nsensing_noise = 0.01\nmotor_lag = 0.0\n")
    opts = rf.scenario().pursuer_options
    assert opts["robot"] == {"noise": 0.01, "tau": 0.0}  # the declared values only
    assert set(opts["estimator"]) == {"estimator_alpha", "estimator_beta"}
    assert rf.undeclared().keys() == {"robot.sensing_delay", "robot.max_wheel_accel"}
    build_controller(rf.scenario(), options=opts)  # the run's own build accepts it


def test_a_silent_track_file_is_not_refused_and_says_what_the_check_would_need():
    rf = loads(TRACK)
    assert not rf.scenario().pursuer_options
    u = rf.undeclared()
    accel = u.pop("robot.max_wheel_accel")
    # the default robot (r = 5 cm) at the capture law's conservative 6 rad/s^2: 10 s to full speed, lost
    assert accel.startswith("WARNING: at the conservative 6 rad/s^2") and "would refuse this start" in accel
    assert "declare it: the check holds this start from about" in accel
    assert all("counted as 0" in w for w in u.values())  # a delay, lag or noise left out cannot be refused


def test_none_in_the_games_options_is_undeclared_for_the_law_and_the_track_check():
    sc = loads("[game]\ntable_resolution = 0.02\n").scenario()
    opts = {"capture_options": {"delay": None, "noise": None, "accel_max": 0.0, "tau": None, "period": 0.01},
            "table_resolution": 0.02}
    pol = build_controller(sc, options=opts).policies[MODE_CAPTURE]
    assert pol.imp.undeclared == {"delay", "noise", "tau"} and pol.imp.accel_max == 0.0
    track = loads(TRACK).scenario()
    build_controller(track, options={"robot": {"delay": None, "accel_max": None, "tau": None, "noise": None}})
    with pytest.raises(ValueError, match="speed margin"):
        build_controller(track, options={"robot": {"delay": None, "accel_max": 4.0, "tau": 0.05, "noise": None}})


def test_run_prints_the_warning_config_check_gives_a_silent_track_file(tmp_path, capsys):
    """``run`` says before anything moves what ``config check`` says: the undeclared acceleration bound,
    played at the conservative default, loses this start; and which bound it needs. The run still runs."""
    f = tmp_path / "robot.toml"
    f.write_text('[game]\nmode = "track"\nevader_speed = 0.3\n')
    assert cli(["config", "check", str(f)]) == 0
    check = capsys.readouterr().out
    assert cli(["run", "--config", str(f), "--transport", "plant", "--sim-time", "--seconds", "0.2",
                "--no-plot", "--json"]) == 0
    cap = capsys.readouterr()
    line = next(w for w in cap.err.splitlines() if "robot.max_wheel_accel" in w)
    assert line.startswith(f"ddr-pursuit run: warning: {f}: robot.max_wheel_accel undeclared: at the conservative 6")
    said = line.split("undeclared: ", 1)[1]
    assert said in check  # the same words as config check's WARNING line
    assert "declare it: the check holds this start from about" in said
    assert json.loads(cap.out.splitlines()[-1])["outcome"] == "tracked"
    # declared (and held): no warning
    f.write_text('[game]\nmode = "track"\nevader_speed = 0.3\n[robot]\nmax_wheel_accel = 200.0\n')
    assert cli(["run", "--config", str(f), "--transport", "plant", "--sim-time", "--seconds", "0.2",
                "--no-plot", "--json"]) == 0
    assert "undeclared" not in capsys.readouterr().err


def test_the_key_descriptions_say_what_the_track_check_does_with_a_left_out_key():
    from ddr_pursuit.controller.capture.robust import UNDECLARED
    from ddr_pursuit.runtime.robotfile.schema import key
    for path in IMPERFECTIONS:
        doc = key(path).doc
        assert "cannot count" not in doc
        assert "track game's configure-time real-wheel check" in doc
    accel = key("robot.max_wheel_accel").doc
    assert f"conservative {UNDECLARED['accel_max']:g} rad/s^2" in accel and "warns" in accel
    assert "counts as 0" in key("robot.motor_lag").doc


def test_a_robot_files_track_run_is_judged_at_the_checks_tolerance():
    """The real-wheel check holds a start to +-10 % of L; the run's verdict uses the same tolerance (the
    thesis's scenarios keep 5 %), so an accepted start is not reported lost at 6 % (named edge case)."""
    from ddr_pursuit.controller.track_check import REAL_WHEEL_TOL
    from ddr_pursuit.runtime.robotfile import loads
    sc = loads('[game]\nmode = "track"\nevader_speed = 0.3\n').scenario()
    assert sc.track_tol == REAL_WHEEL_TOL == 0.1
    cap = loads('[game]\nmode = "capture"\nevader_speed = 0.5\n').scenario()
    assert cap.track_tol == 0.05  # other games untouched
