"""tools.law_replay: closed-loop runs recorded, replayed into the law; a change of behaviour shows as commands that
differ. Lockstep, simulated time only."""
import pytest

from ddr_pursuit.controller.capture import robust as R
from tools import law_replay as lr


@pytest.fixture(scope="module")
def rec():
    # B next to the circle: two short captures, the exact law's handover and the coin included
    return lr.record("B", "ideal", "robust-none", "capture-optimal", starts=2)


def test_a_recording_replays_into_the_same_law_with_every_command_the_same(rec, tmp_path):
    path = str(tmp_path / "rec.json.gz")
    lr.save(rec, path)
    steps, bad = lr.replay(lr.load(path))  # through the file: floats, NaN and the coin's state round-trip
    assert steps == sum(1 for r in rec["runs"] for c in r["calls"] if c[0] == "step") > 50
    assert bad == 0
    assert lr.main(["check", path]) == 0


def test_a_law_that_turns_otherwise_is_caught(rec, monkeypatch):
    monkeypatch.setattr(R, "SAMPLED_K", 0.5 * R.SAMPLED_K)  # a slower turn gain: another command somewhere
    steps, bad = lr.replay(rec)
    assert bad > 0


def test_the_recording_leaves_the_law_as_it_was(rec):
    assert R.RobustCapturePolicy.command.__name__ == "command" and R.build_capture_policy.__name__ == "build_capture_policy"


def test_an_unknown_row_is_refused(capsys):
    assert lr.main(["record", "/dev/null", "--row", "delay 7 ms"]) == 2
    assert "unknown row" in capsys.readouterr().err
