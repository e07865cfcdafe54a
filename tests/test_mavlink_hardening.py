"""Issue 15, MAVLink: forged, replayed and unsigned steering input; udpin answers the autopilot only;
ids checked at construction; junk datagrams never crash nor make an out-of-range setpoint.

The independent signer is pymavlink's own generated ``common`` dialect (``sign_packet``); the
receiver is ours (:func:`bridge.mavlink.signing.harden_signing` replaces only the *check*).
"""
import math
import select
import socket
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as independent

from ddr_pursuit.bridge.mavlink.bridge import HALT_NO_HEARTBEAT, MavlinkBridge
from ddr_pursuit.bridge.mavlink.dialect import mavlink, new_parser
from ddr_pursuit.bridge.mavlink.inputs import NEVER, InputState
from ddr_pursuit.bridge.mavlink.link import MavlinkLink, check_id
from ddr_pursuit.bridge.mavlink.setpoint import SetpointWriter
from ddr_pursuit.bridge.mavlink.signing import STEERING_MSG_IDS, SigningPolicy, harden_signing
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import TrackParams

KEY = bytes(range(40, 72))
AP, EV = 1, 2
PRM = TrackParams(vp_max=1.0, ve_max=0.3, b=0.25, L=1.0)
S = 1_000_000_000
_EPOCH_2015 = 1420070400


def signing_clock(offset_s: float = 0.0) -> int:
    """A MAVLink signing timestamp [10 us since 2015-01-01] ``offset_s`` [s] from now."""
    return int((time.time() + offset_s - _EPOCH_2015) * 1e5)


def signer(sysid=AP, compid=1, key=KEY, offset_s=0.0, link_id=0):
    """pymavlink's own encoder, signing with ``key`` (None: unsigned)."""
    tx = independent.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        tx.signing.secret_key, tx.signing.sign_outgoing, tx.signing.link_id = key, True, link_id
        tx.signing.timestamp = signing_clock(offset_s)
    return tx


def receiver(require_signed_inputs=True):
    """Our receive side exactly as MavlinkLink sets it up (policy + hardened check)."""
    rx = new_parser()
    pol = SigningPolicy(require_signed_inputs)
    rx.signing.secret_key = KEY
    rx.signing.allow_unsigned_callback = pol
    rx.signing.timestamp = signing_clock()
    harden_signing(rx, pol)
    return InputState(AP, EV, parser=rx, policy=pol)


# one message of every steering type, with the field that shows whether it was applied
def _hb(t):
    return independent.MAVLink_heartbeat_message(10, 3, 129, 15, 4, 3)


def _lpn(t):
    return independent.MAVLink_local_position_ned_message(t, 5.0, 6.0, 0, 0, 0, 0)


def _att(t):
    return independent.MAVLink_attitude_message(t, 0, 0, 0.5, 0, 0, 0)


def _odo(t):
    return independent.MAVLink_odometry_message(t * 1000, 1, 12, 5.0, 6.0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0,
                                                [0.0] * 21, [0.0] * 21)


def _origin(t):
    return independent.MAVLink_gps_global_origin_message(-353632620, 1491652370, 0, 0)


def _gpi(t):
    return independent.MAVLink_global_position_int_message(t, -353632000, 1491652000, 0, 0, 0, 0, 0, 0)


def _ft(t):
    return independent.MAVLink_follow_target_message(t, 1, -353632000, 1491652000, 0.0, [0.0] * 3, [0.0] * 3,
                                                     [1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3, 0)


def _lpn_ev(t):
    return _lpn(t)


#: name -> (message factory, sender sysid, "was it applied?")
STEERING = {
    "HEARTBEAT": (_hb, AP, lambda s: s.hb_ns != NEVER),
    "LOCAL_POSITION_NED": (_lpn, AP, lambda s: s.pos_ns != NEVER),
    "ATTITUDE": (_att, AP, lambda s: s.att_ns != NEVER),
    "ODOMETRY": (_odo, AP, lambda s: s.pos_ns != NEVER),
    "GPS_GLOBAL_ORIGIN": (_origin, AP, lambda s: s.lat0 is not None),
    "evader LOCAL_POSITION_NED": (_lpn_ev, EV, lambda s: s.ev_ns != NEVER),
    "evader GLOBAL_POSITION_INT": (_gpi, EV, lambda s: s.ev_ns != NEVER),
    "evader FOLLOW_TARGET": (_ft, EV, lambda s: s.ev_ns != NEVER),
}


def _prime_origin(s):
    """The evader's global messages need an origin first (sent validly signed)."""
    s.feed(_origin(0).pack(signer()), 1)
    assert s.lat0 is not None


def _fresh_state(name):
    s = receiver()
    if name.startswith("evader G") or name.startswith("evader F"):
        _prime_origin(s)
    return s


def test_the_steering_set_covers_every_message_the_decoder_reads():
    ids = {getattr(mavlink, "MAVLINK_MSG_ID_" + n.split()[-1]) for n in STEERING}
    assert ids == set(STEERING_MSG_IDS)


@pytest.mark.parametrize("name", sorted(STEERING))
def test_validly_signed_steering_input_is_applied(name):
    make, sysid, applied = STEERING[name]
    s = _fresh_state(name)
    s.feed(make(1000).pack(signer(sysid)), 5)
    assert applied(s)


@pytest.mark.parametrize("name", sorted(STEERING))
def test_unsigned_steering_input_is_refused_and_counted(name):
    make, sysid, applied = STEERING[name]
    s = _fresh_state(name)
    before = s.stats.msgs_in
    for k in range(5):
        s.feed(make(1000 + k).pack(signer(sysid, key=None)), 5 + k)
    assert not applied(s) if name != "GPS_GLOBAL_ORIGIN" else s.lat0 is None
    assert s.stats.rejected_inputs == 5 and s.stats.msgs_in == before


@pytest.mark.parametrize("name", sorted(STEERING))
def test_forged_steering_input_is_refused_and_counted(name):
    make, sysid, applied = STEERING[name]
    s = _fresh_state(name)
    before = s.stats.msgs_in
    for k in range(5):  # the wrong key, and a far-future timestamp
        s.feed(make(1000 + k).pack(signer(sysid, key=bytes(32), offset_s=1e6)), 5 + k)
    assert not applied(s) if name != "GPS_GLOBAL_ORIGIN" else s.lat0 is None
    assert s.stats.rejected_inputs == 5 and s.stats.bad_signatures == 5 and s.stats.msgs_in == before
    s.feed(make(2000).pack(signer(sysid)), 50)  # ... and the genuine stream is not locked out by it
    assert applied(s)


@pytest.mark.parametrize("name", sorted(STEERING))
def test_replayed_signed_steering_input_is_refused_now_and_7_s_later(name):
    make, sysid, applied = STEERING[name]
    s = _fresh_state(name)
    pkt = make(1000).pack(signer(sysid))
    s.feed(pkt, 5)
    assert applied(s)
    before = s.stats.msgs_in
    s.feed(pkt, 6)
    s.feed(pkt, 6 + 7 * S)
    assert s.stats.replays == 2 and s.stats.rejected_inputs == 2 and s.stats.msgs_in == before


def test_a_new_signed_stream_from_more_than_60_s_ago_is_a_replay():
    s = receiver()
    s.feed(_lpn(1000).pack(signer(offset_s=-120.0)), 5)
    assert s.pos_ns == NEVER and s.stats.replays == 1 and s.stats.rejected_inputs == 1
    s.feed(_lpn(1001).pack(signer(sysid=AP, compid=1, offset_s=-30.0, link_id=3)), 6)  # 30 s: clock skew, fine
    assert s.pos_ns == 6


def test_a_signed_pose_from_another_component_of_the_autopilots_system_is_not_the_pose():
    s = receiver()
    s.feed(_lpn(1000).pack(signer(AP, compid=99)), 5)
    s.feed(_att(1000).pack(signer(AP, compid=99)), 5)
    s.feed(_hb(0).pack(signer(AP, compid=99)), 5)
    assert s.pos_ns == NEVER and s.att_ns == NEVER and s.hb_ns == NEVER


def test_unsigned_heartbeat_claiming_guided_does_not_hold_off_the_heartbeat_loss_halt():
    link = MemLink(key=KEY)
    try:
        b = _bridge(link)
        link.queue(_hb(0).pack(signer()))
        b.tick(0)
        assert b.inputs.hb_ns == 0
        for k in range(1, 5):  # the autopilot's signed heartbeats stop; a forger claims GUIDED, unsigned
            link.queue(_hb(0).pack(signer(key=None)), _hb(0).pack(signer(key=bytes(32))))
            b.tick(k * S)
        assert b.halt == HALT_NO_HEARTBEAT and b.stats.rejected_inputs == 8
    finally:
        link.close()


# -- unsigned link: sender-time replays ----------------------------------------------------------------
def _stream(s, t0_ms, t1_ms, dt_ms, x=1.0):
    for t in range(t0_ms, t1_ms, dt_ms):
        s.feed(_lpn(t).pack(signer(key=None)), t * 1_000_000)


def test_unsigned_replay_of_7_s_old_positions_is_dropped_while_the_stream_goes_on():
    s = InputState(AP, EV)
    old = [independent.MAVLink_local_position_ned_message(t, 90.0, 90.0, 0, 0, 0, 0).pack(signer(key=None))
           for t in range(0, 3000, 20)]
    accepted_old = 0
    for k, t in enumerate(range(10_000, 13_000, 20)):        # genuine 50 Hz stream at sender t = 10 .. 13 s
        s.feed(_lpn(t).pack(signer(key=None)), t * 1_000_000)
        s.feed(old[k], t * 1_000_000 + 1)                     # the attacker replays t = 0 .. 3 s (7+ s old)
        accepted_old += s.x == 90.0
    assert accepted_old == 0 and s.stats.replays_dropped == len(old)


def test_a_sender_reboot_after_silence_is_still_followed():
    s = InputState(AP, EV)
    _stream(s, 10_000, 11_000, 20)
    s.feed(_lpn(500).pack(signer(key=None)), 11_000 * 1_000_000 + 2 * S)  # 2 s silent, then from 0.5 s
    assert s.pos_ns == 11_000 * 1_000_000 + 2 * S and s.stats.replays_dropped == 0


def test_a_forged_future_sample_on_an_unsigned_link_costs_at_most_a_second_of_pose():
    # the documented price of the reboot rule: the genuine stream is refused until 1 s after the forgery
    s = InputState(AP, EV)
    _stream(s, 10_000, 11_000, 20)
    s.feed(_lpn(2 ** 32 - 1).pack(signer(key=None)), 11_000 * 1_000_000)
    refused_until = None
    for t in range(11_000, 13_000, 20):
        s.feed(_lpn(t).pack(signer(key=None)), t * 1_000_000 + 1)
        if s.pos_ns == t * 1_000_000 + 1 and refused_until is None:
            refused_until = t
    assert refused_until is not None and 12_000 <= refused_until <= 12_020


# -- ids ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw", [dict(target_component=300), dict(target_component=-5), dict(target_system=256),
                                dict(target_system=0), dict(evader_system=-1), dict(target_component=1.5),
                                dict(target_component=True), dict(target_component="1")])
def test_out_of_range_ids_are_refused_at_construction(kw):
    link = MemLink()
    try:
        with pytest.raises(ParameterError) as e:
            _bridge(link, **kw)
        assert isinstance(e.value, ValueError)
        assert link.sent == []
    finally:
        link.close()


@pytest.mark.parametrize("kw", [dict(source_system=0), dict(source_system=256), dict(source_component=256),
                                dict(link_id=-1), dict(link_id=256)])
def test_out_of_range_link_ids_are_refused(kw):
    with pytest.raises(ParameterError):
        MavlinkLink("udpin:127.0.0.1:0", **kw)


@settings(max_examples=60, deadline=None)
@given(sysid=st.integers(0, 255), compid=st.integers(0, 255))
def test_a_stop_setpoint_packs_for_every_valid_id(sysid, compid):
    w = SetpointWriter(PRM.robot, sysid, compid)
    buf = w.fill_stop(2 ** 40).pack(new_parser(1, 191))   # time_boot_ms wraps, never overflows
    m = independent.MAVLink(None).decode(bytearray(buf))
    assert (m.target_system, m.target_component, m.vx, m.yaw_rate) == (sysid, compid, 0.0, 0.0)


def test_check_id_accepts_numpy_integers():
    np = pytest.importorskip("numpy")
    assert check_id("x", np.uint8(7)) == 7


# -- udpin: answer the autopilot only ------------------------------------------------------------------
def _udp():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def _received(sock):
    n = 0
    while True:
        try:
            sock.recvfrom(65535)
        except BlockingIOError:
            return n
        n += 1


def _pump(b, now):
    select.select([b.link.conn.port], [], [], 0.05)
    b.tick(now)


@pytest.mark.parametrize("peer", [None, "configured"])
def test_udpin_answers_only_the_autopilot_not_every_sender(peer):
    ap = _udp()
    spammers = [_udp() for _ in range(40)]
    ap_addr = ap.getsockname()
    link = MavlinkLink("udpin:127.0.0.1:0", peer=f"{ap_addr[0]}:{ap_addr[1]}" if peer else None)
    dest = ("127.0.0.1", link.local_port)
    try:
        b = _bridge(link)
        junk = _lpn(5).pack(signer(key=None))
        for sp in spammers:       # every spammer speaks first, some with a heartbeat of a GCS
            sp.sendto(junk, dest)
            sp.sendto(independent.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(signer(255, 190, None)), dest)
        for k in range(10):
            _pump(b, k * 20_000_000)
        if peer is None:
            assert _received(ap) == 0 and b.stats.unsent_no_peer > 0   # nobody to answer yet
        for k in range(10, 30):
            ap.sendto(_hb(0).pack(signer(key=None)), dest)
            for sp in spammers[:5]:
                sp.sendto(junk, dest)
            _pump(b, k * 20_000_000)
        time.sleep(0.05)
        assert sum(_received(sp) for sp in spammers) == 0
        assert _received(ap) >= 20
    finally:
        link.close()
        ap.close()
        for sp in spammers:
            sp.close()


def test_a_configured_peer_is_kept_even_when_the_heartbeat_comes_from_elsewhere():
    ap, other = _udp(), _udp()
    link = MavlinkLink("udpin:127.0.0.1:0", peer=f"127.0.0.1:{other.getsockname()[1]}")
    try:
        b = _bridge(link)
        for k in range(5):
            ap.sendto(_hb(0).pack(signer(key=None)), ("127.0.0.1", link.local_port))
            _pump(b, k * 20_000_000)
        time.sleep(0.05)
        assert _received(ap) == 0 and _received(other) >= 5
    finally:
        link.close()
        ap.close()
        other.close()


def test_a_peer_needs_a_listening_link_and_a_valid_address():
    with pytest.raises(ParameterError):
        MavlinkLink("udpout:127.0.0.1:9", peer="127.0.0.1:9")
    for bad in ("127.0.0.1", "127.0.0.1:0", "127.0.0.1:70000", "a b:1"):
        with pytest.raises(ParameterError):
            MavlinkLink("udpin:127.0.0.1:0", peer=bad)


# -- fuzz: junk datagrams through the whole bridge -----------------------------------------------------
class MemLink(MavlinkLink):
    """A signed/unsigned MavlinkLink whose datagrams come from the test and whose setpoints are recorded."""

    def __init__(self, key=None):
        super().__init__("udpin:127.0.0.1:0", key=key)
        self.q = []
        self.sent = []
        if key is not None:
            self.mav.signing.timestamp = signing_clock()

    def queue(self, *datagrams):
        self.q.extend(datagrams)

    def read_chunks(self, max_chunks=64):
        q, self.q = self.q, []
        yield from q

    def send(self, msg):
        if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            self.sent.append((msg.vx, msg.vy, msg.yaw_rate, msg.type_mask))


def _bridge(link, **kw):
    c = PursuitController(mode="track", track=PRM, input_timeout_s=10.0).configure()
    c.activate()
    kw.setdefault("require_guided", False)
    return MavlinkBridge(link, c, PRM.robot, **kw)


_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32)
_SYS = st.sampled_from([AP, EV, 0, 3, 255])


@st.composite
def datagrams(draw):
    """One datagram: random bytes, or a (possibly signed, possibly corrupted) steering packet with any fields."""
    kind = draw(st.integers(0, 5))
    if kind == 0:
        return draw(st.binary(max_size=300))
    t = draw(st.integers(0, 2 ** 32 - 1))
    x, y, yaw = draw(_FLOATS), draw(_FLOATS), draw(_FLOATS)
    msgs = [independent.MAVLink_local_position_ned_message(t, x, y, 0, 0, 0, 0),
            independent.MAVLink_attitude_message(t, 0, 0, yaw, 0, 0, 0),
            independent.MAVLink_heartbeat_message(draw(st.integers(0, 255)), draw(st.integers(0, 255)), 0,
                                                  draw(st.integers(0, 2 ** 32 - 1)), 4, 3),
            independent.MAVLink_global_position_int_message(t, draw(st.integers(-2 ** 31, 2 ** 31 - 1)),
                                                            draw(st.integers(-2 ** 31, 2 ** 31 - 1)), 0, 0, 0, 0, 0, 0),
            independent.MAVLink_gps_global_origin_message(draw(st.integers(-2 ** 31, 2 ** 31 - 1)),
                                                          draw(st.integers(-2 ** 31, 2 ** 31 - 1)), 0, 0)]
    m = msgs[kind - 1]
    key = draw(st.sampled_from([None, KEY, bytes(32)]))
    tx = signer(draw(_SYS), draw(st.sampled_from([1, 99])), key, draw(st.sampled_from([0, -120, 1e5])))
    buf = bytearray(m.pack(tx))
    if draw(st.booleans()):
        i = draw(st.integers(0, len(buf) - 1))
        buf[i] ^= draw(st.integers(1, 255))
    return bytes(buf)


def _in_range(vx, vy, yaw_rate):
    return (math.isfinite(vx) and math.isfinite(yaw_rate) and vy == 0.0 and abs(vx) <= PRM.vp_max + 1e-9
            and abs(yaw_rate) <= PRM.vp_max / PRM.b + 1e-9)


FUZZ_TALLY = {"datagrams": 0, "setpoints": 0, "bad_setpoints": 0}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(datagrams(), min_size=1, max_size=25), st.booleans())
def test_fuzzed_datagrams_never_raise_nor_make_an_out_of_range_setpoint(dgrams, signed):
    link = MemLink(key=KEY if signed else None)
    try:
        b = _bridge(link)
        for k, d in enumerate(dgrams):
            link.queue(d)
            b.tick(k * 10_000_000)
        b.stop(len(dgrams) * 10_000_000)
    finally:
        link.close()
    FUZZ_TALLY["datagrams"] += len(dgrams)
    FUZZ_TALLY["setpoints"] += len(link.sent)
    bad = [s for s in link.sent if not _in_range(*s[:3])]
    FUZZ_TALLY["bad_setpoints"] += len(bad)
    assert not bad
    assert link.sent[-1][:3] == (0.0, 0.0, 0.0)   # the stop


# -- issue 23 item 2: the udpin peer is locked, the socket exclusive -----------------------------------------
def test_a_relayed_signed_heartbeat_neither_moves_the_peer_nor_makes_the_original_a_replay():
    """A relay copies the autopilot's genuine signed heartbeat and sends it from its own port just before the
    original. The peer stays the autopilot's, every setpoint (and the stop) goes there, the original is taken."""
    ap, relay = _udp(), _udp()
    link = MavlinkLink("udpin:127.0.0.1:0", key=KEY)
    dest = ("127.0.0.1", link.local_port)
    tx = signer()
    try:
        b = _bridge(link)
        ap.sendto(_hb(0).pack(tx), dest)                     # the connect: the peer locks on the autopilot
        _pump(b, 0)
        assert link.peer == ap.getsockname()
        for k in range(1, 20):
            genuine = _hb(0).pack(tx)
            relay.sendto(genuine, dest)                      # the copy first ...
            ap.sendto(genuine, dest)                         # ... then the original
            _pump(b, k * 20_000_000)
        b.stop(20 * 20_000_000)
        time.sleep(0.05)
        assert link.peer == ap.getsockname()
        assert _received(relay) == 0 and _received(ap) >= 20
        assert b.stats.foreign_datagrams == 19 and b.stats.replays == 0
        assert b.stats.heartbeats_in == 20                   # every original accepted
    finally:
        link.close()
        ap.close()
        relay.close()


def test_a_configured_peer_is_the_only_address_read():
    ap, other = _udp(), _udp()
    link = MavlinkLink("udpin:127.0.0.1:0", peer=f"localhost:{ap.getsockname()[1]}")   # a name, resolved once
    dest = ("127.0.0.1", link.local_port)
    try:
        b = _bridge(link)
        for k in range(5):
            other.sendto(_hb(0).pack(signer(key=None)), dest)
            _pump(b, k * 20_000_000)
        assert b.stats.heartbeats_in == 0 and b.stats.foreign_datagrams == 5
        ap.sendto(_hb(0).pack(signer(key=None)), dest)
        _pump(b, 5 * 20_000_000)
        assert b.stats.heartbeats_in == 1
    finally:
        link.close()
        ap.close()
        other.close()


@pytest.mark.parametrize("option", [socket.SO_REUSEADDR, socket.SO_REUSEPORT])
def test_the_listening_socket_is_exclusive(option):
    """pymavlink binds udpin with SO_REUSEADDR: a second socket with it could take the autopilot's datagrams."""
    link = MavlinkLink("udpin:127.0.0.1:0")
    thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        thief.setsockopt(socket.SOL_SOCKET, option, 1)
        with pytest.raises(OSError):
            thief.bind(("127.0.0.1", link.local_port))
    finally:
        thief.close()
        link.close()
