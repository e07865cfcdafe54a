"""The pose's measured age handed to the capture law once during a run (runtime.session_run._AgeTeller).

A lockstep SIL run against the simulated autopilot, which answers TIMESYNC and (``--delay``) publishes
every pose that much older than sent, stamped when it was taken: the law ends up told the measured age,
which is the injected one. A robot file's declared delay wins; where no pose is stamped nothing is told.
The teller itself is checked on real ClockOffset estimators: only honest samples count, a clock mismatch
is not told, a replaced estimator starts over, and waiting costs no allocation.
"""
from __future__ import annotations

import gc
import sys

import pytest

from ddr_pursuit.controller.clock_offset import ClockOffset
from ddr_pursuit.runtime.bringup.ages import MIN_SAMPLES
from ddr_pursuit.runtime.mavlink import MavlinkTransport
from ddr_pursuit.runtime.session_run import MIN_SYNCS, _AgeTeller
from ddr_pursuit.sim import scenarios

MS = 1_000_000


def _sil_run(run_rig, monkeypatch, delay_s: float, scenario="capture-default", seconds=1.0):
    """One lockstep MAVLink SIL run with ``delay_s`` [s] injected: (summary, the run's capture policy)."""
    monkeypatch.setattr(MavlinkTransport, "sil_extra_args", ("--delay", repr(delay_s)))
    seen = {}

    def grab(transport, session):
        seen["policy"] = next(p for p in session.controller.policies if p is not None and hasattr(p, "tell"))
    from ddr_pursuit.runtime import MavlinkOptions, RunOptions, run
    opts = RunOptions(transport="mavlink", lockstep=True, sil=True, scenario=scenario, seconds=seconds,
                      mavlink=MavlinkOptions(url="udpin:127.0.0.1:0", connect_timeout_s=20.0))
    out = run(opts, on_open=grab)
    return out.summary, seen["policy"]


@pytest.mark.timeout(120)
def test_a_sil_run_tells_the_law_the_injected_age_measured_through_timesync(run_rig, monkeypatch):
    s0, law0 = _sil_run(run_rig, monkeypatch, 0.0)
    s50, law50 = _sil_run(run_rig, monkeypatch, 0.05)
    for s in (s0, s50):
        assert s["exit_status"] == 0 and s["lockstep_timeouts"] == 0, s
        assert s["timesync"]["answers"] > 0 and s["timesync"]["refused"] == {}
        assert s["sil"]["autopilot"]["timesyncs_answered"] >= s["timesync"]["answers"]
        assert s["ages"]["pose"]["mode"] == "synced" and s["ages"]["pose"]["clock_mismatch"] is False
        assert s["ages"]["target"]["mode"] == "free"  # another vehicle's clock: never synced
        told = s["age_told"]
        assert told["source"] == "mavlink pose" and told["why"] == "measured" and told["modes"] == ["capture"]
        assert told["samples"] == MIN_SAMPLES and told["at_s"] < 1.0
        # told what was measured, and the law uses it (counted as declared from then on)
        assert told["delay_s"] == pytest.approx(s["ages"]["pose"]["median_s"], abs=0.005 + 1e-9)
    # the injected age, within what a round trip of one lockstep period can tell (an answer read a period
    # late, on a loaded machine, moves the offset's midpoint by half of it)
    half = s50["timesync"]["width_s"] / 2 + 1e-9
    assert s50["timesync"]["width_s"] <= 0.01 + 1e-9
    assert s0["age_told"]["delay_s"] == pytest.approx(0.0, abs=half)
    assert s50["age_told"]["delay_s"] == pytest.approx(0.05, abs=half)
    # (the summary's figure is rounded: 0.045 there is 0.045000000000000005 in the law)
    assert law0.imp.delay == pytest.approx(s0["age_told"]["delay_s"], abs=1e-9) and "delay" not in law0.imp.undeclared
    assert law50.imp.delay == pytest.approx(s50["age_told"]["delay_s"], abs=1e-9)
    assert "delay" not in law50.imp.undeclared


@pytest.mark.timeout(120)
def test_a_declared_delay_wins_over_the_measured_age(run_rig, monkeypatch):
    sc = scenarios.get("capture-default")
    sc = sc.with_(pursuer_options={"capture_options": {"delay": 0.02}})
    s, law = _sil_run(run_rig, monkeypatch, 0.05, scenario=sc, seconds=0.5)
    assert s["exit_status"] == 0
    assert s["age_told"]["delay_s"] is None and s["age_told"]["why"].startswith("declared: delay = 0.02 s")
    assert s["ages"]["pose"]["median_s"] == pytest.approx(0.05, abs=0.005)  # measured all the same
    assert law.imp.delay == 0.02


def test_where_no_pose_is_stamped_nothing_is_told(run_rig):
    s, _ = run_rig("plant", scenario="capture-default", seconds=0.3)
    assert s["exit_status"] == 0
    assert s["age_told"]["delay_s"] is None and s["age_told"]["why"].startswith("no stamped pose")


# -- the teller on real estimators -----------------------------------------------------------------------------
class _Controller:
    def __init__(self):
        self.told = []

    def tell_robot(self, *, delay=None, accel_max=None):
        self.told.append(delay)
        return ("capture",)


class _Owner:
    def __init__(self, est):
        self.ages = est


def _teller(est):
    c, owner = _Controller(), _Owner(est)
    out = {"delay_s": None, "source": est.name, "why": "waiting for honest stamps"}
    return _AgeTeller(c, owner, "ages", out), c, owner, out


def _feed(teller, est, n, age_ns, t0=10**12, offset=0):
    """``n`` samples ``age_ns`` [ns] old, one per 10 ms tick; True once the teller is done."""
    done = False
    for i in range(n):
        now = t0 + i * 10 * MS
        est.observe(now - age_ns - offset, now)
        done = teller(i * 0.01)
        if done:
            return True
    return done


def test_free_clock_samples_do_not_count_and_synced_ones_are_told_their_median():
    est = ClockOffset("mavlink pose")
    teller, c, _, out = _teller(est)
    teller(0.0)  # sees the estimator
    assert not _feed(teller, est, 3 * MIN_SAMPLES, 30 * MS, offset=5 * MS)
    assert c.told == []  # a free clock: its ages are jitter, never told
    est.sync(5 * MS, 2 * MS)
    assert not _feed(teller, est, 3 * MIN_SAMPLES, 30 * MS, t0=2 * 10**12, offset=5 * MS)
    assert c.told == []  # one round trip is not enough: a late-read one moves the midpoint
    for _ in range(MIN_SYNCS - 1):
        est.sync(5 * MS, 2 * MS)
    assert _feed(teller, est, MIN_SAMPLES, 30 * MS, t0=3 * 10**12, offset=5 * MS)
    assert c.told == [pytest.approx(0.030, abs=1e-6)] and out["delay_s"] == pytest.approx(0.030, abs=1e-6)
    assert out["why"] == "measured" and out["samples"] == MIN_SAMPLES


def test_a_clock_mismatch_is_not_told():
    est = ClockOffset("ros2 odometry", shared=True, tolerance_ns=100 * MS)
    teller, c, _, out = _teller(est)
    teller(0.0)
    assert _feed(teller, est, MIN_SAMPLES, -40 * MS)  # stamps 40 ms in our future
    assert c.told == [] and out["delay_s"] is None and "clock_mismatch" in out["why"]


def test_a_replaced_estimator_starts_the_count_again():
    est = ClockOffset("ros2 odometry", shared=True)
    teller, c, owner, _ = _teller(est)
    teller(0.0)
    assert not _feed(teller, est, MIN_SAMPLES - 1, 20 * MS)
    owner.ages = fresh = ClockOffset("ros2 odometry", shared=True)  # our clock restarted
    assert not teller(0.5)
    assert not _feed(teller, fresh, MIN_SAMPLES - 1, 40 * MS, t0=3 * 10**12)
    assert _feed(teller, fresh, 1, 40 * MS, t0=4 * 10**12)
    assert c.told == [pytest.approx(0.040, abs=1e-6)]


def test_waiting_for_samples_allocates_nothing():
    est = ClockOffset("mavlink pose")  # free: the teller waits however many samples come
    teller, _, _, _ = _teller(est)
    teller(0.0)
    for i in range(300):  # warm up: free lists, the estimator's own counters
        est.observe(10**12 + i * 10 * MS - 3 * MS, 10**12 + i * 10 * MS)
        teller(0.0)
    gc.collect()
    blocks, out = sys.getallocatedblocks, [0, 0]
    # measured inside the loop (the harness's own objects not counted; k is never a cached small int)
    for k in range(1000, 21_000):
        teller(0.0)
        if k == 1000:
            out[0] = blocks()
    out[1] = blocks()
    assert out[1] == out[0]
