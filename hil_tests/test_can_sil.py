"""The whole loop over CAN: PursuitController -> drive profile -> bus -> emulated drives -> plant.

Same tests on python-can virtual and on SocketCAN vcan0 (``DDR_CAN_BUS``).
"""
import math

import can
import pytest

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import open_bus
from ddr_pursuit.sim import runner, scenarios

# fig6.13 (start on the dispersal surface) against a fleeing evader: a capture in ~3.3 s.
CAPTURE = dict(scenario="fig6.13", evader="flee", seconds=8.0)
TRACK = dict(scenario="fig3.8", seconds=4.0)


@pytest.fixture(scope="module")
def lockstep_capture_time():
    sc = scenarios.get("fig6.13")
    return runner.run(sc, evader="flee", duration=8.0).capture_time


@pytest.mark.vcan
@pytest.mark.parametrize("drive", ["odrive", "cia402"])
def test_capture_over_can(run_rig, can_bus_spec, drive, lockstep_capture_time):
    s, _ = run_rig("can", bus=can_bus_spec, drive=drive, **CAPTURE)
    assert s["outcome"] == "captured", s["halt_reason"]
    # one tick of feedback latency at most, against the lockstep simulation of the same game
    assert s["capture_time"] == pytest.approx(lockstep_capture_time, abs=0.15)
    assert s["halt_reason"] is None and s["odometry_error"] < 0.01
    b = s["bus"]
    assert b["tx"] > 2 * 300 and b["rx"] > 300 and b["ignored_unknown"] == b["ignored_malformed"] == 0
    assert b["error_frames"] == 0 and b["tx_failed"] == 0 and 0.0 < b["bus_load"] < 0.2


@pytest.mark.vcan
def test_tracking_over_can(run_rig, can_bus_spec):
    s, result = run_rig("can", bus=can_bus_spec, drive="odrive", **TRACK)
    assert s["outcome"] == "tracked" and s["halt_reason"] is None
    L = scenarios.get("fig3.8").params.L
    assert abs(s["final_distance"] - L) < 0.05 * L
    assert result.data[-1, 0] == pytest.approx(4.0, abs=0.05)


@pytest.mark.vcan
def test_capture_with_ten_percent_of_frames_dropped(run_rig, can_bus_spec, lockstep_capture_time):
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", drop_rate=0.10, seed=7, **CAPTURE)
    assert s["outcome"] == "captured", s["halt_reason"]
    assert s["capture_time"] is not None and math.isfinite(s["capture_time"])
    assert s["capture_time"] == pytest.approx(lockstep_capture_time, abs=0.3)
    assert s["drive_side_dropped"] > 50  # ~10 % of ~1400 frames really went missing


def test_cia402_tracking_with_drops(run_rig, can_bus_spec):
    s, _ = run_rig("can", bus=can_bus_spec, drive="cia402", drop_rate=0.10, seed=3, **TRACK)
    assert s["outcome"] == "tracked" and s["halt_reason"] is None and s["drive_side_dropped"] > 20


def _inject_at(tick_no, action):
    """Call ``action(transport, bench)`` once, before control tick ``tick_no``."""
    return (tick_no, lambda tr, session: action(tr, tr.bench))


@pytest.mark.parametrize("drive, fault, reason", [
    ("odrive", lambda em: em.axes[1].inject_error(0x40), "node 1 axis error"),
    ("cia402", lambda em: em.axes[0].inject_fault(0x7300), "node 1 in FAULT"),
])
def test_drive_fault_halts_the_run_with_its_reason(run_rig, can_bus_spec, drive, fault, reason):
    s, result = run_rig("can", bus=can_bus_spec, drive=drive, **CAPTURE, at_tick=_inject_at(100, lambda loop, bench: fault(bench.emulators)))
    assert s["outcome"] == "halted" and reason in s["halt_reason"]
    assert result.data[-1, 6:8].tolist() == [0.0, 0.0]  # the last command recorded is a stop


def test_drive_side_going_silent_halts(run_rig, can_bus_spec):
    def silence(loop, bench):
        bench.emulators.publish = lambda now_ns, angles, speeds: None
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", sync_timeout_s=0.05, **CAPTURE, at_tick=_inject_at(50, silence))
    assert s["outcome"] == "halted"
    assert "missing" in s["halt_reason"]


def test_unknown_and_malformed_frames_are_ignored_during_a_capture(run_rig, virtual_bus_spec):
    can_bus_spec = virtual_bus_spec  # the polluter is a second sender in this process

    def pollute(loop, bench):
        with open_bus(can_bus_spec) as noisy:
            for node in (0, 1):
                noisy.send(can.Message(arbitration_id=p.arb_id(node, 0x1E), data=bytes(8), is_extended_id=False))
                noisy.send(can.Message(arbitration_id=p.arb_id(node, p.HEARTBEAT), data=bytes(3),
                                       is_extended_id=False))
                noisy.send(can.Message(arbitration_id=p.arb_id(node, p.GET_ENCODER_ESTIMATES),
                                       data=bytes(5), is_extended_id=False))  # wrong DLC
            noisy.send(can.Message(arbitration_id=0x5A5, data=bytes(8), is_extended_id=False))
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", **CAPTURE, at_tick=_inject_at(30, pollute))
    assert s["outcome"] == "captured"
    b = s["bus"]
    assert b["ignored_unknown"] == 2 and b["ignored_malformed"] == 4 and b["filtered"] == 1


def test_a_non_finite_encoder_estimate_halts_the_capture_with_the_reason(run_rig, virtual_bus_spec):
    # issue 15: a NaN (or 1e30 rev) estimate is a broken or forged drive, not a frame to skip
    can_bus_spec = virtual_bus_spec

    def pollute(loop, bench):
        with open_bus(can_bus_spec) as noisy:
            noisy.send(can.Message(arbitration_id=p.arb_id(1, p.GET_ENCODER_ESTIMATES),
                                   data=b"\xff" * 8, is_extended_id=False))  # NaN floats
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", **CAPTURE, at_tick=_inject_at(30, pollute))
    assert s["outcome"] == "halted"
    assert "node 1 encoder estimate implausible" in s["halt_reason"]


def test_error_frame_burst_halts(run_rig, virtual_bus_spec):
    can_bus_spec = virtual_bus_spec  # error frames can be injected from userspace only on virtual

    def burst(loop, bench):
        with open_bus(can_bus_spec) as noisy:
            for _ in range(30):
                noisy.send(can.Message(arbitration_id=0x004, is_error_frame=True))
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", **CAPTURE, at_tick=_inject_at(40, burst))
    assert s["outcome"] == "halted" and s["halt_reason"].startswith("bus errors")
    assert s["bus"]["error_frames"] == 30


def test_wall_clock_run_ends_and_reports(run_rig, can_bus_spec):
    # a still target at the tracking distance: tracked whatever the wall clock's jitter does to the ticks
    # (the game's own evader can push the distance past the band when a tick comes late)
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", clock="wall", scenario="fig3.8", evader="still",
                   seconds=1.5)
    assert s["clock"] == "wall" and s["outcome"] == "tracked" and s["halt_reason"] is None
    assert s["end"] == "time limit" and s["final_distance"] == pytest.approx(1.0, abs=0.05)
    assert s["bus"]["tx"] > 100 and s["bus"]["bus_load"] > 0.0


def test_default_scenario_optimal_evader_matches_the_lockstep_sim(run_rig, can_bus_spec):
    sc = scenarios.get("capture-default")
    ref = runner.run(sc)
    s, _ = run_rig("can", bus=can_bus_spec, drive="odrive", scenario="capture-default")
    assert ref.outcome == "captured" and s["outcome"] == "captured", s["halt_reason"]
    assert s["capture_time"] == pytest.approx(ref.capture_time, abs=0.15)
    assert s["capture_time"] == pytest.approx(s["predicted_time_to_capture"], rel=0.05)
