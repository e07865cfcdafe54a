"""Every way a run ends puts the stop on the wire first: SIGINT, SIGTERM, SIGHUP, an exception,
a closed bus, a dead simulated autopilot. CAN in-process (a listener on the virtual bus sees
the frames); MAVLink as a real subprocess against a simulated autopilot that records the stop."""
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import can
import pytest

from ddr_pursuit.bridge.can import odrive_protocol as p

pytestmark = pytest.mark.timeout(120)


class _Frames(can.Listener):
    """Every frame on a virtual channel, with the instant it was seen."""

    def __init__(self, channel):
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.frames, self.mark = [], None
        self.notifier = can.Notifier(self.bus, [self])

    def on_message_received(self, msg):
        self.frames.append(msg)

    def after_mark(self):
        return self.frames[self.mark:]

    def close(self):
        self.notifier.stop()
        self.bus.shutdown()


def _velocity(msg):
    return struct.unpack_from("<f", msg.data, 0)[0]


def _stop_frames(frames, nodes=(0, 1)):
    """(zero velocity seen per node, IDLE requested per node) among ``frames``."""
    zero = {n: False for n in nodes}
    idle = {n: False for n in nodes}
    for m in frames:
        node, cmd = m.arbitration_id >> 5, m.arbitration_id & 0x1F
        if node in nodes and cmd == p.SET_INPUT_VEL and _velocity(m) == 0.0:
            zero[node] = True
        if node in nodes and cmd == p.SET_AXIS_STATE and struct.unpack_from("<I", m.data)[0] == p.AXIS_IDLE:
            idle[node] = True
    return zero, idle


def _mark_then(listener, action):
    def at(tr, session):
        time.sleep(0.05)  # the frames so far reach the listener thread
        listener.mark = len(listener.frames)
        action(tr, session)
    return at


@pytest.mark.parametrize("signame, status", [("SIGTERM", 143), ("SIGHUP", 129), ("SIGINT", 130)])
@pytest.mark.parametrize("clock", ["sim", "wall"])
def test_a_signal_during_a_can_run_disarms_both_drives_and_exits_with_128_plus_n(run_rig, signame, status, clock):
    ch = f"term-{signame}-{clock}"
    listener = _Frames(ch)
    sig = getattr(signal, signame)
    try:
        s, result = run_rig("can", bus=f"virtual:{ch}", clock=clock, scenario="fig3.8", seconds=5.0,
                            at_tick=(60, _mark_then(listener, lambda tr, ss: os.kill(os.getpid(), sig))))
        time.sleep(0.1)
    finally:
        listener.close()
    assert s["exit_status"] == status and s["end"] == f"signal {signame}" and s["outcome"] == "interrupted"
    assert s["steps"] < 200  # it stopped at the signal, not at the 5 s limit
    zero, idle = _stop_frames(listener.after_mark())
    assert all(zero.values()) and all(idle.values()), (zero, idle)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the handlers are the caller's again


def test_sigint_ends_the_run_even_when_the_process_inherited_it_ignored(run_rig):
    # a shell script's background job ("ddr-pursuit run &") starts with SIGINT ignored
    channel = "term-ign"
    listener = _Frames(channel)
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        s, _ = run_rig("can", bus=f"virtual:{channel}", scenario="fig3.8", seconds=5.0, clock="wall",
                       at_tick=(60, _mark_then(listener, lambda tr, ss: os.kill(os.getpid(), signal.SIGINT))))
        time.sleep(0.1)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # the caller's disposition is restored
    finally:
        signal.signal(signal.SIGINT, old)
        listener.close()
    assert s["exit_status"] == 130 and s["end"] == "signal SIGINT" and s["steps"] < 200
    zero, idle = _stop_frames(listener.after_mark())
    assert all(zero.values()) and all(idle.values())


def test_an_exception_in_the_loop_still_disarms(run_rig):
    listener = _Frames("term-exc")

    def boom(tr, session):
        def fail(now_ns):
            raise RuntimeError("a bug in a transport")
        tr.receive = fail
    try:
        s, _ = run_rig("can", bus="virtual:term-exc", scenario="fig3.8", seconds=5.0,
                       at_tick=(50, _mark_then(listener, boom)))
        time.sleep(0.1)
    finally:
        listener.close()
    assert s["exit_status"] == 1 and s["end"].startswith("exception RuntimeError")
    zero, idle = _stop_frames(listener.after_mark())
    assert all(zero.values()) and all(idle.values())


def test_a_closed_bus_halts_the_run_with_a_reason(run_rig):
    s, _ = run_rig("can", bus="virtual:term-closed", scenario="fig3.8", seconds=5.0,
                   at_tick=(50, lambda tr, ss: tr.bus.inner.shutdown()))
    assert s["exit_status"] == 1 and s["outcome"] == "halted"
    assert "send failed" in s["halt_reason"] or "raised" in s["halt_reason"]


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_run(port, *extra):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=root)
    return subprocess.Popen([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--mavlink", f"udpin:127.0.0.1:{port}",
                             "--scenario", "fig3.8", "--seconds", "60", "--json", "--no-plot", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=root)


@pytest.mark.parametrize("signame, status", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_a_signal_during_a_mavlink_run_sends_the_stop_setpoint_and_exits_with_128_plus_n(signame, status):
    from ddr_pursuit.sim.autopilot import SimAutopilot
    from ddr_pursuit.sim.scenarios import get

    port = _free_port()
    proc = _start_run(port)
    ap = SimAutopilot(f"udpout:127.0.0.1:{port}", get("fig3.8"))
    th = threading.Thread(target=ap.run, args=(40.0,), daemon=True)
    th.start()
    try:
        end = time.monotonic() + 30
        while ap.accepted < 50 and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.05)
        assert ap.accepted >= 50 and (ap.vx != 0.0 or ap.yaw_rate != 0.0)  # driving
        proc.send_signal(getattr(signal, signame))
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        ap.ended = True
        th.join(10)
        ap.close()
    assert proc.returncode == status, err
    s = json.loads(out.strip().splitlines()[-1])
    assert s["end"] == f"signal {signame}" and s["exit_status"] == status
    assert ap.vx == 0.0 and ap.yaw_rate == 0.0  # the last setpoint on the wire is the stop
    assert s["link"]["stops_out"] >= 1


def test_sigterm_during_a_sil_mavlink_run_reaps_the_simulated_autopilot():
    port = _free_port()
    proc = _start_run(port, "--sil")
    time.sleep(6.0)  # connected and driving (the child starts in ~1 s)
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert children, "the run had started its sim.autopilot child"
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"
    s = json.loads(out.strip().splitlines()[-1])
    assert s["end"] == "signal SIGTERM" and "sil" in s


def test_a_dead_simulated_autopilot_ends_the_run_with_a_reason(run_rig):
    def kill_child(tr, session):
        tr.proc.kill()
        tr.proc.wait(10)
    s, _ = run_rig("mavlink", clock="wall", scenario="fig3.8", seconds=20.0, at_tick=(50, kill_child))
    assert s["exit_status"] == 1 and s["outcome"] == "halted"
    assert s["end"].startswith("halted: the simulated autopilot exited")
    assert s["link"]["stops_out"] >= 1  # the stop still went out (to whoever listens on the port)


def test_sigterm_while_connecting_reaps_the_simulated_autopilot_and_exits_143(run_rig, monkeypatch):
    import ddr_pursuit.runtime.mavlink as tm
    procs = []
    real_start = tm.MavlinkTransport._start_sil

    def start(self):
        procs.append(real_start(self))
        return procs[-1]

    def connect_then_sigterm(bridge, timeout_s, clock, alive, **kw):
        os.kill(os.getpid(), signal.SIGTERM)  # systemctl stop while the run still waits for the autopilot
        time.sleep(5.0)
        return False
    monkeypatch.setattr(tm.MavlinkTransport, "_start_sil", start)
    monkeypatch.setattr(tm, "connect_wait", connect_then_sigterm)
    s, result = run_rig("mavlink", clock="wall", scenario="fig3.8", seconds=5.0)
    assert result is None and s["exit_status"] == 143 and "while connecting" in s["error"]
    (proc,) = procs
    assert proc.returncode is not None  # terminated and reaped, not orphaned
