"""ODrive CAN Simple: hot-path packing == cantools with our DBC, and the DBC itself."""
import math
import struct

import can
import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigs import arm_odrive_by_hand, odrive_heartbeat

from ddr_pursuit.bridge.can import odrive_protocol as p
from ddr_pursuit.bridge.can.bus import CanBus
from ddr_pursuit.bridge.can.odrive import ODriveDrive
from ddr_pursuit.bridge.can.odrive_dbc import DBC_PATH, dbc_text

DB = cantools.database.load_file(str(DBC_PATH))


class _Capture(can.BusABC):
    """A backend that keeps what was sent (no threads, no channel)."""

    def __init__(self):
        self.sent = []
        self.channel_info = "capture"
        super().__init__(channel="capture")

    def send(self, msg, timeout=None):
        self.sent.append(can.Message(arbitration_id=msg.arbitration_id, data=bytes(msg.data),
                                     is_extended_id=msg.is_extended_id))

    def _recv_internal(self, timeout):
        return None, False


def _drive(nodes=(0, 1), **kw):
    inner = _Capture()
    return ODriveDrive(CanBus(inner), nodes, **kw), inner


def test_shipped_dbc_is_the_generated_one():
    assert DBC_PATH.read_text() == dbc_text()


def test_set_input_vel_example_from_the_protocol_docs():
    # node 1, (-2.5 rev/s, 0.25 Nm) -> id 0x02D, 00 00 20 c0 00 00 80 3e
    msg = DB.get_message_by_frame_id(0x02D)
    assert msg.name == "Axis1_Set_Input_Vel"
    assert msg.encode({"Input_Vel": -2.5, "Input_Torque_FF": 0.25}) == bytes.fromhex("000020c00000803e")
    assert msg.get_signal_by_name("Input_Vel").unit == "rev/s"
    assert msg.get_signal_by_name("Input_Torque_FF").unit == "Nm"


@settings(max_examples=150, deadline=None)
@given(node=st.integers(0, 63), w=st.floats(-50.0, 50.0, allow_nan=False), sign=st.sampled_from([1.0, -1.0]))
def test_hot_path_set_input_vel_is_byte_equal_to_cantools(node, w, sign):
    other = (node + 1) % 64
    drive, inner = _drive((node, other), wheel_rate_max=60.0, directions=(sign, 1.0))
    drive.send_wheel_rates(w, 0.0)
    sent = inner.sent[0]
    assert sent.arbitration_id == p.arb_id(node, p.SET_INPUT_VEL)
    rev_s = struct.unpack("<f", struct.pack("<f", w * sign / (2 * math.pi)))[0]
    ref = DB.get_message_by_frame_id(sent.arbitration_id).encode({"Input_Vel": rev_s, "Input_Torque_FF": 0.0})
    assert bytes(sent.data) == ref


def test_arm_frames_are_byte_equal_to_cantools():
    """Every arming frame, through the version check and the watchdog probe, as the DBC encodes it."""
    drive, inner = _drive((3, 4))
    drive.arm(0)
    for node in (3, 4):  # Get_Version: a data frame with DLC 0 (ODrive's examples/can_param_access.py)
        assert any(m.arbitration_id == p.arb_id(node, p.GET_VERSION) and len(m.data) == 0 for m in inner.sent)
    t = [0]
    queued = []

    def step():
        t[0] += 10_000_000
        drive.poll(t[0])

    drive.bus.inner.recv = lambda timeout=None: queued.pop(0) if queued else None
    drive.bus.inner._recv_internal = lambda timeout: ((queued.pop(0) if queued else None), False)
    arm_odrive_by_hand(queued.append, step, lambda: [queued.append(odrive_heartbeat(n)) for n in (3, 4)], (3, 4))
    assert drive.armed
    by_id = {(m.arbitration_id): bytes(m.data) for m in inner.sent}
    for node in (3, 4):
        assert by_id[p.arb_id(node, p.SET_AXIS_STATE)] == DB.get_message_by_name(f"Axis{node}_Set_Axis_State").encode(
            {"Axis_Requested_State": "CLOSED_LOOP_CONTROL"})
        assert len(by_id[p.arb_id(node, p.SET_AXIS_STATE)]) == 8   # the DBCs' DLC (0.5.6 and 0.6), not 4
        assert by_id[p.arb_id(node, p.SET_CONTROLLER_MODE)] == DB.get_message_by_name(
            f"Axis{node}_Set_Controller_Mode").encode({"Control_Mode": "VELOCITY_CONTROL", "Input_Mode": "PASSTHROUGH"})
        assert by_id[p.arb_id(node, p.CLEAR_ERRORS)] == DB.get_message_by_name(f"Axis{node}_Clear_Errors").encode(
            {"Identify": 0})


@settings(max_examples=100, deadline=None)
@given(err=st.integers(0, 2**32 - 1), state=st.integers(0, 14), res=st.integers(0, 255), done=st.integers(0, 1),
       pos=st.floats(-1e6, 1e6, width=32), vel=st.floats(-1e3, 1e3, width=32))
def test_our_decoders_agree_with_cantools(err, state, res, done, pos, vel):
    hb = DB.get_message_by_name("Axis5_Heartbeat")
    data = hb.encode({"Axis_Error": err, "Axis_State": state, "Procedure_Result": res, "Trajectory_Done_Flag": done})
    assert p.decode_heartbeat(data) == (err, state, res, done)
    enc = DB.get_message_by_name("Axis5_Get_Encoder_Estimates")
    data = enc.encode({"Pos_Estimate": pos, "Vel_Estimate": vel})
    assert p.decode_encoder_estimates(data) == (pos, vel)
    ref = enc.decode(data)
    assert p.decode_frame(enc.frame_id, data) == (5, p.GET_ENCODER_ESTIMATES, (ref["Pos_Estimate"], ref["Vel_Estimate"]))


def test_clipping_and_non_finite_commands():
    drive, inner = _drive(wheel_rate_max=2.0)
    drive.send_wheel_rates(math.nan, 100.0)
    drive.send_wheel_rates(-math.inf, -100.0)
    vals = [struct.unpack("<ff", m.data)[0] for m in inner.sent]
    assert vals[0] == 0.0 and vals[2] == 0.0
    assert vals[1] == pytest.approx(2.0 / (2 * math.pi), rel=1e-6)
    assert vals[3] == pytest.approx(-2.0 / (2 * math.pi), rel=1e-6)


def test_preallocated_messages_are_reused():
    drive, _ = _drive()
    before = [id(m) for m in drive._vel]
    drive.send_wheel_rates(0.5, 0.5)
    drive.send_wheel_rates(0.6, 0.6)
    assert [id(m) for m in drive._vel] == before


def test_bad_configuration_is_refused():
    from ddr_pursuit.controller.errors import ParameterError
    for nodes in ((1, 1), (0, 64), (-1, 2)):
        with pytest.raises(ParameterError):
            _drive(nodes)
    with pytest.raises(ParameterError):
        _drive(directions=(1.0, 0.5))
    with pytest.raises(ParameterError):
        _drive(wheel_rate_max=math.nan)


def test_candump_output_decodes_with_the_cantools_cli():
    # what the vcan VM records with `candump vcan0` (default format), decoded by cantools' own CLI
    import subprocess
    import sys
    lines = "  vcan0  02D   [8]  00 00 20 C0 00 00 80 3E\n  vcan0  021   [8]  00 00 00 00 08 00 00 00\n"
    out = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DBC_PATH)], input=lines,
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert "Axis1_Set_Input_Vel(" in out and "Input_Vel: -2.5 rev/s" in out and "Input_Torque_FF: 0.25 Nm" in out
    assert "Axis1_Heartbeat(" in out and "Axis_State: CLOSED_LOOP_CONTROL" in out
