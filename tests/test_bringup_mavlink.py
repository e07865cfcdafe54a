"""``ddr-pursuit bringup`` of an ArduPilot Rover against the simulated autopilot (wall clock, loopback):
the all-pass case from stock 1 Hz streams, and a missing EKF origin / a mode other than GUIDED failing
exactly their check."""
import json
from typing import Any

import pytest

from ddr_pursuit.runtime.bringup.checks import FAIL, PASS, SKIP
from ddr_pursuit.runtime.bringup.mavlink_steps import CHECK_NAMES
from ddr_pursuit.runtime.bringup.session import run_bringup
from ddr_pursuit.runtime.cli import main
from ddr_pursuit.runtime.robotfile import load, loads

ROVER = "examples/ardupilot-rover.toml"


def _rover(connect_timeout: float = 3.0):
    text = open(ROVER).read().replace("connect_timeout = 30.0", f"connect_timeout = {connect_timeout}")
    return loads(text, source="rover-test.toml")


def test_stock_rover_passes_every_check_streams_raised_from_1hz(capsys):
    assert main(["bringup", "--config", ROVER, "--sil", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["name"] for c in out["checks"]] == list(CHECK_NAMES)
    assert {c["verdict"] for c in out["checks"]} == {PASS}
    streams = {c["name"]: c for c in out["checks"]}["streams"]["measured"]
    rates = [float(part.split()[-2]) for part in streams.split(", ")]
    assert len(rates) == 3 and min(rates) >= 80.0  # the simulated Rover starts at 1 Hz (STOCK_STREAM_HZ)


@pytest.mark.parametrize("sim_args, failed, skipped", [
    # no pose: no age; the step-response test needs an origin and GUIDED: it does not run (SKIP) without them
    (["--no-origin"], {"ekf_origin"}, {"streams", "target", "age.pose", "age.target", "step_response"}),
    (["--mode", "0"], {"mode"}, {"step_response"}),  # MANUAL
])
def test_rover_fault_fails_exactly_its_check(sim_args, failed, skipped):
    checks = run_bringup(_rover(), sil=True, sim_args=sim_args)["checks"]
    assert {c.name for c in checks if c.verdict == FAIL} == failed
    assert {c.name for c in checks if c.verdict == SKIP} == skipped
    assert all(c.hint for c in checks if c.verdict == FAIL)
    assert {c.name: c for c in checks}["stop"].verdict == PASS  # the stop went out whatever failed


def test_a_can_fault_on_a_mavlink_file_is_bad_input(capsys):
    assert main(["bringup", "--config", ROVER, "--sil", "--sil-fault", "gear-x2"]) == 2
    err = capsys.readouterr().err
    assert "CAN drives'" in err and err.count("\n") == 1


def test_ros2_file_is_refused_with_one_line(capsys):
    assert main(["bringup", "--config", "examples/ros2-base.toml", "--sil"]) == 2
    err = capsys.readouterr().err
    assert "output.transport = 'ros2'" in err and err.count("\n") == 1
    assert load("examples/ros2-base.toml")["output.transport"] == "ros2"


def test_sigterm_during_the_rover_bringup_sends_the_stop_and_reaps_the_simulator(monkeypatch):
    import signal

    import ddr_pursuit.runtime.bringup.mavlink_steps as ms
    from ddr_pursuit.controller.session import Terminated
    made = []
    real = ms._transport
    monkeypatch.setattr(ms, "_transport", lambda *a: made.append(real(*a)) or made[-1])

    def say(text):
        if text.startswith("waiting"):  # connected: heartbeat, pose and target are in
            signal.raise_signal(signal.SIGTERM)
    with pytest.raises(Terminated):
        run_bringup(_rover(), sil=True, say=say)
    t = made[0]
    assert t.bridge.stats.stops_out >= 1       # the stop setpoint (and its linger) went out
    assert t.proc is None and t.sil_summary and "error" not in t.sil_summary  # the child ended and was reaped
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def _fake(autopilot, vehicle_type, *, custom_mode=15, base_mode=0x80 | 0x01):
    from types import SimpleNamespace

    from ddr_pursuit.bridge.mavlink.heartbeat import mode_name
    inputs = SimpleNamespace(hb_ns=1, autopilot=autopilot, vehicle_type=vehicle_type, custom_mode=custom_mode,
                             base_mode=base_mode, lat0=-353632620, lon0=1491652370, ev_ns=5)
    stats = SimpleNamespace(heartbeats_in=3, stops_out=0)
    bridge = SimpleNamespace(inputs=inputs, stats=stats, streams=None,
                             autopilot_mode=mode_name(autopilot, vehicle_type, base_mode, custom_mode))

    def stop(now):
        stats.stops_out += 1
    return SimpleNamespace(bridge=bridge, stop=stop)


@pytest.mark.parametrize("autopilot, vehicle_type, failed", [
    (12, 10, {"autopilot", "mode"}),   # PX4 (MAV_AUTOPILOT_PX4): refused as run refuses it; its modes are not GUIDED
    (3, 2, {"vehicle_type"}),          # ArduPilot, a quadrotor: not Rover firmware
    (3, 11, set()),                    # ArduPilot Rover on a boat
])
def test_autopilot_and_vehicle_type_verdicts(autopilot, vehicle_type, failed):
    from ddr_pursuit.runtime.bringup.mavlink_steps import _verdicts
    checks = _verdicts(_fake(autopilot, vehicle_type), _rover(), None)
    assert {c.name for c in checks if c.verdict == FAIL} == failed
    px4 = {c.name: c for c in checks}["autopilot"]
    assert ("PX4" in px4.hint) == (autopilot == 12)


def test_disarmed_rover_fails_armed_only():
    from ddr_pursuit.runtime.bringup.mavlink_steps import _verdicts
    checks = _verdicts(_fake(3, 10, base_mode=0x01), _rover(), None)
    assert {c.name for c in checks if c.verdict == FAIL} == {"armed"}


def _stock_limits(monkeypatch) -> None:
    """The command's simulated Rover with a stock Rover's limits (what SITL reports: ATC_ACCEL_MAX 1 ...)."""
    from ddr_pursuit.runtime.bringup import mavlink_steps
    real = mavlink_steps.run_mavlink
    monkeypatch.setattr(mavlink_steps, "run_mavlink", _with_sim_args(real, ["--stock-limits"]))


def test_the_plain_table_prints_the_limits_warnings_when_piped(capsys, monkeypatch):
    """stdout is not a terminal here (captured), as in ``bringup ... | tee log``: the warnings that show on a
    terminal (stderr) and in --json are printed under the limits row, each with the value to set."""
    _stock_limits(monkeypatch)
    assert main(["bringup", "--config", ROVER, "--sil"]) == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    row = next(k for k, line in enumerate(lines) if line.startswith("limits "))
    warned = [line for line in lines[row + 1:] if line.startswith("    warning: ")]
    assert any("ATC_ACCEL_MAX = 1 m/s^2" in w and "set ATC_ACCEL_MAX = 3" in w for w in warned), cap.out
    assert any("set ATC_DECEL_MAX = 3" in w for w in warned)
    assert lines[row + 1:row + 1 + len(warned)] == warned            # right under their row
    counts = next(line for line in lines if " passed, " in line)     # the table's last line (lines to paste follow)
    assert counts.endswith(f", {len(warned)} warnings") and " 0 failed" in counts
    assert cap.err == ""                                             # not a terminal: no progress lines


def test_the_json_carries_the_same_warnings_as_a_list(capsys, monkeypatch):
    _stock_limits(monkeypatch)
    assert main(["bringup", "--config", ROVER, "--sil", "--json"]) == 0
    lim = {c["name"]: c for c in json.loads(capsys.readouterr().out)["checks"]}["limits"]
    assert lim["warnings"] and lim["hint"] == " | ".join(lim["warnings"])


def _disarmed(monkeypatch) -> None:
    """The command's simulated Rover started disarmed (as a real one is at power-up)."""
    from ddr_pursuit.runtime.bringup import mavlink_steps
    real = mavlink_steps.run_mavlink
    monkeypatch.setattr(mavlink_steps, "run_mavlink", _with_sim_args(real, ["--stock-limits", "--disarmed"]))


def _with_sim_args(real, sim_args: list):
    def run(rf, **kw: Any):
        kw["sim_args"] = sim_args
        return real(rf, **kw)
    return run


def test_a_disarmed_vehicle_fails_armed_and_the_hint_names_mavlink_arm(capsys, monkeypatch):
    _disarmed(monkeypatch)
    assert main(["bringup", "--config", ROVER, "--sil", "--json"]) == 1
    checks = {c["name"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    assert checks["armed"]["verdict"] == FAIL and "--mavlink-arm" in checks["armed"]["hint"]
    assert "never arms" not in checks["armed"]["hint"]
    assert checks["step_response"]["verdict"] == SKIP


def test_mavlink_arm_arms_the_vehicle_and_the_step_response_runs(capsys, monkeypatch):
    _disarmed(monkeypatch)
    assert main(["bringup", "--config", ROVER, "--sil", "--json", "--mavlink-arm", "--mavlink-arm-timeout", "20"]) == 0
    checks = {c["name"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    assert checks["armed"]["verdict"] == PASS and checks["armed"]["measured"] == "armed"
    assert checks["step_response"]["verdict"] == PASS, checks["step_response"]
