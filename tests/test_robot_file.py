"""The robot file: schema, every validation rule, the examples, the template, the docs, ``config`` and ``run --config``."""
import json
import math
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from needs import need

from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.robotfile import SCHEMA, RobotFileError, load, loads
from ddr_pursuit.runtime.robotfile.render import DRIVES, markdown, splice, toml_value
from ddr_pursuit.runtime.robotfile.schema import TINY, key, show

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = sorted(f for f in os.listdir(os.path.join(ROOT, "examples")) if f.endswith(".toml"))
NUMERIC = [k for k in SCHEMA if k.lo is not None]


def _one(path: str, value) -> str:
    section, name = path.split(".")
    return f"[{section}]\n{name} = {toml_value(value)}\n"


def test_every_key_is_documented_with_unit_default_and_rule():
    assert len({k.path for k in SCHEMA}) == len(SCHEMA)
    for k in SCHEMA:
        assert k.doc.endswith((".", ")")) and len(k.doc) > 15, k.path
        assert k.unit and k.rule()
        assert (k.lo is None) == (k.hi is None)
        loads(_one(k.path, k.default))  # each default is valid on its own


def test_an_empty_file_is_the_defaults():
    rf = loads("")
    assert rf.vp == pytest.approx(62.8 * 0.05) and rf.b == pytest.approx(0.15)
    assert rf.wheel_map.gear == 1.0 and rf.nodes is None


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_examples_pass_config_check(name, capsys):
    path = os.path.join(ROOT, "examples", name)
    assert cli(["config", "check", path]) == 0
    out = capsys.readouterr().out
    assert f"{path}: valid" in out and "winnable: yes" in out


def test_examples_cover_the_four_robots():
    files = {n: load(os.path.join(ROOT, "examples", n)) for n in EXAMPLES}
    kinds = {(rf["output.transport"], rf["can.drive"] if rf["output.transport"] == "can" else None)
             for rf in files.values()}
    assert {("can", "odrive"), ("can", "cia402"), ("mavlink", None), ("ros2", None)} <= kinds


@pytest.mark.parametrize("drive", sorted(DRIVES))
def test_the_template_is_valid_and_names_every_key_that_applies(drive, capsys):
    assert cli(["config", "example", "--drive", drive]) == 0
    text = capsys.readouterr().out
    rf = loads(text)
    assert rf["output.transport"] == DRIVES[drive]["output.transport"]
    import tomllib
    doc = tomllib.loads(text)
    from ddr_pursuit.runtime.robotfile.schema import IMPERFECTIONS
    for k in SCHEMA:
        applies = k.drives is None or drive in k.drives
        if k.path in IMPERFECTIONS:  # commented out: the template must not declare an ideal robot
            assert k.name not in doc.get(k.section, {}) and f"\n# {k.name} = " in text, (drive, k.path)
            assert f"# {k.doc}" in text
            continue
        shown = k.name in doc.get(k.section, {})
        assert shown == applies, (drive, k.path)
        if shown:
            assert f"# {k.doc}" in text  # with its sentence
    assert rf.imperfections() == dict.fromkeys(IMPERFECTIONS.values())  # all undeclared


def test_docs_reference_is_current():
    with open(os.path.join(ROOT, "docs", "robot-file.md"), encoding="utf-8") as f:
        doc = f.read()
    assert splice(doc) == doc, "docs/robot-file.md is stale: regenerate it with ddr_pursuit/runtime/robotfile/render.splice"
    for k in SCHEMA:
        assert f"| `{k.name}` |" in markdown()


def test_config_doc_prints_the_reference(capsys):
    assert cli(["config", "doc"]) == 0
    assert capsys.readouterr().out == markdown()


# -- validation rules ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    ("[robot]\nwheel_radus = 0.1\n", ["robot.wheel_radus", "unknown key", "did you mean 'wheel_radius'"]),
    ("[robt]\n", ["[robt]", "unknown section", "did you mean 'robot'"]),
    ("robot = 3\n", ["robot = 3", "table"]),
    ("[robot]\nwheel_radius = \"5cm\"\n", ["robot.wheel_radius = '5cm'", "a number in [0.001, 5] m"]),
    ("[robot]\nwheel_radius = true\n", ["robot.wheel_radius = True", "a number"]),
    ("[robot]\nwheel_radius = nan\n", ["robot.wheel_radius = nan", "a number"]),
    ("[robot]\ndirection_right = 0\n", ["robot.direction_right = 0", "one of 1, -1"]),
    ("[robot]\ngear_ratio = 0\n", ["robot.gear_ratio = 0", "[0.01, 1000]"]),
    ("[can]\nnode_left = 1.5\n", ["can.node_left = 1.5", "an integer"]),
    ("[game]\nmode = \"chase\"\n", ["game.mode = 'chase'", "one of 'track', 'band', 'capture'"]),
    ("[game]\nevader_speed = 4.0\n", ["game.evader_speed = 4.0", "must be < the robot's Vp", "3.14"]),
    ("[game]\ncapture_radius = 0.1\n", ["game.capture_radius = 0.1", ">= half of robot.track_width = 0.15"]),
    ("[game]\nmode = \"band\"\nband_min = 0.1\n", ["game.band_min = 0.1", ">= half of robot.track_width"]),
    ("[game]\nmode = \"band\"\nband_min = 2.0\nband_max = 1.5\n", ["game.band_max = 1.5", ">= game.band_min"]),
    ("[game]\nmode = \"band\"\nband_goal = 3.0\n", ["game.band_goal = 3.0", "[game.band_min, game.band_max]"]),
    ("[game]\non_capture = \"hold\"\nrearm_distance = 0.4\n", ["game.rearm_distance = 0.4", "> game.capture_radius"]),
    ("[game]\nmode = \"track\"\non_capture = \"next\"\n", ["game.on_capture = 'next'", "only the capture game"]),
    ("[can]\nnode_left = 3\n", ["can.node_left = 3, can.node_right = -1", "both or neither"]),
    ("[can]\nnode_left = 3\nnode_right = 3\n", ["can.node_left, can.node_right = 3, 3", "distinct"]),
    ("[target]\nsource = \"udp\"\n[output]\ntransport = \"ros2\"\n", ["target.source = 'udp'", "'can' or 'plant'"]),
    ("[target]\nevader = \"capture-optimall\"\n", ["target.evader = 'capture-optimall'", "did you mean"]),
    ("[target]\nstart_ahead = 0.1\nstart_left = 0.0\n", ["on/inside the capture circle"]),
    ("[robot\n", ["not valid TOML"]),
])
def test_each_rule_names_the_key_the_value_and_the_rule(text, words):
    with pytest.raises(RobotFileError) as e:
        loads(text)
    assert isinstance(e.value, ValueError)
    for w in words:
        assert w in str(e.value)


@settings(deadline=None)
@given(st.sampled_from(NUMERIC), st.floats(allow_nan=True, allow_infinity=True, width=64))
def test_number_ranges_accept_exactly_the_documented_interval(k, x):
    if k.type is int and not math.isfinite(x):
        return  # TOML has no non-finite integers
    value = int(round(x)) if k.type is int else x
    lo = k.lo if k.zero_or is None else k.zero_or
    inside = math.isfinite(value) and (k.zero_or is not None and value == 0 or (
        (lo < value if k.lo_open else lo <= value) and value <= k.hi))
    own_rule = f"{k.path} = {show(float(value) if k.type is float else value)}: must be {k.rule()}"
    if inside and k.type is float and 0 < abs(value) < TINY:  # inside, but no setting is this small
        with pytest.raises(RobotFileError, match=f"must be 0 or at least {TINY:g} in magnitude"):
            loads(_one(k.path, value))
        return
    if not inside:
        with pytest.raises(RobotFileError) as e:
            loads(_one(k.path, value))
        assert str(e.value) == own_rule
        return
    try:
        loads(_one(k.path, value))
    except RobotFileError as e:  # inside its own range: only a rule spanning keys may refuse it
        assert str(e) != own_rule and not str(e).startswith(f"{k.path} = {value!r}: must be {k.rule()}")


@settings(deadline=None)
@given(st.floats(0.001, 5.0), st.floats(0.01, 1000.0), st.floats(1e-3, 1e5))
def test_vp_is_motor_speed_times_radius_over_gear(r, gear, w):
    text = f"[robot]\nwheel_radius = {r!r}\ngear_ratio = {gear!r}\nmax_motor_speed = {w!r}\n"
    try:
        rf = loads(text)
    except RobotFileError as e:
        assert "game." in str(e)  # Ve or l no longer fit this robot
        return
    assert rf.vp == pytest.approx(w * r / gear, rel=1e-12)
    assert rf.params().vp_max == pytest.approx(rf.vp) and rf.params().r == r


def test_winnable_follows_theorem_6_19():
    # the thesis's Fig. 6.10 setup (Vp 1, Ve 0.787, b = l = 1): the barrier splits the space, the evader escapes
    esc = loads("[robot]\nwheel_radius = 1.0\ntrack_width = 2.0\nmax_motor_speed = 1.0\n"
                "[game]\nevader_speed = 0.787\ncapture_radius = 1.0\n[target]\nstart_ahead = 3.0\nstart_left = 0.0\n")
    ok, why = esc.winnable()
    assert not ok and "Theorem 6.19" in why
    assert esc.derived()["y_c_m"] == pytest.approx(1.0 / 0.787)
    assert loads("[game]\nevader_speed = 0.5\n").winnable()[0]


def test_config_check_json_and_partition_plot(tmp_path, capsys):
    png = tmp_path / "p.png"
    path = os.path.join(ROOT, "examples", "odrive-can.toml")
    assert cli(["config", "check", path, "--json", "--plot", str(png)]) == 0
    import json
    d = json.loads(capsys.readouterr().out)
    assert d["vp_m_s"] == pytest.approx(125.0 * 0.0825 / 4.0) and d["winnable"] is True
    assert d["y_c_m"] == pytest.approx(0.6 / (1.5 / d["vp_m_s"])) and d["plot"] == str(png)
    assert png.stat().st_size > 10_000


def test_config_check_of_a_bad_file_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\ntrack_widht = 0.3\n")
    assert cli(["config", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean 'track_width'" in err
    assert cli(["config", "check", str(tmp_path / "missing.toml")]) == 2


# -- run --config: the file sets the run, flags override it ---------------------------------------------------
def _options(argv):
    import argparse

    from ddr_pursuit.runtime.commands import run
    p = argparse.ArgumentParser()
    run.add_arguments(p)
    return run.options(p.parse_args(argv))


def test_run_config_sets_the_robot_and_flags_override(tmp_path):
    path = os.path.join(ROOT, "examples", "odrive-can.toml")
    o = _options(["--config", path])
    assert o.transport == "can" and o.can.bus == "socketcan:can0" and o.can.nodes == (0, 1)
    assert o.wheels.gear == 4.0 and (o.wheels.left, o.wheels.right) == (1, -1)
    assert o.target.source == "udp" and o.target.timeout_s == 0.4 and o.on_capture == "hold"
    assert o.scenario.params.r == 0.0825 and o.scenario.params.b == pytest.approx(0.21)
    assert o.seconds == 600.0 and o.rearm_distance_m == 1.5
    o = _options(["--config", path, "--can", "virtual:x", "--seconds", "5", "--target", "sim", "--bitrate", "500000",
                  "--on-capture", "end", "--nodes", "3,4"])
    assert o.can.bus == "virtual:x" and o.seconds == 5.0 and o.target.source == "sim" and o.can.bitrate == 500000
    assert o.on_capture == "end" and o.can.nodes == (3, 4) and o.wheels.gear == 4.0
    o = _options(["--config", path, "--scenario", "fig6.13", "--sil"])
    assert o.scenario == "fig6.13" and o.wheels.right == -1 and o.sil
    # without --config nothing changes: the defaults of before
    o = _options(["--sil"])
    assert o.scenario == "capture-default" and o.wheels.gear == 1.0 and o.target.source == "sim" and o.seconds is None


def test_run_config_errors_are_exit_2(tmp_path, capsys):
    bad = tmp_path / "r.toml"
    bad.write_text("[game]\nevader_speed = 99.0\n")
    assert cli(["run", "--config", str(bad)]) == 2
    assert "game.evader_speed = 99.0" in capsys.readouterr().err
    assert cli(["run", "--config", str(tmp_path / "none.toml")]) == 2


def test_key_lookup():
    assert key("robot.gear_ratio").unit == "-" and key("can.bitrate").rule() == "an integer in [10000, 8000000] bit/s"


def test_table_resolution_reaches_the_controllers_policy_table():
    from ddr_pursuit.runtime.games import build_controller, games_for, spec
    sc = loads("[game]\ntable_resolution = 0.02\n").scenario()
    kw = spec("capture").controller_kwargs(sc, games_for(sc), 0, sc.pursuer_options)
    assert kw["capture_table"].resolution == 0.02
    assert "table_resolution" not in loads("").scenario().pursuer_options  # 0: the table's own default
    build_controller(sc, options=sc.pursuer_options)  # and the controller takes it


def test_run_config_carries_the_mavlink_and_ros2_keys():
    o = _options(["--config", os.path.join(ROOT, "examples", "ardupilot-rover.toml")])
    assert o.transport == "mavlink" and o.mavlink.url == "udpin:0.0.0.0:14550" and o.mavlink.connect_timeout_s == 30.0
    assert o.mavlink.evader_sysid == 2 and o.mavlink.signing_key_file is None and o.seconds == 300.0
    assert o.mavlink.peer is None and o.mavlink.allow_unsigned_inputs is False
    o = _options(["--config", os.path.join(ROOT, "examples", "ardupilot-rover.toml"), "--mavlink-peer",
                  "127.0.0.1:14555"])
    assert o.mavlink.peer == "127.0.0.1:14555"  # the flag; the file's mavlink.peer maps onto the same option
    need("cyclonedds")
    o = _options(["--config", os.path.join(ROOT, "examples", "ros2-base.toml"), "--ros2-domain", "9"])
    r = o.ros2
    assert o.transport == "ros2" and r.domain_id == 9  # the flag wins over domain_id = 7
    assert r.target_topic == "/person" and r.odom_topic == "/diff_drive_controller/odom"
    assert r.cmd_vel_topic == "/diff_drive_controller/cmd_vel_unstamped" and r.timeout_s == 0.5
    assert o.scenario.game == "band" and (o.scenario.params.L_min, o.scenario.params.L_max) == (0.9, 2.0)


@pytest.mark.parametrize("ve, winnable, outcome", [(0.787, False, "escaped"), (0.5, True, "captured")])
def test_the_winnable_verdict_agrees_with_a_simulated_chase(ve, winnable, outcome):
    """The thesis's Fig. 6.10 start (3 m ahead, the escaping evader) played in the lockstep simulation."""
    from ddr_pursuit.sim import runner
    rf = loads(f"[robot]\nwheel_radius = 1.0\ntrack_width = 2.0\nmax_motor_speed = 1.0\n[game]\nevader_speed = {ve}\n"
               f"capture_radius = 1.0\nseconds = 30.0\n[target]\nevader = \"escape\"\nstart_ahead = 3.0\n"
               f"start_left = 0.0\n")
    assert rf.winnable()[0] is winnable
    assert runner.run(rf.scenario()).outcome == outcome


@pytest.mark.parametrize("mode", ["capture", "track", "band"])
def test_the_robot_starts_at_the_origin_of_its_odometry_frame(mode):
    from ddr_pursuit.sim import runner
    sc = loads(f"[game]\nmode = \"{mode}\"\nseconds = 2.0\n").scenario()
    assert sc.pursuer_pose == (0.0, 0.0, 0.0)
    if mode == "capture":  # x ahead, y left (REP 103)
        assert sc.evader_xy == pytest.approx((-3.0, 2.0))  # the defaults start_ahead, start_left
    else:  # the game's start distance is kept
        assert math.hypot(*sc.evader_xy) == pytest.approx(1.0)
    assert runner.run(sc).data.shape[0] > 100  # and it plays


def test_the_signed_link_keys_become_run_options():
    from ddr_pursuit.runtime.robotfile.run_defaults import cli_values
    v = cli_values(loads('[output]\ntransport = "mavlink"\n[mavlink]\npeer = "127.0.0.1:9"\n'
                         'allow_unsigned_inputs = true\n'))
    assert v["mavlink_peer"] == "127.0.0.1:9" and v["allow_unsigned_inputs"] is True
    v = cli_values(loads('[output]\ntransport = "mavlink"\n'))
    assert "mavlink_peer" not in v and "allow_unsigned_inputs" not in v  # signed inputs stay required


def test_the_robots_imperfections_reach_the_robust_capture_law():
    from ddr_pursuit.controller.capture.robust import RobustCapturePolicy
    from ddr_pursuit.controller.status import MODE_CAPTURE
    from ddr_pursuit.runtime.games import build_controller
    from ddr_pursuit.runtime.session_run import _at_rate
    sc = loads("[robot]\nsensing_delay = 0.05\nsensing_noise = 0.02\nmax_wheel_accel = 10.0\nmotor_lag = 0.05\n"
               "[game]\ntable_resolution = 0.02\n").scenario()
    opts = _at_rate(sc, 50.0)
    assert opts["capture_options"]["period"] == pytest.approx(0.02) and opts["table_resolution"] == 0.02
    pol = build_controller(sc, options=opts).policies[MODE_CAPTURE]
    assert isinstance(pol, RobustCapturePolicy)
    assert (pol.imp.delay, pol.imp.noise, pol.imp.accel_max, pol.imp.tau) == (0.05, 0.02, 10.0, 0.05)
    track = loads('[game]\nmode = "track"\nevader_speed = 0.3\n').scenario()
    assert _at_rate(track, 50.0) is None  # no capture law to tell


@pytest.mark.parametrize("name, extra", [
    # the real robots' bus and perception target swapped for the SIL's, as docs/robot-file.md shows
    ("odrive-can.toml", ["--can", "virtual:ex-odrive", "--target", "sim"]),
    ("cia402-base.toml", ["--can", "virtual:ex-cia402", "--target", "sim"]),
    ("ardupilot-rover.toml", ["--mavlink", "udpin:127.0.0.1:0"]),
])
def test_every_example_robot_file_runs_in_the_sil(name, extra, capsys):
    """The examples as a user tries them first: configure (with their imperfections) and play a second."""
    from ddr_pursuit.runtime.cli import main
    rc = main(["run", "--config", os.path.join(ROOT, "examples", name), "--sil", "--sim-time", "--seconds", "1",
               "--no-plot", "--json", *extra])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert json.loads(out.splitlines()[-1])["outcome"] is not None


def test_a_sil_run_of_a_robot_file_uses_the_private_virtual_bus(tmp_path):
    """``run --sil --config FILE`` never opens the file's real bus (a machine without can0 failed with
    Errno 97); only an explicit --can names another bus for the emulated drives."""
    from ddr_pursuit.runtime.commands.run import DEFAULT_SIL_BUS
    path = os.path.join(ROOT, "examples", "odrive-can.toml")  # bus = "socketcan:can0"
    assert _options(["--config", path, "--sil"]).can.bus == DEFAULT_SIL_BUS
    assert _options(["--config", path]).can.bus == "socketcan:can0"  # no SIL: the robot's own bus
    assert _options(["--config", path, "--sil", "--can", "virtual:mine"]).can.bus == "virtual:mine"
    own = tmp_path / "sil.toml"
    own.write_text('[output]\nsil = true\n[can]\nbus = "socketcan:can7"\n')  # sil from the file itself
    assert _options(["--config", str(own)]).can.bus == DEFAULT_SIL_BUS


def test_the_choices_of_registered_things_are_the_registries():
    """Registries are the single source of choices: a profile --drive takes is a profile the file takes."""
    from ddr_pursuit.bridge.can.drive import DRIVES as DRIVE_PROFILES
    from ddr_pursuit.runtime import TRANSPORTS
    from ddr_pursuit.runtime.games import GAMES
    from ddr_pursuit.runtime.options import ON_CAPTURE
    from ddr_pursuit.runtime.targets import TARGETS
    from ddr_pursuit.sim.evaders import EVADERS
    want = {"can.drive": tuple(DRIVE_PROFILES), "target.source": tuple(TARGETS),
            "output.transport": tuple(TRANSPORTS), "game.mode": tuple(GAMES), "game.on_capture": ON_CAPTURE,
            "target.evader": ("", *sorted(EVADERS))}
    assert {p: tuple(key(p).choices) for p in want} == want
    assert loads('[can]\ndrive = "odrive05"\n')["can.drive"] == "odrive05"  # refused before


def test_run_flags_and_robot_file_keys_offer_the_same_choices():
    """Every file key that becomes a ``run`` option with choices allows exactly the option's choices."""
    import argparse

    from ddr_pursuit.runtime.commands import run
    from ddr_pursuit.runtime.robotfile.run_defaults import _SAME
    p = argparse.ArgumentParser()
    run.add_arguments(p)
    flags = {a.dest: tuple(a.choices) for a in p._actions if a.choices}
    pairs = {path: dest for path, dest in _SAME.items() if dest in flags}
    assert {"can.drive", "target.source", "output.transport", "game.on_capture"} <= set(pairs)
    assert {path: tuple(key(path).choices) for path in pairs} == {path: flags[d] for path, d in pairs.items()}


@pytest.mark.parametrize("path, value, law", [("robot.sensing_delay", 0.6, "delay=0.6"),
                                              ("robot.motor_lag", 1.5, "tau=1.5"),
                                              ("robot.sensing_noise", 2.0, "noise=2.0")])
def test_imperfections_beyond_the_robust_pursuer_are_refused_naming_the_key(path, value, law):
    """In range for the key, beyond the capture law's: refused when the file is read, not mid-run."""
    with pytest.raises(RobotFileError, match=f"^{path} = {value!r}: beyond .*robust pursuer.*{law}"):
        loads(_one(path, value))
    loads(_one(path, value) + '[game]\nmode = "band"\nevader_speed = 0.3\n')  # no capture law to tell
    edge = {"robot.sensing_delay": 0.5, "robot.motor_lag": 1.0, "robot.sensing_noise": 1.0}[path]
    assert loads(_one(path, edge))[path] == edge  # the law's own bound is inside
