"""A capture is decided only on a fresh observation: a lockstep run whose target stops being seen just outside
the capture circle (and then walks into the stopped robot, unseen) ends not captured, its last status stale;
the same run with the target seen throughout is captured."""
from __future__ import annotations

import math

from ddr_pursuit.runtime import RunOptions
from ddr_pursuit.runtime.session_run import run_session
from ddr_pursuit.sim.plant_transport import SimulatedEvader

L = 0.5         # [m] capture-default's capture radius
LOST_AT = 2.0   # [m] the target is last seen at this true distance: outside the circle by > 0.5 s of closing


def _unseen_after(monkeypatch, lost_at: float) -> None:
    """From the first publish within ``lost_at`` [m] of the pursuer: nothing more reaches the controller, and the
    true target walks straight at the robot at its top speed."""
    real = SimulatedEvader.publish
    state = {"lost": False}

    def publish(self, box, now_ns: int) -> None:
        o, b = self.obs, self.body
        if not state["lost"] and self.last_ns is not None and math.hypot(b.x - o.xp, b.y - o.yp) < lost_at:
            state["lost"] = True
        if not state["lost"]:
            return real(self, box, now_ns)
        dx, dy = o.xp - b.x, o.yp - b.y
        n = math.hypot(dx, dy)
        step = min(n, 0.5 * 0.01)  # 0.5 m/s over one 100 Hz tick
        if n > 0.0:
            b.x, b.y = b.x + step * dx / n, b.y + step * dy / n
        self.last_ns = now_ns
    monkeypatch.setattr(SimulatedEvader, "publish", publish)


def _run():
    return run_session(RunOptions(transport="plant", lockstep=True, scenario="capture-default", seconds=12.0))


def test_a_target_lost_just_outside_the_circle_is_not_captured(monkeypatch):
    _unseen_after(monkeypatch, LOST_AT)
    out = _run()
    s, r = out.summary, out.result
    assert s["outcome"] != "captured", s
    assert s["controller"]["stale_ticks"] > 100
    assert float(r.col("d").min()) < L  # the true distance did cross the circle, while the target was unseen


def test_the_same_run_seen_throughout_is_captured():
    assert _run().summary["outcome"] == "captured"


def test_the_run_and_its_replay_say_the_same_outcome_and_the_stale_ticks(monkeypatch, tmp_path):
    from ddr_pursuit.runtime.commands.replay import summarize
    from ddr_pursuit.runtime.record_read import read_record
    from ddr_pursuit.runtime.report import text
    _unseen_after(monkeypatch, LOST_AT)
    path = str(tmp_path / "lost.mcap")
    s = run_session(RunOptions(transport="plant", lockstep=True, scenario="capture-default", seconds=12.0,
                               record=path)).summary
    r = summarize(read_record(path))
    n = s["controller"]["stale_ticks"]
    assert r["outcome"] == s["outcome"] == "timeout"
    assert r["stops"]["by_reason"]["stale"] == n > 100
    assert f"stopped ticks {n} (" in text(s) and f"(stale {n})" in text(s)
