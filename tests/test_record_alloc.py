"""The loop stays allocation-free with the run record on: the tap's ``put`` (and its event path) copies floats
into preallocated rings and grows nothing, while the ring has room and once it is full (drops are counted).

The pattern of tests/test_loop_alloc.py: measured inside the loop, free lists warmed up first, the gc
enabled (a collection or a surviving container would show). The writer thread is not started here: it
allocates by design (JSON, the file), on its own thread, and ``sys.getallocatedblocks`` counts the whole
process; it drains after the window, and what it wrote is checked.
"""
from __future__ import annotations

import gc
import sys
from array import array

import pytest
from rigs import SilHarness, StepClock, default_params

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.runtime.record_mcap import RunTap
from ddr_pursuit.runtime.record_read import read_record

N = 20_000
PERIOD = 1_000_000  # [ns]


@pytest.fixture(scope="module")
def table():
    return CapturePolicyTable.build(CaptureGame(default_params()["capture"]), resolution=0.01)


def _run(h: SilHarness, tap: RunTap, n: int, k0: int, out) -> None:
    read, compute, write, clock = h.read_inputs, h.compute, h.write_outputs, h.clock
    c = h.controller
    put, capture = tap.put, tap.capture
    w = c.wheel_cmd
    blocks = sys.getallocatedblocks
    count = gc.get_count
    for k in range(n):
        read()
        now = clock()
        compute(now)
        write()
        t = (k0 + k) * 1e-3
        put(t, now, w[0], w[1], None)
        if k % 997 == 0:
            capture(t, 0.5)  # the event ring too (it fills: 256 slots, then drops)
        if k == 0:
            out[1], out[2], _ = count()
            out[0] = blocks()
    out[4], out[5], _ = count()
    out[3] = blocks()


@pytest.mark.parametrize("ring", ["room", "full"])
def test_the_tap_allocates_nothing_per_tick(tmp_path, table, ring):
    gc.collect()
    clock = StepClock(step=PERIOD // 2)
    h = SilHarness("capture", PERIOD, params=default_params(), clock=clock, capture_table=table)
    capacity = 4 * N + 20_000 if ring == "room" else 1000
    tap = RunTap(h.controller, path=str(tmp_path / "a.mcap"), capacity=capacity)
    tap.start(thread=False)
    out = array("q", [0] * 6)
    # warm-up (free lists, specialised bytecode, counters past the small ints): one short run and one
    # window of the measured length (the harness alone moves by one block between its first two windows)
    _run(h, tap, 5000, 0, out)
    _run(h, tap, N + 1, 5000, out)
    stats0 = [s["collections"] for s in gc.get_stats()]
    # two windows back to back: the capture law keeps a few floats whose lifetime crosses a window boundary
    # (one block made in one window, freed in the next: +1 then -1); anything allocated per tick and kept
    # would grow by thousands over 2 N ticks
    mark = array("q", [0])  # the first window's start, kept in C (an int object would itself be a block)
    _run(h, tap, N + 1, 5000 + N + 1, out)
    mark[0] = out[0]
    _run(h, tap, N + 1, 5000 + 2 * (N + 1), out)
    grown = out[3] - mark[0]
    stats1 = [s["collections"] for s in gc.get_stats()]
    assert grown <= 0, f"{grown} blocks allocated over {2 * N} ticks with the record on ({ring})"
    assert (out[4], out[5]) == (out[1], out[2]) and stats1 == stats0
    committed = tap.ticks.head
    if ring == "room":
        assert tap.ticks.dropped == 0 and committed >= 5000 + 2 * (N + 1)
    else:
        assert committed == 1000 and tap.ticks.dropped >= N
    tap.close(end="time limit", status=0)
    h.close()
    rec = read_record(tmp_path / "a.mcap")
    assert len(rec.ticks) == committed and rec.end()["dropped"] == tap.ticks.dropped
    assert rec.ticks[0]["mode"] == "capture" and rec.ticks[-1]["t"] == pytest.approx((committed - 1) * 1e-3)
