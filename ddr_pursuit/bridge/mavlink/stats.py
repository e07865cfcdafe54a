"""Link statistics: plain counters, filled in place by the link and the decoder."""
from __future__ import annotations

from dataclasses import dataclass, fields

__all__ = ["LinkStats"]


# declared fields, not a setattr loop, so that a type checker sees every counter; slots keep the
# per-message increments cheap, eq=False keeps identity semantics (a counter block, not a value)
@dataclass(slots=True, eq=False)
class LinkStats:
    """Counters of one MAVLink link [-] (all monotonically increasing ints).

    ``bad_data`` counts every unparsable chunk (bad prefix, bad length, CRC
    error, undecodable payload); ``crc_errors`` is the CRC subset.
    ``rejected_unsigned`` counts command-type messages refused by the signing
    policy (unsigned or wrongly signed); they are not in ``bad_data``.
    ``rejected_inputs`` counts refused steering messages (pose, evader,
    heartbeat, origin) without a valid signature; ``bad_signatures`` signed
    packets with a wrong HMAC, ``replays`` correctly signed ones with an old
    timestamp (both also land in one of the two ``rejected_*`` counters or in
    ``accepted_unsigned``). ``replays_dropped`` counts unsigned samples whose
    sender time jumped back without the sender having gone quiet (a replay, not
    a reboot); ``unsent_no_peer`` messages a listening link had nobody to send to; ``foreign_datagrams``
    datagrams from an address other than the locked peer (dropped unread); ``setpoints_held``
    ticks that sent no setpoint because the autopilot's rate (0.8 x its loop rate) was reached.
    """

    msgs_in: int = 0
    msgs_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    bad_data: int = 0
    crc_errors: int = 0
    rejected_unsigned: int = 0
    accepted_unsigned: int = 0
    unknown_msgs: int = 0
    stale_dropped: int = 0
    unsigned_inputs_ignored: int = 0
    rejected_inputs: int = 0
    bad_signatures: int = 0
    replays: int = 0
    replays_dropped: int = 0
    unsent_no_peer: int = 0
    foreign_datagrams: int = 0
    setpoints_out: int = 0
    setpoints_held: int = 0
    stops_out: int = 0
    heartbeats_out: int = 0
    heartbeats_in: int = 0
    telemetry_out: int = 0
    statustext_out: int = 0

    def as_dict(self) -> dict:
        """All counters by name, for the ``--json`` summary."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
