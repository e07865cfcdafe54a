"""Benchmark of the lockstep SIL runner (not a test: it prints numbers).

    .venv/bin/python -m tools.bench_sim [--dt 0.01] [--repeat 3] [--json]

For every scenario: simulated seconds per wall second at the given control rate
(best of ``--repeat``), through ``controller.loop`` (SIL) and with the direct policy;
for the capture scenarios also the capture times of the game-theoretic pursuer and
the baselines, and the ratio optimal / pure pursuit.
"""
from __future__ import annotations

import argparse
import json
import platform
import time


def _speed(sc, dt, repeat, **kw):
    from ddr_pursuit.sim import runner
    games = runner.games_for(sc)
    runner.run(sc, dt=dt, games=games, duration=min(sc.duration, 1.0), **kw)  # warm the caches (tables)
    best, res = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = runner.run(sc, dt=dt, games=games, **kw)
        best = min(best, time.perf_counter() - t0)
    return res, res.data[-1, 0] / best, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("scenarios", nargs="*")
    a = ap.parse_args(argv)
    from ddr_pursuit.runtime.games import spec
    from ddr_pursuit.runtime.progress import bar
    from ddr_pursuit.sim import runner, scenarios
    from ddr_pursuit.sim.pursuers import BASELINES
    rows = []
    names = a.scenarios or scenarios.names()
    pb = bar(len(names), "scenarios", quiet=a.json)  # updated between the timed runs
    for name in names:
        pb.update(0)
        sc = scenarios.get(name)
        row = {"scenario": name, "game": sc.game}
        for label, kw in (("sil", {"sil": True}), ("direct", {"sil": False})):
            try:
                res, speed, wall = _speed(sc, a.dt, a.repeat, **kw)
            except Exception as e:  # a missing dependency must not hide the other numbers
                row[label] = {"error": f"{type(e).__name__}: {e}"}
                continue
            row[label] = {"outcome": res.outcome, "sim_s": round(res.data[-1, 0], 3), "wall_s": round(wall, 4),
                          "x_realtime": round(speed, 1), "capture_time": res.capture_time}
        if spec(sc.game).baselines:
            for b in BASELINES:
                try:
                    r = runner.run(sc, dt=a.dt, pursuer=b)
                    row[b] = {"outcome": r.outcome, "capture_time": r.capture_time}
                except Exception as e:
                    row[b] = {"error": f"{type(e).__name__}: {e}"}
            opt = (row.get("sil") or {}).get("capture_time")
            pp = row["pure-pursuit"].get("capture_time")
            row["ratio_optimal_over_pure_pursuit"] = round(opt / pp, 4) if opt and pp else None
        rows.append(row)
        pb.update()
    pb.close()
    meta = {"python": platform.python_version(), "machine": platform.processor() or platform.machine(),
            "dt": a.dt, "repeat": a.repeat}
    if a.json:
        print(json.dumps({"meta": meta, "rows": rows}))
        return 0
    print(f"python {meta['python']}, dt {a.dt} s ({1 / a.dt:.0f} Hz), best of {a.repeat}")
    print(f"{'scenario':<16} {'outcome':<9} {'sim s':>6} {'x RT sil':>9} {'x RT direct':>11}  "
          f"{'T opt':>6} {'T pp':>6} {'T rtg':>6} {'opt/pp':>6}")

    def f(v):
        return "-" if v is None else f"{v:.2f}"
    for r in rows:
        s, d = r.get("sil", {}), r.get("direct", {})
        print(f"{r['scenario']:<16} {s.get('outcome', d.get('outcome', 'err')):<9} {s.get('sim_s', 0):>6} "
              f"{s.get('x_realtime', float('nan')):>9} {d.get('x_realtime', float('nan')):>11}  "
              f"{f(s.get('capture_time')):>6} {f(r.get('pure-pursuit', {}).get('capture_time')):>6} "
              f"{f(r.get('rotate-then-go', {}).get('capture_time')):>6} {f(r.get('ratio_optimal_over_pure_pursuit')):>6}")
        for k in ("sil", "direct"):
            if "error" in r.get(k, {}):
                print(f"    {k}: {r[k]['error']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
