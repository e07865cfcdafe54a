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


def test_declared_variants_tell_the_law_the_row_times_their_factor(monkeypatch):
    seen = {}

    def fake_run(sc, **kw):
        seen[kw.get("pursuer", "optimal")] = kw["pursuer_options"]
        raise RuntimeError("stop")
    from ddr_pursuit.sim import runner
    monkeypatch.setattr(runner, "run", fake_run)
    row = br.ROWS["realistic"]  # 50 ms, 2 cm, 10 rad/s^2, 50 ms lag
    for pur, f in (("robust-none", 0.0), ("robust-x4", 4.0), ("robust", 1.0)):
        with pytest.raises(RuntimeError):
            br.play(br.set_params("A"), (3.0, 0.0), row, pur)
        co = seen["optimal"]["capture_options"]
        told = {k: v for k, v in co.items() if k not in ("policy", "period")}
        if f == 0.0:
            assert told == {}  # nothing declared: the law's own defaults
        else:
            assert told == {"delay": 0.05 * f, "noise": 0.02 * f, "accel_max": 10.0 * f, "tau": 0.05 * f}


def test_the_hard_evaders_and_variants_get_their_runs_and_tuned_baselines():
    work = br.tasks(["A"], True, ("robust-none", "pp-rev"), (5.0,), ("juke", "still"), ("ideal",))
    kinds = {(t[2], t[4]) for t in work}
    assert ("robust-none", "juke") in kinds and ("pp-rev", "juke") in kinds  # pure pursuit tuned per evader too
    assert ("robust-none", "still") in kinds and ("pp-rev", "still") not in kinds
    assert len({t[5] for t in work}) == len(br.QUICK_STARTS) and set(br.NEW_STARTS) <= set(br.QUICK_STARTS)


def test_the_table_shows_each_variant_against_the_best_pure_pursuit():
    res = (_runs("pp-rev", 8.0, [("captured", 1.1), ("captured", 1.1)])
           + _runs("robust-none", 0.0, [("captured", 1.0), ("captured", 1.2)])
           + _runs("robust-x4", 0.0, [("captured", 1.0), ("timeout", None)]))
    md = br.table(br.summarize(res), "A", "capture-optimal")
    assert "robust-none / best pp" in md and "robust-x4 / best pp" in md
    assert "| 1.000 | nan |" in md  # 1.1 / 1.1; a variant that lost a run has no ratio


def _saved(tmp_path, name, **extra):
    import json
    p = tmp_path / name
    p.write_text(json.dumps({"runs": _runs("pp-rev", 5.0, [("captured", 1.1)]), **extra}))
    return str(p)


@pytest.mark.parametrize("saved_quick, run_quick, rc", [
    (True, True, 0),      # a --quick run merges the stored --quick runs (the lead's usual split)
    (None, True, 2),      # a file from before the grid was recorded: which grid its indices are is unknown
    (False, True, 2),     # the full grid numbers its starts differently
    (True, False, 2),
])
def test_merge_takes_only_runs_of_the_same_start_grid(tmp_path, capsys, monkeypatch, saved_quick, run_quick, rc):
    """--merge adds an earlier --json's runs only when both are on the same start grid (the start is an index)."""
    extra = {} if saved_quick is None else {"quick": saved_quick}
    path = _saved(tmp_path, "old.json", **extra)
    monkeypatch.setattr(br, "_run_grid", lambda work, jobs: ([], 0.0))  # no simulation: only the merge
    argv = ["--sets", "A", "--rows", "ideal", "--evaders", "capture-optimal", "--pursuers", "robust-none",
            "--no-track", "--merge", path] + (["--quick"] if run_quick else [])
    assert br.main(argv) == rc
    err = capsys.readouterr().err
    assert ("numbered differently" in err) == (rc == 2), err


def test_perf_rounds_print_each_round_and_the_median_of_each_figure(monkeypatch, capsys):
    # one round's p99 moves with the machine's jitter: the benchmark reports the median over rounds
    rounds = iter([[{"policy": "robust", "n": 10, "p50_ns": 20_000, "p99_ns": p99}] for p99 in (90_000, 40_000, 45_000)])
    monkeypatch.setattr(br, "perf", lambda: next(rounds))
    br._print_perf(3)
    out = capsys.readouterr().out
    assert out.count("round ") == 3
    last = out.split("median of 3 rounds")[1]
    assert "p50   20.0 us" in last and "p99   45.0 us" in last and "40.0-90.0 us" in last


def test_perf_prints_the_command_the_work_after_the_send_and_the_tick_with_their_rounds_median(monkeypatch, capsys):
    def row(p99):
        return [{"policy": "robust", "n": 10, "p50_ns": 20_000, "p99_ns": p99, "after_p50_ns": 9_000,
                 "after_p99_ns": 15_000, "tick_p50_ns": 29_000, "tick_p99_ns": p99 + 15_000}]
    rounds = iter([row(p) for p in (90_000, 40_000, 45_000)])
    monkeypatch.setattr(br, "perf", lambda: next(rounds))
    br._print_perf(3)
    last = capsys.readouterr().out.split("median of 3 rounds")[1]
    assert "p99   45.0 us" in last and "after the send p50   9.0 p99  15.0" in last and "tick p50  29.0 p99  60.0" in last
    assert "command p99 of the rounds 40.0-90.0, tick 55.0-105.0 us" in last


def test_tails_pair_each_ticks_command_with_its_work_after_the_send():
    r = br._tails("robust", [10, 30, 20], [5, 1, 0])
    assert (r["p50_ns"], r["after_p50_ns"], r["tick_p50_ns"]) == (20, 1, 20)  # ticks 15, 31, 20: median 20
    assert r["tick_p99_ns"] == 31 and "after_p99_ns" in br._tails("exact", [1], [0]) and "tick_p50_ns" not in br._tails("exact", [1], None)


def test_the_opcode_count_is_the_work_the_same_on_every_run_and_growing_with_it():
    a, b, c = br._opcodes(br._fixed_work, 10), br._opcodes(br._fixed_work, 10), br._opcodes(br._fixed_work, 100)
    assert a == b > 0 and c > 5 * a  # deterministic: no clock, no machine


def test_perf_ops_prints_bytecodes_in_one_round(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(br, "perf", lambda n=20000, ops=False: seen.append((n, ops)) or [
        {"policy": "robust", "n": 5, "p50_ns": 1750, "p99_ns": 2097, "after_p50_ns": 866, "after_p99_ns": 1045,
         "tick_p50_ns": 2669, "tick_p99_ns": 2997}])
    assert br.main(["--perf", "--ops", "--rounds", "5"]) == 0
    out = capsys.readouterr().out
    assert seen == [(2000, True)] and "p99   2097 ops" in out and "tick p50  2669 p99  2997 ops" in out
