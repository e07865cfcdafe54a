"""The bring-up's age lines, the age a run hands the law, CAN's arrival intervals, and the simulated honest stamps."""
from __future__ import annotations

import pytest

from ddr_pursuit.bridge.can.odometry import ArrivalJitter, WheelOdometry
from ddr_pursuit.controller.clock_offset import ClockOffset
from ddr_pursuit.runtime.bringup.ages import MIN_SAMPLES, TELL_MAX_S, age_check, delay_to_tell, jitter_check
from ddr_pursuit.runtime.bringup.checks import FAIL, PASS, SKIP

MS = 1_000_000


def _shared(age_ms: float, n: int, lead_ms: float = 0.0) -> ClockOffset:
    est = ClockOffset("target udp", shared=True)
    for i in range(n):
        t = 10**12 + i * 20 * MS
        est.observe(t - int(age_ms * MS) + int(lead_ms * MS), t)
    return est


def test_delay_to_tell_is_the_median_of_honest_stamps_only():
    assert delay_to_tell(_shared(50, MIN_SAMPLES)) == pytest.approx(0.05)
    assert delay_to_tell(_shared(50, MIN_SAMPLES - 1)) is None  # too few
    assert delay_to_tell(_shared(400, 40)) == TELL_MAX_S  # the law takes at most this once built
    assert delay_to_tell(_shared(0, 40, lead_ms=30)) is None  # stamps 30 ms in our future: a clock mismatch
    free = ClockOffset("mavlink target")
    for i in range(40):
        free.observe(i * 20 * MS, 10**12 + i * 20 * MS + 50 * MS)
    assert delay_to_tell(free) is None  # another vehicle's clock: only the jitter is known


def test_age_check_verdicts():
    assert age_check(_shared(42, 30)).verdict == PASS
    c = age_check(_shared(150, 30))
    assert c.verdict == FAIL and "delay = 0.150" in c.hint
    c = age_check(_shared(0, 30, lead_ms=30))
    assert c.verdict == FAIL and "CLOCK MISMATCH" in c.measured
    c = age_check(ClockOffset("ros2 target", shared=True))
    assert c.verdict == SKIP and c.name == "age ros2 target"


def test_can_feedback_intervals_and_their_jitter():
    odo = WheelOdometry(0.2, 0.05)
    for i in range(50):
        odo.update(0.01 * i, 0.01 * i, i * 10 * MS + (4 * MS if i % 10 == 5 else 0))
    odo.update(0.5, 0.5, 0)  # a clock that went back: skipped, counted
    s = odo.arrivals.summary()
    assert s["n"] == 50 and s["backwards"] == 1
    assert s["median_s"] == pytest.approx(0.01) and s["max_s"] == pytest.approx(0.014)
    assert "no stamp" in odo.arrivals.words()
    assert jitter_check("feedback.interval", odo.arrivals).verdict == PASS
    burst, t = ArrivalJitter(), 0
    for i in range(40):  # four at once, then 300 ms of nothing
        t += 300 * MS if i % 4 == 0 else MS
        burst.note(t)
    assert jitter_check("feedback.interval", burst).verdict == FAIL
    assert jitter_check("feedback.interval", ArrivalJitter()).verdict == SKIP


def test_simulated_honest_stamps_keep_the_capture_time():
    from ddr_pursuit.sim.evader import Observation
    from ddr_pursuit.sim.sensing import Sensing
    on_arrival, honest = Sensing(0.05, 0.0, 0.01), Sensing(0.05, 0.0, 0.01, stamped=True)
    obs = Observation()
    for k in range(20):
        obs.t, obs.xe = k * 0.01, float(k)
        a, h = on_arrival.observe(obs), honest.observe(obs)
        assert a.t == obs.t
        assert h.xe == a.xe == max(0, k - 5)  # the same late observation ...
        assert h.t == pytest.approx(max(0, k - 5) * 0.01)  # ... stamped when it was taken


def test_the_plant_puts_honest_stamps_into_the_boxes():
    from types import SimpleNamespace

    from ddr_pursuit.sim.plant_transport import PlantTransport
    from ddr_pursuit.sim.sensing import Sensing
    puts = []

    class Box:
        def put(self, a, b, c, t_ns):
            puts.append(t_ns)

    class Ev:
        def publish(self, box, now_ns):
            box.put(3.0, 0.0, 0.0, now_ns)

    robot = SimpleNamespace(vp_max=1.0, b=0.5, r=0.1)
    tr = PlantTransport(robot, (0.0, 0.0, 0.0), Ev(), period_ns=10 * MS, step_s=0.01,
                        sensing=Sensing(0.05, 0.0, 0.01, stamped=True))
    tr.open(SimpleNamespace(pose_box=Box(), evader_box=Box()))
    for k in range(1, 12):
        puts.clear()
        tr.receive(k * 10 * MS)
        assert puts == [max(1, k - 5) * 10 * MS] * 2  # evader and pose, at the capture time
