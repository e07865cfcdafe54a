"""Chapter 3 check: the predicted winner (Theorem 3.8) against the SIL simulation of both optimal players."""
from __future__ import annotations

import json

from tools.cli import main  # the product CLI plus the workshop's check
from tools.theory_check import track_confusion


def test_predicted_and_simulated_winner_agree_around_the_critical_ratio():
    out = track_confusion(gammas=(0.5, 1.0), deltas_deg=(10, 45, 80), ratio_factors=(0.8, 0.97, 1.03, 1.25),
                          duration=8.0)
    c = out["confusion"]
    assert c["pursuer->evader"] == 0 and c["evader->pursuer"] == 0
    assert c["pursuer->pursuer"] >= 10 and c["evader->evader"] >= 10


def test_check_track_command_prints_json_and_exits_0(capsys):
    rc = main(["check", "track", "--gamma", "1", "--delta", "40", "--factors", "0.9", "1.1",
               "--duration", "5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["confusion"]["pursuer->pursuer"] == 1 and out["confusion"]["evader->evader"] == 1


def test_check_track_rejects_gamma_above_one(capsys):
    assert main(["check", "track", "--gamma", "2"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_json_output_is_strict_json_even_with_nan():
    from tools.commands.check import _finite

    out = json.dumps(_finite({"a": float("nan"), "b": [1.0, float("inf")], "c": "x"}), allow_nan=False)
    assert json.loads(out) == {"a": None, "b": [1.0, None], "c": "x"}
