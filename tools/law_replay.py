"""Record the robust capture law's inputs in closed-loop runs; replay them into the law of this checkout.

A change to the law that is meant to change nothing (a speed-up, a move) can be checked in seconds. Record runs
on the code before it, then replay them on the code after it. Any step whose command differs is a change of
behaviour; the command is left, right [rad/s] and the control code. The runs are those of
:func:`tools.bench_robust.play`: lockstep, through the plant, the loop and the session. The recording keeps every
call the loop makes into the law (``reset``, ``tell``, each tick's ``command`` with its arguments and the
observations' stamps [ns]), the command each one gave, and the capture table's dispersal-surface coin state. The
coin is a table's, shared by the runs of a process, so it is kept too.

Usage::

    python -m tools.law_replay record OUT.json.gz [--set A] [--row realistic] [--pursuer robust-none]
                                                  [--evader capture-optimal] [--starts 8]
    python -m tools.law_replay check REC.json.gz [REC.json.gz ...]     # exit 1 on any mismatch
"""
from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import sys
from contextlib import contextmanager

from tools import bench_robust as br


def _coin(pol):
    """The capture table's dispersal-surface coin (``random.Random``) the law ``pol`` draws from."""
    return pol._control.__self__._rng


@contextmanager
def _recording(runs: list):
    """Wrap the law's class and builder so that every law built meanwhile logs its calls into ``runs``."""
    from ddr_pursuit.controller.capture import robust as R
    C = R.RobustCapturePolicy
    build, command, reset, tell = R.build_capture_policy, C.command, C.reset, C.tell
    logs: dict = {}
    last: dict = {}

    def built(table, params, ttc=None, options=None):
        pol = build(table, params, ttc, options)
        runs.append({"params": dataclasses.asdict(params), "options": dict(options or {}), "calls": []})
        logs[id(pol)] = runs[-1]["calls"]
        return pol

    def coin(self, log):
        g = _coin(self).getstate()
        if last.get(id(self)) != g:
            log.append(["rng", [g[0], list(g[1]), g[2]]])
        return g

    def logged_command(self, *args):
        log = logs.get(id(self))
        if log is not None:
            coin(self, log)
        command(self, *args)
        if log is not None:
            last[id(self)] = _coin(self).getstate()
            log.append(["step", self.ev_t_ns, self.pose_t_ns, list(args), [self.left, self.right, self.code]])

    def logged_reset(self):
        log = logs.get(id(self))
        if log is not None:
            coin(self, log)
        reset(self)
        if log is not None:
            log.append(["reset"])
            last[id(self)] = _coin(self).getstate()

    def logged_tell(self, **kw):
        tell(self, **kw)
        log = logs.get(id(self))
        if log is not None:
            log.append(["tell", kw])

    R.build_capture_policy = built
    C.command, C.reset, C.tell = logged_command, logged_reset, logged_tell  # type: ignore[method-assign]
    try:
        yield
    finally:
        R.build_capture_policy = build
        C.command, C.reset, C.tell = command, reset, tell  # type: ignore[method-assign]


def record(sname: str = "A", row: str = "realistic", pursuer: str = "robust-none",
           evader: str = "capture-optimal", starts: int = 8) -> dict:
    """The law's calls in ``starts`` runs of the bench's set ``sname``, imperfection ``row``, ``pursuer`` and
    ``evader`` (the bench's first starts, seeded as the bench seeds them)."""
    vp, ve, b, l = br.set_params(sname)
    runs: list = []
    with _recording(runs):
        for i, (x, y) in enumerate(br.STARTS[:starts]):
            br.play((vp, ve, b, l), (x * l, y * l), br.ROWS[row], pursuer, evader=evader, seed=i,
                    stamped=row in br.STAMPED)
    return {"set": sname, "row": row, "pursuer": pursuer, "evader": evader, "runs": runs}


def replay(rec: dict) -> tuple[int, int]:
    """Replay ``rec`` (:func:`record`) into this checkout's law: (steps, steps whose command differs)."""
    from ddr_pursuit.controller.capture.robust import build_capture_policy
    from ddr_pursuit.controller.params import CaptureParams
    from ddr_pursuit.runtime.games import capture_table
    steps = bad = 0
    for run in rec["runs"]:
        d = {k: run["params"][k] for k in ("vp_max", "ve_max", "b", "l", "r")}
        params = CaptureParams(**d)
        table = capture_table(params)
        pol = build_capture_policy(table, params, table.time_to_capture, run["options"])
        for c in run["calls"]:
            if c[0] == "rng":
                _coin(pol).setstate((c[1][0], tuple(c[1][1]), c[1][2]))
            elif c[0] == "reset":
                pol.reset()
            elif c[0] == "tell":
                pol.tell(**c[1])
            else:
                pol.ev_t_ns = c[1]
                pol.pose_t_ns = c[2]
                pol.step(*c[3])
                steps += 1
                # (repr: a NaN command compares equal to itself)
                if repr([pol.left, pol.right, pol.code]) != repr(c[4]):
                    bad += 1
    return steps, bad


def save(rec: dict, path: str) -> None:
    with gzip.open(path, "wt") as f:
        json.dump(rec, f)  # (floats round-trip exactly; NaN and inf as JSON's extensions)


def load(path: str) -> dict:
    with gzip.open(path, "rt") as f:
        return json.load(f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.law_replay", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="record the law's calls in closed-loop runs")
    r.add_argument("out")
    r.add_argument("--set", default="A", help="A, B, or with Ve appended (A0.7, B0.9)")
    r.add_argument("--row", default="realistic", help="an imperfection row of tools.bench_robust.ROWS")
    r.add_argument("--pursuer", default="robust-none", help="robust, robust-none, robust-x0.25, robust-x4, ...")
    r.add_argument("--evader", default="capture-optimal")
    r.add_argument("--starts", type=int, default=8)
    c = sub.add_parser("check", help="replay recordings into this checkout's law")
    c.add_argument("recordings", nargs="+")
    a = ap.parse_args(argv)
    if a.cmd == "record":
        if a.row not in br.ROWS or a.set[:1] not in br.SETS:
            print(f"law_replay: unknown row {a.row!r} or set {a.set!r}", file=sys.stderr)
            return 2
        rec = record(a.set, a.row, a.pursuer, a.evader, a.starts)
        save(rec, a.out)
        print(f"{a.out}: {len(rec['runs'])} runs, {sum(len(x['calls']) for x in rec['runs'])} calls")
        return 0
    worst = 0
    for path in a.recordings:
        steps, bad = replay(load(path))
        print(f"{path}: {steps} steps, {bad} with another command")
        worst = max(worst, bad)
    return 1 if worst else 0


if __name__ == "__main__":
    sys.exit(main())
