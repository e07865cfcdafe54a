"""The ``mavlink`` target source: a second vehicle or a tracker sends its GPS position over MAVLink.

For the transports with no MAVLink link of their own (CAN drives, the plant).
The target system ``target_sysid`` sends GLOBAL_POSITION_INT or FOLLOW_TARGET
(``est_capabilities`` bit 0 set) to our listening link (``udpin:HOST:PORT``, or
any URL :func:`bridge.mavlink.link.check_url` takes). Decoding, duplicate and
replay dropping, the no-fix test and the flat-earth projection about an origin
are the MAVLink transport's own (:class:`bridge.mavlink.inputs.InputState`,
:func:`bridge.mavlink.frames.global_to_ned`): the same code, not a copy.

The origin is where the robot's world frame (its odometry frame: x ahead, y
left at power-on) has its zero: ``origin`` (lat, lon) [deg] from the robot
file, or, without one, the GPS_GLOBAL_ORIGIN (or the own GLOBAL_POSITION_INT
minus LOCAL_POSITION_NED) of system ``origin_sysid``, component 1. The
projection gives east, north [m]; ``heading_deg`` [deg], the compass direction
of the world frame's +x (clockwise from north; 90 = east, the MAVLink
transport's frame), turns them into the world frame.

Each new position is stamped with its receive time and admitted through the
shared timeout and jump gate (:class:`bridge.target.gate.TargetGate`); a
silent sender makes the controller's evader input stale (the robot stops).
Nothing here raises on received bytes.

Who may send: MAVLink 2 without signing has no authentication at all, so by
default this source takes positions only from the system id ``target_sysid``
(which anyone can claim) and, on a listening UDP link, only from the source
addresses of ``allow`` (:class:`bridge.target.auth.AllowList`, default this
machine only: a link on 0.0.0.0 needs the tracker's address said). With
``key`` (a 32-byte MAVLink 2 signing key, not all zeros) every position and
origin must be signed with it; unsigned, wrongly signed and replayed ones are
refused by the link's signing policy (:mod:`bridge.mavlink.signing`). Every
refusal is counted by reason in ``counters()["rejected"]``.
"""
from __future__ import annotations

import logging
import math

from ddr_pursuit.bridge.mavlink.inputs import NEVER, InputState
from ddr_pursuit.bridge.mavlink.link import MavlinkLink, check_id
from ddr_pursuit.bridge.target.auth import LOOPBACK, AllowList
from ddr_pursuit.bridge.target.gate import TargetGate
from ddr_pursuit.bridge.target.reasons import Rejections
from ddr_pursuit.controller.errors import ParameterError

log = logging.getLogger("ddr_pursuit.inputs")

__all__ = ["MavlinkTargetSource", "world_from_enu", "check_origin"]

#: the world frame's +x points east unless told otherwise [deg clockwise from north]
EAST_DEG = 90.0


def check_origin(lat_deg: float, lon_deg: float) -> tuple[int, int] | None:
    """(lat, lon) [deg] -> [1e-7 deg], or None for (0, 0) (no origin given); ParameterError out of range."""
    for name, v, lim in (("origin_lat", lat_deg, 90.0), ("origin_lon", lon_deg, 180.0)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and -lim <= v <= lim):
            raise ParameterError(f"{name}={v!r}: must be a number in [-{lim:g}, {lim:g}] deg")
    if lat_deg == 0.0 and lon_deg == 0.0:
        return None
    return int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7))


def world_from_enu(east: float, north: float, heading_deg: float) -> tuple[float, float]:
    """East, north [m] -> the world frame whose +x points ``heading_deg`` [deg clockwise from north], +y 90 deg
    counter-clockwise of it (x [m], y [m])."""
    h = math.radians(heading_deg)
    s, c = math.sin(h), math.cos(h)
    return east * s + north * c, -east * c + north * s


class MavlinkTargetSource:
    """GLOBAL_POSITION_INT / FOLLOW_TARGET of system ``target_sysid`` on link ``url``, in the robot's world frame.

    ``origin`` (lat, lon) [deg] or None (from ``origin_sysid``'s GPS_GLOBAL_ORIGIN); ``heading_deg`` [deg];
    ``ve_max`` [m/s], ``timeout_s`` [s], ``gate_margin`` [-], ``slack_m`` [m] as
    :class:`bridge.target.gate.TargetGate`; ``allow`` the senders' addresses on a listening UDP link
    (:func:`bridge.target.auth.parse_allow`); ``key`` a 32-byte signing key (None: unsigned accepted).
    ParameterError for a bad URL, id, origin, allow-list or key, or a port in use.
    """

    def __init__(self, url: str, *, target_sysid: int = 2, origin: tuple[float, float] | None = None,
                 origin_sysid: int = 1, heading_deg: float = EAST_DEG, ve_max: float, timeout_s: float = 0.5,
                 gate_margin: float = 1.5, slack_m: float = 0.1, allow: str = LOOPBACK,
                 key: bytes | None = None) -> None:
        target_sysid = check_id("target_sysid", target_sysid, 1)
        origin_sysid = check_id("origin_sysid", origin_sysid, 1)
        if target_sysid == origin_sysid:
            raise ParameterError(f"target_sysid={target_sysid}: must differ from origin_sysid")
        if not (isinstance(heading_deg, (int, float)) and math.isfinite(heading_deg)):
            raise ParameterError(f"heading_deg={heading_deg!r}: must be a finite number")
        fixed = check_origin(*origin) if origin is not None else None
        self.allow = AllowList(allow, "target.mavlink_allow")
        if key is not None and (len(key) != 32 or not any(key)):
            raise ParameterError("target mavlink key: must be 32 bytes, not all zero (all zeros is no secret)")
        self.rejections = Rejections("target mavlink")
        self.gate = TargetGate(ve_max=ve_max, timeout_s=timeout_s, gate_margin=gate_margin, slack_m=slack_m,
                               rejections=self.rejections)
        self.heading_deg = float(heading_deg)
        # listening and never sending: no peer is ever confirmed; with a key, unsigned inputs are refused
        self.link = MavlinkLink(url, key=key, require_signed_inputs=True)
        self.signed = key is not None
        host = url.split(":")[1] if self.link.listening and url.count(":") == 2 else "127.0.0.1"
        if not host.startswith("127.") and self.allow.loopback_only:
            log.warning("target mavlink: listening on %s but the allow-list is %r: datagrams from other machines "
                        "are refused (set target.mavlink_allow to let them in)", host, self.allow.text)
        # a fixed origin: no system is "own" (id 0 never sends), so no message can move it
        self.inputs = InputState(0 if fixed else origin_sysid, target_sysid, self.link.stats, parser=self.link.mav,
                                 policy=self.link.policy, evader_local=False, require_signed_inputs=self.signed)
        if fixed:
            self.inputs.lat0, self.inputs.lon0 = fixed
        self.origin_from = "robot file" if fixed else f"system {origin_sysid}"
        self._fixed = fixed
        self._ev_ns = NEVER
        self.x = self.y = math.nan
        self.last_ns: int | None = None

    @property
    def address(self) -> tuple[str, int]:
        """Where the link listens (host, port)."""
        return "127.0.0.1", self.link.local_port

    @property
    def xy(self) -> tuple[float, float]:
        """The last accepted target in the world frame (x [m], y [m]); NaN before the first."""
        return self.x, self.y

    def publish(self, box, now_ns: int) -> None:
        """Drain the link; a new target position, if admitted, into ``box`` stamped ``now_ns`` [ns]."""
        inp, link = self.inputs, self.link
        fixed = self._fixed
        check = link.listening and not self.allow.everyone
        for chunk in link.read_chunks():
            if check:
                addr = getattr(link, "_rx_addr", None)  # the source of the datagram just read
                if not self.allow.allows(addr[0] if addr else None):
                    # bind this datagram's source now, not the loop variable's value whenever the detail is made
                    self.rejections.add("source_not_allowed",
                                        lambda src=addr: f"from {src!r}, allowed {self.allow.text!r}")
                    continue
            inp.feed(chunk, now_ns, link.datagram)
            if fixed is not None:  # a sender with system id 0 must not move a robot-file origin
                inp.lat0, inp.lon0 = fixed
        ev = inp.ev_ns
        if ev == NEVER or ev == self._ev_ns:
            return
        self._ev_ns = ev
        x, y = world_from_enu(inp.ex, inp.ey, self.heading_deg)  # InputState's plane frame: x east, y north
        gate = self.gate
        if gate.admit(now_ns, ev, x, y, False):
            self.x, self.y, self.last_ns = x, y, ev
            box.put(x, y, 0.0, ev)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """A real target decides for itself (the simulated evader's hook)."""

    def counters(self) -> dict:
        """Messages [-] (msgs_in, bad_data, crc_errors, stale_dropped, replays_dropped), whether the origin is
        known, the admission's counters, and ``ages``: the target's ``time_boot_ms`` ages [s] (its own clock,
        never synced: the jitter above the fastest message)."""
        st = self.link.stats
        return {"msgs_in": st.msgs_in, "bad_data": st.bad_data, "crc_errors": st.crc_errors,
                "stale_dropped": st.stale_dropped, "replays_dropped": st.replays_dropped,
                "origin": self.origin_from if self.inputs.lat0 is not None else "none yet", **self.gate.counters(),
                "rejected": self.rejected(), "signed": self.signed, "allow": self.allow.text,
                "ages": self.inputs.target_ages.summary()}

    def rejected(self) -> dict:
        """Every refusal by reason [-]: the source's and the gate's, and the link's (garbage, checksums,
        unsigned or wrongly signed, duplicates and replays), in the words of :data:`bridge.target.reasons.REASONS`."""
        st, pol = self.link.stats, self.link.policy
        out = dict(self.rejections.as_dict())
        bad_sig, replays = (pol.bad_signatures, pol.replays) if pol else (0, 0)
        # the policy refuses a wrongly signed or replayed input too (rejected_inputs): counted once, by its reason
        unsigned = max(0, pol.rejected_inputs - bad_sig - replays) if pol else 0
        link = {"bad_crc": st.crc_errors, "undecodable": st.bad_data - st.crc_errors,
                "reordered": st.stale_dropped + st.replays_dropped + replays,
                "unsigned": getattr(st, "unsigned_inputs_ignored", 0) + unsigned, "bad_tag": bad_sig}
        for k, v in link.items():
            if v > 0:
                out[k] = out.get(k, 0) + v
        return dict(sorted(out.items(), key=lambda kv: (-kv[1], kv[0])))

    def close(self) -> None:
        """Close the link (idempotent)."""
        self.link.close()
