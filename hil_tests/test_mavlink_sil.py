"""SIL over UDP loopback: the bridge against the simulated autopilot (sim.autopilot).

Most tests start the autopilot as a separate process exactly as
``ddr-pursuit run --mavlink udpin:127.0.0.1:PORT --sil`` does; the injection test
runs it in a thread of this process to reach its socket. Ports are picked free
(port 0 or a just-released ephemeral port) so parallel runs do not collide.
Outcome checks run ``--lockstep`` (simulated time, so a loaded machine cannot
turn a tracked run into a lost one); the wall-clock tests check what wall time
is for: that the loop keeps going under a flood and that capture still happens.
"""
import json
import math
import os
import random
import socket
import sys
import threading
import time

import pytest

from ddr_pursuit.bridge.mavlink.bridge import MavlinkBridge
from ddr_pursuit.bridge.mavlink.dialect import mavlink, mavutil, new_parser
from ddr_pursuit.bridge.mavlink.link import MavlinkLink
from ddr_pursuit.runtime.games import build_controller, games_for, spec
from ddr_pursuit.runtime.mavlink import connect_wait
from ddr_pursuit.sim.scenarios import get

pytestmark = pytest.mark.timeout(120)


def run_json(capsys, *argv):
    from ddr_pursuit.runtime.cli import main  # the real `ddr-pursuit run`

    rc = main(["run", "--sil", "--json", "--no-plot", *argv])
    out = capsys.readouterr().out.strip().splitlines()[-1]
    return rc, json.loads(out)


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_capture_scenario_end_to_end(capsys):
    rc, s = run_json(capsys, "--mavlink", "udpin:127.0.0.1:0", "--scenario", "fig6.13", "--seconds", "8",
                     "--lockstep")
    assert rc == 0 and s["transport"] == "mavlink" and s["clock"] == "lockstep"
    assert s["lockstep_timeouts"] == 0
    assert s["outcome"] == "captured"
    assert s["capture_time"] == pytest.approx(s["predicted_time_to_capture"], abs=0.3)  # thesis: 3.71 s
    sil = s["sil"]
    assert sil["outcome"] == "captured"                   # ground truth in the autopilot process
    ap = sil["autopilot"]
    assert ap["setpoints_accepted"] > 100 and ap["command_timeouts"] == 0
    assert list(ap["setpoint_sources"]) == ["1/191"]      # only our onboard component drove it
    assert s["link"]["bad_data"] == 0 and s["halts"] == 0
    assert [r["region"] for r in s["regions"]][:2] == ["II", "I"]


def test_capture_on_wall_clock(capsys):
    rc, s = run_json(capsys, "--mavlink", "udpin:127.0.0.1:0", "--scenario", "fig6.13", "--seconds", "8")
    assert rc == 0 and s["clock"] == "wall"
    assert s["outcome"] == "captured"
    # Ground truth. The bridge judges the capture from positions a period old and quantized (the evader's
    # GLOBAL_POSITION_INT: 1e-7 deg, 1.1 cm), the autopilot on its exact world; on the wall clock under load the
    # stop can leave the true distance a hair outside l (1 m here): within one period of closing (1 cm at
    # 100 Hz) plus the quantization.
    sil = s["sil"]
    assert sil["outcome"] == "captured" or sil["min_distance"] <= 1.0 + 0.01 + 0.011, sil
    assert sil["autopilot"]["command_timeouts"] == 0


def test_tracking_scenario_end_to_end(capsys):
    rc, s = run_json(capsys, "--mavlink", "udpin:127.0.0.1:0", "--scenario", "fig3.8", "--seconds", "4",
                     "--lockstep")
    assert rc == 0 and s["steps"] >= 400          # the whole 4 s, not stopped as "lost"
    assert s["outcome"] == "tracked" and s["sil"]["outcome"] == "tracked"
    L = get("fig3.8").params.L
    assert abs(s["sil"]["max_distance"] - L) <= 0.05 * L and abs(s["sil"]["min_distance"] - L) <= 0.05 * L
    assert s["link"]["msgs_in"] > 0 and s["link"]["setpoints_out"] >= s["ticks"]


def test_signed_link_end_to_end(capsys, tmp_path):
    key = tmp_path / "mav.key"
    key.write_bytes(os.urandom(32))
    os.chmod(key, 0o600)
    rc, s = run_json(capsys, "--mavlink", "udpin:127.0.0.1:0", "--scenario", "fig3.8", "--seconds", "2",
                     "--signing-key-file", str(key), "--require-signed-inputs", "--lockstep")
    assert rc == 0 and s["link"]["signed"] is True
    assert s["outcome"] == "tracked"
    assert s["sil"]["autopilot"]["rejected_unsigned"] == 0          # every one of ours was signed
    assert s["sil"]["autopilot"]["setpoints_accepted"] > 50
    assert s["link"]["unsigned_inputs_ignored"] == 0                 # and every one of its was too


def test_garbage_injection_neither_crashes_nor_stalls_the_loop(capsys):
    port = free_udp_port()
    stop = threading.Event()
    sent = [0]

    def flood():
        rng = random.Random(1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        enc = new_parser(1, 1)
        while not stop.is_set():
            junk = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 120)))
            bad = bytearray(mavlink.MAVLink_local_position_ned_message(1, 99.0, 99.0, 0, 0, 0, 0).pack(enc))
            bad[-1] ^= 0x5A                                           # a CRC error
            for d in (junk, bytes(bad), b"\xfd" + junk[:5]):
                sock.sendto(d, ("127.0.0.1", port))
                sent[0] += 1
            time.sleep(0.005)
        sock.close()

    t = threading.Thread(target=flood, daemon=True)
    t.start()
    try:
        rc, s = run_json(capsys, "--mavlink", f"udpin:127.0.0.1:{port}", "--scenario", "fig3.8", "--seconds", "3")
    finally:
        stop.set()
        t.join(5)
    assert rc == 0 and sent[0] > 100
    assert s["link"]["bad_data"] > 50 and s["link"]["crc_errors"] > 10
    assert s["steps"] > 0 and s["link"]["setpoints_out"] >= s["ticks"]  # one setpoint per tick, to the end
    assert s["sil"]["autopilot"]["command_timeouts"] == 0             # setpoints never paused 3 s
    assert s["controller"]["faults"] == 0


def test_signed_autopilot_rejects_injected_unsigned_and_forged_setpoints():
    from ddr_pursuit.sim.autopilot import SimAutopilot

    key = os.urandom(32)
    sc = get("fig3.8")
    link = MavlinkLink("udpin:127.0.0.1:0", source_system=1, key=key)
    sim = SimAutopilot(f"udpout:127.0.0.1:{link.local_port}", sc, key=key)
    th = threading.Thread(target=sim.run, args=(4.0,), daemon=True)
    rogue = mavutil.mavlink_connection("udpout:127.0.0.1:9", source_system=1, source_component=190)
    forger = new_parser(1, 190)
    forger.signing.secret_key, forger.signing.sign_outgoing = bytes(32), True  # the wrong key
    forger.signing.timestamp = sim.mav.signing.timestamp + 10
    try:
        controller, m_value = build_controller(sc), spec(sc.game).m_value(sc, games_for(sc))
        bridge = MavlinkBridge(link, controller, sc.params.robot, m_value=m_value, boot_ns=time.monotonic_ns())
        th.start()
        assert connect_wait(bridge, 20.0)
        sim_port = sim.conn.port.getsockname()[1]
        rogue.destination_addr = ("127.0.0.1", sim_port)
        controller.activate()
        injected = 0
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            bridge.tick(time.monotonic_ns())
            rogue.mav.set_position_target_local_ned_send(0, 1, 1, 8, 0x05E7, 0, 0, 0, 0.9, 0, 0, 0, 0, 0, 0, 0.5)
            forged = mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 8, 0x05E7, 0, 0, 0, -0.9, 0, 0, 0, 0, 0, 0, -0.5).pack(forger)
            rogue.write(forged)
            injected += 2
            time.sleep(0.01)
        bridge.stop(time.monotonic_ns())
        time.sleep(0.2)
    finally:
        th.join(10)
        rogue.close()
        link.close()
        sim.close()
    assert not th.is_alive()                                 # the simulated autopilot's thread ended: no leak
    print(f"injected {injected}, rejected {sim.policy.rejected}, accepted from the rogue "
          f"{sim.setpoint_sources.get((1, 190), 0)}, signed setpoints accepted {sim.setpoint_sources.get((1, 191), 0)}")
    assert injected > 50
    assert sim.policy.rejected == injected                   # every injected one refused and counted ...
    assert sim.setpoint_sources.get((1, 190), 0) == 0        # ... none accepted
    assert sim.setpoint_sources.get((1, 191), 0) > 50        # while the signed controller drove it


def test_cli_run_mavlink_sil_json(capsys):
    from ddr_pursuit.runtime.cli import main

    rc = main(["run", "--mavlink", "udpin:127.0.0.1:0", "--sil", "--sim-time", "--scenario", "fig6.13",
               "--seconds", "6", "--json", "--no-plot"])
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0 and s["transport"] == "mavlink" and s["outcome"] == "captured"
    assert {"msgs_in", "msgs_out", "bad_data", "rejected_unsigned"} <= set(s["link"])


@pytest.mark.parametrize("argv", [
    ["--mavlink", "not-a-url", "--sil"],
    ["--mavlink", "udpin:127.0.0.1:0", "--lockstep"],                      # lockstep needs the SIL peer
    ["--mavlink", "udpin:10.0.0.1:14550", "--sil"],                        # SIL is loopback only
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--signing-key-file", "/nonexistent/key"],
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--mavlink-rate", "0.1"],
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--require-signed-inputs"],   # nothing to check them with
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--mavlink-origin=91,0"],      # no such latitude
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--mavlink-origin=nan,0"],
    ["--mavlink", "udpin:127.0.0.1:0", "--sil", "--mavlink-origin=1,2,3"],
])
def test_cli_bad_input_is_exit_2(capsys, argv):
    from ddr_pursuit.runtime.cli import main

    assert main(["run", *argv]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# -- MAVProxy (a real ArduPilot ground-station router) between the bridge and the simulated autopilot ----------
def _mavproxy() -> tuple[str, dict]:
    """MAVProxy's script and the environment to run it in (tools/bootstrap.sh installs it in ``<venv>/mavproxy``,
    apart from the project's packages); skip loudly without it, fail on CI."""
    home = os.path.join(sys.prefix, "mavproxy")
    exe = os.path.join(home, "bin", "mavproxy.py")
    if os.path.exists(exe):
        return exe, dict(os.environ, PYTHONPATH=os.pathsep.join([home] + os.environ.get("PYTHONPATH", "").split(
            os.pathsep)).rstrip(os.pathsep))
    why = f"MAVProxy is not installed ({exe} missing): tools/bootstrap.sh installs it"
    if os.environ.get("CI") == "true":
        pytest.fail(why)
    pytest.skip(why)


def test_a_chase_through_mavproxy_drives_and_stops_the_rover(capsys, tmp_path):
    """autopilot (stock 1 Hz streams) -> MAVProxy --master=udpin:A --out=udpout:B -> ``run --mavlink udpin:B``.

    MAVProxy as in docs/notes/upstream/ardupilot.md §7: ``--streamrate=-1`` (else it would send
    REQUEST_DATA_STREAM and reset Rover's intervals), ``--no-state`` (no logs on disk),
    ``--default-modules=link`` (routing only). The bridge must raise the streams through it
    (SET_MESSAGE_INTERVAL forwarded, COMMAND_ACK back), drive the rover and leave it stopped.
    """
    import subprocess

    from ddr_pursuit.sim.autopilot import SimAutopilot
    exe, env = _mavproxy()
    a, b = free_udp_port(), free_udp_port()
    proxy = subprocess.Popen([sys.executable, exe, f"--master=udpin:127.0.0.1:{a}", f"--out=udpout:127.0.0.1:{b}",
                              "--daemon", "--non-interactive", "--no-state", "--streamrate=-1", "--nowait",
                              "--default-modules=link"], cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sc = get("fig6.13")
    sim = SimAutopilot(f"udpout:127.0.0.1:{a}", sc)            # stock Rover: 1 Hz streams until asked
    done = threading.Event()
    clock = lambda: time.monotonic_ns() + (10**15 if done.is_set() else 0)  # noqa: E731 - ends sim.run at once
    th = threading.Thread(target=sim.run, args=(60.0,), kwargs={"clock": clock, "linger_s": 60.0}, daemon=True)
    start = sc.pursuer_pose
    try:
        th.start()
        rc, s = run_json_real(capsys, "--mavlink", f"udpin:127.0.0.1:{b}", "--scenario", "fig6.13", "--seconds", "10")
        time.sleep(0.3)                                          # the last stop setpoints reach the rover
    finally:
        done.set()
        th.join(10)
        proxy.terminate()
        try:
            out, _ = proxy.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proxy.kill()
            out, _ = proxy.communicate()
        sim.close()
    assert proxy.returncode is not None and "Traceback" not in out, out[-2000:]
    assert rc == 0, s
    assert sim.commands.get(511, 0) >= 1                         # SET_MESSAGE_INTERVAL came through MAVProxy
    assert s["streams"] is not None and s["streams"]["verified"], s["streams"]
    x, y, _ = sim.plant.pose
    print(f"through MAVProxy: outcome {s['outcome']} (the rover's own record: capture at {sim.capture_time}), "
          f"accepted {sim.accepted}, moved {math.hypot(x - start[0], y - start[1]):.2f} m, "
          f"sources {sim.setpoint_sources}")
    assert sim.accepted > 100 and math.hypot(x - start[0], y - start[1]) > 0.5     # it drove ...
    assert list(sim.setpoint_sources) == [(1, 191)]             # ... driven by the bridge only, through the router
    assert sim.ended and sim.vx == 0.0 and sim.yaw_rate == 0.0   # ... and was left stopped: its last command
    sim.step(final=True)                                         # (the world froze at the capture: apply it once)
    assert sim.plant.wheel_command == (0.0, 0.0)
    # no halt (pose, heartbeat, streams) on the way, and the capture. The simulated Rover freezes its world when
    # *its* record says captured; the bridge sees the evader through GLOBAL_POSITION_INT (1e-7 deg: 1.1 cm north,
    # 0.9 cm east here), so it either decides the capture itself or is left within that quantum of the radius
    assert s["halts"] == 0, s["halt_reason"]
    quantum = 2 * 1.2e-2                                         # two GPS steps of the evader's position [m]
    assert s["outcome"] == "captured" or (                       # the bridge's decision, or the rover's own record
        s["outcome"] == "timeout" and sim.capture_time is not None and s["min_distance"] <= sc.params.l + quantum), s


def run_json_real(capsys, *argv):
    """``ddr-pursuit run`` against a real (here: routed) autopilot: no --sil, wall clock."""
    from ddr_pursuit.runtime.cli import main

    rc = main(["run", "--json", "--no-plot", *argv])
    out = capsys.readouterr().out.strip().splitlines()
    return rc, json.loads(out[-1]) if out else {}


def test_the_simulated_rovers_unsigned_exceptions_are_ardupilots():
    """ArduPilot (GCS_Signing.cpp, docs/notes/upstream/ardupilot.md): with signing on, unsigned RADIO_STATUS and
    RADIO pass, everything else unsigned is refused, and channel 0 (USB) accepts all unsigned traffic."""
    from ddr_pursuit.sim.autopilot import _ArduSigning
    p = _ArduSigning()
    assert p(None, mavlink.MAVLINK_MSG_ID_RADIO_STATUS) and p(None, mavlink.MAVLINK_MSG_ID_RADIO)
    assert not p(None, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED)
    assert not p(None, mavlink.MAVLINK_MSG_ID_HEARTBEAT) and p.rejected == 2
    ch0 = _ArduSigning(channel0=True)
    assert ch0(None, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED) and ch0.rejected == 0


# -- an autopilot without an EKF origin (indoors, no GPS) ------------------------------------------------------
@pytest.mark.parametrize("origin", [None, "-35.3632620,149.1652370"])
def test_no_ekf_origin_is_named_at_connect_or_set_with_mavlink_origin(capsys, monkeypatch, origin):
    from ddr_pursuit.runtime.mavlink import MavlinkTransport
    monkeypatch.setattr(MavlinkTransport, "sil_extra_args", ("--no-origin",))
    extra = [f"--mavlink-origin={origin}"] if origin else []   # "=": a negative latitude is not an option
    rc, s = run_json(capsys, "--mavlink", "udpin:127.0.0.1:0", "--scenario", "fig6.13", "--seconds", "8",
                     "--lockstep", "--connect-timeout", "4", *extra)
    if origin is None:
        assert rc == 1 and s["error"].startswith("no EKF origin") and "--mavlink-origin" in s["error"]
    else:
        assert rc == 0 and s["outcome"] == "captured" and s["sil"]["outcome"] == "captured"
        assert s["sil"]["autopilot"]["setpoints_accepted"] > 100
