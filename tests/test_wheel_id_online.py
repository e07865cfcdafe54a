"""On line: the CAN transport feeds the identifier from what it sent and what the ODrive emulators report
(encoder velocity estimates on the bus), lockstep, with a plant whose accel bound is 4 rad/s^2 (the robot
file does not declare it); the estimate reaches the run summary (JSON-safe) and the record's surfaces."""
from __future__ import annotations

import json
import random
import uuid

import pytest

from ddr_pursuit.runtime.bringup.can_rig import _BenchTransport
from ddr_pursuit.runtime.can import wheel_response_summary
from ddr_pursuit.runtime.options import CanOptions
from ddr_pursuit.runtime.record_inputs import surfaces
from ddr_pursuit.runtime.robotfile import load

DT_NS = 10_000_000  # [ns] a 100 Hz loop


class _Box:
    def put(self, *sample) -> None:
        return None


class _Controller:
    pose_box = evader_box = _Box()


def _drive(lag: float, accel: float, seconds: float, seed: int = 1):
    """The run's transport with the bench's plant, commanded as a pursuit law does: levels anywhere in
    [-W, W] held 0.3 - 2.5 s (rarely long enough for a step to settle)."""
    rf = load("examples/odrive-can.toml")
    opts = CanOptions(bus=f"virtual:wid-{uuid.uuid4().hex[:8]}", drive="odrive")
    t = _BenchTransport(opts, rf.params(), sil=True, fault="none", wheels=rf.wheel_map, lag_s=lag, accel=accel,
                        seed=seed)
    w = rf.vp / rf["robot.wheel_radius"]
    rng = random.Random(seed)
    try:
        t.open(_Controller())
        now, left, right, switch = 0, 0.0, 0.0, 0
        for k in range(int(seconds * 1e9 / DT_NS)):
            now += DT_NS
            t.receive(now)
            if k >= switch and t.ready(now):
                left, right = rng.uniform(-w, w), rng.uniform(-w, w)
                switch = k + rng.randint(30, 250)
            t.send(now, left, right)
            t.sync(now)
        return t, t.report(seconds)
    finally:
        t.stop(now)
        t.close()


@pytest.fixture(scope="module")
def slow():
    return _drive(0.05, 4.0, 60.0)


def test_an_undeclared_4_rad_s2_bound_is_identified_on_line_within_20_percent(slow):
    t, rep = slow
    est = rep["wheel_response"]
    assert est["max_wheel_accel_state"] in ("estimated", "confident")
    assert abs(est["max_wheel_accel"] - 4.0) <= 0.8, est
    assert t.wheel_id.axes[0].samples > 5000


def test_the_summary_field_is_json_safe_and_the_record_sees_the_surface(slow):
    t, rep = slow
    json.dumps(rep["wheel_response"], allow_nan=False)
    (surf,) = [s for s in surfaces(t) if s.short == "wheels"]
    c = surf.counts()
    assert c["accepted"] > 0 and c["refused"] == 0
    assert abs(c["detail"]["max_wheel_accel_mrad_s2"] - 4000) <= 800


def test_a_pure_lag_is_never_taken_for_an_accel_bound():
    _, rep = _drive(0.3, 0.0, 30.0)
    est = rep["wheel_response"]
    assert est["max_wheel_accel_state"] in ("not seen", "bound") and est["max_wheel_accel"] is None


def test_the_summary_turns_nan_and_inf_into_none():
    out = wheel_response_summary({"a": float("nan"), "b": float("inf"), "c": 1.23456789, "d": "x", "e": 3})
    assert out == {"a": None, "b": None, "c": 1.234568, "d": "x", "e": 3}
