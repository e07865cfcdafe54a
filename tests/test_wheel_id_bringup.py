"""``bringup``'s step-response test against the drive emulators (ODrive, CiA 402 built from the vendors'
definitions) turning a plant whose lag and acceleration bound the robot file does not declare: identified
within 20 %, the lines to paste name the real keys; a wrong declaration fails with the value; nobody
confirming skips it; a signal in the middle of a step leaves the stop on the wire."""
from __future__ import annotations

import re
import signal

import can
import pytest

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.controller.session import Terminated
from ddr_pursuit.runtime.bringup import step_response
from ddr_pursuit.runtime.bringup.can_rig import CanRig
from ddr_pursuit.runtime.bringup.can_steps import CHECK_NAMES, Settings, run_can
from ddr_pursuit.runtime.bringup.checks import FAIL, PASS, SKIP
from ddr_pursuit.runtime.bringup.observers import NoObserver, OperatorObserver, SimObserver
from ddr_pursuit.runtime.bringup.session import run_bringup
from ddr_pursuit.runtime.robotfile import load

FILES = {"odrive": "examples/odrive-can.toml", "cia402": "examples/cia402-base.toml"}
_IMPERFECT = re.compile(r"^(max_wheel_accel|motor_lag)\s*=.*$", re.M)


def _undeclared(tmp_path, drive: str, extra: str = ""):
    """The example file with its wheel imperfections left out (and ``extra`` lines under [robot])."""
    text = _IMPERFECT.sub("", open(FILES[drive]).read()).replace("[robot]\n", "[robot]\n" + extra, 1)
    path = tmp_path / f"{drive}.toml"
    path.write_text(text)
    return load(str(path))


def _bench(rf, plant, on_tick=None):
    rig = CanRig(rf, sil=True, plant=plant, on_tick=on_tick)
    try:
        checks = run_can(rig, Settings(), SimObserver())
    finally:
        rig.close()
    return {c.name: c for c in checks}, rig.wheel_response


@pytest.mark.parametrize("drive", sorted(FILES))
@pytest.mark.parametrize("lag,accel", [(0.05, 20.0), (0.0, 4.0)])
def test_an_undeclared_lag_and_accel_bound_are_identified_within_20_percent(tmp_path, drive, lag, accel):
    rf = _undeclared(tmp_path, drive)
    assert "robot.max_wheel_accel" not in rf.given and "robot.motor_lag" not in rf.given
    checks, est = _bench(rf, (lag, accel))
    row = checks["wheel_response"]
    assert row.verdict == PASS, row
    assert est["max_wheel_accel_state"] == "confident"
    assert abs(est["max_wheel_accel"] - accel) <= 0.2 * accel
    if lag:
        assert abs(est["motor_lag"] - lag) <= 0.2 * lag
    else:  # an ideal lag under the bound: never a lag of its own, at most an upper bound
        assert est["motor_lag"] != est["motor_lag"] or est["motor_lag"] < 0.02
    assert abs(est["dead_time"]) <= 0.02  # the lockstep bench: the response starts within two ticks
    lines = step_response.robot_file_lines(est)
    assert lines[0] == "[robot]" and any(x.startswith("max_wheel_accel = ") for x in lines)
    pasted = float(next(x for x in lines if x.startswith("max_wheel_accel")).split("=")[1].split("#")[0])
    assert abs(pasted - accel) <= 0.2 * accel


def test_a_declared_accel_bound_four_times_too_high_fails_with_the_value(tmp_path):
    rf = _undeclared(tmp_path, "cia402", "max_wheel_accel = 32.0\n")
    checks, est = _bench(rf, (0.05, 8.0))
    row = checks["wheel_response"]
    assert row.verdict == FAIL and "robot.max_wheel_accel = 32" in row.hint and "max_wheel_accel = 8" in row.hint


def test_the_run_and_the_cli_print_the_lines_to_paste(capsys):
    from ddr_pursuit.runtime.cli import main
    assert main(["bringup", "--config", FILES["cia402"], "--sil"]) == 0
    out = capsys.readouterr().out
    assert "to paste into the robot file" in out and "max_wheel_accel = 8" in out and "motor_lag = 0.05" in out
    assert main(["bringup", "--config", FILES["cia402"], "--sil", "--no-step-response", "--json"]) == 0
    assert '"wheel_response": null' in capsys.readouterr().out


class _Rig:
    sil, wheel_rate_max = False, 10.0


@pytest.mark.parametrize("answer,free", [("y\n", True), ("yes\n", True), ("n\n", False), ("\n", False)])
def test_the_operator_confirms_the_wheels_are_free_before_anything_is_armed(answer, free):
    asked = []
    obs = OperatorObserver(ask=lambda q: asked.append(q) or answer)
    assert step_response.confirm(obs, _Rig()) is free
    assert "off the ground" in asked[0] and "6 rad/s" in asked[0]


def test_nobody_watching_real_drives_skips_the_steps():
    assert step_response.confirm(NoObserver(), _Rig()) is False
    row, est = step_response.run_steps(_Rig(), False)
    assert row.verdict == SKIP and est is None and "confirmed" in row.hint


def test_the_table_keeps_its_order_with_the_new_row(tmp_path):
    assert CHECK_NAMES.index("wheel_response") == CHECK_NAMES.index("drive_side_stop") - 1


def test_sigterm_in_the_middle_of_a_step_leaves_a_stop_on_the_wire():
    state = {}

    def hook(rig):
        if "bus" not in state:
            state["bus"] = can.Bus(interface="virtual", channel=rig.bus_spec.split(":", 1)[1])
        # the spins end near 8 s of bench time; 2 s later both wheels are on a step
        if "fired" not in state and rig.t >= 10.0:
            state["fired"] = rig.drive.armed
            signal.raise_signal(signal.SIGTERM)

    with pytest.raises(Terminated):
        run_bringup(load(FILES["odrive"]), sil=True, on_tick=hook)
    assert state["fired"]
    frames = []
    while (m := state["bus"].recv(0.0)) is not None:
        frames.append(m)
    state["bus"].shutdown()
    for node in (0, 1):
        vel_i = [i for i, m in enumerate(frames) if m.arbitration_id == p.arb_id(node, p.SET_INPUT_VEL)][-1]
        st_i = [i for i, m in enumerate(frames) if m.arbitration_id == p.arb_id(node, p.SET_AXIS_STATE)][-1]
        assert p.FLOAT2_FMT.unpack_from(frames[vel_i].data, 0)[0] == 0.0
        assert st_i > vel_i and p.U32_FMT.unpack_from(frames[st_i].data, 0)[0] == p.AXIS_IDLE


@pytest.mark.parametrize("drive", sorted(FILES))
def test_an_ideal_drive_passes_with_no_limit_seen_and_nothing_to_declare(tmp_path, drive):
    """A file without max_wheel_accel / motor_lag turns the SIL's ideal wheels: every step is covered within
    one sample, which is a bound (no limit up to |step| / dt), not a hardware fault."""
    rf = _undeclared(tmp_path, drive)
    checks, est = _bench(rf, None)
    row = checks["wheel_response"]
    assert row.verdict == PASS, row
    assert est["episodes"] > 0 and est["max_wheel_accel"] != est["max_wheel_accel"]
    assert est["max_wheel_accel_min"] > 0 and "no acceleration limit or lag seen up to" in row.hint
    lines = step_response.robot_file_lines(est)
    assert not any(x.startswith(("max_wheel_accel =", "motor_lag =")) for x in lines)


def test_the_bringup_of_the_generated_example_passes_in_the_sil(tmp_path, capsys):
    from ddr_pursuit.runtime.cli import main
    (tmp_path / "t.toml").write_text(_example("odrive", capsys))
    rc = _rc(main, ["bringup", "--config", str(tmp_path / "t.toml"), "--sil"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "no step gave a usable response" not in out


def _example(drive: str, capsys) -> str:
    from ddr_pursuit.runtime.cli import main
    assert _rc(main, ["config", "example", "--drive", drive]) == 0
    return capsys.readouterr().out


def _rc(main, argv) -> int:
    try:
        return main(argv) or 0
    except SystemExit as e:
        return int(e.code or 0)
