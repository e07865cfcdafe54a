"""Progress bars (ddr_pursuit.runtime.progress): drawn on a terminal's stderr only, never without a TTY or under --json."""
from __future__ import annotations

import io
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddr_pursuit.runtime import progress

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class _Tty(io.StringIO):
    """A text stream that says it is a terminal (the bar's logic without a device)."""

    def isatty(self) -> bool:
        return True


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _pty_pair():
    """(master fd, slave as a text stream): a real pseudo-terminal, so ``isatty()`` is the kernel's answer."""
    master, slave = os.openpty()
    return master, os.fdopen(slave, "w", buffering=1)


def _drain(fd: int) -> bytes:
    """Everything readable on ``fd`` now (the pty's master end)."""
    import select
    out = b""
    while select.select([fd], [], [], 0.2)[0]:
        try:
            chunk = os.read(fd, 65536)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    return out


def test_no_output_without_a_tty():
    s = io.StringIO()
    with progress.bar(10, "work", stream=s, interval_s=0.0) as b:
        for _ in range(10):
            b.update()
        b(5, 10)
    assert s.getvalue() == ""
    assert not progress.wanted(s)


def test_no_output_on_a_tty_under_json():
    s = _Tty()
    with progress.bar(10, "work", stream=s, quiet=True, interval_s=0.0) as b:
        b.update(10)
    assert s.getvalue() == ""


def test_closed_or_odd_streams_are_not_terminals():
    s = io.StringIO()
    s.close()
    assert not progress.wanted(s)
    assert not progress.wanted(object())


def test_bar_on_a_real_pty_draws_and_erases():
    master, slave = _pty_pair()
    try:
        assert progress.wanted(slave)
        with progress.bar(4, "runs", stream=slave, interval_s=0.0) as b:
            for _ in range(4):
                b.update()
        out = _drain(master).decode()
    finally:
        slave.close()
        os.close(master)
    assert "runs [" in out and "100% 4/4" in out and " 25% 1/4" in out
    assert out.endswith("\r")  # erased: the next output starts on a clean line
    assert "\n" not in out  # one line, redrawn in place


def test_redraws_are_throttled_but_the_end_is_drawn():
    s, clock = _Tty(), _Clock()
    b = progress.Bar(1000, "x", stream=s, interval_s=1.0, clock=clock)
    for _ in range(999):
        b.update()  # no time passes: only the first update draws
    assert s.getvalue().count("\r") == 1
    b.update()
    assert "100% 1000/1000" in s.getvalue()
    clock.t = 5.0
    b.close()
    b.close()  # idempotent
    b.update()  # after close: nothing more
    assert s.getvalue().endswith(" " * len(b.line()) + "\r") or s.getvalue().endswith("\r")


def test_callback_form_takes_done_and_total():
    s = _Tty()
    b = progress.Bar(1, "table", stream=s, interval_s=0.0)
    b(3, 12)
    assert " 25% 3/12" in s.getvalue()
    b(12, 12)
    assert "100% 12/12" in s.getvalue()


def test_echo_keeps_result_lines_whole(capsys):
    s = _Tty()
    b = progress.Bar(2, "rows", stream=s, interval_s=0.0)
    b.update()
    b.echo("| row 1 |")
    assert capsys.readouterr().out == "| row 1 |\n"
    drawn = s.getvalue()
    # the bar was erased before the line and drawn again after it
    assert drawn.count("rows [") == 2 and ("\r" + " " * len(b.line()) + "\r") in drawn


def test_timed_bar_moves_from_its_own_thread_and_stops():
    master, slave = _pty_pair()
    try:
        before = threading.active_count()
        with progress.timed(0.3, "loop", stream=slave, interval_s=0.05):
            threading.Event().wait(0.4)
        assert threading.active_count() == before  # the drawing thread was joined
        out = _drain(master).decode()
    finally:
        slave.close()
        os.close(master)
    assert "loop [" in out and "100%" in out and out.endswith("\r")


def test_timed_bar_without_a_tty_starts_no_thread():
    s = io.StringIO()
    before = threading.active_count()
    with progress.timed(10.0, "loop", stream=s, interval_s=0.01):
        assert threading.active_count() == before
    assert s.getvalue() == ""


@given(st.floats(-1e6, 1e6), st.floats(1e-3, 1e6))
def test_line_percent_and_width_stay_in_range(done, total):
    b = progress.Bar(total, "p", stream=io.StringIO(), clock=_Clock())
    b.set(done)
    line = b.line()
    pct = int(line.split("]")[1].split("%")[0])
    assert 0 <= pct <= 100
    assert line.count("#") + line.count(".") - line.split("]")[1].count(".") == progress.WIDTH


@pytest.mark.parametrize("total", [0, -3, float("nan"), float("inf")])
def test_degenerate_totals_draw_a_finite_bar(total):
    s = _Tty()
    b = progress.Bar(total, "d", stream=s, interval_s=0.0)
    b.update()
    assert "100%" in s.getvalue() and "nan" not in s.getvalue()


def _cli_on_pty(args: list[str]) -> tuple[str, str, int]:
    """Run ``ddr-pursuit ARGS`` with stderr on a pseudo-terminal; (stdout, what the terminal got, status)."""
    master, slave = os.openpty()
    env = dict(os.environ, MPLBACKEND="Agg")
    try:
        p = subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=slave, env=env)
        os.close(slave)
        chunks = []
        while True:
            try:
                c = os.read(master, 65536)
            except OSError:  # EIO: the child closed its end
                break
            if not c:
                break
            chunks.append(c)
        out = p.stdout.read().decode()
        p.wait(timeout=120)
    finally:
        os.close(master)
    return out, b"".join(chunks).decode(errors="replace"), p.returncode


@pytest.mark.parametrize("json_flag", [False, True])
def test_check_track_bar_on_a_terminal_not_under_json(json_flag):
    args = ["check", "track", "--gamma", "1", "--delta", "20", "40", "--factors", "0.5", "2", "--duration", "0.5"]
    out, tty, status = _cli_on_pty(args + (["--json"] if json_flag else []))
    assert status == 0, tty
    if json_flag:
        assert tty == "" and out.startswith("{")
    else:
        assert "track runs [" in tty and "100% 4/4" in tty
        assert "[" not in out.split("\n")[0]  # the report on stdout has no bar in it


def test_check_track_no_bar_when_stderr_is_a_pipe():
    p = subprocess.run([sys.executable, "-m", "tools.cli", "check", "track", "--gamma", "1", "--delta", "20",
                        "--factors", "2", "--duration", "0.5"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stderr == ""


def test_table_build_reports_its_rows_and_builds_the_same_table():
    from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
    from ddr_pursuit.controller.params import CaptureParams
    game = CaptureGame(CaptureParams(1.0, 0.787, 1.0, 1.0))  # a small region I: a fast build
    seen = []
    t = CapturePolicyTable.build(game, progress=lambda k, n: seen.append((k, n)))
    plain = CapturePolicyTable.build(game)
    assert seen[-1][0] == seen[-1][1] == len(seen) and [k for k, _ in seen] == list(range(1, len(seen) + 1))
    assert t._cells == plain._cells and np.array_equal(t.values, plain.values, equal_nan=True)
    none = []
    CapturePolicyTable.build(game, value_resolution=0.0, progress=lambda k, n: none.append((k, n)))
    assert none == [(1, 1)]  # no value grid: one unit, the cells


def test_prepare_builds_once_and_reports_only_a_real_build():
    from ddr_pursuit.runtime import games
    from ddr_pursuit.sim import scenarios
    sc = scenarios.get("fig6.13").with_(pursuer_options={"table_resolution": 0.0123})
    first, again = [], []
    games.prepare(sc, lambda k, n: first.append(k))
    games.prepare(sc, lambda k, n: again.append(k))
    assert first and again == []  # the second call finds the cached table
    t = games.capture_table(sc.params, 0, 0.0123)
    assert t.resolution == pytest.approx(0.0123, rel=1e-2)
    games.prepare(scenarios.get("fig3.8"), lambda k, n: again.append(k))  # no table in a tracking game
    assert again == []
