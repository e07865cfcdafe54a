"""Service-grade run: --version, the path without matplotlib, continuous operation, the systemd unit."""
import configparser
import json
import math
import os
import sys
import time

import pytest

from ddr_pursuit.runtime.cli import main as cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_version_prints_the_distribution_version(capsys):
    from importlib.metadata import version
    assert cli(["--version"]) == 0
    assert capsys.readouterr().out == f"ddr-pursuit {version('ddr-pursuit')}\n"
    assert cli(["-V"]) == 0


# -- without matplotlib ---------------------------------------------------------------------------------------
@pytest.fixture
def no_matplotlib(monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError


def test_an_asked_for_plot_without_matplotlib_is_one_warning_and_the_summary_is_printed(no_matplotlib, tmp_path,
                                                                                   capsys):
    png = tmp_path / "run.png"
    status = cli(["run", "--transport", "plant", "--scenario", "fig6.13", "--sim-time", "--json", "--plot", str(png)])
    cap = capsys.readouterr()
    s = json.loads(cap.out)
    assert s["outcome"] == "captured" and s["exit_status"] == 0
    assert cap.err == "ddr-pursuit run: warning: plot not written: matplotlib is not installed (pip install " \
                      "'ddr-pursuit[plot]')\n"
    assert status == 0 and not png.exists()  # a skipped optional plot is no failure (issue 23, item 7)


def test_the_default_plot_without_matplotlib_is_a_hint_not_a_failure(no_matplotlib, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()  # CAN --sil writes out/run-sil.png by default when out/ exists
    status = cli(["run", "--sil", "--can", "virtual:noplot", "--sim-time", "--seconds", "1"])
    cap = capsys.readouterr()
    assert status == 0 and "over CAN" in cap.out and "matplotlib is not installed" in cap.err
    assert cap.err.count("\n") == 1 and not (tmp_path / "out" / "run-sil.png").exists()


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_without_matplotlib_the_summary_names_no_plot_that_is_not_written(extra, no_matplotlib, tmp_path,
                                                                          monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    assert cli(["run", "--sil", "--can", "virtual:noplot-path", "--sim-time", "--seconds", "0.5", *extra]) == 0
    cap = capsys.readouterr()
    assert "run-sil.png" not in cap.out and "plot" not in (json.loads(cap.out) if extra else {})
    assert cap.err.count("\n") == 1 and "matplotlib is not installed" in cap.err  # the hint instead


def test_sim_plot_without_matplotlib_is_the_hint_after_the_summary(no_matplotlib, tmp_path, capsys):
    png = tmp_path / "ddr_pursuit.sim.png"
    assert cli(["sim", "fig6.13", "--no-baselines", "--plot", str(png)]) == 0  # asked for, skipped: no failure
    cap = capsys.readouterr()
    assert "captured" in cap.out and "plot:" not in cap.out and not png.exists()
    assert cap.err == "ddr-pursuit sim: warning: plot not written: matplotlib is not installed (pip install " \
                      "'ddr-pursuit[plot]')\n"


def test_config_check_plot_without_matplotlib(no_matplotlib, tmp_path, capsys):
    status = cli(["config", "check", os.path.join(ROOT, "examples", "odrive-can.toml"), "--plot",
                  str(tmp_path / "p.png")])
    cap = capsys.readouterr()
    assert status == 0 and "valid" in cap.out and "partition picture" not in cap.out
    assert cap.err.count("\n") == 1 and "warning: plot not written: matplotlib is not installed" in cap.err


# -- continuous operation -------------------------------------------------------------------------------------
class Status:
    """The controller status fields AfterCapture reads, set by the test."""

    def __init__(self):
        self.pursuer, self.evader = (0.0, 0.0, 0.0), (5.0, 0.0)
        self.has_inputs, self.reason = True, "ok"


def _after(policy, status, rearm=1.5):
    from ddr_pursuit.runtime.continuous import AfterCapture
    return AfterCapture(lambda t, now: False, status, policy, capture_m=0.5, rearm_m=rearm)


def test_hold_station_until_the_target_is_beyond_the_rearm_distance():
    st = Status()
    a = _after("hold", st)
    assert a(0.0, 0) is True and not a.holding           # the recorder's verdict does not end the run
    st.evader = (0.4, 0.0)
    a(1.0, 1)
    assert a.holding and a.captures == 1 and a.capture_times == [1.0]
    st.evader = (1.4, 0.0)
    a(2.0, 2)
    assert a.holding                                     # still inside 1.5 m
    st.evader = (1.6, 0.0)
    a(3.0, 3)
    assert not a.holding and a.resumed == 1
    st.evader = (0.3, 0.0)
    a(4.0, 4)
    assert a.captures == 2 and a.report()["capture_times"] == [1.0, 4.0]


def test_next_target_waits_for_the_input_to_go_stale_then_fresh():
    st = Status()
    a = _after("next", st)
    st.evader = (0.4, 0.0)
    a(1.0, 1)
    assert a.holding
    st.evader = (5.0, 0.0)
    a(2.0, 2)
    assert a.holding                                     # far away but never gone: the same target
    st.reason = "stale"
    a(3.0, 3)
    assert a.holding
    st.reason = "ok"
    a(4.0, 4)
    assert not a.holding and a.resumed == 1              # a fresh target after the gap


@pytest.mark.parametrize("policy, rearm", [("stay", 1.0), ("hold", 0.5), ("hold", 0.2)])
def test_bad_continuous_settings_are_refused(policy, rearm):
    with pytest.raises(ValueError):
        _after(policy, Status(), rearm)


def test_holding_zeroes_the_command_and_passes_the_rest_through():
    from ddr_pursuit.runtime.continuous import HoldingTransport

    class Inner:
        def __init__(self):
            self.sent, self.extra = [], "x"

        def send(self, now, left, right):
            self.sent.append((left, right))

        def report(self, run_s=0.0):
            return {"transport": "fake"}

    class After:
        holding = False

        def report(self):
            return {"captures": 0}
    inner, after = Inner(), After()
    t = HoldingTransport(inner, after)
    t.send(0, 1.0, 2.0)
    after.holding = True
    t.send(1, 1.0, 2.0)
    assert inner.sent == [(1.0, 2.0), (0.0, 0.0)] and t.extra == "x"
    assert t.report() == {"transport": "fake", "continuous": {"captures": 0}}


@pytest.mark.parametrize("transport", ["plant", "can"])
def test_a_continuous_run_captures_again_after_holding(transport):
    from ddr_pursuit.runtime import CanOptions, RunOptions, run
    out = run(RunOptions(transport=transport, scenario="capture-default", seconds=12.0, lockstep=True, sil=True,
                         on_capture="hold", rearm_distance_m=1.0, can=CanOptions(bus=f"virtual:cont-{transport}")))
    s = out.summary
    c = s["continuous"]
    assert s["exit_status"] == 0 and s["end"] == "time limit" and s["ticks"] >= 1199   # not ended by the capture
    assert c["captures"] >= 2 and c["resumed"] >= 1 and c["held_ticks"] > 0
    assert c["capture_times"][0] == pytest.approx(s["capture_time"], abs=0.02)
    assert s["outcome"] == "captured"  # the record: the first chase


def test_on_capture_is_refused_for_a_game_without_capture(capsys):
    assert cli(["run", "--transport", "plant", "--scenario", "fig3.8", "--on-capture", "hold"]) == 2
    assert "only the capture game" in capsys.readouterr().err


# -- the unit file --------------------------------------------------------------------------------------------
def test_the_systemd_unit_runs_the_installed_script_and_stops_cleanly():
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str
    unit.read(os.path.join(ROOT, "examples", "ddr-pursuit.service"))
    svc = unit["Service"]
    exec_start = svc["ExecStart"].split()
    assert exec_start[0].endswith("/bin/ddr-pursuit") and "tools/ddr-pursuit" not in svc["ExecStart"]
    assert exec_start[1:3] == ["run", "--config"]
    # the exit status of SIGTERM (session: 128 + 15) is a clean stop, not a failure
    from ddr_pursuit.controller.session import exit_status
    assert str(exit_status(15)) in svc["SuccessExitStatus"].split() and svc["KillSignal"] == "SIGTERM"
    assert svc["Restart"] == "always" and unit["Install"]["WantedBy"] == "multi-user.target"
    assert "pip" not in svc.get("ExecStartPre", "")  # nothing is installed at boot
    assert math.isfinite(float(svc["TimeoutStopSec"]))


def _unit_lines(section: str) -> dict[str, list[str]]:
    """``key -> [value, ...]`` of one section of the unit (systemd allows a key several times)."""
    out, current = {}, None
    for line in open(os.path.join(ROOT, "examples", "ddr-pursuit.service")):
        line = line.strip()
        if line.startswith("["):
            current = line
        elif current == f"[{section}]" and "=" in line and not line.startswith("#"):
            k, v = line.split("=", 1)
            out.setdefault(k, []).append(v)
    return out


def test_the_unit_does_not_restart_on_bad_input_and_follows_the_can_device():
    """Issue 23, item 10: a bad robot file (exit 2) restarted forever; After= the CAN device had no BindsTo=."""
    from ddr_pursuit.runtime.robotfile import RobotFileError  # what exit 2 means for the robot file
    assert issubclass(RobotFileError, ValueError)  # ValueError -> one line, exit 2 (runtime.cli)
    svc, unit = _unit_lines("Service"), _unit_lines("Unit")
    assert svc["RestartPreventExitStatus"] == ["2"]
    device = "sys-subsystem-net-devices-can0.device"
    assert unit["BindsTo"] == [device] and device in " ".join(unit["After"]).split()
    assert svc["KillMode"] == ["mixed"]  # SIGTERM to the main process, which reaps its own children
    assert "network.target" not in " ".join(unit.get("Wants", []))  # a passive unit, not for services to pull


def test_a_bad_robot_file_exits_2_the_status_the_unit_does_not_restart_on(tmp_path):
    import subprocess
    bad = tmp_path / "robot.toml"
    bad.write_text("[robot]\nwheel_radus = 0.1\n")
    p = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--config", str(bad)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "did you mean 'wheel_radius'" in p.stderr
    assert str(p.returncode) in _unit_lines("Service")["RestartPreventExitStatus"]


def test_systemctl_stop_while_holding_station_puts_the_stop_on_the_wire(run_rig):
    """SIGTERM after a capture, in continuous operation: both drives get zero and idle, exit 143."""
    import signal

    from test_run_termination import _Frames, _mark_then, _stop_frames
    listener = _Frames("svc-hold")
    try:
        # capture-default is caught at 6.6 s: the signal comes during the hold that follows
        s, _ = run_rig("can", bus="virtual:svc-hold", scenario="capture-default", seconds=20.0, on_capture="hold",
                       at_tick=(700, _mark_then(listener, lambda tr, ss: os.kill(os.getpid(), signal.SIGTERM))))
        time.sleep(0.1)  # the last frames reach the listener's thread
    finally:
        listener.close()
    assert s["exit_status"] == 143 and s["end"] == "signal SIGTERM"
    assert s["continuous"]["captures"] >= 1 and s["continuous"]["holding_at_end"]
    zero, idle = _stop_frames(listener.after_mark())
    assert all(zero.values()) and all(idle.values()), (zero, idle)


def test_systemd_analyze_accepts_the_unit():
    """systemd's own parser (where installed): no complaint but the install path missing on this machine."""
    import shutil
    import subprocess
    tool = shutil.which("systemd-analyze")
    if tool is None:
        if os.environ.get("CI") == "true":  # never skipped silently under CI
            pytest.fail("systemd-analyze not installed on the CI machine (apt-get install systemd)")
        pytest.skip("systemd-analyze not installed")
    p = subprocess.run([tool, "verify", os.path.join(ROOT, "examples", "ddr-pursuit.service")],
                       capture_output=True, text=True, timeout=60)
    complaints = [ln for ln in (p.stdout + p.stderr).splitlines()
                  if ln.strip() and "/opt/ddr-pursuit/venv/bin/ddr-pursuit" not in ln]
    assert complaints == []


# -- signals twice: every path exits 128 + N with the stop on the wire -------------------------------------------
#: a CAN SIL run in a process of its own, with a listener on its virtual bus; the frames seen, with the wall
#: time they were sent, go to a JSON file after the run (virtual buses live in one process)
_CHILD = """
import json, sys, time
import can
from ddr_pursuit.runtime.cli import main
channel, out = sys.argv[1], sys.argv[2]
bus = can.Bus(interface="virtual", channel=channel)
frames = []
notifier = can.Notifier(bus, [lambda m: frames.append((m.timestamp, m.arbitration_id, m.data.hex()))])
sys.argv = ["ddr-pursuit", "run", "--sil", "--can", "virtual:" + channel, "--no-plot", "--seconds", "60",
            "--scenario", "fig3.8", "--log-level", "info"]
status = main()  # the console script's own call: argv from sys.argv
time.sleep(0.2)  # the last frames reach the listener's thread
notifier.stop()
json.dump(frames, open(out, "w"))
sys.exit(status)
"""


def _stop_after(frames, t0, nodes=(0, 1)):
    """(zero velocity seen per node, IDLE requested per node) among the ODrive frames sent after ``t0``."""
    import struct

    from ddr_pursuit.bridge.can import odrive_protocol as p
    zero, idle = {n: False for n in nodes}, {n: False for n in nodes}
    for t, arb, data in frames:
        node, cmd, raw = arb >> 5, arb & 0x1F, bytes.fromhex(data)
        if t < t0 or node not in nodes:
            continue
        zero[node] |= cmd == p.SET_INPUT_VEL and struct.unpack_from("<f", raw, 0)[0] == 0.0
        idle[node] |= cmd == p.SET_AXIS_STATE and struct.unpack_from("<I", raw)[0] == p.AXIS_IDLE
    return zero, idle


@pytest.mark.parametrize("second, gap_s", [("SIGTERM", 0.0), ("SIGTERM", 0.003), ("SIGTERM", 0.03),
                                           ("SIGTERM", 0.3), ("SIGHUP", 0.03), ("SIGINT", 0.03)])
def test_a_second_signal_still_exits_143_with_the_stop_on_the_wire(second, gap_s, tmp_path):
    """Issue 23, item 10: SIGTERM twice ended the process by the default action (-15), the second one
    arriving after the session had restored it (while the summary was written)."""
    import signal
    import subprocess
    out = tmp_path / "frames.json"
    child = subprocess.Popen([sys.executable, "-c", _CHILD, f"dbl-{second}-{gap_s}", str(out)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in child.stderr:  # the session runs: its first status line
            if "status t=" in line:
                break
        t0 = time.time()
        child.send_signal(signal.SIGTERM)
        time.sleep(gap_s)
        child.send_signal(getattr(signal, second))
        stdout, stderr = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 143, stderr
    assert "interrupted" in stdout and "[signal SIGTERM]" in stdout  # the summary of the first signal
    assert "Traceback" not in stderr
    zero, idle = _stop_after(json.load(open(out)), t0)
    assert all(zero.values()) and all(idle.values()), (zero, idle)
