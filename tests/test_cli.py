"""The CLI dispatcher: exit codes and one-line errors, never a traceback."""
from __future__ import annotations

import subprocess
import sys

import pytest

from ddr_pursuit.runtime.cli import COMMANDS, main


def test_no_arguments_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "commands:" in capsys.readouterr().out


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_unknown_command_is_one_line_exit_2(capsys):
    assert main(["fly"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown command" in err


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "abc"])
def test_non_finite_number_is_rejected_with_exit_2(value, capsys):
    rc = main(["decide", "capture", "--vp", value, "--ve", "0.5", "--b", "1", "--l", "1", "--x", "0", "--y", "3"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_every_command_module_has_the_contract():
    import importlib

    for mod, _help in COMMANDS.values():
        m = importlib.import_module(mod)
        assert isinstance(m.HELP, str) and m.HELP
        assert callable(m.add_arguments) and callable(m.main)


def test_console_script_bad_parameters_exit_2_without_traceback():
    # Vp <= Ve is a parameter error: the real process must exit 2 with one line.
    proc = subprocess.run(
        [sys.executable, "-m", "ddr_pursuit.runtime.cli", "decide", "capture", "--vp", "0.5", "--ve", "1",
         "--b", "1", "--l", "1", "--x", "0", "--y", "3", "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "ve_max" in proc.stderr
