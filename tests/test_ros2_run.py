"""``ddr-pursuit run --transport ros2`` as its own process against ROS 2 topics on loopback DDS.

Two processes (this test and the controller) on Cyclone DDS, unicast on
127.0.0.1, no multicast (``ros2_rig``): the test publishes the target
(``geometry_msgs/PointStamped``) and the odometry, and watches ``cmd_vel``
and ``/diagnostics``; then the SIL runs from the CLI and the options and
configurations that are refused (the path without the extra: ``test_ros2_extra.py``).
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from needs import need

need("cyclonedds")

from ddr_pursuit.bridge.ros2 import types as T  # noqa: E402
from ddr_pursuit.bridge.ros2.node import Ros2Node  # noqa: E402
from ros2_rig import ros2_env  # noqa: E402,F401

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = [sys.executable, "-m", "ddr_pursuit.runtime.cli", "run"]


def _run(env, *args, **kw):
    return subprocess.run(CLI + list(args), env=env, cwd=ROOT, capture_output=True, text=True, **kw)


class RosSide:
    """This test as the ROS 2 side: a static robot at (0, 0, 0) in ``odom``, a target, cmd_vel observed."""

    def __init__(self, domain: int) -> None:
        self.node = Ros2Node(domain)
        self.odom = self.node.writer("/odom", T.Odometry)
        self.target = self.node.writer("/target", T.PointStamped, "sensor_data")
        self.cmd = self.node.reader("/cmd_vel", T.Twist)
        self.diag = self.node.reader("/diagnostics", T.DiagnosticArray)
        self.twists: list[tuple[float, float, float]] = []  # (receive time [s], linear.x, angular.z)
        self.statuses: list = []
        self.publish_target = True

    def spin(self, seconds: float, until=None) -> bool:
        """Publish odometry (+ target) at 20 Hz, stamped with the system clock, and collect what comes back."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            sec, nsec = divmod(time.time_ns(), 1_000_000_000)
            h = T.Header(T.Time(sec, nsec), "odom")
            self.odom.write(T.Odometry(h, "base_link"))
            if self.publish_target:
                self.target.write(T.PointStamped(h, T.Point(-3.0, 2.0, 0.0)))
            now = time.monotonic()
            self.twists += [(now, m.linear.x, m.angular.z) for m in self.cmd.take(64) if _valid(m)]
            self.statuses += [m for m in self.diag.take(8) if _valid(m)]
            if until is not None and until():
                return True
            time.sleep(0.05)
        return until is None

    def moving(self) -> bool:
        return any(v != 0.0 or w != 0.0 for _, v, w in self.twists)


def _valid(m) -> bool:
    return getattr(m, "sample_info", None) is not None and m.sample_info.valid_data


def _controller(env, domain: int, *extra) -> subprocess.Popen:
    return subprocess.Popen(CLI + ["--transport", "ros2", "--ros2-domain", str(domain), "--scenario",
                                   "capture-default", "--seconds", "120", "--json", *extra],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _terminate(proc, side: RosSide) -> dict:
    proc.send_signal(signal.SIGTERM)
    side.spin(10.0, until=lambda: proc.poll() is not None)
    out, err = proc.communicate(timeout=10)
    side.spin(0.3)
    assert proc.returncode == 143, err
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.timeout(90)
def test_targets_in_cmd_vel_out_and_a_zero_twist_on_sigterm(ros2_env):
    side = RosSide(ros2_env.domain)
    proc = _controller(ros2_env.env, ros2_env.domain)
    try:
        assert side.spin(40.0, until=lambda: side.moving() and side.statuses), proc.stderr.read() if proc.poll() else ""
        side.spin(1.2)                                   # the controller's own ~1 Hz status
        s = _terminate(proc, side)
    finally:
        if proc.poll() is None:
            proc.kill()
        side.node.close()
    _, v, w = side.twists[-1]
    assert (v, w) == (0.0, 0.0)                          # the stop is the last Twist on the wire
    moving = [(v, w) for _, v, w in side.twists if (v, w) != (0.0, 0.0)]
    assert moving and all(abs(v) <= 1.0 and abs(w) <= 4.0 for v, w in moving)  # capture-default: vp 1, b 0.25
    kv = {k.key: k.value for k in side.statuses[-1].status[0].values}
    assert kv["mode"] == "capture" and kv["reason"] in ("ok", "stale") and float(kv["distance"]) > 3.0
    assert kv["target_refused"] and kv["odometry_refused"]  # refusals by reason ("none": none yet)
    assert s["end"] == "signal SIGTERM" and s["transport"] == "ros2"
    assert s["inputs"]["target_accepted"] > 0 and s["inputs"]["target_jumps"] == 0
    assert isinstance(s["inputs"]["rejected"], dict) and isinstance(s["inputs"]["odometry_rejected"], dict)
    from ddr_pursuit.runtime.report import text
    assert "\n  refused: target " in text(s) and "; odometry " in text(s)
    assert s["outputs"]["zero_twists_out"] >= 1 and s["outputs"]["statuses_out"] >= 2


@pytest.mark.timeout(90)
def test_a_stale_target_stops_the_robot(ros2_env):
    side = RosSide(ros2_env.domain)
    proc = _controller(ros2_env.env, ros2_env.domain, "--ros2-timeout", "0.3")
    try:
        assert side.spin(40.0, until=side.moving)
        side.publish_target = False                      # the tracker loses the target; odometry goes on
        t_lost = time.monotonic()
        side.spin(2.0)
        s = _terminate(proc, side)
    finally:
        if proc.poll() is None:
            proc.kill()
        side.node.close()
    late = [(v, w) for t, v, w in side.twists if t > t_lost + 1.0]  # timeout 0.3 s + delivery under load
    assert late and all(vw == (0.0, 0.0) for vw in late)  # zero Twists while the target is stale
    assert s["outputs"]["stale_ticks"] > 0


@pytest.mark.timeout(60)
def test_no_target_within_the_connect_timeout_is_exit_1_with_zero_twists_only(ros2_env):
    side = RosSide(ros2_env.domain)
    side.publish_target = False                          # odometry only: never ready
    proc = _controller(ros2_env.env, ros2_env.domain, "--ros2-connect-timeout", "2")
    try:
        side.spin(30.0, until=lambda: proc.poll() is not None)
        out, err = proc.communicate(timeout=10)
        side.spin(0.3)
    finally:
        if proc.poll() is None:
            proc.kill()
        side.node.close()
    assert proc.returncode == 1, err
    s = json.loads(out.strip().splitlines()[-1])
    assert s["end"].startswith("not ready") and s["inputs"]["odometry_in"] > 0
    assert side.twists and all((v, w) == (0.0, 0.0) for _, v, w in side.twists)


#: one scenario per game and its run length [s]
GAMES = {"capture-default": 12.0, "fig3.8": 2.0, "fig4.2": 2.0}


@pytest.fixture(scope="module")
def reference():
    """The lockstep in-process run of the same scenarios and lengths: the outcome and final distance to expect."""
    from ddr_pursuit.sim import runner, scenarios
    return {n: runner.run(scenarios.get(n), duration=d) for n, d in GAMES.items()}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("scenario", sorted(GAMES))
def test_a_sil_run_over_ros2_from_the_cli(ros2_env, reference, scenario):
    """The target comes in over DDS as a ROS 2 topic, the commands leave as cmd_vel, for every game."""
    r = _run(ros2_env.env, "--transport", "ros2", "--sil", "--ros2-domain", str(ros2_env.domain),
             "--scenario", scenario, "--seconds", str(GAMES[scenario]), "--json", timeout=100)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["exit_status"] == 0 and s["transport"] == "ros2"
    ref = reference[scenario]
    assert s["outcome"] == ref.outcome
    # the same game from the same start: within what two wall-clock loops' latency (~2 periods) allows
    assert s["final_distance"] == pytest.approx(float(ref.col("d")[-1]), abs=0.1)
    sil = s["sil"]
    assert sil["twists_in"] > 0 and sil["last_twist"] == [0.0, 0.0]   # the robot got the stop
    assert s["inputs"]["target_jumps"] == 0 and s["inputs"]["wrong_frame"] == 0
    if scenario == "capture-default":
        assert s["capture_time"] == pytest.approx(s["predicted_time_to_capture"], rel=0.15)


@pytest.mark.timeout(120)
def test_a_robot_frame_pose_target_without_odometry_is_captured(ros2_env, reference):
    """PoseStamped in base_link (an on-board tracker), no odometry: the capture game needs nothing else."""
    r = _run(ros2_env.env, "--transport", "ros2", "--sil", "--ros2-domain", str(ros2_env.domain),
             "--ros2-odom-topic", "none", "--ros2-target-type", "pose", "--ros2-target-topic", "/tracker/target",
             "--scenario", "capture-default", "--seconds", "12", "--json", timeout=100)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["outcome"] == "captured" and s["odometry"] is None and s["inputs"]["odometry_in"] == 0
    assert s["target"].startswith("/tracker/target (pose") and s["inputs"]["target_accepted"] > 100
    assert s["capture_time"] == pytest.approx(reference["capture-default"].capture_time, rel=0.15)


@pytest.mark.timeout(120)
def test_a_sil_run_with_twist_stamped_for_jazzys_diff_drive_controller(ros2_env, reference):
    r = _run(ros2_env.env, "--transport", "ros2", "--sil", "--ros2-domain", str(ros2_env.domain),
             "--ros2-cmd-vel-type", "stamped", "--ros2-cmd-vel-topic", "/diff_drive_controller/cmd_vel",
             "--scenario", "fig3.8", "--seconds", "2", "--json", timeout=100)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["cmd_vel"] == "/diff_drive_controller/cmd_vel (TwistStamped)"
    assert s["sil"]["twists_in"] > 50 and s["sil"]["last_twist"] == [0.0, 0.0]
    assert s["outcome"] == reference["fig3.8"].outcome


def test_a_dds_configuration_cyclone_cannot_use_is_exit_2_naming_cycloneddds_uri(ros2_env, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<CycloneDDS><Domain><General><Interfaces><NetworkInterface address='203.0.113.9'/>"
                   "</Interfaces></General></Domain></CycloneDDS>")
    env = dict(ros2_env.env, CYCLONEDDS_URI=bad.as_uri())
    r = _run(env, "--transport", "ros2", "--ros2-domain", str(ros2_env.domain), timeout=50)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "ddr-pursuit run: error: no DDS participant on domain" in r.stderr and "CYCLONEDDS_URI" in r.stderr


@pytest.mark.parametrize("args, needle", [
    (["--sil", "--sim-time"], "wall clock"),
    (["--ros2-target-topic", "/a b"], "topic"),
    (["--ros2-odom-topic", "none", "--scenario", "fig4.2"], "only the capture game"),
    (["--ros2-domain", "233"], "232"),
])
def test_bad_ros2_options_are_one_line_and_exit_2(ros2_env, args, needle):
    r = _run(ros2_env.env, "--transport", "ros2", "--ros2-domain", str(ros2_env.domain), *args, timeout=50)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr

