"""The vehicle's limits as the capture law's wheel model, and the GCS failsafe after a SIGKILL, against ArduPilot
Rover's real firmware (SITL, skid-steer, stock parameters; hil_tests/sitl.py).

A robot file whose model turns faster than the vehicle (Vp 1.95 m/s, b 0.19 m: a 10.3 rad/s pivot against stock
ATC_STR_RAT_MAX 120 deg/s) is replanned at connect for b = Vp / 2.09 rad/s, so no setpoint is clipped on the turn
rate, and still captures a fleeing target when the simulator says so, at the default 40 Hz and at 100 Hz on 40 Hz
poses. Bounds are generous (measured numbers are printed with ``-s``); ground truth is the simulator's SIMSTATE.
"""
import math
import signal

import pytest

from ddr_pursuit.runtime.bringup.mavlink_steps import GCS_FAILSAFE
from hil_tests.sitl import mavlink
from hil_tests.test_sitl_rover import (
    Fleeing,
    finish,
    first_still,
    robot_file,
    start_run,
    stop_figures,
    true_capture,
)

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]

VP, B, R, L = 1.95, 0.19, 0.1, 1.0          # the robot file's speed [m/s], half track [m], wheel radius [m], radius
TURN_MAX = math.radians(120.0)              # stock ATC_STR_RAT_MAX [rad/s]


def fast_turning_file(tmp_path, port: int, seconds: float = 45.0, vp: float = VP, b: float = B) -> str:
    """The robot file of a chassis turning faster than the vehicle lets it (its own track, not Vp / turn cap)."""
    assert R == 0.1  # robot_file's wheel radius
    return robot_file(tmp_path, port, seconds, vp=vp, b=b, name="rover-fast-turning.toml")


@pytest.mark.parametrize("rate", [None, 100.0])
def test_a_file_turning_faster_than_the_vehicle_is_replanned_at_connect_and_captures(sitl, tmp_path, rate):
    target = Fleeing(sitl, 6.0, math.radians(50.0), 0.5)
    sitl.target = target
    n_texts = len(sitl.controller_texts)
    extra = () if rate is None else ("--mavlink-rate", repr(rate))
    rc, s, err = finish(start_run(fast_turning_file(tmp_path, sitl.udp_port), *extra))
    t_true, d_min = true_capture(sitl, target)
    t_ctrl = next((t for t, text in sitl.controller_texts[n_texts:] if text == "ddr: stopped"), None)
    law = s.get("law_model") or {}
    print(f"rate {s.get('rate_hz')} Hz: law b {law.get('b')} (file {law.get('file_b')}), rebuilt in "
          f"{law.get('build_s')} s; capture: controller {s.get('capture_time')} s, truth "
          f"{None if t_true is None else round(t_true - target.t_go, 2)} s after the rover moved; least true distance "
          f"{d_min:.2f} m; clipped {s.get('setpoints_clipped')}; ticks {s.get('ticks')}, halts {s.get('halts')}")
    assert rc == 0 and s["outcome"] == "captured", (s, err[-2000:])
    assert law["rebuilt"] and law["b"] == pytest.approx(VP / TURN_MAX, rel=1e-3)     # the vehicle's wheel model
    assert s["setpoints_clipped"]["turn_rate"] == 0       # before: the law asked 10.3 rad/s, clipped to 2.09
    assert s["rate_hz"] == (rate or 40.0) and s["halts"] == 0
    assert s["capture_time"] <= 20.0                      # measured 4.9-5.9 s; a stall would run to 45 s
    assert t_true is not None and d_min <= L              # the simulator saw the capture too ...
    assert t_ctrl is not None and abs(t_ctrl - t_true) <= 0.5   # ... when the controller did [s]
    assert "FS_GCS_ENABLE" in s["vehicle_limits"]["params"]     # read once for bringup's SIGKILL advice


def _gcs_sysid_param(sitl) -> str:
    """MAV_GCS_SYSID (ArduPilot 4.7+), SYSID_MYGCS before."""
    try:
        sitl.get_param("MAV_GCS_SYSID", 3.0)
        return "MAV_GCS_SYSID"
    except AssertionError:
        return "SYSID_MYGCS"


def test_the_gcs_failsafe_on_our_heartbeat_stops_the_rover_sooner_after_a_sigkill(sitl, tmp_path):
    """FS_GCS_ENABLE = 1 keyed to this program's heartbeat (MAV_GCS_SYSID = its system id 1), FS_GCS_TIMEOUT 1.5 s,
    FS_TIMEOUT 0.5 s, FS_ACTION 2 (Hold), bringup's values: after a SIGKILL the Rover holds before Guided's own 3 s
    timeout would (test_sitl_rover: stopped 4.4-4.6 s and 4.9-5.5 m after the kill without it)."""
    gcs = _gcs_sysid_param(sitl)
    before = {k: sitl.get_param(k) for k in (gcs, "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_TIMEOUT", "FS_ACTION")}
    sitl.target = Fleeing(sitl, 12.0, 0.0, 1.4)
    path = fast_turning_file(tmp_path, sitl.udp_port, seconds=90.0, vp=1.5, b=1.5 / TURN_MAX)
    n_texts = len(sitl.texts)
    try:
        p = start_run(path, "--mavlink-arm")
        try:
            sitl.wait(lambda: sitl.speed(4) >= 1.2, 80.0, "the rover at speed")
            # the failsafe armed only now, at speed: a loaded test machine that stalls our run for 1.5 s before
            # the kill would otherwise trip it early (seen once with two CI runs side by side) and hold the rover
            for k, v in dict(GCS_FAILSAFE, **{gcs: 1}).items():
                sitl.set_param(k, float(v))
            sitl.wait(lambda: sitl.speed(4) >= 1.2, 20.0, "the rover at speed with the failsafe set")
            t_sig, v_sig = sitl.boot_s, sitl.speed(4)
            tr = sitl.truth[-1]
            p.send_signal(signal.SIGKILL)
            p.wait()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        sitl.wait(lambda: sitl.boot_s > t_sig + 5.0, 20.0, "5 s of vehicle time after the kill")
        still = first_still(sitl, t_sig)
        fs_text = next(((t, text) for t, text in sitl.texts[n_texts:] if t > t_sig and "Failsafe" in text), None)
        mode = sitl.mode
    finally:  # the session's SITL is shared: its ground station's heartbeat clears the failsafe, then it is off
        held = len(sitl.texts)
        sitl.set_param("FS_GCS_TIMEOUT", before["FS_GCS_TIMEOUT"])
        sitl.set_param(gcs, before[gcs])
        try:
            sitl.wait(lambda: any("Cleared" in text for _, text in sitl.texts[held:]), 10.0, "failsafe cleared")
        except AssertionError:
            pass  # it never triggered (the test failed before): nothing to clear
        for k in ("FS_GCS_ENABLE", "FS_TIMEOUT", "FS_ACTION"):
            sitl.set_param(k, before[k])
    assert still is not None and fs_text is not None, sitl.texts[-6:]
    stop_s, dist = stop_figures(still, t_sig, tr)
    print(f"SIGKILL at {v_sig:.2f} m/s with the GCS failsafe: {fs_text[1]!r} after {fs_text[0] - t_sig:.2f} s, "
          f"stopped after {stop_s:.2f} s and {dist:.2f} m (vehicle time), mode {mode}")
    assert fs_text[0] - t_sig <= 2.8                      # FS_GCS_TIMEOUT + FS_TIMEOUT (2 s), at the 10 Hz check
    assert mode == mavlink.ROVER_MODE_HOLD                # FS_ACTION = 2 acted, not Guided's timeout
    assert stop_s < 3.5     # Guided alone: 3 s timeout + 1.2 s braking at 1 m/s^2 from 1.2 m/s
