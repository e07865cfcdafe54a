"""Hypothesis: no decoder, drive poll or emulator raises on any (id, dlc, data) frame."""
import math

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rigs import QueueBus

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import CanBus
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor
from ddr_pursuit.sim.drives.odrive_node import ODriveAxisEmulator

ids = st.one_of(st.integers(0, 0x7FF), st.integers(0, 0x1FFFFFFF))
payload = st.binary(min_size=0, max_size=8)
frames = st.builds(
    lambda arb, data, ext, rtr, err: can.Message(arbitration_id=arb if ext else arb & 0x7FF, data=b"" if rtr else data,
                                                 dlc=len(data), is_extended_id=ext, is_remote_frame=rtr,
                                                 is_error_frame=err),
    ids, payload, st.booleans(), st.booleans(), st.booleans())
# ids near our nodes are the interesting ones
near = st.builds(lambda node, cmd, data: can.Message(arbitration_id=node << 5 | cmd, data=data, is_extended_id=False),
                 st.integers(0, 2), st.integers(0, 31), payload)


@settings(max_examples=200, deadline=None)
@given(arb=st.integers(-10, 0x1FFFFFFF), data=payload, rtr=st.booleans())
def test_odrive_decoders_never_raise(arb, data, rtr):
    r = p.decode_frame(arb, data, rtr)
    assert r is None or (0 <= r[0] <= 63 and r[1] in p.DLC)
    hb = p.decode_heartbeat(data)
    assert hb is None or len(data) == 8
    pv = p.decode_encoder_estimates(data)
    assert pv is None or (math.isfinite(pv[0]) and math.isfinite(pv[1]))


@settings(max_examples=150, deadline=None)
@given(batch=st.lists(st.one_of(frames, near), max_size=30))
def test_odrive_poll_and_supervisor_never_raise_and_never_command_non_finite(batch):
    inner = QueueBus()
    bus = CanBus(inner, ODriveDrive.filters((0, 1)))
    drive = ODriveDrive(bus, (0, 1), wheel_rate_max=3.0)
    sup = DriveSupervisor(drive, bus.stats)
    sup.start(0)
    for m in batch:
        inner.feed(m)
    sup.poll(10_000_000)
    sup.command(10_000_000, 1.0, -1.0)
    fb = drive.feedback
    assert all(math.isnan(v) or math.isfinite(v) for v in fb.pos + fb.vel)
    for m in inner.sent:
        if m.arbitration_id & 0x1F == p.SET_INPUT_VEL:
            v, tff = p.FLOAT2_FMT.unpack_from(m.data, 0)
            assert math.isfinite(v) and abs(v) <= 3.0 / (2 * math.pi) + 1e-6 and tff == 0.0
    st_ = bus.stats
    counted = st_.rx + st_.filtered + st_.error_frames
    assert counted == len(batch)


@settings(max_examples=150, deadline=None)
@given(batch=st.lists(st.one_of(frames, near), max_size=30))
def test_odrive_emulator_never_raises_and_stays_finite(batch):
    ax = ODriveAxisEmulator(1)
    t = 0
    for m in batch:
        t += 1_000_000
        if not m.is_error_frame and (m.arbitration_id >> 5) == 1:
            ax.handle(m, t)
        ax.update(t)
    assert math.isfinite(ax.velocity_command)
    assert len(ax.due_frames(t, 0.0, 0.0)) == 2


# -- CiA 402 -----------------------------------------------------------------------------
import uuid  # noqa: E402

import pytest  # noqa: E402

from ddr_pursuit.bridge.can import cia402_protocol as c  # noqa: E402
from ddr_pursuit.sim.drives.cia402_node import next_state  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(data=payload, sw=st.integers(0, 0xFFFF))
def test_cia402_decoders_never_raise(data, sw):
    for dec, n in ((c.decode_tpdo1, 6), (c.decode_tpdo2, 5), (c.decode_heartbeat, 1), (c.decode_emcy, 8)):
        r = dec(data)
        assert (r is None) == (len(data) != n)
    assert 0 <= c.state_of(sw) <= c.FAULT


@settings(max_examples=200, deadline=None)
@given(state=st.integers(0, 7), cw=st.integers(0, 0xFFFF), prev=st.integers(0, 0xFFFF))
def test_cia402_drive_state_machine_stays_in_range(state, cw, prev):
    new = next_state(state, cw, prev)
    assert 0 <= new <= c.FAULT
    if state == c.FAULT:
        assert new in (c.FAULT, c.SWITCH_ON_DISABLED)
    if new == c.OPERATION_ENABLED:
        assert state in (c.SWITCHED_ON, c.OPERATION_ENABLED)  # never straight from power-off


@pytest.fixture(scope="module")
def cia402_pair():
    """One master + emulator pair for the module; the frames are handed to the callbacks directly."""
    from ddr_pursuit.bridge.can.bus import open_bus
    from ddr_pursuit.bridge.can.cia402 import CiA402Drive
    from ddr_pursuit.sim.drives.cia402_node import CiA402Emulators
    ch = f"virtual:prop-{uuid.uuid4().hex[:8]}"
    bus = open_bus(ch, CiA402Drive.filters((1, 2)))
    dbus = open_bus(ch, CiA402Emulators.filters((1, 2)))
    drive, em = CiA402Drive(bus, (1, 2)), CiA402Emulators(dbus, (1, 2))
    yield drive, em
    drive.close()
    em.close()
    bus.shutdown()
    dbus.shutdown()


#: the ids our callbacks subscribe to for nodes 1 and 2 (EMCY, TPDO1, TPDO2, heartbeat; RPDO1 drive side)
_CIA_IDS = [base + n for base in (0x080, 0x180, 0x280, 0x700, 0x200) for n in (1, 2)]


def _ours(cb) -> bool:
    return getattr(cb, "__module__", "") in ("ddr_pursuit.bridge.can.cia402", "ddr_pursuit.sim.drives.cia402_node")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(batch=st.lists(st.tuples(st.one_of(st.sampled_from(_CIA_IDS), st.integers(0, 0x7FF)), payload), max_size=20))
def test_cia402_callbacks_never_raise(cia402_pair, batch):
    drive, em = cia402_pair
    for arb, data in batch:
        # what canopen's Notifier would call for this id (ours only; canopen guards its own)
        for net in (drive.network, em.network):
            for cb in list(net.subscribers.get(arb, ())):
                if _ours(cb):
                    cb(arb, bytes(data), 0.0)
    assert all(any(_ours(cb) for cb in net.subscribers.get(i, ())) for i in _CIA_IDS
               for net in (drive.network, em.network) if i in net.subscribers)
    drive.poll(1)
    drive.health(1)
    assert drive.send_wheel_rates(1.0, -1.0) in (True, False)
    em.update(2)
    assert all(abs(v) < 1e12 for v in em.wheel_commands())
