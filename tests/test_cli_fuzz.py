"""CLI arguments, fuzzed: every call ends with exit 0, 1 or 2 (one line on stderr), never a traceback
and never a hang; plus the disk-full write (summary kept, no partial file)."""
import errno
import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tools.cli import main  # the product CLI plus the workshop's check

NUMBERS = st.one_of(
    st.sampled_from(["0", "-0", "1", "-1", "-1e-3", "1e-9", "1e308", "-1e308", "nan", "inf", "-inf", "300", "-5",
                     "0x10", "1e6", "65536", "2.5", "", "x", "--", "1,2", "0,0", "63,64"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-2**40, 2**40).map(str),
)

# command -> (fixed arguments that keep a call short, options to fuzz)
COMMANDS = {
    "decide capture": (["--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "1", "--y", "3", "--json"],
                       ["--vp", "--ve", "--b", "--l", "--x", "--y", "--seed"]),
    "decide track": (["--vp", "1", "--ve", "0.4", "--b", "1", "--L", "1", "--theta", "40", "--phi", "180", "--json"],
                     ["--vp", "--ve", "--b", "--L", "--theta", "--phi"]),
    "sim": (["fig3.8", "--json", "--no-baselines"], ["--dt", "--seed", "--duration", "--tau", "--accel-max"]),
    "run": (["--transport", "plant", "--scenario", "fig3.8", "--json", "--no-plot"],
            ["--seconds", "--rate", "--seed"]),
    "run mavlink": (["--mavlink", "udpin:127.0.0.1:0", "--connect-timeout", "0.05", "--json", "--no-plot"],
                    ["--target-sysid", "--target-compid", "--evader-sysid", "--heartbeat-timeout",
                     "--pose-timeout", "--mavlink-rate", "--connect-timeout"]),
    "profile": (["--seconds", "0.02", "--json"], ["--hz", "--spin-us", "--rt-priority", "--bitrate", "--nodes"]),
}
SHORT = {"sim": ("--duration", 0.3), "run": ("--seconds", 0.3), "profile": ("--seconds", 0.05),
         "run mavlink": ("--connect-timeout", 0.3)}


def _short(cmd, opt, value):
    """Keep a call short: a fuzzed duration above the cap is replaced (its refusal is tested elsewhere)."""
    cap = SHORT.get(cmd)
    if cap and opt == cap[0]:
        try:
            if float(value) > cap[1]:
                return str(cap[1])
        except ValueError:
            pass
    return value


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(cmd=st.sampled_from(sorted(COMMANDS)), data=st.data())
def test_fuzzed_arguments_exit_0_1_or_2_without_a_traceback(cmd, data, capsys):
    fixed, options = COMMANDS[cmd]
    picks = data.draw(st.lists(st.tuples(st.sampled_from(options), NUMBERS), min_size=1, max_size=3))
    argv = cmd.split()[:1] + (cmd.split()[1:] if cmd.startswith("decide") else []) + list(fixed)
    for opt, value in picks:
        argv += [opt, _short(cmd, opt, value)]
    capsys.readouterr()  # what an earlier example printed
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc in (0, 1, 2), (argv, rc, err)
    assert "Traceback" not in err, argv
    if rc == 2:
        assert err.count("\n") == 1, (argv, err)
    if rc == 0 and "--json" in argv and out.strip():
        json.loads(out.strip().splitlines()[0], parse_constant=lambda c: pytest.fail(f"{c} in JSON: {argv}"))


@pytest.mark.parametrize("argv, needle", [
    (["run", "--sil", "--mavlink", "udpin:127.0.0.1:0", "--target-compid", "300"], "[0, 255]"),
    (["run", "--sil", "--mavlink", "udpin:127.0.0.1:0", "--target-compid", "-5"], "[0, 255]"),
    (["run", "--sil", "--seconds", "1e308"], "86400"),
    (["profile", "--hz", "1e-9"], "[1, 100000] Hz"),
    (["sim", "fig6.13", "--duration", "1e308"], "3600"),
    (["check", "capture", "--vp", "1", "--ve", "0.5", "--b", "0.2", "--l", "0.5", "--h", "0.001"], "cells"),
    (["run", "--mavlink", "/dev/ttyX,57600"], "pyserial"),
    (["run", "--sil", "--plot", "/nonexistent-ddr/dir/x.png"], "does not exist"),
    (["run", "--sil", "--plot", "x"], "does not exist"),
])
def test_out_of_range_and_impossible_arguments_name_the_bound(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if argv[-1] == "x":
        argv = argv[:-1] + [str(tmp_path / "x")]
        needle = ".png"
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err


def test_a_missing_folder_is_created_below_the_current_one_only(tmp_path, monkeypatch, capsys):
    # the README's commands write out/...png on a fresh clone
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["sim", "fig3.8", "--duration", "0.3", "--plot", "out/a/fig.png", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plot"] == "out/a/fig.png" and (work / "out/a/fig.png").exists()
    assert main(["sim", "fig3.8", "--duration", "0.3", "--plot", "../elsewhere/fig.png"]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "elsewhere").exists()
    assert main(["partition", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--extent", "-3"]) == 2
    assert "--extent" in capsys.readouterr().err
    assert main(["run", "--sil", "--mavlink", "bogus", "--seconds", "1"]) == 2
    assert "expected udpin" in capsys.readouterr().err


def test_a_negative_number_parses_as_a_value(capsys):
    rc = main(["decide", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1", "--x", "-2", "--y", "-1e-3",
               "--json"])
    assert rc == 0 and json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("argv", [
    ["run", "--transport", "plant", "--scenario", "fig3.8", "--seconds", "0.3", "--json"],
    ["sim", "fig3.8", "--duration", "0.3", "--json"],
], ids=["run", "sim"])
def test_disk_full_keeps_the_summary_and_leaves_no_partial_plot(argv, tmp_path, capsys, monkeypatch):
    from matplotlib.figure import Figure

    def full(self, fname, *a, **kw):
        with open(fname, "wb") as f:
            f.write(b"\x89PNG partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(Figure, "savefig", full)
    png = tmp_path / "run.png"
    rc = main(argv + ["--plot", str(png)])
    out, err = capsys.readouterr()
    assert rc == 1 and "No space left" in err and err.count("\n") == 1
    s = json.loads(out.strip().splitlines()[0])  # printed before the plot was tried
    assert s["outcome"] == "tracked" and s["plot"] == str(png)
    assert os.listdir(tmp_path) == []  # neither the PNG nor the temporary file
