"""What the docs say about the robot file, bring-up, ROS 2 keys and the install, against the program (issue 23, 11).

Each claim that contradicted the program (guide.md section 3: bring-up refuses autopilots; the
troubleshooting table: ``can.drive = 'odrive05'`` is refused; notes/ros2.md: the ``[ros2]`` keys do not
exist; "14 other wheels") is read from the doc and checked against the code that decides it.
"""
import os
import re

import pytest

from ddr_pursuit.runtime.cli import main as cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _doc(name: str) -> str:
    return open(os.path.join(ROOT, "docs", name), encoding="utf-8").read()


def _section(text: str, title: str) -> str:
    start = text.index(title)
    end = text.find("\n## ", start + len(title))
    return text[start:end if end >= 0 else None]


def test_guide_bringup_section_names_the_mavlink_checks_the_bringup_runs():
    from ddr_pursuit.runtime.bringup.mavlink_steps import CHECK_NAMES
    s = " ".join(_section(_doc("guide.md"), "## 3. Bench bring-up").split())
    assert "Autopilots and ROS 2 bases are refused" not in s
    words = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine",
             10: "ten", 11: "eleven", 12: "twelve", 13: "thirteen", 14: "fourteen"}
    assert f"runs {words[len(CHECK_NAMES)]} checks" in s
    assert "A ROS 2 base is refused (exit 2)" in s


def test_bringup_refuses_a_ros2_base_as_the_guide_says(tmp_path, capsys):
    path = tmp_path / "robot.toml"
    path.write_text(open(os.path.join(ROOT, "examples", "ros2-base.toml")).read())
    assert cli(["bringup", "--config", str(path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_every_config_error_the_troubleshooting_table_quotes_is_what_config_check_prints(tmp_path, capsys):
    table = _section(_doc("guide.md"), "## 9. Troubleshooting")
    quoted = re.findall(r"`ddr-pursuit config: error: (\w+)\.(\w+) = ([^:`]+): ([^`]*)`", table)
    for section, name, value, rule in quoted:  # none today; a row added later is checked here
        path = tmp_path / "robot.toml"
        path.write_text(f"[{section}]\n{name} = {value.replace(chr(39), chr(34))}\n")
        assert cli(["config", "check", str(path)]) == 2
        assert rule.rstrip(". ") in capsys.readouterr().err


def test_the_troubleshooting_table_does_not_say_the_file_refuses_a_drive_it_accepts():
    from ddr_pursuit.bridge.can.drive import DRIVES
    from ddr_pursuit.runtime.robotfile import loads
    table = _section(_doc("guide.md"), "## 9. Troubleshooting")
    for drive in DRIVES:
        loads(f'[can]\ndrive = "{drive}"\n')  # every registered drive is a robot-file value
        assert f"can.drive = '{drive}': must be one of" not in table
    assert 'can.drive = "odrive05"' in table  # the row that says how to choose it


def test_the_ros2_note_names_each_flag_s_robot_file_key():
    from ddr_pursuit.runtime.robotfile.run_defaults import _SAME
    from ddr_pursuit.runtime.robotfile.schema import key
    note = _doc(os.path.join("notes", "ros2.md"))
    assert "do not exist" not in note
    keyed = {dest: path for path, dest in _SAME.items() if path.startswith("ros2.")}
    flags = re.findall(r"^\| `--(ros2-[a-z-]+)` \|", note, flags=re.M)
    assert flags, "the note's option table"
    keyless = []
    for flag in flags:
        dest = flag.replace("-", "_")
        if dest in keyed:
            key(keyed[dest])  # a real key of the schema
        else:
            keyless.append(flag)
    said = re.search(r"Two flags have no key: ([^.]+)\.", " ".join(note.split()))
    assert said and sorted(re.findall(r"`--(ros2-[a-z-]+)`", said.group(1))) == sorted(keyless)


def test_the_guide_counts_the_wheels_of_the_default_install():
    """``pip wheel .`` builds one wheel per distribution of the default install's dependency closure."""
    from importlib.metadata import requires

    from packaging.requirements import Requirement

    seen = set()

    def walk(name):
        norm = re.sub(r"[-_.]+", "-", name).lower()
        if norm in seen:
            return
        seen.add(norm)
        for r in requires(name) or []:
            req = Requirement(r)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                walk(req.name)
    walk("ddr-pursuit")
    text = " ".join(_doc("guide.md").split())
    m = re.search(r"ddr_pursuit-[\d.]+-py3-none-any\.whl` and (\d+) other wheels", text)
    assert m and int(m.group(1)) == len(seen) - 1, (m and m.group(1), sorted(seen))


@pytest.mark.parametrize("doc", ["guide.md", "robot-file.md"])
def test_the_docs_say_the_unit_does_not_restart_on_bad_input(doc):
    text = " ".join(_doc(doc).split())
    assert "does not restart on exit status 2" in text or "does not restart on exit" in text
    assert "RestartPreventExitStatus=2" in open(os.path.join(ROOT, "examples", "ddr-pursuit.service")).read()
