"""Every fault halts with a reason or is ignored and counted; nothing raises out of the loop."""
import struct

import can
from rigs import QueueBus, arm_odrive_by_hand, frame
from rigs import odrive_encoder as encoder
from rigs import odrive_heartbeat as heartbeat

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import CAN_ERR_BUSOFF, CanBus
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor

MS = 1_000_000


class Armed:
    """A drive on an in-memory bus, armed by hand-fed heartbeats at t = 10 ms."""

    def __init__(self, **sup_kw):
        self.inner = QueueBus()
        self.bus = CanBus(self.inner, ODriveDrive.filters((0, 1)))
        self.drive = ODriveDrive(self.bus, (0, 1), wheel_rate_max=2.0)
        self.sup = DriveSupervisor(self.drive, self.bus.stats, **sup_kw)
        self.now = 0
        self.sup.start(0)
        arm_odrive_by_hand(self.inner.feed, self.step, self.alive)
        assert self.drive.armed and not self.sup.halted

    def alive(self):
        for n in (0, 1):
            self.inner.feed(heartbeat(n))
            self.inner.feed(encoder(n))

    def step(self, left=0.5, right=0.5):
        self.now += 10 * MS
        self.sup.poll(self.now)
        return self.sup.command(self.now, left, right)


def test_unknown_ids_and_wrong_dlc_are_ignored_and_counted():
    a = Armed()
    f = a.inner.feed
    f(frame(p.arb_id(0, 0x1F), bytes(8)))                  # unknown command of our node
    f(frame(p.arb_id(1, p.HEARTBEAT), bytes(5)))            # wrong DLC
    f(frame(p.arb_id(0, p.GET_ENCODER_ESTIMATES), bytes(7)))
    f(can.Message(arbitration_id=p.arb_id(0, p.GET_ENCODER_ESTIMATES), is_remote_frame=True, dlc=8,
                  is_extended_id=False))                   # someone's request
    f(frame(p.arb_id(9, p.HEARTBEAT), bytes(8)))            # other node: filtered in software
    a.alive()
    assert a.step() is True
    st = a.bus.stats
    # (NaN estimates halt now: tests/test_can_hardening.py)
    assert st.ignored_unknown == 2 and st.ignored_malformed == 2 and st.filtered == 1
    assert not a.sup.halted


def test_a_few_error_frames_are_counted_a_burst_halts():
    a = Armed(error_frames_max=10, error_window_s=1.0)
    for _ in range(5):
        a.inner.feed(can.Message(arbitration_id=0x4, is_error_frame=True))  # CAN_ERR_CRTL
    a.alive()
    a.step()
    assert a.bus.stats.error_frames == 5 and not a.sup.halted
    for _ in range(20):
        a.inner.feed(can.Message(arbitration_id=0x4, is_error_frame=True))
    a.alive()
    assert a.step() is False
    assert a.sup.halted and a.sup.reason.startswith("bus errors")


def test_error_frames_leak_away_over_time():
    a = Armed(error_frames_max=10, error_window_s=1.0)
    for _ in range(40):  # 8 error frames every 0.1 s: 80/s > 10/s, but never 10 at once after leaking
        if _ % 5 == 0:
            for _k in range(8):
                a.inner.feed(can.Message(arbitration_id=0x4, is_error_frame=True))
        a.alive()
        a.step()
    assert a.sup.halted  # the sustained rate is above the limit
    b = Armed(error_frames_max=10, error_window_s=1.0)
    for i in range(300):  # 1 error frame every 0.2 s: 5/s, below the limit
        if i % 20 == 0:
            b.inner.feed(can.Message(arbitration_id=0x4, is_error_frame=True))
        b.alive()
        b.step()
    assert not b.sup.halted and b.bus.stats.error_frames == 15


def test_bus_off_halts_at_once():
    a = Armed()
    a.inner.feed(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True))
    a.alive()
    a.step()
    assert a.sup.halted and "bus-off" in a.sup.reason


def test_drive_in_error_halts_and_zero_goes_out():
    a = Armed()
    a.inner.feed(heartbeat(1, state=p.AXIS_IDLE, error=0x200))
    a.inner.feed(heartbeat(0))
    n_sent = len(a.inner.sent)
    assert a.step(1.0, 1.0) is False
    assert a.sup.halted and "node 1 axis error 0x00000200" == a.sup.reason
    vels = [struct.unpack("<ff", m.data)[0] for m in a.inner.sent[n_sent:]]
    assert vels == [0.0, 0.0]


def test_heartbeat_timeout_halts():
    a = Armed()
    for _ in range(60):  # encoders keep coming, heartbeats do not
        for n in (0, 1):
            a.inner.feed(encoder(n))
        a.step()
    assert a.sup.halted and "heartbeat missing" in a.sup.reason


def test_failing_sends_halt_after_a_few_ticks():
    a = Armed(tx_fail_max=3)
    a.inner.fail_send = True
    for _ in range(3):
        a.alive()
        a.step()
    assert a.sup.halted and "send failed 3 ticks" in a.sup.reason
    assert a.bus.stats.tx_failed == 6


def test_a_raising_profile_halts_instead_of_raising(monkeypatch):
    a = Armed()

    def boom(now_ns):
        raise RuntimeError("decoder bug")
    monkeypatch.setattr(a.drive, "poll", boom)
    assert a.step() is False
    assert a.sup.halted and "RuntimeError: decoder bug" in a.sup.reason


def test_first_reason_wins_until_recover():
    a = Armed()
    a.sup.halt(a.now, "first")
    a.sup.halt(a.now, "second")
    assert a.sup.reason == "first" and a.sup.halts == 1
    a.sup.recover(a.now)
    assert not a.sup.halted and a.sup.reason is None


def test_commands_before_start_are_zero():
    inner = QueueBus()
    bus = CanBus(inner)
    drive = ODriveDrive(bus, (0, 1))
    sup = DriveSupervisor(drive, bus.stats)
    assert sup.command(0, 1.0, 1.0) is False
    assert struct.unpack("<ff", inner.sent[0].data)[0] == 0.0
