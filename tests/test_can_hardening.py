"""Issue 15, CAN: every heartbeat / status frame of a poll counts, a fault in any frame halts even if a
later one says healthy, implausible encoder readings halt with a reason, canopen's log noise is
rate-limited and counted, and fuzzed frames on the drives' own ids never crash nor make an
out-of-range command."""
import logging
import math
import struct
import uuid

import canopen
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rigs import QueueBus, arm_odrive_by_hand, frame
from rigs import odrive_encoder as encoder
from rigs import odrive_heartbeat as heartbeat

from ddr_pursuit.bridge.can import cia402_protocol as c
from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import CanBus, open_bus
from ddr_pursuit.bridge.can.canopen_log import CANOPEN_LOGGER, LogLimiter
from ddr_pursuit.bridge.can.cia402 import CiA402Drive
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.plausibility import POS_LIMIT_RAD, VEL_FACTOR, EncoderGate
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor

MS = 1_000_000
WMAX = 2.0


# -- ODrive ---------------------------------------------------------------------------------------------
class ODriveRig:
    """An ODrive pair on an in-memory bus, armed by hand-fed frames; ``step`` = poll + command."""

    def __init__(self):
        self.inner = QueueBus()
        self.bus = CanBus(self.inner, ODriveDrive.filters((0, 1)))
        self.drive = ODriveDrive(self.bus, (0, 1), wheel_rate_max=WMAX)
        self.sup = DriveSupervisor(self.drive, self.bus.stats)
        self.now = 0
        self.pos = [0.0, 0.0]
        self.sup.start(0)
        arm_odrive_by_hand(self.inner.feed, self.step, self.alive)
        assert self.drive.armed and not self.sup.halted

    def alive(self, advance=(0.0, 0.0)):
        for n in (0, 1):
            self.pos[n] += advance[n]
            self.inner.feed(heartbeat(n))
            self.inner.feed(encoder(n, self.pos[n]))

    def step(self, left=0.5, right=0.5):
        self.now += 10 * MS
        self.sup.poll(self.now)
        return self.sup.command(self.now, left, right)

    def commands(self):
        out = []
        for m in self.inner.sent:
            if m.arbitration_id & 0x1F == p.SET_INPUT_VEL:
                out.append(p.FLOAT2_FMT.unpack_from(m.data, 0))
        return out


@pytest.mark.parametrize("bad", [dict(error=0x40), dict(state=p.AXIS_IDLE), dict(error=p.ESTOP_REQUESTED)])
def test_odrive_fault_in_an_early_heartbeat_halts_though_a_later_one_says_healthy(bad):
    r = ODriveRig()
    r.inner.feed(heartbeat(0, **bad))
    r.inner.feed(encoder(0))
    r.inner.feed(heartbeat(0))          # forged (or just later) "healthy"
    r.inner.feed(heartbeat(1))
    r.inner.feed(encoder(1))
    assert r.step() is False
    assert r.sup.halted and r.sup.reason.startswith("node 0 ")
    assert r.commands()[-1] == (0.0, 0.0)


@pytest.mark.parametrize("pos, vel, why", [
    (1e30, 0.0, "position"), (math.nan, 0.0, "position"), (math.inf, 0.0, "position"),
    (0.0, math.nan, "speed"), (0.0, 1e6, "speed"), (50.0, 0.0, "jumped"),
])
def test_odrive_implausible_encoder_estimate_halts_with_a_reason_and_never_reaches_odometry(pos, vel, why):
    r = ODriveRig()
    r.inner.feed(heartbeat(0))
    r.inner.feed(heartbeat(1))
    r.inner.feed(encoder(0, pos, vel))  # [rev], [rev/s]
    r.inner.feed(encoder(1))
    assert r.step() is False
    assert r.sup.halted and "node 0 encoder estimate implausible" in r.sup.reason and why in r.sup.reason
    assert r.drive.feedback.pos[0] == 0.0 and r.drive.feedback.vel[0] == 0.0


def test_odrive_fast_but_possible_motion_passes_the_gate():
    r = ODriveRig()
    rev_per_tick = 1.5 * WMAX / (2 * math.pi) * 0.01   # 1.5 x the command bound for 10 ms
    for _ in range(50):
        r.alive(advance=(rev_per_tick, -rev_per_tick))
        assert r.step() is True
    assert r.drive.feedback.pos[0] == pytest.approx(50 * rev_per_tick * 2 * math.pi, rel=1e-5)


def test_odrive_disarmed_drive_ignores_junk_estimates_without_a_fault():
    inner = QueueBus()
    bus = CanBus(inner, ODriveDrive.filters((0, 1)))
    d = ODriveDrive(bus, (0, 1), wheel_rate_max=WMAX)
    inner.feed(encoder(0, 1e30))
    inner.feed(encoder(1, 3.0))
    inner.feed(encoder(1, 300.0))   # turned by hand while disarmed: not a fault
    d.poll(10 * MS)
    assert math.isnan(d.feedback.pos[0]) and d.feedback.pos[1] == pytest.approx(300.0 * 2 * math.pi)
    assert d.health(10 * MS) == "not armed"


def test_encoder_gate_limits():
    g = EncoderGate(1.0)
    assert g.check(0, 0.0, 0.0, 0) is None
    lim = VEL_FACTOR * 1.0
    assert g.check(0, lim * 0.2, None, 100 * MS) is None           # 0.1 s + 0.1 s slack
    assert g.check(0, lim * 0.2 + lim * 0.25, None, 200 * MS) is not None
    assert g.check(1, POS_LIMIT_RAD * 1.01, None, 0) is not None
    assert g.rejected == 2


# -- CiA 402 --------------------------------------------------------------------------------------------
SW_OE, SW_FAULT, SW_SOD = 0x27, 0x08, 0x40


class CiARig:
    """A CiA402Drive on a virtual channel with no drive on it: frames are handed to canopen's
    ``Network.notify`` exactly as its Notifier thread would, so every test is deterministic."""

    def __init__(self):
        self.bus = open_bus(f"virtual:ddr-i15-{uuid.uuid4().hex[:8]}", CiA402Drive.filters((1, 2)))
        cycle = canopen.Network.NOTIFIER_CYCLE
        canopen.Network.NOTIFIER_CYCLE = 0.01  # its receive timeout [s]: close() then takes 10 ms, not 1 s
        try:
            self.drive = CiA402Drive(self.bus, (1, 2), wheel_rate_max=WMAX)
        finally:
            canopen.Network.NOTIFIER_CYCLE = cycle
        self.sup = DriveSupervisor(self.drive, self.bus.stats)
        self.sent = []
        send = self.bus.send

        def record(msg, timeout=None):
            if 0x201 <= msg.arbitration_id <= 0x202:
                self.sent.append(c.RPDO1.unpack_from(msg.data, 0))
            return send(msg, timeout)
        self.bus.send = record
        self.now = 0
        self.pos = [0, 0]
        self.sup.start(0)
        self.alive()
        self.step()
        assert self.drive.armed, self.sup.reason

    def notify(self, can_id, data):
        self.drive.network.notify(can_id, bytearray(data), 0.0)

    def alive(self, sw=SW_OE, nmt=c.NMT_OPERATIONAL, advance=(0, 0)):
        for i, n in enumerate((1, 2)):
            self.pos[i] += advance[i]
            self.notify(0x180 + n, c.TPDO1.pack(sw, 0))
            self.notify(0x280 + n, c.TPDO2.pack(self.pos[i], 3))
            self.notify(0x700 + n, bytes([nmt]))

    def step(self, left=0.5, right=0.5):
        self.now += 10 * MS
        self.sup.poll(self.now)
        return self.sup.command(self.now, left, right)

    def close(self):
        self.drive.close()
        self.bus.shutdown()


@pytest.fixture
def cia():
    r = CiARig()
    yield r
    r.close()


@pytest.mark.parametrize("kind", ["statusword FAULT", "statusword SWITCH ON DISABLED", "NMT STOPPED", "EMCY"])
def test_cia402_fault_in_an_early_frame_halts_though_a_later_one_says_healthy(cia, kind):
    if kind == "statusword FAULT":
        cia.notify(0x181, c.TPDO1.pack(SW_FAULT, 0))
    elif kind == "statusword SWITCH ON DISABLED":
        cia.notify(0x181, c.TPDO1.pack(SW_SOD, 0))
    elif kind == "NMT STOPPED":
        cia.notify(0x701, bytes([c.NMT_STOPPED]))
    else:
        cia.notify(0x081, struct.pack("<HB5s", 0x7300, 1, b""))
    cia.alive()                               # every later frame says healthy
    assert cia.step() is False
    assert cia.sup.halted and cia.sup.reason.startswith("node 1 "), cia.sup.reason
    assert [t for _, t in cia.sent[-2:]] == [0, 0]          # both wheels commanded zero


def test_cia402_implausible_position_jump_halts_with_a_reason(cia):
    cia.alive(advance=(2 ** 30, 0))
    assert cia.step() is False
    assert "node 1 position implausible" in cia.sup.reason and "jumped" in cia.sup.reason
    assert cia.drive.feedback.pos[0] == 0.0


def test_cia402_possible_motion_passes(cia):
    inc = int(1.5 * WMAX / (2 * math.pi) * 4096 * 0.01)
    for _ in range(30):
        cia.alive(advance=(inc, -inc))
        assert cia.step() is True, cia.sup.reason


def test_canopen_errors_on_short_frames_are_rate_limited_and_counted(cia, capsys, caplog):
    lim = cia.drive.log_limiter
    base_total = lim.count
    from ddr_pursuit.bridge.can.canopen_log import limit_canopen_log
    assert limit_canopen_log() is lim                        # one filter, however many drives
    with caplog.at_level(logging.ERROR, logger=CANOPEN_LOGGER):
        for _ in range(500):  # canopen's EMCY consumer raises on these; its listener logs each one
            from canopen.network import MessageListener
            MessageListener(cia.drive.network).on_message_received(frame(0x081, b"\x01\x02"))
    cia.step()
    lines = [r for r in caplog.records if r.name == CANOPEN_LOGGER]
    assert lim.count - base_total == 500 and len(lines) <= 1
    assert cia.bus.stats.library_errors >= 500
    assert cia.bus.stats.ignored_malformed >= 500              # ours saw (and counted) every one too


def test_log_limiter_lets_one_through_per_period_and_says_how_many_it_dropped():
    t = [0.0]
    f = LogLimiter(10.0, clock=lambda: t[0])
    rec = lambda: logging.LogRecord("x", logging.ERROR, "f", 1, "boom", (), None)  # noqa: E731
    assert f.filter(rec())
    assert not any(f.filter(rec()) for _ in range(99))
    t[0] = 10.0
    r = rec()
    assert f.filter(r) and "99 similar" in r.getMessage() and f.count == 101


# -- fuzz on the drives' own ids ------------------------------------------------------------------------
payload = st.binary(min_size=0, max_size=8)
FUZZ_TALLY = {"odrive_frames": 0, "cia402_frames": 0, "bad_commands": 0}


def _odrive_frames():
    return st.builds(lambda node, cmd, data, rtr: frame(node << 5 | cmd, b"" if rtr else data, is_remote_frame=rtr),
                     st.sampled_from([0, 1]), st.integers(0, 31), payload, st.booleans())


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(_odrive_frames(), max_size=8), min_size=1, max_size=12))
def test_fuzzed_frames_on_the_odrive_ids_never_raise_nor_command_out_of_range(polls):
    r = ODriveRig()
    for batch in polls:
        r.alive()
        for m in batch:
            r.inner.feed(m)
        r.step(1e9, -1e9)
        fb = r.drive.feedback
        assert all(v == v and abs(v) <= POS_LIMIT_RAD for v in fb.pos)
    FUZZ_TALLY["odrive_frames"] += sum(len(b) for b in polls)
    bad = [(v, t) for v, t in r.commands()
           if not (math.isfinite(v) and abs(v) <= WMAX / (2 * math.pi) + 1e-6 and t == 0.0)]
    FUZZ_TALLY["bad_commands"] += len(bad)
    assert not bad


_CIA_IDS = [base + n for n in (1, 2) for base in (0x080, 0x180, 0x280, 0x580, 0x700)]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(st.tuples(st.sampled_from(_CIA_IDS), payload), max_size=8), min_size=1, max_size=10))
def test_fuzzed_frames_on_the_cia402_ids_never_raise_nor_command_out_of_range(polls):
    from canopen.network import MessageListener
    cia = CiARig()
    try:
        listener = MessageListener(cia.drive.network)   # what the Notifier thread calls, exceptions and all
        for batch in polls:
            cia.alive()
            for can_id, data in batch:
                listener.on_message_received(frame(can_id, data))
            cia.step(1e9, -1e9)
            fb = cia.drive.feedback
            assert all(v == v and abs(v) <= POS_LIMIT_RAD for v in fb.pos)
    finally:
        cia.close()
    FUZZ_TALLY["cia402_frames"] += sum(len(b) for b in polls)
    k = 4096 / (2 * math.pi)
    bad = [(cw, t) for cw, t in cia.sent if abs(t) > WMAX * k + 1]
    FUZZ_TALLY["bad_commands"] += len(bad)
    assert not bad
