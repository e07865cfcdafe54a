"""Benchmark: one table lookup vs one exact-classifier evaluation, side by side in one run.

``python -m tools.bench_policy [--vp 1 --ve 0.5 --b 1 --l 1] [--json]``

Both are timed on the same seeded random states (outside the capture circle, in
``[-3 l, 3 l]^2``), in interleaved batches, with ``time.perf_counter_ns``; the median
per-call time of each and their ratio are printed. Numbers, not a test: nothing here
asserts a duration.
"""
from __future__ import annotations

import argparse
import json
import platform
import random
import statistics
import sys
import time


def _states(l: float, n: int, seed: int) -> list[tuple[float, float]]:
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        x, y = rng.uniform(-3 * l, 3 * l), rng.uniform(-3 * l, 3 * l)
        if x * x + y * y > l * l:
            out.append((x, y))
    return out


def _per_call_ns(fn, states, reps: int) -> float:
    t0 = time.perf_counter_ns()
    for _ in range(reps):
        for x, y in states:
            fn(x, y)
    return (time.perf_counter_ns() - t0) / (reps * len(states))


def run(vp: float = 1.0, ve: float = 0.5, b: float = 1.0, l: float = 1.0, rounds: int = 15, seed: int = 0,
        progress=None) -> dict:
    """Time ``CapturePolicyTable.control`` and ``CaptureGame.classify`` [ns per call];
    ``progress(done, total)`` after each round (between the timings; None: not at all)."""
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.controller.params import CaptureParams

    g = CaptureGame(CaptureParams(vp, ve, b, l))
    t0 = time.perf_counter()
    table = g.table()
    build_s = time.perf_counter() - t0
    states = _states(l, 200, seed)
    few = states[:20]
    tab, exact, ctl = [], [], []
    for _ in range(rounds):  # interleaved so that machine load hits both alike
        tab.append(_per_call_ns(table.control, states, 25))
        exact.append(_per_call_ns(g.classify, few, 1))
        ctl.append(_per_call_ns(g.control, few, 1))
        if progress is not None:
            progress(len(tab), rounds)
    t_med, e_med, c_med = statistics.median(tab), statistics.median(exact), statistics.median(ctl)
    return {
        "params": {"vp": vp, "ve": ve, "b": b, "l": l},
        "table_lookup_median_ns": t_med,
        "exact_classify_median_ns": e_med,
        "exact_control_median_ns": c_med,
        "ratio_exact_over_table": e_med / t_med,
        "table_cells": table.n * table.n,
        "table_resolution_m": table.resolution,
        "table_build_s": build_s,
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "machine": platform.machine(),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vp", type=float, default=1.0)
    ap.add_argument("--ve", type=float, default=0.5)
    ap.add_argument("--b", type=float, default=1.0)
    ap.add_argument("--l", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    from ddr_pursuit.runtime.progress import bar
    with bar(a.rounds, "rounds", quiet=a.json) as pb:
        out = run(a.vp, a.ve, a.b, a.l, a.rounds, progress=pb)
    if a.json:
        print(json.dumps(out))
    else:
        print(f"table lookup     median {out['table_lookup_median_ns'] / 1e3:8.3f} us/call "
              f"({out['table_cells']} cells of {out['table_resolution_m']:g} m, built in {out['table_build_s']:.3f} s)")
        print(f"exact classify   median {out['exact_classify_median_ns'] / 1e3:8.3f} us/call")
        print(f"exact control    median {out['exact_control_median_ns'] / 1e3:8.3f} us/call")
        print(f"ratio exact/table      {out['ratio_exact_over_table']:8.1f} x   "
              f"({out['implementation']} {out['python']}, {out['machine']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
