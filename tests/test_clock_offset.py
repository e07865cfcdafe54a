"""The clock offset / age estimator: known offsets, delays, jitter, drift, wraps, resets, hostile stamps."""
from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from ddr_pursuit.controller.clock_offset import REASONS, REFUSED, RESTART_AFTER, ClockOffset, wrap_ms

MS = 1_000_000
offsets = st.integers(-10**15, 10**15)
delays = st.integers(0, 500 * MS)
jitters = st.lists(st.integers(0, 30 * MS), min_size=5, max_size=60)


def _feed(est, offset_ns, delay_ns, jitter, start_ns=10**12, period_ns=20 * MS):
    """Samples stamped every period on the sender's clock (ours minus ``offset_ns``), arriving late by
    ``delay_ns`` + a jitter; returns the ages."""
    out = []
    for i, j in enumerate(jitter):
        cap = start_ns + i * period_ns  # capture time on our clock
        out.append(est.observe(cap - offset_ns, cap + delay_ns + j))
    return out


@given(offsets, delays, jitters)
def test_synced_age_is_the_injected_delay(offset, delay, jitter):
    est = ClockOffset("t", max_age_ns=10**10)
    est.sync(offset, 2 * MS)
    ages = _feed(est, offset, delay, jitter)
    assert ages == [delay + j for j in jitter]
    assert est.capture_ns == 10**12 + (len(jitter) - 1) * 20 * MS


@given(delays, jitters)
def test_shared_clock_age_is_the_injected_delay(delay, jitter):
    est = ClockOffset("t", shared=True)
    assert _feed(est, 0, delay, jitter) == [delay + j for j in jitter]
    assert not est.summary()["clock_mismatch"]


@given(offsets, delays, jitters)
def test_free_mode_gives_the_jitter_above_the_fastest_sample(offset, delay, jitter):
    est = ClockOffset("t")
    ages = _feed(est, offset, delay, jitter)
    low = jitter[0]
    for a, j in zip(ages, jitter):
        low = min(low, j)
        assert a == j - low  # the minimum so far is the bound: never negative
        assert a >= 0
    assert est.offset_ns == offset + delay + min(jitter)


@given(st.integers(-200, 200), st.integers(0, 20 * MS))
def test_free_mode_follows_drift(ppm, delay):
    """A sender clock running ``ppm`` fast or slow: the sliding minimum ages out, the age stays small."""
    est = ClockOffset("t", window_s=1.0)
    period = 20 * MS
    for i in range(500):  # 10 s
        cap = 10**12 + i * period
        stamp = cap + (cap - 10**12) * ppm // 1_000_000
        age = est.observe(stamp, cap + delay)
        assert age != REFUSED
        if i > 50:  # after a window: the offset lags the drift by at most a window's worth
            assert abs(age) <= abs(ppm) * 10**9 // 1_000_000 + MS


@given(st.integers(0, 2**32 - 1), delays, st.integers(1, 300))
def test_time_boot_ms_wraps_without_a_reset(start_ms, delay, n):
    est = ClockOffset("t", wrap_ns=wrap_ms(32))
    est.sync(0, MS)
    for i in range(n):
        ms = (start_ms + 20 * i) % 2**32
        arrival = (start_ms + 20 * i) * MS + delay
        assert est.observe(ms * MS, arrival) == delay
    assert est.resets == 0


@given(st.integers(20_000, 10**7), st.integers(0, 9_000))
def test_a_reboot_restarts_the_estimate(before_ms, after_ms):
    est = ClockOffset("t", wrap_ns=wrap_ms(32))
    est.sync(5 * MS, MS)
    t = 10**12
    est.observe(before_ms * MS, t)
    assert est.mode == "synced"
    age = est.observe(after_ms * MS, t + 20 * MS)  # the autopilot rebooted: its clock restarted
    assert est.resets == 1
    assert est.mode == "free"  # the round trip belonged to the old clock
    assert age == 0  # the first sample of the new clock: the bound


hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**200, 2**200),
                    st.none(), st.text(max_size=3), st.booleans())


@given(st.lists(hostile, min_size=1, max_size=40), st.sampled_from(["free", "shared", "synced"]))
def test_hostile_stamps_never_raise_and_are_counted(stamps, mode):
    est = ClockOffset("t", shared=mode == "shared", wrap_ns=wrap_ms(32) if mode == "free" else 0)
    if mode == "synced":
        est.sync(0, MS)
    accepted = 0
    for i, s in enumerate(stamps):
        age = est.observe(s, 10**12 + i * MS)
        accepted += age != REFUSED
        assert age == REFUSED or -est.tolerance_ns <= age <= est.max_age_ns
    assert accepted + sum(est.refused.values()) == len(stamps)
    assert set(est.refused) == set(REASONS)
    s = est.summary()
    assert s["n"] == est.n
    est.words()


def test_a_future_stamp_is_refused_and_a_run_of_them_restarts():
    est = ClockOffset("t", shared=True, tolerance_ns=50 * MS)
    assert est.observe(10**12, 10**12 + 5 * MS) == 5 * MS
    assert est.observe(10**12 + 10**9, 10**12 + 10 * MS) == REFUSED  # a second ahead of us
    assert est.refused["future_stamp"] == 1
    assert est.observe(math.nan, 10**12) == REFUSED and est.refused["non_finite"] == 1
    assert est.observe(2**70, 10**12) == REFUSED and est.refused["out_of_range"] == 1
    for _ in range(RESTART_AFTER):
        est.observe(10**12 + 10**10, 10**12 + 20 * MS)
    assert est.resets == 1


def test_a_clock_mismatch_is_said():
    est = ClockOffset("target udp", shared=True, tolerance_ns=500 * MS)
    for i in range(10):
        est.observe(10**12 + i * 20 * MS + 200 * MS, 10**12 + i * 20 * MS)  # stamped 200 ms in our future
    assert est.summary()["clock_mismatch"]
    assert "CLOCK MISMATCH" in est.words()


def test_words_name_the_median_and_p95():
    est = ClockOffset("t")
    est.sync(0, 2 * MS)
    for i in range(100):
        est.observe(i * 20 * MS, i * 20 * MS + (42 if i < 90 else 61) * MS)
    w = est.words()
    assert w.startswith("age 42 ms median, 61 ms p95, offset 0.0 ms (+- 1.0 ms)"), w
    assert ClockOffset("t").words() == "no stamped sample yet"
