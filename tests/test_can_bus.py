"""Bus factory, filters, counters, frame bits and bus load."""
import uuid

import can
import pytest
from rigs import QueueBus, frame

from ddr_pursuit.bridge.can.bus import BusSpecError, CanBus, CanSendError, open_bus, parse_bus_spec, send_ok
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.stats import BusStats, frame_bits, frame_bits_worst


@pytest.mark.parametrize("text", ["vcan0", "socketcan:", ":vcan0", "nosuch:x", "", None])
def test_bad_bus_specs_are_refused(text):
    with pytest.raises(BusSpecError):
        parse_bus_spec(text)


def test_bus_spec_parses_interface_and_channel():
    s = parse_bus_spec("socketcan:can0")
    assert (s.interface, s.channel, str(s)) == ("socketcan", "can0", "socketcan:can0")
    assert parse_bus_spec("virtual:a:b").channel == "a:b"
    with pytest.raises(BusSpecError):
        parse_bus_spec("virtual:x", bitrate=5)


def test_bus_spec_error_is_a_value_error():
    assert issubclass(BusSpecError, ValueError)


def test_frame_bits_formula():
    assert frame_bits(0) == 47 and frame_bits(8) == 111
    assert frame_bits(8, extended=True) == 131
    # worst-case stuffing: standard 8-byte frame = 111 + floor((34+64-1)/4) = 135
    assert frame_bits_worst(8) == 135


def test_load_accounting_counts_sent_and_received_bits():
    st = BusStats(bitrate=500_000)
    st.count_frame(frame(0x2D, bytes(8)), sent=True)
    st.count_frame(frame(0x21, bytes(8)), sent=False)
    st.count_frame(can.Message(arbitration_id=0x29, is_remote_frame=True, dlc=8, is_extended_id=False), sent=True)
    assert st.bits == 111 + 111 + 47
    assert st.load(0.001) == pytest.approx(269 / 500.0)
    assert st.load(0.0) == 0.0
    d = st.as_dict(1.0)
    assert d["tx"] == 2 and d["rx"] == 1 and d["bits_per_s"] == 269


def test_filters_accept_configured_nodes_and_error_frames_on_virtual():
    ch = f"virtual:f-{uuid.uuid4().hex[:8]}"
    with open_bus(ch, ODriveDrive.filters((0, 1))) as a, open_bus(ch) as b:
        for arb in (0x009, 0x029, 0x049, 0x7FF):
            b.send(frame(arb, bytes(8)))
        b.send(can.Message(arbitration_id=0x009, data=bytes(8), is_extended_id=True))
        b.send(can.Message(arbitration_id=0x40, is_error_frame=True))
        got = list(a.drain())
        assert [m.arbitration_id for m in got if not m.is_error_frame] == [0x009, 0x029]
        assert a.stats.filtered == 3 and a.stats.error_frames == 1 and a.stats.bus_off == 1
        assert a.stats.rx == 2 and b.stats.tx == 6


def test_shutdown_is_idempotent_and_context_managed():
    bus = open_bus(f"virtual:s-{uuid.uuid4().hex[:8]}")
    with bus:
        pass
    bus.shutdown()
    bus.shutdown()
    assert bus.inner._is_shutdown


def test_failed_send_raises_a_can_error_and_is_counted():
    inner = QueueBus(fail_send=True)
    bus = CanBus(inner)
    with pytest.raises(CanSendError) as e:
        bus.send(frame(0x2D, bytes(8)))
    assert isinstance(e.value, can.CanOperationError)
    assert bus.stats.tx_failed == 1 and bus.stats.tx == 0
    assert send_ok(bus, frame(0x2D, bytes(8))) is False and bus.stats.tx_failed == 2
    bus.shutdown()


def test_send_after_shutdown_raises_so_canopen_sees_it():
    bus = CanBus(QueueBus())
    bus.shutdown()
    with pytest.raises(CanSendError):
        bus.send(frame(0x2D, bytes(8)))


def test_socketcan_filters_go_to_the_kernel(monkeypatch):
    seen = {}

    def fake_bus(**kw):
        seen.update(kw)
        return QueueBus()
    monkeypatch.setattr(can, "Bus", fake_bus)
    bus = open_bus("socketcan:vcan0", ODriveDrive.filters((0, 1)))
    assert seen["can_filters"] == [{"can_id": 0, "can_mask": 0x7E0, "extended": False},
                                   {"can_id": 0x20, "can_mask": 0x7E0, "extended": False}]
    assert "bitrate" not in seen
    bus.shutdown()
