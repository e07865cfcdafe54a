"""Review of bridge/: the stop edge must go out on every exit path (Ctrl-C, a crash), not only on a normal end."""
import argparse
import math

import pytest

from bridge.run_can import CanRunOptions, run_can


def test_run_can_interrupted_mid_run_still_disarms_the_drives():
    calls = []

    def ready(loop, bench):
        drive = loop.drive
        disarm = drive.disarm

        def spy(now_ns):
            calls.append(now_ns)
            disarm(now_ns)
        drive.disarm = spy
        tick = loop.tick

        def tick_then_ctrl_c(now_ns):
            tick(now_ns)
            if loop.t0_ns is not None and loop.k >= 5:  # armed and moving: Ctrl-C now
                raise KeyboardInterrupt
        loop.tick = tick_then_ctrl_c
        ready.drive = drive

    with pytest.raises(KeyboardInterrupt):
        run_can(CanRunOptions(clock="sim", bus="virtual:review-ctrl-c", seconds=2.0), on_ready=ready)
    assert len(calls) == 1          # zero + IDLE sent once, the drives are not left in closed loop
    assert not ready.drive.armed


def _mavlink_args(argv):
    from tools.commands.run import add_arguments  # the real `ddr-pursuit run` parser

    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(argv)


def test_run_mavlink_interrupted_mid_run_still_sends_the_stop_setpoint(monkeypatch):
    import bridge.mavlink.run as mr
    from bridge.mavlink.bridge import MavlinkBridge
    from controller.rate import RateRunner

    stops = []
    real_stop = MavlinkBridge.stop
    monkeypatch.setattr(MavlinkBridge, "stop", lambda self, now_ns: (stops.append(now_ns), real_stop(self, now_ns)))
    monkeypatch.setattr(mr, "connect_wait", lambda bridge, timeout_s: True)

    def ctrl_c(self, *a, **kw):
        raise KeyboardInterrupt
    monkeypatch.setattr(RateRunner, "run", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        mr.run_mavlink(_mavlink_args(["--mavlink", "udpin:127.0.0.1:0", "--seconds", "1"]))
    assert len(stops) == 1


def test_a_peripherals_heartbeat_on_the_autopilots_sysid_does_not_keep_the_link_alive():
    # A camera / OSD / companion component on the vehicle's system id sends HEARTBEAT with
    # MAV_AUTOPILOT_INVALID: it must neither count as the autopilot being alive nor overwrite its mode.
    from bridge.mavlink.dialect import mavlink, new_parser
    from bridge.mavlink.inputs import NEVER, InputState

    enc = new_parser(1, 100)
    cam = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    ap = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           1, 15, 4, 3)
    s = InputState(1, 2)
    s.feed(cam.pack(enc), 10)
    assert s.hb_ns == NEVER and s.custom_mode == -1
    s.feed(ap.pack(new_parser(1, 1)), 20)
    s.feed(cam.pack(enc), 30)
    assert (s.hb_ns, s.custom_mode, s.autopilot) == (20, 15, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)


def test_an_evader_global_position_without_a_fix_is_not_a_position():
    # lat = lon = 0 is what a GPS without a fix reports (the rover's own one is already ignored):
    # projected about the origin it would put the evader thousands of km away.
    from bridge.mavlink.dialect import mavlink, new_parser
    from bridge.mavlink.inputs import NEVER, InputState

    s = InputState(1, 2)
    s.feed(mavlink.MAVLink_gps_global_origin_message(-353632620, 1491652370, 0, 0).pack(new_parser(1, 1)), 1)
    s.feed(mavlink.MAVLink_global_position_int_message(5, 0, 0, 0, 0, 0, 0, 0, 0).pack(new_parser(2, 1)), 2)
    assert s.ev_ns == NEVER
    ft = mavlink.MAVLink_follow_target_message(6, 1, 0, 0, 0.0, [0.0] * 3, [0.0] * 3, [1.0, 0, 0, 0],
                                               [0.0] * 3, [0.0] * 3, 0)
    s.feed(ft.pack(new_parser(2, 1)), 3)
    assert s.ev_ns == NEVER and math.isnan(s.ex)
