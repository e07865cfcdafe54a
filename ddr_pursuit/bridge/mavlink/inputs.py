"""Decoding received MAVLink messages into the loop's inputs, with receive stamps.

Own pose: LOCAL_POSITION_NED (x, y) + ATTITUDE (yaw), or ODOMETRY in
MAV_FRAME_LOCAL_NED, from the autopilot ``target_system``. Evader: from system
``evader_system``: GLOBAL_POSITION_INT or FOLLOW_TARGET (what ArduPilot's Follow mode
uses; FOLLOW_TARGET needs ``est_capabilities`` bit 0), projected
about the EKF origin (GPS_GLOBAL_ORIGIN, or derived from the autopilot's own
GLOBAL_POSITION_INT minus its LOCAL_POSITION_NED). The evader's LOCAL_POSITION_NED
only with ``evader_local``: it is relative to the evader's own EKF origin, so it
is offset unless both vehicles share one (e.g. in a simulator).

When the evader sends both (with ``evader_local``), LOCAL_POSITION_NED wins (GLOBAL_POSITION_INT is
quantised to 1e-7 deg ~ 1.1 cm, and alternating the two sources shakes the
velocity estimate); the global one is used after 1 s without a local one.

Everything is converted to the controller frame (:mod:`.frames`). Every sample
is stamped with the receive time ``now_ns`` [ns] of the bridge's monotonic clock,
which the loop's staleness checks use; a sample whose sender time does not
advance (duplicate or reordered datagram) is dropped so it cannot refresh a
stamp. A sender time that jumps back by more than 5 s is a reboot only if our
own clock confirms it: the stream must have been silent for at least 1 s
(an autopilot takes seconds to boot); otherwise it is an old sample replayed
while the genuine stream goes on, and it is dropped (``replays_dropped``).
On a signed link, signatures with per-stream timestamps (:mod:`.signing`)
stop replays before any of this.

Ages: the rover's LOCAL_POSITION_NED and ATTITUDE carry ``time_boot_ms``, the
autopilot's clock; TIMESYNC (:mod:`.timesync`) measures that clock's offset from
ours by a round trip. Every such sample's age is measured (``pose_ages``, a
:class:`controller.clock_offset.ClockOffset`, uint32 wraps and reboots handled);
once synced the sample is stamped with its capture time on our clock (arrival
minus the age), so the loop's staleness checks and the capture law see how old
it really is. Before the first TIMESYNC answer (or from an autopilot that does
not answer) stamps stay the arrival times and the age reported is the jitter
above the fastest sample. The evader's messages are stamped by another vehicle's
clock, never synced here: their ages (``target_ages``) are that jitter, and the
evader keeps its arrival stamps. ODOMETRY's ``time_usec`` is measured and stamped
the same way when it counts the autopilot's boot clock (the MAVLink spec lets the
sender pick: a value below :data:`EPOCH_US` is time since boot, above it UNIX time,
which is not the clock TIMESYNC measures: such a sample keeps its arrival stamp,
counted in ``odometry_epoch``). ``pos_rx_ns``, ``att_rx_ns`` are the arrival times
whatever the stamp (the lockstep SIL waits on them). Our own clock going back (a
lockstep run on simulated time after a connect on the wall clock: nothing else
does that) is a new clock on our side: the round trips and the ages restart
(``clock_restarts``). ``ages_frozen`` (set when the run stops) ends the measuring:
the stop setpoints that linger after a run (on the wall clock after a lockstep one)
are no part of it; the samples then keep their arrival stamps.

The rover's own pose, heartbeat and origin count only from the autopilot
component ``(target_system, target_component)``. Nothing here raises on any
input: :meth:`InputState.feed` turns any byte string into counters and state.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.clock_offset import REFUSED, ClockOffset, wrap_ms

from .dialect import mavlink, new_parser
from .frames import global_to_ned, ned_to_global, ned_to_plane, yaw_from_quaternion, yaw_ned_to_theta
from .signing import STEERING_MSG_IDS
from .stats import LinkStats
from .timesync import TimeSync

__all__ = ["InputState", "NEVER", "EPOCH_US"]

#: stamp of a value never received [ns]
NEVER = -1

_NAN = math.nan
#: a sender clock going back by more than this may mean it rebooted [ms] ...
_REBOOT_MS = 5000
#: ... if the stream had been silent for at least this long on our clock [ns]
_REBOOT_SILENCE_NS = 1_000_000_000
#: an ODOMETRY ``time_usec`` at or above this is UNIX time, below it time since boot [us] (2001-09-09: no
#: autopilot has been up for 31 years; the MAVLink spec's "infer it from the magnitude")
EPOCH_US = 10**15
#: the evader's global position (1e-7 deg ~ 1.1 cm steps) is used only if no local one came for this long [ns]
_PREFER_LOCAL_NS = 1_000_000_000

_HB = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE
_ODO = mavlink.MAVLINK_MSG_ID_ODOMETRY
_GPI = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_FT = mavlink.MAVLINK_MSG_ID_FOLLOW_TARGET
_ORIGIN = mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN
_BAD = mavlink.MAVLINK_MSG_ID_BAD_DATA
_ACK = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
_PARAM = mavlink.MAVLINK_MSG_ID_PARAM_VALUE
_TEXT = mavlink.MAVLINK_MSG_ID_STATUSTEXT
_SYNC = mavlink.MAVLINK_MSG_ID_TIMESYNC
_MS = 1_000_000
_WRAP32 = 1 << 32
_WRAP_NS = wrap_ms(32)  # time_boot_ms's wrap [ns]
_MIN_PACKET = mavlink.HEADER_LEN_V1 + 2  # the parser's initial expected_length
_UNKNOWN = mavlink.MAVLINK_MSG_ID_UNKNOWN
#: heartbeats from these vehicle types are never "the autopilot"
_NOT_AUTOPILOT = frozenset((mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                            mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB))
#: what every component that is not a flight controller puts in HEARTBEAT.autopilot
_NO_AUTOPILOT = mavlink.MAV_AUTOPILOT_INVALID


def _finite(*v: float) -> bool:
    for a in v:
        if not math.isfinite(a):
            return False
    return True


class InputState:
    """Latest inputs from the link (single writer: the bridge's receive step).

    Controller-frame values: ``x, y`` [m], ``theta`` [rad] of the rover,
    ``ex, ey`` [m] of the evader; NaN until first received. Stamps [ns]:
    ``pos_ns``, ``att_ns``, ``ev_ns``, ``hb_ns`` (autopilot heartbeat), ``NEVER``
    until received. Heartbeat content: ``custom_mode``, ``base_mode``,
    ``autopilot``, ``vehicle_type``.

    Parameters
    ----------
    target_system : int
        The autopilot's system id [-] (1..255).
    target_component : int
        The autopilot's component id [-] (0..255; 1 = MAV_COMP_ID_AUTOPILOT1).
    evader_system : int
        System id publishing the evader [-]; 0 disables evader input.
    stats : LinkStats
        Counters to fill.
    require_signed_inputs : bool
        If True, steering messages (pose, evader, heartbeat, origin) that were
        not validly signed are ignored (counted in ``unsigned_inputs_ignored``).
        A second gate behind the link's :class:`~.signing.SigningPolicy`, which
        already refuses them by default. Only meaningful with signing.
    parser : pymavlink MAVLink, optional
        Parser used by :meth:`feed` (the link passes its own, so signing applies).
    """

    __slots__ = ("target_system", "target_component", "evader_system", "stats", "require_signed", "parser", "policy",
                 "x", "y", "theta", "pos_ns", "att_ns", "ex", "ey", "ev_ns",
                 "hb_ns", "custom_mode", "base_mode", "autopilot", "vehicle_type",
                 "lat0", "lon0", "_own_ned", "_last_ms", "_last_rx", "_ev_local_ns", "streams", "evader_local",
                 "evader_local_ignored", "limits", "texts", "timesync", "pose_ages", "target_ages", "pos_rx_ns",
                 "att_rx_ns", "odometry_epoch", "clock_restarts", "_last_now", "ages_frozen")

    def __init__(self, target_system: int = 1, evader_system: int = 0, stats: LinkStats | None = None,
                 require_signed_inputs: bool = False, parser=None, policy=None, target_component: int = 1,
                 streams=None, evader_local: bool = True, limits=None) -> None:
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.evader_system = int(evader_system)
        self.stats = stats if stats is not None else LinkStats()
        self.require_signed = bool(require_signed_inputs)
        self.parser = parser if parser is not None else new_parser()
        self.policy = policy  # SigningPolicy or None: its counters are mirrored into stats
        self.x = self.y = self.theta = _NAN
        self.ex = self.ey = _NAN
        self.pos_ns = self.att_ns = self.ev_ns = self.hb_ns = NEVER
        self.custom_mode = -1
        self.base_mode = 0
        self.autopilot = -1
        self.vehicle_type = -1
        self.lat0: int | None = None       # EKF origin latitude [1e-7 deg]
        self.lon0: int | None = None       # EKF origin longitude [1e-7 deg]
        self._own_ned = (_NAN, _NAN)       # rover (north, east) [m] at the same time
        self._last_ms: dict = {}           # (sysid, compid, msgid) -> last sender time [ms]
        self._last_rx: dict = {}           # (sysid, compid, msgid) -> our receive time of it [ns]
        self._ev_local_ns = NEVER          # last evader LOCAL_POSITION_NED [ns]
        self.streams = streams             # StreamRequests or None: arrivals and COMMAND_ACKs go there
        self.evader_local = bool(evader_local)
        self.evader_local_ignored = 0      # evader LOCAL_POSITION_NED refused (its own EKF origin) [-]
        self.limits = limits               # VehicleLimits or None: the autopilot's PARAM_VALUEs go there
        self.texts: list[str] = []         # the autopilot's last STATUSTEXTs (at most 8; pre-arm reasons)
        self.timesync = TimeSync(target_system, target_component)
        self.pos_rx_ns = self.att_rx_ns = NEVER  # arrival of the last own position / attitude [ns]
        self.odometry_epoch = 0            # ODOMETRY samples stamped in UNIX time: arrival stamps kept [-]
        self.clock_restarts = 0            # our clock went back (a lockstep start): ages measured afresh [-]
        self._last_now: int | None = None  # the last receive time [ns]
        self.ages_frozen = False           # the run stopped: no more age or time-sync measuring
        self._new_ages()

    def _new_ages(self) -> None:
        """Fresh age estimators (time_boot_ms is a uint32 of ms: wraps after 49.7 days; a reboot is a stamp
        5 s back)."""
        self.pose_ages = ClockOffset("mavlink pose", wrap_ns=wrap_ms(32))
        self.target_ages = ClockOffset("mavlink target", wrap_ns=wrap_ms(32))

    # -- derived --------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        """The autopilot's last heartbeat said armed (MAV_MODE_FLAG_SAFETY_ARMED)."""
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def pose_ns(self) -> int:
        """Stamp of the whole pose: the older of position and attitude [ns]."""
        return self.pos_ns if self.pos_ns < self.att_ns else self.att_ns

    # -- bytes in -------------------------------------------------------------------------
    def feed(self, data: bytes, now_ns: int, datagram: bool = False) -> int:
        """Parse ``data`` (any bytes) and apply every message; returns messages applied.

        Never raises on the content of ``data``: garbage and CRC errors are
        counted in ``stats.bad_data`` / ``stats.crc_errors``. With ``datagram``
        (UDP: every datagram holds whole packets) a partial packet left at the
        end is dropped and counted: carried over, a truncated junk header would
        swallow the start of the next, valid datagram.
        """
        n = 0
        st = self.stats
        st.bytes_in += len(data)
        last = self._last_now
        if last is not None and now_ns < last and not self.ages_frozen:
            self._our_clock_restarted()
        self._last_now = now_ns
        try:
            msgs = self.parser.parse_buffer(data)
        except Exception:  # pymavlink raises only without robust parsing; count, never die
            st.bad_data += 1
            self.parser.buf = bytearray()
            self.parser.buf_index = 0
            msgs = None
        while msgs:
            for m in msgs:
                n += self.handle(m, now_ns)
            try:
                msgs = self.parser.parse_buffer(b"")
            except Exception:
                st.bad_data += 1
                msgs = None
        if datagram:
            p = self.parser
            if len(p.buf) - p.buf_index > 0:
                st.bad_data += 1
                p.buf = bytearray()
                p.buf_index = 0
                p.expected_length = _MIN_PACKET
        pol = self.policy
        if pol is not None:
            st.rejected_unsigned = pol.rejected
            st.accepted_unsigned = pol.accepted_unsigned
            st.rejected_inputs = pol.rejected_inputs
            st.bad_signatures = pol.bad_signatures
            st.replays = pol.replays
        return n

    def _our_clock_restarted(self) -> None:
        """Our receive clock went back (a lockstep session's simulated time after a wall-clock connect): the
        round trips and the ages were measured against the old clock; measure both again."""
        self.clock_restarts += 1
        self.timesync.forget()
        self._new_ages()

    # -- messages in ----------------------------------------------------------------------
    def _fresh(self, m, mid: int, t_ms: int, now_ns: int) -> bool:
        """False for a sample whose sender time did not advance (duplicate / reordered / replayed)."""
        key = (m.get_srcSystem(), m.get_srcComponent(), mid)
        last = self._last_ms.get(key)
        if last is not None and t_ms <= last:
            if last - t_ms < _REBOOT_MS:
                self.stats.stale_dropped += 1
                return False
            if now_ns - self._last_rx[key] < _REBOOT_SILENCE_NS:
                self.stats.replays_dropped += 1   # far back while the stream goes on: not a reboot
                return False
        self._last_ms[key] = t_ms
        self._last_rx[key] = now_ns
        return True

    def handle(self, m, now_ns: int) -> int:
        """Apply one decoded message received at ``now_ns`` [ns]; returns 1 if counted as a message."""
        st = self.stats
        mid = m.get_msgId()
        if mid == _BAD:
            reason = getattr(m, "reason", "")
            if reason == "Invalid signature":
                return 0  # counted by the signing policy as rejected
            st.bad_data += 1
            if "CRC" in reason:
                st.crc_errors += 1
            return 0
        st.msgs_in += 1
        if mid == _UNKNOWN:
            st.unknown_msgs += 1
            return 1
        try:
            self._apply(m, mid, now_ns)
        except (AttributeError, TypeError, ValueError, OverflowError):
            st.bad_data += 1  # a decodable packet with nonsense content
        return 1

    def _apply(self, m, mid: int, now_ns: int) -> None:
        src = m.get_srcSystem()
        if self.require_signed and not m.get_signed() and mid in STEERING_MSG_IDS:
            self.stats.unsigned_inputs_ignored += 1
            return
        own = src == self.target_system and m.get_srcComponent() == self.target_component
        streams = self.streams
        if streams is not None:
            if mid == _ACK:
                streams.on_ack(src, m.command, m.result)
                return
            streams.note(src, mid)
        if mid == _HB:
            # a camera, OSD, ... on the vehicle's system id says MAV_AUTOPILOT_INVALID: not the autopilot
            if own and m.type not in _NOT_AUTOPILOT and m.autopilot != _NO_AUTOPILOT:
                self.hb_ns = now_ns
                self.custom_mode = m.custom_mode
                self.base_mode = m.base_mode
                self.autopilot = m.autopilot
                self.vehicle_type = m.type
                self.stats.heartbeats_in += 1
            return
        if mid == _SYNC:  # judged by the time sync, which counts an answer from anyone else
            if self.ages_frozen:
                return
            ts = self.timesync
            if ts.on_message(m, now_ns) and ts.offset_ns is not None and ts.width_ns is not None:
                self.pose_ages.sync(ts.offset_ns, ts.width_ns)
            return
        if own:
            self._apply_own(m, mid, now_ns)
        elif src == self.evader_system and self.evader_system != 0:
            self._apply_evader(m, mid, now_ns)

    def _apply_own(self, m, mid: int, now_ns: int) -> None:
        if mid == _PARAM:
            if self.limits is not None:
                self.limits.on_param(str(m.param_id), float(m.param_value))
        elif mid == _TEXT:
            text = str(m.text)
            if self.streams is not None:
                self.streams.on_text(text)
            self.texts.append(text)
            if len(self.texts) > 8:
                del self.texts[0]
        elif mid == _LPN:
            if _finite(m.x, m.y) and self._fresh(m, mid, m.time_boot_ms, now_ns):
                self.x, self.y = ned_to_plane(m.x, m.y)
                self.pos_ns = self._captured(m.time_boot_ms * _MS, now_ns)
                self.pos_rx_ns = now_ns
                self._own_ned = (m.x, m.y)
        elif mid == _ATT:
            if _finite(m.yaw) and self._fresh(m, mid, m.time_boot_ms, now_ns):
                self.theta = yaw_ned_to_theta(m.yaw)
                self.att_ns = self._captured(m.time_boot_ms * _MS, now_ns)
                self.att_rx_ns = now_ns

        elif mid == _ODO:
            q = m.q
            if (m.frame_id == mavlink.MAV_FRAME_LOCAL_NED and _finite(m.x, m.y, *q)
                    and self._fresh(m, mid, m.time_usec // 1000, now_ns)):
                self.x, self.y = ned_to_plane(m.x, m.y)
                self.theta = yaw_ned_to_theta(yaw_from_quaternion(q[0], q[1], q[2], q[3]))
                self.pos_ns = self.att_ns = self._odometry_stamp(m.time_usec, now_ns)
                self.pos_rx_ns = self.att_rx_ns = now_ns
                self._own_ned = (m.x, m.y)
        elif mid == _GPI:
            if self.lat0 is None and _finite(*self._own_ned) and m.lat != 0:
                # origin = own global position minus own local position (both latest)
                n, e = self._own_ned
                self.lat0, self.lon0 = ned_to_global(-n, -e, m.lat, m.lon)
        elif mid == _ORIGIN:
            self.lat0, self.lon0 = m.latitude, m.longitude

    def _odometry_stamp(self, t_us: int, now_ns: int) -> int:
        """The stamp [ns] of an ODOMETRY sample of ``time_usec`` ``t_us`` [us]: on the autopilot's boot clock as
        :meth:`_captured` (wrapped as time_boot_ms is, one clock for all the rover's samples); UNIX time
        (:data:`EPOCH_US`) is another clock than TIMESYNC's: the arrival, counted."""
        if not 0 <= t_us < EPOCH_US:
            self.odometry_epoch += 1
            return now_ns
        return self._captured((t_us * 1000) % _WRAP_NS, now_ns)

    def _captured(self, stamp_ns: int, now_ns: int) -> int:
        """The stamp [ns] of a rover sample taken at ``stamp_ns`` [ns, the autopilot's boot clock] that arrived
        at ``now_ns``: its capture time once TIMESYNC has synced the clocks, else the arrival (age measured)."""
        if self.ages_frozen:
            return now_ns
        ages = self.pose_ages
        resets = ages.resets
        age = ages.observe(stamp_ns, now_ns)
        if ages.resets != resets:
            self.timesync.forget()  # a reboot seen in time_boot_ms: the round trips were of the old clock
        if age == REFUSED or ages.mode != "synced" or age < 0:
            return now_ns
        return ages.capture_ns

    def _apply_evader(self, m, mid: int, now_ns: int) -> None:
        if mid == _LPN:
            if not self.evader_local:
                self.evader_local_ignored += 1  # relative to the evader's own EKF origin: offset
                return
            if _finite(m.x, m.y) and self._fresh(m, mid, m.time_boot_ms, now_ns):
                self.ex, self.ey = ned_to_plane(m.x, m.y)
                self.ev_ns = self._ev_local_ns = now_ns
                if not self.ages_frozen:
                    self.target_ages.observe(m.time_boot_ms * _MS, now_ns)
        elif mid == _GPI or mid == _FT:
            lat0, lon0 = self.lat0, self.lon0
            if lat0 is None or lon0 is None:
                return  # no origin yet: cannot place a global position
            if m.lat == 0 and m.lon == 0:
                return  # no GPS fix (as for the rover's own position): not thousands of km away
            if self._ev_local_ns != NEVER and now_ns - self._ev_local_ns < _PREFER_LOCAL_NS:
                return  # a local position (float metres) is coming: do not mix in 1 cm steps
            if mid == _FT:
                if not (m.est_capabilities & 1):
                    return  # position not valid (ArduPilot AP_Follow does the same)
                t_ms = m.timestamp
            else:
                t_ms = m.time_boot_ms
            if self._fresh(m, mid, t_ms, now_ns):
                n, e = global_to_ned(m.lat, m.lon, lat0, lon0)
                self.ex, self.ey = ned_to_plane(n, e)
                self.ev_ns = now_ns
                if not self.ages_frozen:  # FOLLOW_TARGET's ms are a uint64
                    self.target_ages.observe((t_ms % _WRAP32) * _MS, now_ns)
