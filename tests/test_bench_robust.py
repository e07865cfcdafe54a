"""tools.bench_robust: the tuned baseline picks the best gain that captures every start; reversal count."""
import math

import numpy as np
import pytest

from tools import bench_robust as br


def _runs(pursuer, gain, outcomes_ratios):
    return [{"set": "A", "row": "ideal", "pursuer": pursuer, "gain": gain, "evader": "capture-optimal", "start": i,
             "outcome": o, "time": 1.0, "ratio": q, "rev_per_s": 0.0} for i, (o, q) in enumerate(outcomes_ratios)]


def test_tuned_pure_pursuit_is_the_fastest_gain_that_captures_every_start():
    res = (_runs("pp-rev", 3.0, [("captured", 1.2), ("captured", 1.3)])
           + _runs("pp-rev", 8.0, [("captured", 1.05), ("captured", 1.1)])
           + _runs("pp-rev", 20.0, [("captured", 1.0), ("timeout", None)])  # faster, but loses one
           + _runs("robust", 0.0, [("captured", 1.0), ("captured", 1.01)]))
    s = br.summarize(res)["A"]["ideal"]["capture-optimal"]
    assert s["pp-rev"]["gain"] == 8.0 and s["pp-rev"]["mean"] == pytest.approx(1.075)
    assert s["robust"]["captured"] == 2
    md = br.table({"A": br.summarize(res)["A"]}, "A", "capture-optimal")
    assert "k=8" in md and "0.935" in md  # robust / best pp = 1.005 / 1.075


def test_no_gain_capturing_everything_keeps_the_most_captures():
    res = _runs("pp", 3.0, [("timeout", None), ("timeout", None)]) + _runs("pp", 5.0, [("captured", 1.4), ("timeout", None)])
    s = br.summarize(res)["A"]["ideal"]["capture-optimal"]["pp"]
    assert s["captured"] == 1 and s["gain"] == 5.0


def test_reversals_count_crossings_between_the_half_rate_bands():
    w = np.array([1.0, 0.9, 0.2, -0.2, -0.9, -1.0, 0.0, 0.8, 0.6, -0.6])
    assert br.reversals(w, np.ones_like(w), 1.0) == 3  # + -> - -> + -> -
    assert br.reversals(np.full(5, 0.3), np.full(5, -0.3), 1.0) == 0  # never past half rate


def test_one_benchmark_run_reports_outcome_ratio_and_switches():
    r = br.run_one(("A", "delay 50 ms", "robust", 0.0, "capture-optimal", 0, True))
    assert r["outcome"] == "captured" and 0.99 < r["ratio"] < 1.02 and math.isfinite(r["rev_per_s"])
