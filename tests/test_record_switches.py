"""`sim` and `run` count the pursuer's mode switches with one rule (ddr_pursuit.runtime.record.Recorder.label)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from ddr_pursuit.runtime.record import Recorder
from ddr_pursuit.sim import scenarios

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cli_json(*argv) -> dict:
    """``ddr-pursuit ARGV --json`` in a fresh process (the user's view; no state shared between the two runs)."""
    p = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", *argv, "--json"], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def _pursuer_modes(summary):
    return [(m["t"], m["mode"]) for m in summary["modes"] if m["who"] == "pursuer"]


@pytest.mark.parametrize("name", ["capture-default", "fig6.13"])
def test_sim_and_run_count_the_same_switches(name):
    s = _cli_json("sim", name, "--no-baselines")
    r = _cli_json("run", "--transport", "plant", "--sim-time", "--scenario", name, "--no-plot")
    assert s["outcome"] == r["outcome"] == "captured"
    # `sim` tells the law the ideal plant it simulates (its --delay, --noise ... default to a declared 0); `run`
    # tells it what the robot's file says, here nothing: undeclared, so the law keeps its conservative 6 rad/s^2
    # until the robot shows it is ideal. The same rule counts the switches; they come a tick or two later.
    assert r["capture_time"] == pytest.approx(s["capture_time"], rel=0.01)  # the undeclared default costs < 1 %
    assert r["switches"] == s["switches"]
    rm, sm = _pursuer_modes(r), _pursuer_modes(s)
    assert [m for _, m in rm] == [m for _, m in sm]
    assert all(abs(tr - ts) <= 0.03 for (tr, _), (ts, _) in zip(rm, sm))
    assert all(m != "captured" for _, m in rm)


def _recorder():
    sc = scenarios.get("capture-default")
    return Recorder(sc, 10), sc.params.l


def test_a_label_after_the_deciding_row_is_not_a_switch():
    rec, l = _recorder()
    rec.add(0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 1.0, 1.0)
    rec.label(0.0, "pursuer", "cw")
    rec.add(0.1, 0.0, 0.0, 0.0, 2.0, 0.0, 1.0, 1.0)
    rec.label(0.1, "pursuer", "forward")
    assert rec.add(0.2, 0.0, 0.0, 0.0, 0.5 * l, 0.0, 1.0, 1.0) is False  # inside the circle: decided
    rec.label(0.2, "pursuer", "captured")
    rec.label(0.2, "evader", "caught")
    assert rec.switches == 1 and [m for _, _, m in rec.events] == ["cw", "forward"]


def test_repeats_and_evader_modes_are_not_switches():
    rec, _ = _recorder()
    for k, m in enumerate(["cw", "cw", "forward", "forward", "ccw"]):
        rec.add(0.1 * k, 0.0, 0.0, 0.0, 3.0, 0.0, 1.0, 1.0)
        rec.label(0.1 * k, "pursuer", m)
        rec.label(0.1 * k, "evader", "optimal")
    assert rec.switches == 2 and not math.isnan(rec.rows[0, 0])
