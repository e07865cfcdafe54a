"""Bus statistics: frame counters and bus load from stuffing-free frame bits.

Bus load [-] = bits on the wire per second [bit/s] / bitrate [bit/s]. The bit
count of one classic CAN frame *without* bit stuffing is::

    standard (11-bit id): 1 SOF + 11 id + 1 RTR + 1 IDE + 1 r0 + 4 DLC
                          + 8 n data + 15 CRC + 1 CRC delim + 1 ACK + 1 ACK delim
                          + 7 EOF + 3 IFS                      = 47 + 8 n
    extended (29-bit id): 1 SOF + 11 id + 1 SRR + 1 IDE + 18 id + 1 RTR + 2 r1 r0
                          + 4 DLC + 8 n + 25 (CRC .. IFS as above) = 67 + 8 n

with ``n`` data bytes (0 for a remote frame, whatever its DLC). Stuffing adds at
most one bit per 4 after the first of the 34 + 8 n (standard) / 54 + 8 n
(extended) stuffed bits (SOF..CRC); :func:`frame_bits_worst` gives that bound.
Error frames are counted, not added to the load.
"""
from __future__ import annotations

__all__ = ["frame_bits", "frame_bits_worst", "BusStats"]


def frame_bits(n_data: int, extended: bool = False) -> int:
    """Bits of one classic CAN frame without stuffing [bit], ``n_data`` in 0..8 [byte]."""
    return (67 if extended else 47) + 8 * n_data


def frame_bits_worst(n_data: int, extended: bool = False) -> int:
    """Upper bound with worst-case bit stuffing [bit]."""
    stuffed = (54 if extended else 34) + 8 * n_data
    return frame_bits(n_data, extended) + (stuffed - 1) // 4


class BusStats:
    """Counters of one bus endpoint (all plain ints, updated in place).

    ``tx``/``rx`` frames sent/received (after filters), ``tx_bits``/``rx_bits``
    their wire bits [bit], ``error_frames`` received error frames, ``bus_off`` error frames
    flagging bus-off, ``tx_failed`` sends that raised, ``ignored_unknown``
    frames from a configured node with an id no decoder knows,
    ``ignored_malformed`` known ids with a wrong DLC or non-finite payload,
    ``filtered`` frames of other nodes dropped by the software filter,
    ``dropped`` frames deliberately dropped by a fault injector, ``library_errors``
    frames a protocol library (canopen) logged an error for (its log is rate-limited:
    :mod:`.canopen_log`).
    """

    __slots__ = ("bitrate", "tx", "rx", "tx_bits", "rx_bits", "error_frames", "bus_off", "tx_failed",
                 "ignored_unknown", "ignored_malformed", "filtered", "dropped", "library_errors")

    def __init__(self, bitrate: int = 1_000_000) -> None:
        self.bitrate = int(bitrate)
        self.reset()

    def reset(self) -> None:
        self.tx = self.rx = self.tx_bits = self.rx_bits = 0
        self.error_frames = self.bus_off = self.tx_failed = 0
        self.ignored_unknown = self.ignored_malformed = self.filtered = self.dropped = 0
        self.library_errors = 0

    def count_frame(self, msg, sent: bool) -> None:
        """Account one data/remote frame ``msg`` (a ``can.Message``)."""
        n = 0 if msg.is_remote_frame else len(msg.data)
        bits = (67 if msg.is_extended_id else 47) + 8 * (n if n < 8 else 8)
        # separate tx/rx counters: send and receive may run in different threads
        if sent:
            self.tx += 1
            self.tx_bits += bits
        else:
            self.rx += 1
            self.rx_bits += bits

    @property
    def bits(self) -> int:
        """Wire bits sent + received, stuffing-free [bit]."""
        return self.tx_bits + self.rx_bits

    def load(self, duration_s: float) -> float:
        """Mean bus load over ``duration_s`` [s] as a fraction of the bitrate [-]."""
        if not duration_s > 0.0:
            return 0.0
        return self.bits / (duration_s * self.bitrate)

    def as_dict(self, duration_s: float | None = None) -> dict:
        """All counters, plus ``bus_load`` [-] and ``bits_per_s`` [bit/s] if ``duration_s`` [s] is given."""
        d = {k: getattr(self, k) for k in self.__slots__}
        d["bits"] = self.bits
        if duration_s is not None:
            d["duration_s"] = duration_s
            d["bits_per_s"] = self.bits / duration_s if duration_s > 0 else 0.0
            d["bus_load"] = self.load(duration_s)
        return d
