"""Open registries: an out-of-tree package (``examples/plugin/``) adds a drive, its emulator, a target source
and an evader through entry points, without touching the tree.

The example is installed for real (pip, no network, no build isolation) into a folder of its own, and
every check runs in a child interpreter that has that folder on its path: the test process's own
registries never see the plug-in. A second, hand-written distribution (``ddr-pursuit-broken-plugin``:
only its ``dist-info``, which is all that entry-point discovery reads) declares a drive whose module does
not import and a drive named like a built-in.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ddr_pursuit.bridge.can.drive import drive_names
from ddr_pursuit.runtime.targets import TARGETS

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin"


@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory) -> Path:
    """The example plug-in installed (pip --target) into a fresh folder."""
    src = tmp_path_factory.mktemp("src") / "plugin"
    shutil.copytree(PLUGIN, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    site = tmp_path_factory.mktemp("site")
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                        "--disable-pip-version-check", "-q", "--target", str(site), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert list(site.glob("ddr_pursuit_example_plugin-*.dist-info"))
    return site


@pytest.fixture(scope="module")
def broken_dir(tmp_path_factory) -> Path:
    """A distribution whose drive module raises on import and whose other drive takes a built-in's name."""
    site = tmp_path_factory.mktemp("broken")
    (site / "ddr_broken_plugin.py").write_text("raise ImportError('needs the vendor SDK libfoo.so')\n")
    info = site / "ddr_pursuit_broken_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ddr-pursuit-broken-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [ddr_pursuit.drives]
        brokendrive = ddr_broken_plugin:Drive
        odrive = ddr_pursuit_example_plugin.drive:ExampleODrive

        [ddr_pursuit.targets]
        brokentarget = ddr_broken_plugin:factory
        """))
    return site


def _py(paths, *args, code: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """A child interpreter with ``paths`` first on its path: ``python -c code`` or ``python -m ddr_pursuit args``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(p) for p in paths), MPLBACKEND="Agg")
    argv = [sys.executable, "-c", code] if code is not None else [sys.executable, "-m", "ddr_pursuit", *args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env, cwd=paths[0])


def test_the_test_process_does_not_see_the_plug_in():
    # the plug-in reaches only the child interpreters: this process's registries stay the tree's own
    assert "example-odrive" not in drive_names() and "circle" not in TARGETS


def test_plug_in_choices_reach_every_registry_the_cli_and_the_robot_file(plugin_dir):
    r = _py([plugin_dir], code=textwrap.dedent("""\
        import json
        from ddr_pursuit.bridge.can.drive import drive_class, drive_names
        from ddr_pursuit.runtime.robotfile.schema import key
        from ddr_pursuit.runtime.scenario import EVADERS
        from ddr_pursuit.runtime.targets import TARGETS
        from ddr_pursuit.sim.drives import EMULATORS
        cls = drive_class("example-odrive")
        print(json.dumps({"drives": drive_names(), "targets": list(TARGETS), "evaders": list(EVADERS),
                          "emulators": list(EMULATORS), "nodes": cls.default_nodes,
                          "schema_drive": key("can.drive").choices, "schema_target": key("target.source").choices,
                          "schema_evader": key("target.evader").choices}))
        """))
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["drives"][:3] == ["odrive", "odrive05", "cia402"] and got["drives"][3:] == ["example-odrive"]
    assert "circle" in got["targets"] and "zigzag" in got["evaders"] and "example-odrive" in got["emulators"]
    assert got["nodes"] == [4, 5]
    assert "example-odrive" in got["schema_drive"] and "circle" in got["schema_target"]
    assert "zigzag" in got["schema_evader"]
    h = _py([plugin_dir], "run", "--help")
    assert h.returncode == 0 and "example-odrive" in h.stdout and "circle" in h.stdout


def test_a_sil_run_drives_the_plug_in_drive_and_chases_the_plug_in_target(plugin_dir):
    r = _py([plugin_dir], "run", "--sil", "--sim-time", "--can", "virtual:plugin-run", "--drive", "example-odrive",
            "--target", "circle", "--scenario", "capture-default", "--seconds", "20", "--json", "--no-plot")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["drive"] == "example-odrive" and s["nodes"] == [4, 5] and s["halt_reason"] is None
    # the emulated ODrives on nodes 4, 5 armed and drove the plant; the circling target (half the evader's
    # speed) is caught, in simulated time (3.73 s when written; the scenario's own evader takes 6.55 s)
    assert s["outcome"] == "captured" and 1.0 < s["capture_time"] < 20.0
    assert s["target"] == {"source": "circle", "published": s["steps"]}  # one sample a control step, all ours


def test_a_plug_in_evader_plays_in_the_simulator(plugin_dir):
    r = _py([plugin_dir], "sim", "capture-default", "--evader", "zigzag", "--no-baselines", "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    # capture-default is a capture state of the game: its value (6.55 s) is the longest any evader holds out,
    # so the plug-in's zig-zag is caught, and no later (5.36 s when written)
    assert s["evader"] == "zigzag" and s["outcome"] == "captured"
    assert s["capture_time"] <= s["predicted_time_to_capture"] + 0.05


@pytest.mark.parametrize("argv, names", [
    (["run", "--sil", "--sim-time", "--drive", "brokendrive", "--seconds", "1", "--no-plot"], "brokendrive"),
    (["run", "--sil", "--sim-time", "--target", "brokentarget", "--seconds", "1", "--no-plot"], "brokentarget"),
])
def test_a_broken_plug_in_is_one_line_naming_it(plugin_dir, broken_dir, argv, names):
    r = _py([broken_dir, plugin_dir], *argv)
    assert r.returncode == 2, (r.stdout, r.stderr)
    err = [line for line in r.stderr.splitlines() if "ignored: the name is taken" not in line]
    assert len(err) == 1 and names in err[0] and "ddr_broken_plugin" in err[0] and "libfoo" in err[0], r.stderr
    assert "Traceback" not in r.stderr


def test_a_name_clash_keeps_the_built_in_and_is_reported(plugin_dir, broken_dir):
    r = _py([broken_dir, plugin_dir], code=textwrap.dedent("""\
        from ddr_pursuit.bridge.can.drive import DRIVES, drive_class
        from ddr_pursuit.bridge.can.odrive import ODriveDrive
        assert drive_class("odrive") is ODriveDrive
        print(*DRIVES.clashes(), sep="\\n")
        """))
    assert r.returncode == 0, r.stderr
    (clash,) = r.stdout.splitlines()
    assert "'odrive'" in clash and "ddr-pursuit-broken-plugin" in clash and "ignored" in clash
    assert clash in r.stderr  # said on stderr once, when the entry points were read
    h = _py([broken_dir, plugin_dir], "run", "--help")
    assert h.returncode == 0 and h.stderr.count("ignored: the name is taken") == 1


def test_a_robot_file_may_name_the_plug_in_drive_and_target(plugin_dir, tmp_path):
    text = (ROOT / "examples" / "odrive-can.toml").read_text()
    assert 'drive = "odrive"' in text and 'source = "udp"' in text
    robot = tmp_path / "plugged.toml"
    robot.write_text(text.replace('drive = "odrive"', 'drive = "example-odrive"')
                     .replace('source = "udp"', 'source = "circle"'))
    r = _py([plugin_dir], "config", "check", str(robot))
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout and "target from circle" in r.stdout
    bare = _py([tmp_path], "config", "check", str(robot))  # the same file without the plug-in: one line, exit 2
    assert bare.returncode == 2 and bare.stderr.count("\n") == 1 and "'circle'" in bare.stderr
