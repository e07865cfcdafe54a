"""Allocation-free steady state: 100 000 ticks against the SIL plant allocate nothing, in every mode.

The measurement is taken inside the loop (after tick 1 and after the last
tick), so the harness's own bookkeeping is not counted. Free lists are warmed
up first (transient floats and tuples are reused from them; what must not
happen is growth). The gc stays *enabled* here: a collection would show in
``gc.get_stats()``, and the gen-0 count would grow with every container that
survives a tick.
"""
from __future__ import annotations

import gc
import sys
from array import array

import pytest
from rigs import SilHarness, StepClock, default_params

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.perf import StagePerf
from ddr_pursuit.controller.policies import CODE_CAPTURED
from ddr_pursuit.controller.rate import RateRunner

N = 100_000
PERIOD = 1_000_000  # [ns]


@pytest.fixture(scope="module")
def params():
    return default_params()


@pytest.fixture(scope="module")
def table(params):
    return CapturePolicyTable.build(CaptureGame(params["capture"]), resolution=0.01)


def _warm_up(h: SilHarness, out, codes) -> None:
    """5 000 ticks, then on until a robust capture law told nothing has judged whether the robot is the ideal one
    (at most 40 000 more): its one-time "not ideal" stops stepping the exact law, and the live floats change once
    by a block or two there (measured: at about 17 500 ticks in this harness). A change of state, not growth."""
    _run(h, 5000, out, codes)
    for _ in range(16):
        if _judged(h):
            break
        _run(h, 2500, out, codes)
    _run(h, 2500, out, codes)


def _judged(h: SilHarness) -> bool:
    """True unless the capture law is a robust one told nothing that still takes the robot for the ideal one."""
    pol = h.controller.policies[2]
    return not (getattr(pol, "_handover", False) and getattr(pol, "_ideal_ok", False))


def _run(h: SilHarness, n: int, out, codes) -> None:
    read = h.read_inputs
    compute = h.compute
    write = h.write_outputs
    clock = h.clock
    c = h.controller
    blocks = sys.getallocatedblocks
    count = gc.get_count
    for k in range(n):
        read()
        compute(clock())
        write()
        code = c.code
        codes[code if code >= 0 else 101] += 1
        if k == 0:
            g0, g1, g2 = count()
            out[1] = g0
            out[2] = g1
            out[0] = blocks()
    g0, g1, g2 = count()
    out[4] = g0
    out[5] = g1
    out[3] = blocks()


@pytest.mark.slow  # 100 000 ticks per mode: ~5-10 s each on a loaded 2-core machine
@pytest.mark.parametrize("mode", ["track", "band", "capture"])
def test_steady_state_allocates_nothing_over_100k_ticks(mode, params, table):
    # Collect the configure-time garbage (the table's value grid, earlier tests) *before* the
    # warm-up, as callers of the rate runner do: left for later it made the count off by one
    # depending on which tests ran first (docs/notes/loop.md, "Integration round").
    gc.collect()
    clock = StepClock(step=PERIOD // 2)  # two clock reads per tick: 1 ms of controller time per tick
    h = SilHarness(mode, PERIOD, params=params, clock=clock, capture_table=table)
    out = array("q", [0] * 6)
    codes = array("q", [0] * 102)
    # Warm-up: fills the free lists to the run's peak, specialises the bytecode and
    # takes every counter past 256 (the small-int cache). No gc.collect() after it:
    # a collection empties the free lists and a branch first met later would refill one.
    _warm_up(h, out, codes)
    stats0 = [s["collections"] for s in gc.get_stats()]
    for i in range(len(codes)):
        codes[i] = 0
    _run(h, N + 1, out, codes)
    grown = out[3] - out[0]
    if grown != 0:
        # A block *freed* during the window (a float leaving a full free list for pymalloc,
        # a leftover of whatever ran before in this process) is not an allocation; it showed
        # once in a full-suite ordering. Nor is one block more: a branch met for the first time
        # (the table's boundary cells, 2 % of them, run the closed-form test) raised a free
        # list's high-water mark once. Either must be a one-off: the next window is exact.
        assert grown <= 1, f"{mode}: {grown} blocks allocated over {N} ticks"
        _run(h, N + 1, out, codes)
        grown = out[3] - out[0]
    stats1 = [s["collections"] for s in gc.get_stats()]
    c = h.controller
    assert grown == 0, f"{mode}: {grown} blocks allocated over {N} ticks"
    assert (out[4], out[5]) == (out[1], out[2]), f"{mode}: gc counts {list(out)}"
    assert stats1 == stats0
    # The run was real work, not a stopped robot.
    assert c.faults == 0 and c.stale_ticks == 0
    moving = sum(codes[i] for i in range(101) if i != CODE_CAPTURED)
    assert moving > N // 2
    if mode == "capture":
        assert h.captures >= 1 and sum(1 for i in range(5) if codes[i]) >= 2
    h.close()


def test_rate_runner_cycle_allocates_nothing(params, table):
    """The runner's own loop (fake clock, so it never sleeps for real) adds no growth either."""
    clock = StepClock(step=50_000)  # each read costs 50 us: sleep, spin and overrun paths all taken
    h = SilHarness("capture", PERIOD, params=params, clock=clock, capture_table=table)
    _warm_up(h, array("q", [0] * 6), array("q", [0] * 102))  # as above
    out = array("q", [0, 0, 0])
    blocks = sys.getallocatedblocks
    inner = h.write_outputs

    def write():
        inner()
        k = out[2] + 1
        out[2] = k
        if k == 500:
            out[0] = blocks()
        out[1] = blocks()

    def sleep(s):
        clock.t += int(s * 1e9)

    r = RateRunner(PERIOD, read_inputs=h.read_inputs, compute=h.compute, write_outputs=write,
                   clock=clock, sleep=sleep, spin_ns=300_000, perf=StagePerf(1 << 15))
    # (rings larger than the measured run: a ring index wrapping to 0 re-crosses the small-int
    # cache, a bounded +-6 block step that would land in the measurement)
    r.run(max_ticks=5000)  # warm-up of the runner's own paths (sleep, spin, stages)
    for _ in range(16):  # ... and past the capture law's judgement of the robot (see _warm_up)
        if _judged(h):
            break
        r.run(max_ticks=2500)
    r.run(max_ticks=2500)
    out[2] = 0
    assert r.run(max_ticks=20_000) == 20_000
    if out[1] - out[0] == 1:  # a branch met for the first time (see above): the next window is exact
        out[2] = 0
        assert r.run(max_ticks=20_000) == 20_000
    assert out[1] == out[0], f"{out[1] - out[0]} blocks over {20_000 - 500} runner cycles"
    h.close()
