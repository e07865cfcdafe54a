"""MAVLink ages beyond time_boot_ms: ODOMETRY's time_usec, our own clock restarting (a lockstep start), the
run's end freezing the ages, the simulated autopilot's TIMESYNC answers and injected delay, and the record
surfaces of the MAVLink transport (the rover's pose and the target, read once the bridge exists)."""
from __future__ import annotations

import math
import socket

import pytest
from test_ages_sources import MS, _Autopilot, _synced_inputs

from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.inputs import EPOCH_US, InputState
from ddr_pursuit.bridge.mavlink.stats import LinkStats
from ddr_pursuit.runtime.record_inputs import age_words, surfaces
from ddr_pursuit.sim.autopilot import SimAutopilot
from ddr_pursuit.sim.scenarios import get

_NAN21 = [math.nan] * 21


def _odometry(t_us: int, x=1.0, y=2.0):
    m = mavlink.MAVLink_odometry_message(t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, x, y, 0.0,
                                         [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0, 0, 0, _NAN21, _NAN21, 0, 0, 0)
    return m.pack(new_parser(1, 1))


# -- ODOMETRY ---------------------------------------------------------------------------------------------------
def test_odometry_on_the_boot_clock_is_stamped_at_its_capture_once_synced():
    boot = 4 * 10**9
    s, _, now = _synced_inputs(boot, 10**12)
    for k in range(30):
        sent = now + k * 20 * MS
        s.feed(_odometry((sent - boot) // 1000, x=float(k)), sent + 40 * MS)
        assert s.pose_ns == sent and s.pos_rx_ns == sent + 40 * MS  # its capture time; the arrival kept too
    a = s.pose_ages.summary()
    assert a["mode"] == "synced" and a["median_s"] == pytest.approx(0.04, abs=1e-3) and a["refused"] == {}
    assert s.odometry_epoch == 0


def test_odometry_in_unix_time_keeps_its_arrival_stamp_and_is_counted():
    s, _, now = _synced_inputs(4 * 10**9, 10**12)
    n = s.pose_ages.n
    s.feed(_odometry(1_766_000_000 * 10**6), now)  # 2025 in microseconds: not the autopilot's boot clock
    assert 1_766_000_000 * 10**6 >= EPOCH_US
    assert s.pose_ns == now and s.odometry_epoch == 1
    assert s.pose_ages.n == n and s.pose_ages.refused == dict.fromkeys(s.pose_ages.refused, 0)


def test_odometry_before_any_timesync_keeps_the_arrival():
    s = InputState(1, 2)
    s.feed(_odometry(5_000_000), 10**12)
    assert s.pose_ns == 10**12 and s.pose_ages.n == 1 and s.pose_ages.mode == "free"


# -- our clock, the run's end -----------------------------------------------------------------------------------
def test_our_clock_going_back_restarts_the_round_trips_and_the_ages():
    boot = 4 * 10**9
    s, ap, now = _synced_inputs(boot, 10**12)
    for data in ap.pose(now):
        s.feed(data, now + 30 * MS)
    old = s.pose_ages
    assert old.mode == "synced" and s.timesync.offset_ns is not None
    # a lockstep session's simulated time starts near zero after a connect on the wall clock
    t = 10 * MS
    ap.boot_ns = t - (now - boot) - 100 * MS  # the autopilot's clock goes on, seen from our new one
    for data in ap.pose(t):
        s.feed(data, t + 5 * MS)
    assert s.clock_restarts == 1 and s.pose_ages is not old and s.timesync.offset_ns is None
    assert s.pose_ages.mode == "free" and s.pose_ages.refused == dict.fromkeys(old.refused, 0)
    assert s.pose_ns == t + 5 * MS  # unsynced: the arrival
    req = s.timesync.due(t)  # asked again at once
    assert req is not None
    s.feed(ap.answer(req, t + MS), t + 2 * MS)
    for data in ap.pose(t + 3 * MS):
        s.feed(data, t + 33 * MS)
    assert s.pose_ages.mode == "synced" and s.pose_ages.age_ns == pytest.approx(30 * MS, abs=MS)


def test_frozen_ages_measure_nothing_more():
    s, ap, now = _synced_inputs(4 * 10**9, 10**12)
    s.ages_frozen = True
    n, answers = s.pose_ages.n, s.timesync.answers
    req = s.timesync.due(now + 10**10)
    s.feed(ap.answer(req, now + 10**10), now + 10**10)
    for data in ap.pose(now):
        s.feed(data, now + 10**11)  # the wall clock of a lockstep run's linger: far ahead
    assert s.pose_ages.n == n and s.timesync.answers == answers and s.pose_ns == now + 10**11
    assert s.clock_restarts == 0


# -- the simulated autopilot ------------------------------------------------------------------------------------
@pytest.fixture
def sim():
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    made = []

    def make(**kw):
        a = SimAutopilot(f"udpout:127.0.0.1:{sink.getsockname()[1]}", get("capture-default"), **kw)
        made.append(a)
        return a
    make.sink = sink
    yield make
    for a in made:
        a.close()
    sink.close()


def _received(sink) -> list:
    p, out = new_parser(255, 190), []
    while True:
        try:
            data = sink.recv(65536)
        except BlockingIOError:
            return out
        out += p.parse_buffer(data) or []


def _decoded(msg, src=(255, 190)):
    return new_parser(*src).decode(bytearray(msg.pack(new_parser(*src))))


def test_the_simulated_autopilot_answers_timesync_as_ardupilot_does(sim):
    a = sim()
    a.tick = 1234
    a._handle(_decoded(mavlink.MAVLink_timesync_message(0, 777_000)))
    a._handle(_decoded(mavlink.MAVLink_timesync_message(5, 778_000)))  # an answer: not answered
    got = [m for m in _received(sim.sink) if m.get_type() == "TIMESYNC"]
    assert [(m.tc1, m.ts1) for m in got] == [(int(round(1234 * a.dt * 1e9)), 777_000)]
    assert got[0].get_srcSystem() == 1 and got[0].get_srcComponent() == 1 and a.timesyncs == 1
    # our side takes it: the request it answers was ours
    s = InputState(1, 2)
    req = s.timesync.due(10**12)
    a._handle(_decoded(req))
    s.feed(_received(sim.sink)[0].pack(new_parser(1, 1)), 10**12 + 2 * MS)
    assert s.timesync.answers == 1 and s.timesync.offset_ns == 10**12 + MS - int(round(1234 * a.dt * 1e9))


def test_in_lockstep_the_clock_is_read_in_the_middle_of_the_setpoints_period(sim):
    a = sim()
    a.lockstep, a.tick = True, 50
    a._handle(_decoded(mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_BODY_NED, 0x05E7, 0, 0, 0, 0.1, 0, 0, 0, 0, 0, 0, 0.0)))
    a.tick = 51  # stepped: the request is read after the step, in the same period
    a._handle(_decoded(mavlink.MAVLink_timesync_message(0, 1)))
    got = [m for m in _received(sim.sink) if m.get_type() == "TIMESYNC"]
    assert got[0].tc1 == int(round(50.5 * a.dt * 1e9))


def test_an_injected_delay_publishes_older_states_stamped_when_taken(sim):
    a = sim(delay_s=0.05, stream_hz=100.0)
    steps = int(round(0.05 / a.dt))
    a.started = True
    a._handle(_decoded(mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_BODY_NED, 0x05E7, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0.0)))
    truth = []
    for _ in range(steps + 10):
        a.step()
        a.tick += 1
        truth.append((int(a.tick * a.dt * 1000.0), a.plant.pose[0]))
        a.publish()
    lpn = [m for m in _received(sim.sink) if m.get_type() == "LOCAL_POSITION_NED" and m.get_srcSystem() == 1]
    assert len(lpn) == 10  # nothing older than the delay in the first `steps` periods
    for m, (t_ms, x) in zip(lpn, truth):  # the state of `steps` periods ago, with its own time
        assert m.time_boot_ms == t_ms and m.y == pytest.approx(x, abs=1e-6)
    assert lpn[-1].time_boot_ms == truth[-1][0] - 50


def test_the_delay_is_bounded(sim):
    with pytest.raises(ValueError):
        sim(delay_s=math.inf)


# -- record surfaces ----------------------------------------------------------------------------------------------
class _Link:
    def __init__(self):
        self.stats = LinkStats()


class _Opts:
    evader_sysid = 2


class _Transport:
    """What record_inputs reads of a MAVLink transport: its link, options and (once open) bridge."""

    def __init__(self):
        self.link, self.opts = _Link(), _Opts()


def test_the_mavlink_surfaces_find_their_ages_once_the_bridge_exists():
    tr = _Transport()
    got = {s.name: s for s in surfaces(tr)}
    assert set(got) == {"mavlink link", "mavlink evader"}
    assert got["mavlink link"].ages is None and got["mavlink evader"].ages is None  # not open yet
    inp = InputState(1, 2, evader_local=False)
    tr.bridge = type("Bridge", (), {"inputs": inp})()
    ap = _Autopilot(3 * 10**9)
    for k in range(5):
        inp.feed(mavlink.MAVLink_local_position_ned_message(k, 1.0, 1.0, 0, 0, 0, 0).pack(new_parser(2, 1)),
                 10**12 + k * 20 * MS)
        for data in ap.pose(10**12 + k * 20 * MS):
            inp.feed(data, 10**12 + k * 20 * MS + 7 * MS)
    c = got["mavlink evader"].counts()
    assert c["rejected"] == {"evader_local_ignored": 5} and c["refused"] == 5
    assert got["mavlink link"].counts()["ages"]["n"] == 10 and "ages" in c
    assert " link age ~" in age_words(list(got.values()))
    inp._new_ages()  # a restart of our clock: the surfaces read the new estimators
    assert got["mavlink link"].ages is inp.pose_ages


def test_a_link_without_a_target_system_has_no_target_surface():
    tr = _Transport()
    tr.opts.evader_sysid = 0
    assert [s.name for s in surfaces(tr)] == ["mavlink link"]


def test_a_lockstep_tick_waits_for_the_answer_to_its_request_only_from_an_autopilot_that_answers():
    # (an answer read a tick late widened the offset's bound to two periods, and the age told the law moved with
    # the machine's load: CI, tests/test_ages_told.py, width 0.02 s)
    ap = _Autopilot(boot_ns=5 * 10**9)
    s = InputState(1, 2)
    t = 10**12
    first = s.timesync.due(t)
    assert not s.timesync.awaiting(t)  # nothing answered yet: a peer without TIMESYNC is never waited for
    s.feed(ap.answer(first, t + MS), t + 10 * MS)
    t2 = t + s.timesync.fast_ns
    req = s.timesync.due(t2)
    assert s.timesync.awaiting(t2) and not s.timesync.awaiting(t2 - 10 * MS)  # only the request of that tick
    s.feed(ap.answer(req, t2 + MS), t2 + 10 * MS)
    assert not s.timesync.awaiting(t2) and s.timesync.answers == 2
