"""``ddr-pursuit profile``: the JSON contract, the plot, the extra-stats hook, bad input.

Short runs only (a fraction of a second); no assertion on any duration.
"""
from __future__ import annotations

import json
import os

import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.rt import RtSettings
from ddr_pursuit.runtime.cli import main
from ddr_pursuit.sim import profiler

CONTRACT = {"hz", "ticks", "deadline_misses", "lateness_p50_us", "lateness_p99_us", "step_p50_ns",
            "alloc_blocks_per_tick", "gc_collections"}


@pytest.mark.parametrize("mode", ["capture", "track", "band"])
def test_json_has_the_contract_keys_in_every_mode(mode, capsys):
    assert main(["profile", "--hz", "1000", "--seconds", "0.4", "--mode", mode, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    r = json.loads(out)
    assert CONTRACT <= set(r)
    assert r["hz"] == 1000.0 and r["mode"] == mode and r["ticks"] > 0
    assert r["gc_collections"] == 0  # the runner freezes and disables the gc
    assert r["controller"]["faults"] == 0 and r["step_p50_ns"] > 0
    assert r["deadline_misses"] <= r["ticks"]


def test_text_report_and_plot(tmp_path, capsys):
    png = tmp_path / "h.png"
    assert main(["profile", "--hz", "500", "--seconds", "0.3", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "wake-up lateness" in out and "deadline misses" in out
    # read by a person: counters as words, nothing unmeasured as "nan", no Python dict reprs
    assert "controller ticks" in out and "{" not in out and " nan\n" not in out.lower() and "nan%" not in out
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_extra_stats_hook_joins_the_json(capsys):
    def bus():
        return {"bus_load": 0.25}

    profiler.register_extra_stats(bus)
    try:
        assert main(["profile", "--hz", "500", "--seconds", "0.2", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["bus_load"] == 0.25
    finally:
        profiler._EXTRA_STATS.remove(bus)


def test_real_time_settings_are_applied_or_reported(capsys):
    assert main(["profile", "--hz", "500", "--seconds", "0.2", "--json", "--cpus", "0", "--rt-priority", "10"]) == 0
    rt = json.loads(capsys.readouterr().out)["rt"]
    # Each requested setting lands in exactly one of the two lists.
    assert set(rt["applied"]) | set(rt["refused"]) == {"affinity", "sched_fifo"}
    assert not set(rt["applied"]) & set(rt["refused"])
    assert os.sched_getaffinity(0)  # restored to a usable set


@pytest.mark.parametrize("argv", [["--hz", "0"], ["--hz", "-5"], ["--hz", "nan"], ["--seconds", "0"],
                                  ["--seconds", "inf"], ["--mode", "chase"], ["--plot", "x.pdf"],
                                  ["--cpus", "a,b"], ["--spin-us", "-1"], ["--rt-priority", "200"]])
def test_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert main(["profile", "--seconds", "0.1", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_rt_settings_validate_and_restore():
    with pytest.raises(ParameterError):
        RtSettings(fifo_priority=0)
    with pytest.raises(ParameterError):
        RtSettings(cpus=[])
    before = os.sched_getaffinity(0)
    s = RtSettings(cpus=[sorted(before)[0]], lock_memory=True)
    rep = s.apply()
    assert set(rep.applied) | set(rep.refused) == {"affinity", "mlockall"}
    s.restore()
    s.restore()  # idempotent
    assert os.sched_getaffinity(0) == before


def test_policy_step_benchmark_helper_reports_positive_times():
    r = profiler.measure_step("capture", n=2000)
    assert r["p50_ns"] > 0 and r["p99_ns"] >= r["p50_ns"]
