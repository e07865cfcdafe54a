"""The bring-up's arithmetic and table: named edge cases and properties."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddr_pursuit.runtime.bringup.checks import (
    FAIL,
    PASS,
    SKIP,
    Check,
    exit_status,
    mean,
    ratio_error,
    settle_latency,
    table,
)

finite = st.floats(-1e4, 1e4, allow_nan=False)


def test_settle_latency_of_a_sampled_first_order_response():
    tau, dt = 0.05, 0.001
    samples = [(k * dt, 2.0 - 1.0 * (1.0 - math.exp(-k * dt / tau))) for k in range(1000)]  # 2 -> 1
    assert settle_latency(samples, 0.0, 2.0, 1.0) == pytest.approx(tau * math.log(1 / 0.37), abs=dt)


def test_settle_latency_edge_cases():
    assert math.isnan(settle_latency([(0.0, 1.0)], 0.0, 1.0, 1.0))           # no step
    assert math.isnan(settle_latency([(0.1, 0.0), (0.2, 0.1)], 0.0, 0.0, 1.0))  # never gets there
    assert math.isnan(settle_latency([], 0.0, 0.0, 1.0))                      # no samples
    assert settle_latency([(0.0, 5.0), (0.5, math.nan), (0.7, 1.0)], 0.4, 0.0, 1.0) == pytest.approx(0.3)
    assert math.isnan(settle_latency([(1.0, 1.0)], 0.0, 0.0, 1.0, fraction=0.0))


@given(t_step=st.floats(0, 10), before=finite, after=finite, delay=st.floats(0, 5))
def test_settle_latency_of_an_ideal_delayed_step_is_the_delay(t_step, before, after, delay):
    if before == after:
        return
    samples = [(t_step + delay * k / 10, before) for k in range(10)] + [(t_step + delay, after)]
    assert settle_latency(samples, t_step, before, after) == pytest.approx(delay, abs=1e-9 + delay * 1e-12)


@given(cmd=finite.filter(lambda v: abs(v) > 1e-6), k=st.floats(-3, 3))
def test_ratio_error_is_the_relative_error(cmd, k):
    assert ratio_error(k * cmd, cmd) == pytest.approx(100.0 * (k - 1.0), abs=1e-6)


def test_ratio_error_undefined_cases_are_nan():
    assert math.isnan(ratio_error(1.0, 0.0))
    assert math.isnan(ratio_error(math.nan, 1.0))
    assert math.isnan(ratio_error(1.0, math.inf))


def test_mean_skips_nan_and_is_nan_when_empty():
    assert mean([1.0, math.nan, 3.0]) == 2.0
    assert math.isnan(mean([]))


def test_table_shows_hints_only_for_rows_that_did_not_pass_and_counts():
    rows = [Check("a", "1", "1", PASS, "not shown"), Check("b", "2", "1", FAIL, "fix b"), Check("c", "-", "1", SKIP, "why")]
    text = table(rows)
    assert "not shown" not in text and "    -> fix b" in text and "    -> why" in text
    assert text.endswith("1 passed, 1 failed, 1 skipped")
    assert exit_status(rows) == 1 and exit_status(rows[::2]) == 0


def test_a_check_refuses_an_unknown_verdict():
    with pytest.raises(ValueError):
        Check("a", "1", "1", "MAYBE")


def test_warnings_are_shown_under_their_row_whatever_the_verdict_and_counted():
    rows = [Check("a", "1", "1", PASS, "hidden", warnings=("slow: set X = 3",)), Check("b", "2", "1", FAIL, "fix b")]
    text = table(rows).splitlines()
    assert text[3] == "    warning: slow: set X = 3" and "hidden" not in "\n".join(text)
    assert text[-1] == "1 passed, 1 failed, 0 skipped, 1 warning"
