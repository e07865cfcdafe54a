"""``bringup``'s MAVLink step-response test against ArduPilot Rover SITL (the real firmware): the speed step's
ramp and the pivot's plateau, measured from the vehicle's own pose, match the parameters the firmware
reports (ATC_ACCEL_MAX, ATC_STR_RAT_MAX, read back over SERIAL0) within 25 %. The numbers are printed (-s)."""
import math

import pytest

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]


def test_the_rovers_acceleration_and_turn_rate_limits_are_measured_within_25_percent(sitl):
    from ddr_pursuit.runtime.bringup.checks import PASS
    from ddr_pursuit.runtime.bringup.mavlink_steps import run_mavlink
    from ddr_pursuit.runtime.robotfile import loads

    text = open("examples/ardupilot-rover.toml").read().replace(
        'url = "udpin:0.0.0.0:14550"', f'url = "udpin:127.0.0.1:{sitl.udp_port}"').replace(
        "evader_sysid = 2", "evader_sysid = 0")
    rf = loads(text, source="sitl-step.toml")
    out: dict = {}
    checks = {c.name: c for c in run_mavlink(rf, sil=False, steps=True, out=out, settle_s=10.0)}
    accel = sitl.get_param("ATC_ACCEL_MAX")
    rate = math.radians(sitl.get_param("ATC_STR_RAT_MAX"))
    m = out["vehicle_response"]
    print(f"SITL: ATC_ACCEL_MAX {accel:g} m/s^2 measured {m['accel']:.3f}; ATC_STR_RAT_MAX "
          f"{math.degrees(rate):g} deg/s measured {math.degrees(m['turn_rate']):.1f} (commanded "
          f"{math.degrees(m['turn_cmd']):.0f}); decel {m['decel']:.3f}; samples {m['samples']}")
    row = checks["step_response"]
    assert row.verdict == PASS, row
    assert abs(m["accel"] - accel) <= 0.25 * accel
    assert m["turn_limited"] and abs(abs(m["turn_rate"]) - rate) <= 0.25 * rate
    assert any(x.startswith("max_wheel_accel = ") for x in out["paste"])
    assert checks["stop"].verdict == PASS
