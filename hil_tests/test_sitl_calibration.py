"""The simulated autopilot (ddr_pursuit.sim.autopilot, ``limits=STOCK_LIMITS``) calibrated against ArduPilot Rover SITL.

One command sequence (speed steps, a turn, a pivot beyond the turn-rate limit, a stop) goes through the bridge's
setpoint writer to each; both are measured the same way, from the pose each vehicle reports (what the bridge
receives), so the comparison is of the vehicles' responses, not of two measuring methods. Stated bounds:
steady-state speed within 0.12 m/s, steady-state yaw rate within 0.1 rad/s, the 10-90 % rise time of the speed
step and of the pivot within 0.35 s. The numbers are printed (``-s``).
"""
import math
import threading

import pytest

from hil_tests.sitl import drive_steps

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]

STEPS = [(1.0, 0.0, 4.0), (1.0, 1.0, 4.0), (0.0, 3.0, 4.0), (1.5, -0.5, 4.0), (0.0, 0.0, 3.0)]
ROBOT = """[robot]
wheel_radius = 0.1
track_width = 0.4
gear_ratio = 1.0
max_motor_speed = 30.0
[game]
mode = "capture"
evader_speed = 0.5
capture_radius = 1.0
"""


def response(trace, steps):
    """Per step: (steady speed [m/s], steady yaw rate CCW [rad/s], 10-90 % rise time of speed, of yaw rate [s])
    from the reported pose [(vehicle time, x, y, theta, step)], every 4th sample (40 Hz -> 0.1 s), on the
    vehicle's own clock (a CPU-starved simulator is measured in its own time, not ours)."""
    rows = []
    for i in range(len(steps)):
        seg = [p for p in trace if p[4] == i][::4]
        start, end = seg[0][0], seg[-1][0]
        rates = []
        for a, b in zip(seg, seg[1:]):
            dt = b[0] - a[0]
            if dt > 0:
                rates.append((a[0] - start, math.hypot(b[1] - a[1], b[2] - a[2]) / dt,
                              math.remainder(b[3] - a[3], 2 * math.pi) / dt))
        late = [r for r in rates if r[0] >= 0.5 * (end - start)]
        sv = sum(r[1] for r in late) / len(late)
        sw = sum(r[2] for r in late) / len(late)

        rows.append((sv, sw, _rise(rates, 1, sv), _rise(rates, 2, sw)))
    return rows


def _rise(rates, k: int, final: float):
    """10-90 % rise time [s] of column ``k`` of ``rates`` towards ``final`` (None for a step to about 0)."""
    if abs(final) < 0.2:
        return None
    lo = next((r[0] for r in rates if abs(r[k]) >= 0.1 * abs(final)), None)
    hi = next((r[0] for r in rates if abs(r[k]) >= 0.9 * abs(final)), None)
    return None if lo is None or hi is None else hi - lo


def test_the_simulated_rover_answers_a_command_sequence_as_the_real_firmware_does(sitl):
    from ddr_pursuit.bridge.mavlink.link import MavlinkLink
    from ddr_pursuit.runtime.robotfile import loads
    from ddr_pursuit.sim.autopilot import STOCK_LIMITS, SimAutopilot

    with MavlinkLink(f"udpin:127.0.0.1:{sitl.udp_port}") as link:
        real, _ = drive_steps(link, STEPS)
    with MavlinkLink("udpin:127.0.0.1:0") as link:
        sim = SimAutopilot(f"udpout:127.0.0.1:{link.local_port}", loads(ROBOT, source="cal.toml").scenario(),
                           limits=STOCK_LIMITS, evader_sysid=2)
        done = threading.Event()
        th = threading.Thread(target=sim.run, args=(60.0,), kwargs={"clock": lambda: _clock(done)}, daemon=True)
        th.start()
        try:
            simulated, _ = drive_steps(link, STEPS)
        finally:
            done.set()
            th.join(10)
            sim.close()
    a, b = response(real, STEPS), response(simulated, STEPS)
    print("SITL (v, w, rise v, rise w):", [tuple(None if x is None else round(x, 3) for x in r) for r in a])
    print("SIL  (v, w, rise v, rise w):", [tuple(None if x is None else round(x, 3) for x in r) for r in b])
    for (v, omega, _), ra, rb in zip(STEPS, a, b):
        assert abs(ra[0] - rb[0]) <= 0.12, (v, omega, ra, rb)
        assert abs(ra[1] - rb[1]) <= 0.1, (v, omega, ra, rb)
        for x, y in zip(ra[2:], rb[2:]):
            if x is not None and y is not None:
                assert abs(x - y) <= 0.35, (v, omega, ra, rb)


def _clock(done):
    import time
    return time.monotonic_ns() + (10**15 if done.is_set() else 0)  # ends sim.run at once
