"""Benchmark of the controller loop (numbers for docs/notes/loop.md; not a test).

    .venv/bin/python -m tools.bench_loop [--seconds 60] [--hz 1000] [--modes capture,track,band]
                                          [--rt-priority 50 --cpus 1 --mlock] [--json]

Prints, with the machine (``nproc``, CPU model, Python, load average):

* the policy step alone per mode (median / p99 [ns]; target: median <= 3 us), and the
  whole ``update()`` (gates, estimator, policy) in a tight loop;
* the whole loop against the SIL plant at ``--hz`` for ``--seconds`` per mode:
  deadline misses (target <= 0.1 %), wake-up lateness p50/p99/p99.9/max [us]
  (target p99 <= 200 us), compute p50, allocated blocks per tick (target 0),
  gc collections.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys


def machine() -> dict:
    """nproc, CPU model, Python version, load average [-]."""
    model = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"nproc": os.cpu_count(), "cpu": model, "python": platform.python_version(),
            "loadavg_1_5_15": [round(x, 2) for x in load]}


def main(argv: list[str] | None = None) -> int:
    from ddr_pursuit.controller.rt import RtSettings
    from ddr_pursuit.sim.profiler import measure_step, measure_update, profile

    ap = argparse.ArgumentParser(prog="bench_loop", description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--hz", type=float, default=1000.0)
    ap.add_argument("--modes", default="capture,track,band")
    ap.add_argument("--spin-us", type=float, default=200.0)
    ap.add_argument("--rt-priority", type=int, default=None)
    ap.add_argument("--cpus", default=None)
    ap.add_argument("--mlock", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    modes = [m for m in a.modes.split(",") if m]
    cpus = {int(c) for c in a.cpus.split(",")} if a.cpus else None
    from ddr_pursuit.runtime.progress import bar
    out = {"machine_before": machine(), "step": {}, "update": {}, "loop": {}}
    with bar(len(modes), "step and update timing", quiet=a.json) as b:  # drawn between the timings
        for m in modes:
            out["step"][m] = measure_step(m, n=50_000)
            out["update"][m] = measure_update(m, n=50_000)
            b.update()
    for m in modes:
        rt = None
        if a.rt_priority is not None or cpus is not None or a.mlock:
            rt = RtSettings(fifo_priority=a.rt_priority, cpus=cpus, lock_memory=a.mlock)
        r, _ = profile(a.hz, a.seconds, m, a.spin_us, rt=rt, progress=not a.json)
        out["loop"][m] = {k: r[k] for k in (
            "ticks", "deadline_misses", "skipped_periods", "miss_ratio", "lateness_p50_us", "lateness_p99_us",
            "lateness_p99_9_us", "lateness_max_us", "jitter_p99_us", "step_p50_ns", "step_p99_ns", "read_p50_ns",
            "write_p50_ns", "alloc_blocks_per_tick", "alloc_blocks_growth", "gc_collections", "captures", "rt")}
    out["machine_after"] = machine()
    if a.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    mb = out["machine_before"]
    print(f"machine: nproc {mb['nproc']}, {mb['cpu']}, Python {mb['python']}, "
          f"load {mb['loadavg_1_5_15']} -> {out['machine_after']['loadavg_1_5_15']}")
    print("| mode | policy step p50 / p99 [ns] | update() tight loop p50 / p99 [ns] |")
    print("|---|---|---|")
    for m, s in out["step"].items():
        u = out["update"][m]
        print(f"| {m} | {s['p50_ns']} / {s['p99_ns']} | {u['p50_ns']} / {u['p99_ns']} |")
    print()
    print(f"| mode @ {a.hz:g} Hz x {a.seconds:g} s | cycles | misses (%) | lateness p50/p99/p99.9/max [us] "
          f"| update p50 [ns] | blocks/tick | gc |")
    print("|---|---|---|---|---|---|---|")
    for m, r in out["loop"].items():
        print(f"| {m} | {r['ticks']} | {r['deadline_misses']} ({100 * r['miss_ratio']:.3f}) | "
              f"{r['lateness_p50_us']:.1f} / {r['lateness_p99_us']:.1f} / {r['lateness_p99_9_us']:.1f} / "
              f"{r['lateness_max_us']:.1f} | {r['step_p50_ns']:.0f} | {r['alloc_blocks_per_tick']:.4f} | "
              f"{r['gc_collections']} |")
        if r["rt"]:
            print(f"|   rt: applied {r['rt']['applied']} refused {r['rt']['refused']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
