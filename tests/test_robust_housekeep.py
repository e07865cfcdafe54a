"""The robust capture law's tick in two parts: ``command`` (observation in, wheel command out) and ``housekeep`` (what
it measures from that tick: reversals, the observation's age, the wheel response, the noise), which the session runs
once the command is on the wire (``PursuitController.after_update``). The split must change no command: a caller that
never calls ``housekeep`` gets it at the next ``command``, in the same order. Simulated time only."""
import math

import pytest

from ddr_pursuit.controller.capture.robust import build_capture_policy
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.session import Session, Transport
from ddr_pursuit.controller.status import REASON_EXCEPTION, REASON_OK
from ddr_pursuit.runtime.games import capture_table
from tools import bench_robust as br

A = CaptureParams(*br.SETS["A"])
REAL = {"policy": "robust", "delay": 0.05, "noise": 0.02, "accel_max": 10.0, "tau": 0.05}
_MS = 1_000_000


def _law(options=None):
    table = capture_table(A)
    pol = build_capture_policy(table, A, table.time_to_capture, options or {"policy": "robust"})
    pol.reset()
    return pol


def _inputs(k):
    """A turning robot and a moving evader at tick ``k`` (10 ms ticks, poses every other tick)."""
    th = 0.3 * math.sin(0.02 * k)
    return (0.002 * k, 0.001 * k, th, 3.0 + 0.004 * k, 1.0 + 0.5 * math.sin(0.01 * k), math.nan, math.nan,
            k * 10 * _MS)


def _play(pol, ticks, split):
    out = []
    for k in range(ticks):
        pol.pose_t_ns = (k // 2) * 20 * _MS  # a pose every other tick: repeats are no new observation
        pol.ev_t_ns = k * 10 * _MS
        if split == "step":
            pol.step(*_inputs(k))
        else:
            pol.command(*_inputs(k))
            if split == "after":
                pol.housekeep()
        out.append((pol.left, pol.right, pol.code, pol.ttc, pol.delay_seen, pol.noise_seen, pol.accel_seen))
    return out


@pytest.mark.parametrize("options", [{"policy": "robust"}, REAL], ids=["told nothing", "realistic"])
@pytest.mark.parametrize("split", ["after", "never"])
def test_a_split_tick_commands_what_the_whole_step_does_bit_for_bit(options, split):
    # "never": a caller that does not call housekeep gets it at the next command, before that tick's work
    whole = _play(_law(options), 600, "step")
    got = _play(_law(options), 600, split)
    if split == "never":  # what it measures shows one tick later; every command is the same
        assert [g[:4] for g in got] == [w[:4] for w in whole]
    else:
        assert repr(got) == repr(whole)  # (repr: NaN == NaN)


def test_the_measurements_wait_for_housekeep_and_run_once():
    pol = _law()
    pol.command(*_inputs(0))
    pol.command(*_inputs(1))  # the first tick's measurements ran here
    assert pol._hk_due
    pol.housekeep()
    assert not pol._hk_due
    seen = (pol._id_cnt, pol._rev)
    pol.housekeep()  # nothing due: nothing runs again
    assert (pol._id_cnt, pol._rev) == seen


@pytest.mark.parametrize("call", ["reset", "tell"])
def test_reset_and_tell_take_the_last_ticks_measurements_first(call, monkeypatch):
    pol = _law()
    for k in range(3):
        pol.command(*_inputs(k))
    ran = []
    hk = type(pol).housekeep
    monkeypatch.setattr(type(pol), "housekeep", lambda self: (ran.append(self._hk_due), hk(self)))
    pol.reset() if call == "reset" else pol.tell(accel_max=8.0)
    assert ran[:1] == [True] and not pol._hk_due


class _Wire(Transport):
    """A transport that feeds a fixed robot and evader and logs the order of what happens."""

    def __init__(self, log):
        self.log = log
        self.c = None

    def open(self, controller):
        self.c = controller

    def receive(self, now_ns):
        self.c.pose_box.put(0.0, 0.0, 0.0, now_ns)
        self.c.evader_box.put(3.0, 1.0, 0.0, now_ns)

    def send(self, now_ns, left, right):
        self.log.append("send")

    def stop(self, now_ns):
        self.log.append("stop")


def _session(log):
    c = PursuitController(mode="capture", capture=A, capture_table=capture_table(A),
                          capture_options={"policy": "robust"}).configure()
    wire = _Wire(log)
    wire.open(c)
    s = Session(c, wire, period_ns=10 * _MS, max_ticks=20, lockstep=True)
    return c, s


def test_the_session_runs_the_measurements_after_the_command_is_on_the_wire(monkeypatch):
    log = []
    c, s = _session(log)
    pol = c.policies[c.mode]
    hk = type(pol).housekeep
    monkeypatch.setattr(type(pol), "housekeep", lambda self: (log.append("housekeep"), hk(self)))
    c.activate()
    for k in range(5):
        s.tick(k * 10 * _MS)
    assert log[:6] == ["send", "housekeep"] * 3
    assert c.reason == REASON_OK


def test_a_fault_in_the_measurements_is_counted_and_the_next_tick_commands_zero(monkeypatch):
    log = []
    c, s = _session(log)
    armed = []
    hk = type(c.policies[c.mode]).housekeep

    def boom(self):
        if armed:
            raise RuntimeError("housekeeping failed")
        hk(self)

    monkeypatch.setattr(type(c.policies[c.mode]), "housekeep", boom)  # (before activate: it binds the steps)
    c.activate()
    s.tick(0)
    s.tick(10 * _MS)
    assert c.reason == REASON_OK and c.faults == 0
    armed.append(True)
    c.update(20 * _MS)
    c.after_update()  # never raises
    assert c.faults == 1 and c.fault_type == "RuntimeError"
    c.update(30 * _MS)
    assert c.reason == REASON_EXCEPTION and list(c.wheel_cmd) == [0.0, 0.0]
    armed.clear()
    c.update(40 * _MS)
    assert c.reason == REASON_OK  # one tick of zero, then the law again
