"""Link statistics: plain counters, filled in place by the link and the decoder."""
from __future__ import annotations

__all__ = ["LinkStats"]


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

    __slots__ = ("msgs_in", "msgs_out", "bytes_in", "bytes_out", "bad_data", "crc_errors",
                 "rejected_unsigned", "accepted_unsigned", "unknown_msgs", "stale_dropped",
                 "unsigned_inputs_ignored", "rejected_inputs", "bad_signatures", "replays",
                 "replays_dropped", "unsent_no_peer", "foreign_datagrams", "setpoints_out", "setpoints_held",
                 "stops_out", "heartbeats_out",
                 "heartbeats_in", "telemetry_out", "statustext_out")

    def __init__(self) -> None:
        for k in self.__slots__:
            setattr(self, k, 0)

    def as_dict(self) -> dict:
        """All counters by name, for the ``--json`` summary."""
        return {k: getattr(self, k) for k in self.__slots__}
