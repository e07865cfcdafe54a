"""TIMESYNC against ArduPilot Rover's real firmware (SITL): its answer's tc1 is the clock time_boot_ms counts.

The bridge asks (``bridge.mavlink.timesync``) as a run does, from its housekeeping after the first heartbeat;
ArduPilot answers on SERIAL1 with tc1 = its microsecond clock x 1000. The rover's ATTITUDE and
LOCAL_POSITION_NED stamps (time_boot_ms) are then placed on our clock by that offset: what is asserted is
what the wall clock cannot break (answers taken, none refused; the round trip's offset and the stamps' agree to
the simulator's clock drift, no sample placed far in our future; the pose stamped before it arrived). The
measured ages are printed (``-s``).
"""
import time

import pytest

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]


def test_ardupilot_answers_timesync_and_the_pose_gets_its_capture_time(sitl):
    from ddr_pursuit.bridge.mavlink.bridge import MavlinkBridge
    from ddr_pursuit.bridge.mavlink.link import MavlinkLink
    from ddr_pursuit.controller.params import RobotParams
    from ddr_pursuit.runtime.bringup.ages import age_check
    from ddr_pursuit.runtime.bringup.mavlink_steps import _NoController
    from ddr_pursuit.runtime.mavlink import connect_wait

    with MavlinkLink(f"udpin:127.0.0.1:{sitl.udp_port}") as link:
        b = MavlinkBridge(link, _NoController(), RobotParams(vp_max=1.0, b=0.2, r=1.0), evader_system=0,
                          stream_rate_hz=40.0, boot_ns=time.monotonic_ns())
        assert connect_wait(b, 20.0), "no heartbeat + pose from the autopilot"
        ts, ages = b.inputs.timesync, b.inputs.pose_ages
        end = time.monotonic() + 6.0
        late = 0
        while time.monotonic() < end:
            now = time.monotonic_ns()
            b.receive(now)
            b.housekeeping(now)
            if ages.mode == "synced" and b.inputs.pose_ns > now:
                late += 1
            time.sleep(0.01)
    c, s = ts.counters(), ages.summary()
    print(f"\nTIMESYNC {c}\npose ages {s}, tightened {ages.tightened}\n{age_check(ages)}")
    assert c["answers"] >= 8 and c["refused"] == {}, c
    assert s["mode"] == "synced" and s["n"] > 50 and s["resets"] == 0 and s["refused"] == {}, s
    # tc1 in ns of the clock time_boot_ms counts in ms (in us it would be 1000 x off): the two agree to the
    # simulator's drift between two syncs (measured: 5-11 ms over 2-6 s on a loaded machine), and no pose is
    # placed far in our future
    assert abs(c["offset_s"] - s["offset_s"]) < 0.03, (c, s)
    assert s["min_delay_s"] >= -0.03, s
    assert late == 0  # stamped at capture: never after the tick that received it
    assert s["median_s"] <= s["p95_s"] < 0.5  # younger than any timeout (loopback)
