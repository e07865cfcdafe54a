"""Hostile and mistaken robot files: every one refused by the loader on one line (exit 2) or passed with warnings.

Issue 23, item 5: nested arrays, a NUL in a host name, numbers too small to be settings, integers too large
for a float -- each ended ``config check`` or ``run`` with a traceback; unit mistakes (rpm for rad/s, cm for m)
passed as valid; nothing said which defaults a file left out.
"""
import json
import math
import os
import string
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.robotfile import SCHEMA, SECTIONS, RobotFileError, loads
from ddr_pursuit.runtime.robotfile.plausible import RANGES, warnings
from ddr_pursuit.runtime.robotfile.render import toml_value

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = sorted(f for f in os.listdir(os.path.join(ROOT, "examples")) if f.endswith(".toml"))
DEEP = "[robot]\nwheel_radius = " + "[" * 5000 + "]" * 5000 + "\n"

#: file text -> words of the one-line refusal
REFUSED = [
    (DEEP, "nested too deep"),
    ("[game]\nmode = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "nested too deep"),
    ('[output]\ntransport = "plant"\n[target]\nsource = "udp"\nudp_host = "127.0.0.1\\u0000"\n',
     "target.udp_host = '127.0.0.1\\x00': must not hold a control character ('\\x00' at position 9)"),
    ('[log]\nplot = "out/run\\n.png"\n', "log.plot = 'out/run\\n.png': must not hold a control character"),
    ('[log]\nrecord = "' + "r" * 5000 + '.mcap"\n', "log.record = 'rrr"),
    ("[game]\ntable_resolution = 1e-320\n", "game.table_resolution = 1e-320: must be 0 (the default) or a number in "
                                           "[0.0001, 10] m"),
    ("[game]\ntable_resolution = 0.0002\n", "cells per side, more than the table holds (4096)"),
    ("[game]\ntable_resolution = 9.0\n", "must be <= the table's half width"),
    ("[can]\narm_timeout = 1e-320\n", "can.arm_timeout = 1e-320: must be a number in [0.1, 60] s"),
    ("[game]\nrate = 1e-300\n", "game.rate = 1e-300: must be 0 (the default) or a number in [1, 2000] Hz"),
    ("[target]\ntimeout = 1e-320\n", "target.timeout = 1e-320: must be 0 or at least 1e-12 in magnitude"),
    ("[robot]\nsensing_noise = 5e-324\n", "robot.sensing_noise = 5e-324: must be 0 or at least 1e-12"),
    ("[robot]\nwheel_radius = 1" + "0" * 400 + "\n", "robot.wheel_radius = 1000"),
    ("[robot]\nwheel_radius = 1" + "0" * 5000 + "\n", "an integer of more than 4300 digits"),
    ("robot = " + "[" * 100 + "]" * 100 + "\n", "robot = [[[...]]]: must be a [robot] table"),
    ('[log]\nplot = "GZ"\n', "log.plot = 'GZ': must be empty (none) or name a .png file"),
    ('[log]\nrecord = "run.txt"\n', "log.record = 'run.txt': must be empty (none) or name a .mcap file"),
    ("[game]\nevader_speed = 0.0001\n", "game.evader_speed = 0.0001 with Vp = 3.14 m/s: ve_max/vp_max=3.18471e-05: "
                                        "region I reaches"),
    # the wheel radius in cm, in the capture game: no policy table covers it, and the error says why
    ("[robot]\nwheel_radius = 5\n", "; is the robot right? robot.wheel_radius = 5 m: above what real robots have "
                                    "(0.01..1 m); if it is in cm, write 0.05"),
]


def _file(tmp_path, text: str, name: str = "robot.toml") -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("text, words", REFUSED, ids=range(len(REFUSED)))
def test_a_hostile_file_is_one_line_exit_2_in_config_check(text, words, tmp_path, capsys):
    assert cli(["config", "check", _file(tmp_path, text)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddr-pursuit config: error: ") and err.count("\n") == 1 and len(err) < 400, err
    assert words in err


@pytest.mark.parametrize("text, words", REFUSED[:4] + REFUSED[5:7] + REFUSED[-4:], ids=range(10))
def test_a_hostile_file_is_one_line_exit_2_in_run_before_anything_moves(text, words, tmp_path, capsys):
    assert cli(["run", "--config", _file(tmp_path, text), "--sim-time", "--seconds", "0.2"]) == 2
    cap = capsys.readouterr()
    assert cap.err.startswith("ddr-pursuit run: error: ") and cap.err.count("\n") == 1 and words in cap.err
    assert cap.out == ""  # refused at configure time: no run, no summary


def test_the_new_floors_keep_every_example_and_default_valid():
    for name in EXAMPLES:
        loads(open(os.path.join(ROOT, "examples", name)).read(), name)
    loads("[game]\nrate = 0\ntable_resolution = 0\n[can]\narm_timeout = 0.1\n")


# -- unit mistakes: valid, with a warning naming the unit and the likely mistake ----------------------------------
@pytest.mark.parametrize("text, words", [
    ("[robot]\nmax_motor_speed = 3000\n", ["robot.max_motor_speed = 3000 rad/s: above what real robots have "
                                           "(1..2100 rad/s); if it is in rpm, write 314.2",
                                           "Vp = 150 m/s", "above what ground robots run (0.05..20 m/s)"]),
    ('[robot]\nwheel_radius = 5\n[game]\nmode = "track"\n', ["robot.wheel_radius = 5 m: above what real robots "
                                                             "have (0.01..1 m); if it is in cm, write 0.05",
                                                             "Vp = 314 m/s"]),
    ("[robot]\ntrack_width = 15\n[game]\nmode = \"track\"\ntrack_distance = 10\n", ["robot.track_width = 15 m", "in cm, write 0.15"]),
    ("[robot]\ngear_ratio = 0.05\nmax_motor_speed = 50\n", ["wheel turns per motor turn, write 20"]),
    ("[game]\nevader_speed = 36\n[robot]\nmax_motor_speed = 1000\n", ["game.evader_speed = 36 m/s", "in km/h, write 10"]),
    ("[game]\nrate = 2\n", ["game.rate = 2 Hz: below what real robots have (10..1000 Hz)"]),
    ("[can]\nbitrate = 300000\n", ["can.bitrate = 300000 bit/s: not a classic CAN bitrate"]),
    ('[output]\ntransport = "mavlink"\n[mavlink]\nheartbeat_timeout = 0.5\n', ["mavlink.heartbeat_timeout = 0.5 s"]),
])
def test_an_implausible_value_is_valid_with_a_warning_that_names_the_unit(text, words, tmp_path, capsys):
    assert cli(["config", "check", _file(tmp_path, text)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith(("valid, 1 warning", "valid, 2 warnings"))
    for w in words:
        assert w in out
    assert cli(["config", "check", _file(tmp_path, text), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert any(words[0] in w for w in d["warnings"])


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_examples_are_plausible_robots(name):
    assert warnings(loads(open(os.path.join(ROOT, "examples", name)).read(), name)) == []


def test_every_range_is_inside_its_keys_rule_and_holds_the_default():
    from ddr_pursuit.runtime.robotfile.schema import key
    for path, (lo, hi) in RANGES.items():
        k = key(path)
        assert k.lo <= lo < hi <= k.hi, path
        assert k.default == 0 or lo <= k.default <= hi, path


# -- the defaults a file leaves out are listed ----------------------------------------------------------------
def test_an_empty_file_lists_every_default_it_filled_in(tmp_path, capsys):
    assert cli(["config", "check", _file(tmp_path, ""), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    used = [k for k in SCHEMA if k.section not in ("mavlink", "ros2")]  # a CAN robot reads [can], not these
    assert d["defaults"] == {k.path: k.default for k in used}
    assert d["sections_missing"] == sorted({"robot", "game", "target", "output", "can", "log"})
    assert cli(["config", "check", _file(tmp_path, "")]) == 0
    out = capsys.readouterr().out
    assert f"defaults (not in the file, {len(used)} keys):" in out
    assert "[can] (no such section in the file) bus = \"socketcan:can0\"" in out
    assert "wheel_radius = 0.05 m" in out and "arm_timeout = 3.0 s" in out


def test_a_missing_section_and_missing_keys_are_named(tmp_path, capsys):
    text = open(os.path.join(ROOT, "examples", "odrive-can.toml")).read()
    start = text.index("[can]")
    end = text.find("\n[", start + 1)
    without_can = text[:start] + (text[end + 1:] if end >= 0 else "")
    assert cli(["config", "check", _file(tmp_path, without_can), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sections_missing"] == ["can"]
    assert {p for p in d["defaults"] if p.startswith("can.")} == {k.path for k in SCHEMA if k.section == "can"}
    assert "robot.wheel_radius" not in d["defaults"]  # the file gives it
    assert cli(["config", "check", _file(tmp_path, "[can]\n")]) == 0  # an empty [can] table is there, all defaults
    assert "[can] bus = " in capsys.readouterr().out


def test_a_file_that_gives_every_key_lists_no_default(tmp_path, capsys):
    text = "".join(f"[{s}]\n" + "".join(f"{k.name} = {toml_value(k.default)}\n" for k in SCHEMA if k.section == s)
                   for s in SECTIONS)
    assert cli(["config", "check", _file(tmp_path, text)]) == 0
    assert "defaults: none" in capsys.readouterr().out


# -- the property: no TOML text makes `config check` raise ----------------------------------------------------------
def _toml(v) -> str:
    """``v`` as a TOML literal (nested lists and dicts as arrays and inline tables)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + "}"


def _near(k):
    """Values a key's rules turn on: its bounds and their neighbours, its choices, zero, tiny and huge numbers."""
    edges = [k.default, 0, 0.0, -0.0, 1e-320, 5e-324, 1e-12, 1e308, -1e308, 10 ** 40, -1, 1]
    if k.lo is not None:
        edges += [k.lo, k.hi, math.nextafter(k.lo, -math.inf), math.nextafter(k.hi, math.inf), k.lo * 1.5 + 1e-3]
    if k.zero_or is not None:
        edges += [k.zero_or, math.nextafter(k.zero_or, 0.0)]
    if k.choices is not None:
        edges += list(k.choices)
    inside = st.just(k.default)
    if k.lo is not None:
        inside = (st.floats(k.lo, k.hi) if k.type is float else st.integers(int(k.lo), int(k.hi)))
    elif k.choices is not None:
        inside = st.sampled_from(k.choices)
    elif k.type is str:
        inside = st.one_of(st.just(k.default), st.text(string.printable.strip(), max_size=20))
    wild = st.one_of(st.sampled_from(edges), st.floats(), st.integers(), st.text(max_size=20))
    # mostly valid values, so that files get past the keys' own rules to those that span keys
    return st.integers(0, 7).flatmap(lambda i: wild if i == 0 else inside)


_LEAF = st.one_of(st.booleans(), st.integers(), st.floats(), st.text(max_size=12))
_ANY = st.recursive(_LEAF, lambda c: st.one_of(st.lists(c, max_size=3),
                                              st.dictionaries(st.text(string.ascii_letters, min_size=1, max_size=4),
                                                              c, max_size=3)), max_leaves=8)


@st.composite
def _robot_files(draw) -> str:
    keys = draw(st.lists(st.sampled_from(SCHEMA), max_size=8, unique=True))
    doc: dict[str, dict] = {}
    for k in keys:
        doc.setdefault(k.section, {})[k.name] = draw(_ANY if draw(st.integers(0, 19)) == 0 else _near(k))
    if draw(st.integers(0, 9)) == 0:  # now and then a section or key of no schema
        doc.setdefault(draw(st.sampled_from([*SECTIONS, "robots"])), {})[draw(st.text(string.ascii_lowercase,
                                                                                       min_size=1))] = 1
    return "".join(f"[{s}]\n" + "".join(f"{n} = {_toml(v)}\n" for n, v in t.items()) for s, t in doc.items())


def _check_quietly(text: str, capsys) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "robot.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        status = cli(["config", "check", path, "--json"])
    cap = capsys.readouterr()
    assert status in (0, 2), cap.err
    if status == 2:
        assert cap.err.startswith("ddr-pursuit config: error: ") and cap.err.count("\n") == 1, cap.err
    else:
        json.loads(cap.out)


@settings(max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=_robot_files())
def test_no_robot_file_makes_config_check_raise(text, capsys):
    _check_quietly(text, capsys)


@settings(max_examples=200, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=200))
def test_no_text_at_all_makes_config_check_raise(text, capsys):
    _check_quietly(text, capsys)


def test_loads_raises_only_the_robot_file_error_for_deep_nesting():
    with pytest.raises(RobotFileError):
        loads(DEEP)


def test_run_says_the_warnings_of_its_robot_file_before_it_runs(tmp_path, capsys):
    path = _file(tmp_path, '[robot]\nmax_motor_speed = 3000\n[output]\ntransport = "plant"\n[game]\nseconds = 0.2\n')
    assert cli(["run", "--config", path, "--sim-time", "--json"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (f"ddr-pursuit run: warning: {path}: robot.max_motor_speed = 3000 rad/s: above what real robots "
                      f"have (1..2100 rad/s); if it is in rpm, write 314.2 (in deg/s: 52.36)")
    assert err[1].startswith(f"ddr-pursuit run: warning: {path}: Vp = 150 m/s")


@pytest.mark.parametrize("key, name", [("plot", "run.png"), ("record", "run.mcap")])
def test_an_output_in_a_folder_that_cannot_be_made_is_one_line_exit_2_in_run(key, name, tmp_path, capsys):
    """A fuzzed file found it: log.plot = "GZ" passed and then ended run with an ArgumentTypeError traceback."""
    missing = tmp_path / "no" / "such" / name  # absolute: never created (only folders below the cwd are)
    path = _file(tmp_path, f'[output]\ntransport = "plant"\n[log]\n{key} = "{missing}"\n')
    assert cli(["run", "--config", path, "--sim-time", "--seconds", "0.2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"log.{key}: " in err and "does not exist" in err


def _evader_pairs():
    from ddr_pursuit.runtime.scenario import EVADERS
    return [(mode, ev) for mode in ("capture", "track", "band") for ev in sorted(EVADERS)]


@pytest.mark.parametrize("mode, evader", _evader_pairs())
def test_the_loader_refuses_exactly_the_evaders_a_run_of_that_game_refuses(mode, evader):
    """A fuzzed file found it: target.evader = "track-optimal" with the capture game passed config check,
    then run refused it (one place validates the robot file)."""
    import contextlib
    import io

    from ddr_pursuit.controller.errors import ParameterError
    from ddr_pursuit.runtime import RunOptions, run
    from ddr_pursuit.runtime.robotfile.run_defaults import run_fields
    text = f'[output]\ntransport = "plant"\n[game]\nmode = "{mode}"\nseconds = 0.1\n[target]\nevader = "{evader}"\n'
    try:
        rf = loads(text)
    except RobotFileError as e:
        assert f"target.evader = {evader!r}: plays the " in str(e)
        refused = True
    else:
        refused = False
    scenario = run_fields(rf)["scenario"] if not refused else loads(text.replace(f'evader = "{evader}"', 'evader = ""')
                                                                    ).scenario().with_(evader=evader)
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            run(RunOptions(transport="plant", lockstep=True, scenario=scenario, seconds=0.1))
        ran = True
    except ParameterError:
        ran = False
    assert ran != refused


@st.composite
def _plant_files(draw) -> str:
    """A robot file config check accepts, as a bench run: the in-process plant, a simulated target, short."""
    while True:
        text = draw(_robot_files())
        try:
            rf = loads(text)
        except RobotFileError:
            continue
        break
    given = {p: rf.values[p] for p in rf.given if p.split(".")[0] in ("robot", "game", "target", "log")}
    given.update({"target.source": "sim", "log.plot": "", "log.record": ""})  # no network, no files
    return '[output]\ntransport = "plant"\n' + "".join(
        f"[{s}]\n" + "".join(f"{p.split('.')[1]} = {_toml(v)}\n" for p, v in given.items() if p.startswith(s + "."))
        for s in ("robot", "game", "target", "log"))


@settings(max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                                   HealthCheck.filter_too_much, HealthCheck.large_base_example])
@given(text=_plant_files())
def test_a_file_config_check_accepts_is_one_run_accepts(text, capsys):
    """One place validates the robot file: whatever config check calls valid, run does not refuse (exit 2)
    nor end with a traceback. Fuzzing this found three: log.plot = "GZ", an evader of another game, a
    target so slow that no policy table covers region I."""
    try:
        loads(text)
    except RobotFileError:  # the plant/sim rewrite broke a rule spanning keys: not this property's case
        return
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "robot.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        status = cli(["run", "--config", path, "--sim-time", "--seconds", "0.2", "--no-plot", "--json"])
    err = capsys.readouterr().err
    assert status in (0, 1) and "Traceback" not in err, err
