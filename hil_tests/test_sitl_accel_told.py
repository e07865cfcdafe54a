"""The vehicle's wheel acceleration bound told to the capture law or not, against ArduPilot Rover's real firmware
(SITL, stock ATC_ACCEL_MAX 1 m/s^2: 10 rad/s^2 at r 0.1 m). ``fit_law_to_vehicle`` reports the bound and does not
hand it over; a robot file that declares ``robot.max_wheel_accel`` has it used. Both ways capture a fleeing target
and the simulator agrees; the capture times are printed (``-s``) for docs/notes/mavlink.md, not asserted."""
import math

import pytest

from hil_tests.test_sitl_rover import VE, Fleeing, L, finish, robot_file, start_run, true_capture

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]


@pytest.mark.parametrize("told", [None, 10.0])
def test_the_vehicles_accel_bound_told_or_not_captures_a_fleeing_target(sitl, tmp_path, told):
    target = Fleeing(sitl, 6.0, math.radians(50.0), VE)
    sitl.target = target
    path = robot_file(tmp_path, sitl.udp_port, seconds=45.0)
    if told is not None:
        with open(path) as f:
            text = f.read().replace("gear_ratio = 1.0", f"gear_ratio = 1.0\nmax_wheel_accel = {told}")
        with open(path, "w") as f:
            f.write(text)
    rec_path = tmp_path / "run.mcap"
    rc, s, err = finish(start_run(path, "--record", str(rec_path)))
    t_true, d_min = true_capture(sitl, target)
    law = s.get("law_model") or {}
    print(f"told {told}: capture controller {s.get('capture_time')} s, truth "
          f"{None if t_true is None else round(t_true - target.t_go, 2)} s after the rover moved; law accel "
          f"{law.get('accel_max')} (vehicle {law.get('vehicle_accel_max')}); least true distance {d_min:.2f} m; "
          f"clipped {s.get('setpoints_clipped')}")
    assert rc == 0 and s["outcome"] == "captured", (s, err[-2000:])
    assert law["accel_max"] == told and law["vehicle_accel_max"] == pytest.approx(10.0)
    assert t_true is not None and d_min <= L
    # the record says which game was played: the law's robot model as told, the vehicle's bound reported
    from ddr_pursuit.runtime.record_read import read_record
    game = read_record(rec_path).game
    assert game["fit"]["vehicle_accel_max"] == pytest.approx(10.0) and not game["fit"]["rebuilt"]
    assert ("accel_max" in game["robot"]["undeclared"]) == (told is None)
    assert told is None or game["robot"]["accel_max"] == told
