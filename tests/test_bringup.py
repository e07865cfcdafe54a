"""``ddr-pursuit bringup`` against the emulated drives: every injected fault fails exactly its check,
the all-pass case, the stop on the wire on a signal or an exception, bad input exits 2 with one line."""
import json
import signal

import can
import pytest

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.controller.session import Terminated
from ddr_pursuit.runtime.bringup.can_rig import FAULTS, physical_wheels
from ddr_pursuit.runtime.bringup.can_steps import CHECK_NAMES, Settings
from ddr_pursuit.runtime.bringup.checks import FAIL, PASS, SKIP, exit_status
from ddr_pursuit.runtime.bringup.observers import OperatorObserver
from ddr_pursuit.runtime.bringup.session import run_bringup
from ddr_pursuit.runtime.cli import main
from ddr_pursuit.runtime.options import WheelMap
from ddr_pursuit.runtime.robotfile import load

FILES = {"odrive": "examples/odrive-can.toml", "cia402": "examples/cia402-base.toml"}
#: the one check (per wheel) each fault must fail, and the robot-file key or setup its hint names
EXPECTED = {
    "none": (set(), None),
    "wrong-sign-left": ({"left.direction"}, "robot.direction_left"),
    "wrong-sign-right": ({"right.direction"}, "robot.direction_right"),
    "watchdog-off": ({"drive_side_stop"}, None),
    # the encoders read through the wrong gear: the identified accel bound is twice the file's too
    "gear-x2": ({"left.gear", "right.gear", "wheel_response"}, "robot.gear_ratio"),
}
WATCHDOG_HINT = {"odrive": "enable_watchdog = True", "cia402": "0x1016"}


@pytest.fixture(scope="module")
def results():
    out = {}
    for drive, path in FILES.items():
        rf = load(path)
        for fault in FAULTS:
            out[drive, fault] = run_bringup(rf, sil=True, fault=fault)
    return out


@pytest.mark.parametrize("drive", sorted(FILES))
@pytest.mark.parametrize("fault", FAULTS)
def test_each_sil_fault_fails_exactly_its_check_with_a_hint(results, drive, fault):
    checks = results[drive, fault]["checks"]
    assert [ch.name for ch in checks] == list(CHECK_NAMES)
    failed = {ch.name for ch in checks if ch.verdict == FAIL}
    want, key = EXPECTED[fault]
    assert failed == want, [ch for ch in checks if ch.verdict != PASS]
    assert all(ch.verdict == PASS for ch in checks if ch.name not in want)  # nothing skipped in the SIL either
    for ch in checks:
        if ch.name in want:
            assert ch.hint
            assert (key or WATCHDOG_HINT[drive]) in ch.hint
    assert exit_status(checks) == (1 if want else 0)


def test_wrong_sign_hint_gives_the_value_to_write(results):
    ch = {x.name: x for x in results["odrive", "wrong-sign-right"]["checks"]}["right.direction"]
    assert "robot.direction_right = 1" in ch.hint and ch.measured.startswith("backward")  # the file says -1


def test_gear_hint_names_the_measured_ratio(results):
    ch = {x.name: x for x in results["cia402", "gear-x2"]["checks"]}["left.gear"]
    assert "robot.gear_ratio = 40" in ch.hint and ch.measured.startswith("0.500")


def test_latency_is_measured_in_simulated_ticks_and_bounded(results):
    # cia402-base.toml: motor_lag 0.05 s, max_wheel_accel 8 rad/s^2; a step of 0.785 rad/s -> about 0.11 s
    for drive in FILES:
        for name in ("left.latency", "right.latency"):
            ch = {x.name: x for x in results[drive, "none"]["checks"]}[name]
            ms = float(ch.measured.split()[0])
            assert 0 < ms <= float(ch.expected.split()[1])


def test_physical_wheels_changes_only_what_the_fault_says():
    w = WheelMap(4.0, 1, -1)
    assert physical_wheels(w, "none") == w
    assert physical_wheels(w, "wrong-sign-left") == WheelMap(4.0, -1, -1)
    assert physical_wheels(w, "wrong-sign-right") == WheelMap(4.0, 1, 1)
    assert physical_wheels(w, "gear-x2") == WheelMap(8.0, 1, -1)
    with pytest.raises(ValueError):
        physical_wheels(w, "bogus")


class _Snoop:
    """Opens a listener on the rig's virtual channel at the first tick, raises at ``at_s`` of bench time."""

    def __init__(self, at_s, raise_it):
        self.at_s, self.raise_it, self.bus, self.fired = at_s, raise_it, None, None

    def __call__(self, rig):
        if self.bus is None:
            self.bus = can.Bus(interface="virtual", channel=rig.bus_spec.split(":", 1)[1])
        if self.fired is None and rig.t >= self.at_s:
            self.fired = (rig.t, rig.drive.armed)
            self.raise_it()

    def frames(self):
        out = []
        while (m := self.bus.recv(0.0)) is not None:
            out.append(m)
        self.bus.shutdown()
        return out


def _last(frames, arb):
    hits = [i for i, m in enumerate(frames) if m.arbitration_id == arb]
    return hits[-1] if hits else None


@pytest.mark.parametrize("how", ["sigterm", "exception"])
def test_odrive_sigterm_or_exception_mid_spin_leaves_a_stop_on_the_wire(how):
    raise_it = (lambda: signal.raise_signal(signal.SIGTERM)) if how == "sigterm" else \
        (lambda: (_ for _ in ()).throw(RuntimeError("bench bug")))
    snoop = _Snoop(1.5, raise_it)  # arming ends at 0.7 s: the left wheel is ramping up
    with pytest.raises(Terminated if how == "sigterm" else RuntimeError):
        run_bringup(load(FILES["odrive"]), sil=True, on_tick=snoop)
    assert snoop.fired[1]  # it came while the drives were armed and the wheel turning
    frames = snoop.frames()
    for node in (0, 1):
        i_vel = _last(frames, p.arb_id(node, p.SET_INPUT_VEL))
        i_state = _last(frames, p.arb_id(node, p.SET_AXIS_STATE))
        vel, _ = p.FLOAT2_FMT.unpack_from(frames[i_vel].data, 0)
        assert vel == 0.0
        assert i_state > i_vel and p.U32_FMT.unpack_from(frames[i_state].data, 0)[0] == p.AXIS_IDLE
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is given back


def test_cia402_sigterm_mid_spin_leaves_shutdown_and_zero_on_the_wire():
    snoop = _Snoop(1.0, lambda: signal.raise_signal(signal.SIGTERM))
    with pytest.raises(Terminated):
        run_bringup(load(FILES["cia402"]), sil=True, on_tick=snoop)
    assert snoop.fired[1]
    frames = snoop.frames()
    for node in (1, 2):
        cw, target = c.RPDO1.unpack_from(frames[_last(frames, 0x200 + node)].data, 0)
        assert (cw, target) == (c.CW_SHUTDOWN, 0)


def test_operator_answers_drive_the_wheel_side_checks():
    # asked after the stop: the left wheel went backward, the right one 0.78 turns where 0.39 were expected
    answers = iter(["", "b", "0.39", "f", "0.78"])
    prompts, rigs = [], []

    def ask(prompt):  # a person may take minutes: never while the drives are armed (they must be fed)
        prompts.append((prompt, rigs[-1].drive.armed if rigs else False))
        return next(answers)
    res = run_bringup(load(FILES["cia402"]), sil=True, observer=OperatorObserver(ask=ask), on_tick=rigs.append)
    assert "left wheel will turn about 0.39 turns" in prompts[0][0] and len(prompts) == 5
    assert not any(armed for _, armed in prompts)
    v = {ch.name: ch.verdict for ch in res["checks"]}
    assert v["left.direction"] == FAIL and v["left.gear"] == PASS
    assert v["right.direction"] == PASS and v["right.gear"] == FAIL


def test_operator_saw_no_motion_fails_direction_and_skips_gear():
    answers = iter(["", "n", "f", "0.78"])
    res = run_bringup(load(FILES["odrive"]), sil=True, observer=OperatorObserver(ask=lambda prompt: next(answers)))
    v = {ch.name: ch for ch in res["checks"]}
    assert v["left.direction"].verdict == FAIL and "coupled" in v["left.direction"].hint
    assert v["left.gear"].verdict == SKIP
    assert v["right.direction"].verdict == v["right.gear"].verdict == PASS


def test_operator_skip_answer_skips():
    answers = iter(["", "s", "?"])
    res = run_bringup(load(FILES["odrive"]), sil=True, observer=OperatorObserver(ask=lambda prompt: next(answers)),
                      settings=Settings(hold_s=0.3))
    v = {ch.name: ch.verdict for ch in res["checks"]}
    assert {v[f"{w}.{k}"] for w in ("left", "right") for k in ("direction", "gear")} == {SKIP}
    assert exit_status(res["checks"]) == 0


# -- the command -------------------------------------------------------------------------------------------------------
def test_cli_json_all_pass_and_fault(capsys):
    assert main(["bringup", "--config", FILES["odrive"], "--sil", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == 0 and out["sil"] and {ch["verdict"] for ch in out["checks"]} == {PASS}
    assert main(["bringup", "--config", FILES["odrive"], "--sil", "--sil-fault", "watchdog-off", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert [ch["name"] for ch in out["checks"] if ch["verdict"] == FAIL] == ["drive_side_stop"]


def test_cli_table_names_every_check(capsys):
    assert main(["bringup", "--config", FILES["cia402"], "--sil", "--sil-fault", "wrong-sign-left"]) == 1
    out = capsys.readouterr().out
    assert all(name in out for name in CHECK_NAMES)
    assert "-> the motor is mounted the other way: set robot.direction_left = -1" in out
    assert "\n17 passed, 1 failed, 0 skipped\n" in out  # feedback.interval, wheel_response; then the lines to paste


@pytest.mark.parametrize("argv, needle", [
    (["--config", "no/such/robot.toml", "--sil"], "No such file"),
    (["--config", "BADTOML", "--sil"], "robot.wheel_radus: unknown key"),
    (["--config", FILES["odrive"], "--sil-fault", "gear-x2"], "needs --sil"),
    (["--config", "examples/ros2-base.toml", "--sil"], "CAN drives and MAVLink"),
    (["--config", FILES["odrive"], "--sil", "--sil-fault", "bogus"], "invalid choice"),
    (["--config", FILES["odrive"], "--sil", "--speed-fraction", "0.9"], "outside"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nwheel_radus = 0.1\n")
    argv = [str(bad) if a == "BADTOML" else a for a in argv]
    assert main(["bringup", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


# -- drives that are not there or not right ------------------------------------------------------------------------
class _FakeClock:
    """Wall-clock stand-in: ``sleep`` advances it (the real-drive path runs instantly)."""

    def __init__(self):
        self.ns = 1_000_000_000

    def __call__(self):
        return self.ns

    def sleep(self, s):
        self.ns += int(s * 1e9)


def test_real_path_with_nothing_on_the_bus_fails_errors_and_skips_the_rest(tmp_path):
    from ddr_pursuit.runtime.bringup.can_rig import CanRig
    from ddr_pursuit.runtime.bringup.can_steps import run_can
    robot = tmp_path / "r.toml"
    robot.write_text(open(FILES["odrive"]).read().replace('"socketcan:can0"', '"virtual:bringup-empty-test"'))
    clock = _FakeClock()
    rig = CanRig(load(str(robot)), sil=False, clock=clock, sleep=clock.sleep)
    try:
        checks = run_can(rig)
    finally:
        rig.close()
    v = {ch.name: ch for ch in checks}
    assert v["errors"].verdict == FAIL and "no heartbeat from node 0, 1" in v["errors"].measured
    assert "can.node_left" in v["errors"].hint
    assert v["arming"].verdict == FAIL
    assert [ch.name for ch in checks] == list(CHECK_NAMES)
    assert {ch.verdict for ch in checks[4:]} == {SKIP}
    assert clock.ns > 1_000_000_000 + 3 * 10**9  # it waited its arming timeout on the (fake) wall clock


def test_an_axis_error_before_arming_fails_errors_only_and_arming_clears_it():
    def hook(rig):
        if rig.t < 0.015:
            rig.transport.bench.emulators.axes[1].inject_error(0x40)
    res = run_bringup(load(FILES["odrive"]), sil=True, on_tick=hook)
    failed = [ch for ch in res["checks"] if ch.verdict != PASS]
    assert [ch.name for ch in failed] == ["errors"] and "node 1 axis error 0x00000040" in failed[0].measured


def test_firmware_0_5_on_the_0_6_profile_fails_identity_and_stops_there():
    def hook(rig):
        for ax in rig.transport.bench.emulators.axes:
            ax.firmware, ax.legacy = (0, 5, 6), True
    res = run_bringup(load(FILES["odrive"]), sil=True, on_tick=hook)
    v = {ch.name: ch for ch in res["checks"]}
    assert v["identity"].verdict == FAIL and "odrive05" in v["identity"].hint
    assert v["arming"].verdict == SKIP and v["left.tracking"].verdict == SKIP


def test_real_drive_path_on_the_wall_clock_against_emulators_in_their_own_thread():
    # the path of a real robot (sil=False: wall-clock ticks, nobody watching the wheels), with the ODrive
    # emulators stepping in a thread on the file's bus as real drives would; verdicts only, no timing asserted
    import uuid

    from ddr_pursuit.bridge.can.bus import open_bus
    from ddr_pursuit.runtime.robotfile import loads
    from ddr_pursuit.sim.drives import emulator_class
    from ddr_pursuit.sim.drives.bench import DriveBench
    from ddr_pursuit.sim.drives.gearing import MotorSidePlant
    from ddr_pursuit.sim.plant import DDRPlant, PlantConfig
    ch = f"virtual:bringup-wall-{uuid.uuid4().hex[:6]}"
    rf = loads(open(FILES["odrive"]).read().replace('"socketcan:can0"', f'"{ch}"'), "wall.toml")
    dbus = open_bus(ch, emulator_class("odrive").filters((0, 1)))
    em = emulator_class("odrive")(dbus, (0, 1), watchdog_timeout_s=0.2)
    r = rf["robot.wheel_radius"]
    plant = MotorSidePlant(DDRPlant(PlantConfig(b=rf.b, r=r, wheel_rate_max=rf.vp / r)), rf.wheel_map)
    bench = DriveBench(em, plant)
    bench.start(period_s=0.002)
    try:
        res = run_bringup(rf, sil=False, settings=Settings(hold_s=0.4))
    finally:
        bench.close()
        dbus.shutdown()
    v = {ch.name: ch.verdict for ch in res["checks"]}
    assert {v[f"{w}.{k}"] for w in ("left", "right") for k in ("direction", "gear")} == {SKIP}
    assert v["identity"] == v["arming"] == v["drive_side_stop"] == v["stop"] == PASS
    assert not res["sil"] and res["bus"] == ch


def test_a_drive_fault_in_the_middle_of_a_spin_fails_and_stops():
    def hook(rig):
        if 1.5 <= rig.t < 1.505:  # the left wheel is turning
            rig.transport.bench.emulators.axes[0].inject_error(0x200)
    res = run_bringup(load(FILES["odrive"]), sil=True, on_tick=hook)
    failed = [ch for ch in res["checks"] if ch.verdict == FAIL]
    assert "left.halt" in [ch.name for ch in failed] and "0x00000200" in failed[-1].measured
    assert exit_status(res["checks"]) == 1
    assert {ch.verdict for ch in res["checks"] if ch.name.startswith("right.")} == {SKIP}
    v = {ch.name: ch.verdict for ch in res["checks"]}
    assert v["left.latency"] == SKIP  # no step from a speed never reached
    assert v["stop"] == PASS          # the stop is still checked after a halt
