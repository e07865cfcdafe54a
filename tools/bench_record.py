"""Benchmark of the run record (numbers for docs/benchmarks.md; not a test).

    .venv/bin/python -m tools.bench_record [--seconds 10] [--hz 100] [--rounds 3] [--json]

Prints, side by side in one run, with the machine:

* the hot path: one loop tick against the SIL plant alone, and with :meth:`RunTap.put` after it
  (median of batches [ns/tick]);
* the writer thread: rows per second it turns into MCAP messages (JSON + zstd chunks), and bytes per tick;
* a wall-clock plant run at ``--hz`` for ``--seconds``, record off and on, interleaved ``--rounds`` times:
  wake-up lateness p50 / p99 / max [us] and deadline misses (the writer thread competes for the GIL).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time


def _hot_path(n: int = 20_000, batches: int = 7) -> dict:
    """Median [ns] per tick of the loop alone, of the loop + ``put``, and of ``put`` alone (same controller)."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from rigs import SilHarness, StepClock, default_params

    from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
    from ddr_pursuit.runtime.record_mcap import RunTap
    prm = default_params()
    table = CapturePolicyTable.build(CaptureGame(prm["capture"]), resolution=0.01)
    h = SilHarness("capture", 1_000_000, params=prm, clock=StepClock(step=500_000), capture_table=table)
    tap = RunTap(h.controller, capacity=n + 10)
    tap.active = True  # as with a record or INFO on, but nothing drains: the loop's side alone
    read, compute, write, clock, put = h.read_inputs, h.compute, h.write_outputs, h.clock, tap.put
    w = h.controller.wheel_cmd

    def loop(with_put: bool) -> float:
        tap.ticks.tail = tap.ticks.head  # room again (nothing is written here)
        t0 = time.perf_counter_ns()
        for k in range(n):
            read()
            now = clock()
            compute(now)
            write()
            if with_put:
                put(k * 1e-3, now, w[0], w[1], None)
        return (time.perf_counter_ns() - t0) / n

    def put_only() -> float:
        tap.ticks.tail = tap.ticks.head
        t0 = time.perf_counter_ns()
        for k in range(n):
            put(k * 1e-3, k, 0.5, -0.5, None)
        return (time.perf_counter_ns() - t0) / n
    res = {"tick": [], "tick+put": [], "put alone": []}
    for _ in range(batches):  # interleaved, so that the machine's load hits all three alike
        res["tick"].append(loop(False))
        res["tick+put"].append(loop(True))
        res["put alone"].append(put_only())
    h.close()
    return {k: statistics.median(v) for k, v in res.items()}


def _writer(n: int = 20_000) -> dict:
    from ddr_pursuit.runtime.record_mcap import RunTap

    class C:
        xp = yp = th = 0.1
        xe, ye, ev_t_ns, have_ev, mode, code, reason, ttc = 1.0, 2.0, 0, True, 2, 1, 0, 3.0
        wheel_cmd = (0.5, -0.5)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "w.mcap")
        tap = RunTap(C(), path=path, capacity=n + 10)
        tap.start(thread=False)
        for k in range(n):
            tap.put(k * 0.01, k, 0.5, -0.5, (0.1, 0.2, 0.3, 1.0, 2.0))
        t0 = time.perf_counter()
        tap.drain(batch=1 << 30, status=False)
        dt = time.perf_counter() - t0
        tap.close(end="time limit", status=0)
        size = os.path.getsize(path)
    return {"rows_per_s": n / dt, "us_per_row": 1e6 * dt / n, "bytes_per_tick": size / n}


def _wall(seconds: float, hz: float, record: bool) -> dict:
    from ddr_pursuit.controller.perf import StagePerf
    from ddr_pursuit.runtime import RunOptions, run
    perf = StagePerf(int(seconds * hz) + 100)

    def on_open(tr, session):
        session.runner_kw["perf"] = perf
    with tempfile.TemporaryDirectory() as d:
        opts = RunOptions(transport="plant", scenario="fig3.8", seconds=seconds, rate_hz=hz, lockstep=False,
                          record=os.path.join(d, "r.mcap") if record else "")
        s = run(opts, on_open=on_open).summary
    lat = perf.summary()["lateness"]
    return {"p50_us": lat["p50"] / 1e3, "p99_us": lat["p99"] / 1e3, "max_us": lat["max"] / 1e3,
            "overruns": s["overruns"], "ticks": s["ticks"]}


def main(argv=None) -> int:
    from tools.bench_loop import machine
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--hz", type=float, default=100.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = {"machine": machine(), "hot_path_ns": _hot_path(), "writer": _writer(), "wall": {"off": [], "on": []}}
    for _ in range(a.rounds):
        for key in ("off", "on"):
            res["wall"][key].append(_wall(a.seconds, a.hz, key == "on"))
    if a.json:
        print(json.dumps(res))
        return 0
    m, hp, w = res["machine"], res["hot_path_ns"], res["writer"]
    print(f"machine: {m}")
    print(f"hot path [ns/tick, median of 7 x 20 000]: loop tick {hp['tick']:.0f}, tick + put {hp['tick+put']:.0f}, "
          f"put alone {hp['put alone']:.0f}")
    print(f"writer: {w['rows_per_s']:.0f} rows/s ({w['us_per_row']:.1f} us/row), {w['bytes_per_tick']:.1f} bytes/tick")
    print(f"wall clock, plant, {a.hz:g} Hz x {a.seconds:g} s, lateness p50 / p99 / max [us], overruns:")
    for k in range(a.rounds):
        off, on = res["wall"]["off"][k], res["wall"]["on"][k]
        print(f"  round {k + 1}: off {off['p50_us']:.0f} / {off['p99_us']:.0f} / {off['max_us']:.0f}, "
              f"{off['overruns']}   on {on['p50_us']:.0f} / {on['p99_us']:.0f} / {on['max_us']:.0f}, {on['overruns']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
