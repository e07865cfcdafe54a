"""Without matplotlib (the wheel's default install): a skipped optional plot is no failure (issue 23, item 7).

Each command runs in a fresh interpreter whose import system refuses matplotlib (a ``sys.meta_path``
finder), as a user's install without the ``[plot]`` extra does: the command's normal exit status, its
whole report, and one warning line on stderr naming ``pip install 'ddr-pursuit[plot]'``. ``partition``,
whose picture is its only output, is refused on one line (exit 2).
"""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HINT = "plot not written: matplotlib is not installed (pip install 'ddr-pursuit[plot]')"

#: a fresh interpreter with matplotlib hidden, then the command line (tools.cli: the product plus `check`)
_BLOCKED = """
import sys
class _NoMatplotlib:
    def find_spec(self, name, path=None, target=None):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _NoMatplotlib())
from tools.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _run(*argv, hidden: bool = True, cwd=None) -> subprocess.CompletedProcess:
    code = _BLOCKED if hidden else _BLOCKED.replace("sys.meta_path.insert(0, _NoMatplotlib())", "")
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=300,
                          cwd=cwd or ROOT, env=env)


def test_the_blocker_hides_matplotlib():
    p = subprocess.run([sys.executable, "-c", _BLOCKED.split("from tools.cli")[0] + "import matplotlib"],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=ROOT))
    assert p.returncode == 1 and "ModuleNotFoundError: No module named 'matplotlib'" in p.stderr


def _one_warning(p: subprocess.CompletedProcess, command: str) -> None:
    assert p.stderr == f"ddr-pursuit {command}: warning: {HINT}\n", p.stderr


@pytest.mark.parametrize("argv, command", [
    (["run", "--transport", "plant", "--scenario", "fig6.13", "--sim-time", "--json"], "run"),
    (["sim", "fig6.13", "--no-baselines", "--json"], "sim"),
    (["config", "check", os.path.join(ROOT, "examples", "odrive-can.toml"), "--json"], "config"),
    (["profile", "--hz", "200", "--seconds", "0.2", "--json"], "profile"),
])
def test_a_skipped_plot_keeps_the_report_and_the_exit_status(argv, command, tmp_path):
    png = tmp_path / "p.png"
    p = _run(*argv, "--plot", str(png))
    assert p.returncode == 0, p.stderr
    _one_warning(p, command)
    report = json.loads(p.stdout)  # the whole report, naming no plot that was not written
    assert "plot" not in report and not png.exists()
    assert len(report) > 3


def test_check_capture_without_matplotlib_has_the_status_of_the_comparison(tmp_path):
    argv = ["check", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--h", "0.25", "--refine", "2"]
    plain = _run(*argv)
    p = _run(*argv, "--plot", str(tmp_path / "c.png"))
    assert p.returncode == plain.returncode and p.returncode in (0, 1)
    _one_warning(p, "check")
    assert p.stdout == plain.stdout and "agreement:" in p.stdout and not list(tmp_path.iterdir())


def test_profile_text_report_is_whole_without_matplotlib(tmp_path):
    p = _run("profile", "--hz", "200", "--seconds", "0.2", "--plot", str(tmp_path / "h.png"))
    assert p.returncode == 0
    _one_warning(p, "profile")
    assert "wake-up lateness" in p.stdout and "allocated blocks per tick" in p.stdout


def test_partition_without_matplotlib_is_one_line_exit_2(tmp_path):
    p = _run("partition", "--out", str(tmp_path / "part.png"))
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == ("ddr-pursuit partition: error: the partition picture (the command's only output) needs "
                        "matplotlib, which is not installed (pip install 'ddr-pursuit[plot]')\n")
    assert not list(tmp_path.iterdir())


def test_the_plots_are_written_when_matplotlib_is_there(tmp_path):
    import matplotlib  # noqa: F401  (the dev extra installs it)
    p = _run("profile", "--hz", "200", "--seconds", "0.2", "--json", "--plot", str(tmp_path / "h.png"), hidden=False)
    assert p.returncode == 0 and p.stderr == "" and (tmp_path / "h.png").stat().st_size > 1000
    assert json.loads(p.stdout)["plot"] == str(tmp_path / "h.png")
