"""The outcome of a run: the JSON summary every runner reports (lockstep sim, CAN, MAVLink, ROS 2).

The rules that decide a game (captured, escaped, tracked, lost, timeout) are the game registry's
(:meth:`ddr_pursuit.runtime.games.GameSpec.decided`, ``verdict``), applied as rows are recorded
(:class:`ddr_pursuit.runtime.record.Recorder`); this module turns the recorded result into the summary.
"""
from __future__ import annotations

import math
from typing import cast

from .games import spec
from .record import SimResult
from .scenario import Scenario

__all__ = ["summarize"]


def _fnum(v):
    return None if v is None or not math.isfinite(v) else round(float(v), 6)


def summarize(result: SimResult, baselines: dict | None = None, games: dict | None = None) -> dict:
    """The JSON summary of one run (and, for capture scenarios, of its baselines).

    Keys: ``scenario``, ``game``, ``pursuer``, ``evader``, ``outcome``, ``expected``,
    ``time`` [s], ``capture_time`` [s] or null, ``predicted_time_to_capture`` [s] or null,
    ``predicted_outcome``, ``min_distance``, ``max_distance``, ``final_distance`` [m],
    ``switches``, ``modes`` (mode-change events), ``regions`` (capture), ``dt`` [s], ``seed``,
    ``steps``; ``baselines``: name -> the same fields.
    """
    d = result.col("d")
    sc = cast(Scenario, result.scenario)  # SimResult.scenario is annotated `object` (runtime/record.py)
    s = {
        "scenario": sc.name,
        "game": sc.game,
        "pursuer": result.pursuer,
        "evader": result.evader,
        "outcome": result.outcome,
        "expected": sc.expected or None,
        "time": _fnum(result.time),
        "capture_time": _fnum(result.capture_time),
        "predicted_time_to_capture": _fnum(result.predicted_time),
        "predicted_outcome": result.predicted_outcome,
        "min_distance": _fnum(float(d.min())),
        "max_distance": _fnum(float(d.max())),
        "final_distance": _fnum(float(d[-1])),
        "switches": result.switches,
        "modes": [{"t": round(t, 6), "who": w, "mode": m} for t, w, m in result.events[:200]],
        "dt": result.dt,
        "seed": result.seed,
        "steps": int(len(d)),
    }
    s.update(spec(sc.game).summary_extra(result, games))
    if baselines is not None:
        s["baselines"] = {k: {kk: vv for kk, vv in summarize(v).items() if kk not in ("modes", "baselines")}
                          for k, v in baselines.items()}
    return s
