"""The live status line: stdlib logging at INFO, one journald-friendly line (no ANSI) about once a second, on
every transport (the run tap's writer thread formats it, never the loop); the bus load where there is a bus."""
from __future__ import annotations

import logging
import re

import pytest

from ddr_pursuit.runtime.record_mcap import RunTap

LINE = re.compile(r"^status t=-?\d+\.\ds mode=(track|band|capture|none) region=\S+ d=(\d+\.\d\d|-)m "
                  r"reason=[a-z_]+( load=(\d+\.\d%|-))?"
                  # then the optional words: refusals, the measured ages ("can interval 10/10 ms"), the game fit
                  r"( [a-z].*)?$")


def _status(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.status"]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("transport", ["plant", "can", "mavlink"])
def test_a_run_logs_status_lines_at_info(run_rig, caplog, transport):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    kw = {"bus": "virtual:status-can"} if transport == "can" else {}
    s, _ = run_rig(transport, scenario="capture-default", seconds=3.0, **kw)
    lines = _status(caplog)
    assert s["exit_status"] == 0 and len(lines) >= 1, lines  # (simulated time may end within the first second)
    for ln in lines:
        assert LINE.match(ln), ln
        assert "\x1b" not in ln and "\n" not in ln
    assert all(" mode=capture " in ln for ln in lines) and len(set(lines)) == len(lines)
    last = lines[-1]
    assert f"t={s['ticks'] * 0.01 - 0.01:.1f}s" in last or f"t={s['time']:.1f}s" in last
    assert float(re.search(r" d=([\d.]+)m", last).group(1)) == pytest.approx(s["final_distance"], abs=0.06)
    # How many lines a lockstep run logs is the wall clock's business (the writer thread paces them by wall
    # time, the run is simulated and may end before a second has passed): only what holds for any number of
    # lines is asserted (issue 23, item 12: a run whose only line was the first, "load=-", failed CI).
    if transport == "can":
        assert all(" load=" in ln for ln in lines)
        # the first line has no interval to measure over; every later one has one (game time moved on)
        assert all(re.search(r" load=\d+\.\d%( |$)", ln) for ln in lines[1:]), lines
        loads = [float(m.group(1)) for m in (re.search(r"load=([\d.]+)%", ln) for ln in lines) if m]
        assert all(abs(v - 100 * s["bus"]["bus_load"]) < 1.5 for v in loads)
    else:
        assert all(" load=" not in ln for ln in lines)


def test_the_status_line_load_is_the_bus_load_over_the_game_time_since_the_last_line(caplog):
    """The load figure, deterministically: the tap's clock is the test's, a line per game second."""
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    now = [0.0]
    tap = RunTap(_Controller(), status_period_s=1.0, clock=lambda: now[0], bus=_Bus)
    tap.start(thread=False)
    for k in range(40):  # 4 s at 10 Hz, 20 kbit per game second on a 500 kbit/s bus: 4.0 %
        now[0] = k * 0.1
        _Bus.stats.bits = k * 2000
        tap.put(k * 0.1, k * 100_000_000, 0.0, 0.0, None)
        tap.drain()
    tap.close(end="time limit", status=0)
    lines = _status(caplog)
    assert lines[0].endswith(" load=-") and len(lines) == 5
    assert all(ln.endswith(" load=4.0%") for ln in lines[1:]), lines


def test_a_wall_clock_can_run_logs_about_once_a_second(run_rig, caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    s, _ = run_rig("can", bus="virtual:status-wall", clock="wall", scenario="fig3.8", seconds=3.0)
    ts = [float(re.search(r"t=([\d.]+)s", ln).group(1)) for ln in _status(caplog)]
    # the first line and the forced last one at least; how far apart in game time depends on how the loop kept
    # up with the wall clock (the pacing itself: test_the_line_is_formatted_at_most_once_per_period)
    # (two lines may show the same tenth of a second: the last periodic one and the forced one at close)
    assert s["exit_status"] == 0 and ts == sorted(ts) and len(ts) >= 2


class _Controller:
    xp = yp = th = 0.0
    xe, ye = 3.0, 4.0
    ev_t_ns, have_ev = 0, True
    mode, code, reason, ttc = 0, -1, 2, float("nan")

    def __init__(self):
        from array import array
        self.wheel_cmd = array("d", (0.0, 0.0))


class _Bus:
    class stats:
        bits = 0
        bitrate = 500_000


def test_the_line_is_formatted_at_most_once_per_period(caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    now = [0.0]
    tap = RunTap(_Controller(), status_period_s=1.0, clock=lambda: now[0], bus=_Bus)
    tap.start(thread=False)
    formatted = []
    inner = tap.status_line
    tap.status_line = lambda row: formatted.append(row[0]) or inner(row)
    for k in range(30):  # 3 s of loop time, the writer draining every 0.1 s
        now[0] = k * 0.1
        _Bus.stats.bits = k * 5000
        tap.put(k * 0.1, k * 100_000_000, 0.0, 0.0, None)
        tap.drain()
    tap.close(end="time limit", status=0)
    lines = _status(caplog)
    assert formatted == pytest.approx([0.0, 1.0, 2.0, 2.9], abs=1e-9)  # 0, every second, and the last at close
    assert lines[1] == "status t=1.0s mode=track region=none d=5.00m reason=stale load=10.0%"
    assert lines[0].endswith("load=-")  # no interval yet


def test_below_info_nothing_is_formatted(caplog):
    caplog.set_level(logging.WARNING, logger="ddr_pursuit.status")
    tap = RunTap(_Controller(), clock=lambda: 0.0)
    tap.start(thread=False)
    called = []
    tap.status_line = lambda row: called.append(row)
    tap.put(0.0, 0, 0.0, 0.0, None)
    tap.drain()
    tap.close(end="time limit", status=0)
    assert called == [] and _status(caplog) == []


def test_cli_log_level_info_prints_status_lines_on_stderr(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--transport", "plant", "--sim-time", "--scenario",
                        "fig3.8", "--seconds", "1", "--log-level", "info", "--json"], cwd=root, capture_output=True,
                       text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    status = [ln for ln in r.stderr.splitlines() if "status t=" in ln]
    assert status and all(ln.startswith("INFO ddr_pursuit.status: status t=") for ln in status)
    assert "\x1b" not in r.stderr
    q = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--transport", "plant", "--sim-time", "--scenario",
                        "fig3.8", "--seconds", "1", "--log-level", "warning", "--json"], cwd=root,
                       capture_output=True, text=True, timeout=100)
    assert q.returncode == 0 and "status t=" not in q.stderr
