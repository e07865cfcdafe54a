"""The admission every real target source shares (bridge.target.gate.TargetGate): timeout, placement, jump gate."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.target.gate import TargetGate

S = 1_000_000_000
MS = 1_000_000


def _gate(**kw):
    args = dict(ve_max=1.0, vp_max=1.0, omega_max=2.0, timeout_s=0.5, gate_margin=1.5, slack_m=0.05)
    args.update(kw)
    return TargetGate(**args)


def test_a_zero_or_nonfinite_timeout_is_refused():
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="timeout_s"):
            _gate(timeout_s=bad)


def test_the_timeout_edge_is_inclusive_both_ways():
    g = _gate()
    assert g.admit(S, S - 500 * MS, 0.0, 0.0, False)           # exactly the timeout old: fresh
    assert not g.admit(S, S - 500 * MS - 1, 0.0, 0.0, False)   # one ns more: stale
    assert not g.admit(S, S + 500 * MS + 1, 0.0, 0.0, False)   # from the future beyond it: stale
    assert g.counters()["stale"] == 2 and g.counters()["accepted"] == 1


def test_after_the_timeout_without_a_sample_the_next_is_a_new_reference():
    g = _gate()
    assert g.admit(S, S, 0.0, 0.0, False)
    later = S + 600 * MS
    assert g.admit(later, later, 50.0, 0.0, False)  # far, but after a stale gap: reacquired, not a jump
    c = g.counters()
    assert c["reacquired"] == 1 and c["jumps"] == 0 and (g.x, g.y, g.stamp_ns) == (50.0, 0.0, later)


def test_a_polar_sample_without_a_pose_is_no_pose_then_placed():
    g = _gate()
    assert not g.admit(S, S, 2.0, 0.0, True) and g.counters()["no_pose"] == 1
    g.bind(lambda: (1.0, 1.0, 0.0))
    assert g.admit(S, S, 2.0, math.pi / 2, True) and (g.x, g.y) == pytest.approx((1.0, 3.0))


@settings(deadline=None, derandomize=True, database=None)  # fixed examples: no flake on CI
@given(st.lists(st.tuples(st.integers(0, 300), st.integers(-700, 700), st.floats(-5, 5), st.floats(-5, 5)),
                max_size=40))
def test_consecutive_accepted_samples_are_fresh_and_within_reach(steps):
    """A random stream (tick step [ms], stamp offset [ms], x, y): whatever is accepted obeys the rules."""
    g = _gate()
    now, last = S, None
    for step_ms, off_ms, x, y in steps:
        now += step_ms * MS
        stamp = now + off_ms * MS
        if g.admit(now, stamp, x, y, False):
            assert abs(now - stamp) <= g.timeout_ns
            if last is not None and stamp - last[0] <= g.timeout_ns:
                dt = (stamp - last[0]) * 1e-9
                assert dt > 0 and math.hypot(x - last[1], y - last[2]) <= 1.5 * 1.0 * dt + 0.05 + 1e-12
            last = (stamp, x, y)
    c = g.counters()
    assert c["accepted"] + c["stale"] + c["jumps"] + c["reordered"] + c["nonfinite"] == len(steps)


def test_a_stamp_of_any_size_is_refused_and_logged_without_an_overflow(caplog):
    """A Python feed's stamp is any int: the refusal and its debug line must not convert it to a float."""
    import logging
    caplog.set_level(logging.DEBUG, logger="ddr_pursuit.inputs")
    g = TargetGate(ve_max=1.0, timeout_s=0.5)
    assert not g.admit(S, 10**400, 0.0, 0.0, False) and not g.admit(S, -(10**400), 0.0, 0.0, False)
    assert not g.admit_age(S, math.inf, 0.0, 0.0, False) and not g.admit_age(S, math.nan, 0.0, 0.0, False)
    assert not g.admit_age(S, -1e300, 0.0, 0.0, False)
    assert g.rejections.as_dict() == {"stale": 3, "future_stamp": 2}
    lines = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.inputs"]
    assert len(lines) == 5 and lines[0].endswith("refused (future_stamp): age -over 1e15 s, the timeout is 0.5 s"), lines


def test_out_of_range_and_non_finite_samples_are_refused_by_reason():
    g = TargetGate(ve_max=1.0, timeout_s=0.5)
    g.bind(lambda: (0.0, 0.0, 0.0))
    for a, b, polar in ((2e5, 0.0, False), (0.0, -2e5, False), (2e5, 0.0, True), (1.0, 7.0, True), (-1.0, 0.0, True),
                        (math.nan, 0.0, True), (0.0, math.inf, False)):
        assert not g.admit(S, S, a, b, polar)
    assert g.rejections.as_dict() == {"out_of_range": 5, "non_finite": 2}
    assert g.counters()["out_of_range"] == 5 and g.counters()["nonfinite"] == 2
