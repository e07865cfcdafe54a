"""A MAVLink 2 link from a pymavlink URL: open, drain received bytes, send, close.

Accepted URLs: ``udpin:HOST:PORT`` (listen; replies go to whoever sent last),
``udpout:HOST:PORT``, ``udp:HOST:PORT`` (= udpin), ``tcp:HOST:PORT``,
``tcpin:HOST:PORT``, or a serial device ``/dev/ttyX[,BAUD]`` / ``COMn[,BAUD]``.
Anything else is a ParameterError (mavutil would silently open it as a log file).

We read raw bytes with ``conn.recv`` and parse them ourselves instead of
``recv_msg``: ``mavudp.recv_msg`` parses at most one datagram per call and
returns None after a partial packet even while more datagrams wait, which
would let injected junk stall a tick's draining.
"""
from __future__ import annotations

import re

from controller.errors import ParameterError

from .dialect import mavlink, mavutil
from .signing import SigningPolicy, harden_signing
from .stats import LinkStats

__all__ = ["MavlinkLink", "check_url", "ONBOARD_COMPONENT"]

ONBOARD_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
_NET = re.compile(r"^(udpin|udpout|udp|tcp|tcpin):[A-Za-z0-9.\-]+:\d{1,5}$")
_SERIAL = re.compile(r"^(/dev/[^,]+|COM\d+)(,\d+)?$")


def check_url(url: str) -> str:
    """Return ``url`` if it is a supported pymavlink URL, else raise ParameterError."""
    if not isinstance(url, str) or not (_NET.match(url) or _SERIAL.match(url)):
        raise ParameterError(
            f"--mavlink {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "tcpin:HOST:PORT or a serial device /dev/ttyX[,BAUD]")
    if _NET.match(url) and not 0 <= int(url.rsplit(":", 1)[1]) <= 65535:
        raise ParameterError(f"--mavlink {url!r}: port out of range")
    return url


class MavlinkLink:
    """One MAVLink 2 connection, context-managed; ``close()`` is idempotent.

    Parameters
    ----------
    url : str
        pymavlink URL (see module doc).
    source_system : int
        Our system id [-]; a companion computer uses its autopilot's id.
    source_component : int
        Our component id [-] (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    key : bytes or None
        32-byte signing key; with it, everything sent is signed and the
        :class:`~.signing.SigningPolicy` decides what may arrive unsigned.
    link_id : int
        Signing link id [-] (0..255).
    stats : LinkStats, optional
    """

    __slots__ = ("url", "conn", "mav", "stats", "policy", "datagram", "_closed")

    def __init__(self, url: str, source_system: int = 1, source_component: int = ONBOARD_COMPONENT,
                 key: bytes | None = None, link_id: int = 1, stats: LinkStats | None = None) -> None:
        check_url(url)
        if not (1 <= int(source_system) <= 255):
            raise ParameterError(f"source_system={source_system!r}: must be in 1..255")
        if key is not None and len(key) != 32:
            raise ParameterError(f"signing key: must be 32 bytes, got {len(key)}")
        dev, baud = url, 115200
        if _SERIAL.match(url) and "," in url:
            dev, b = url.split(",", 1)
            baud = int(b)
        try:
            self.conn = mavutil.mavlink_connection(dev, baud=baud, source_system=int(source_system),
                                                   source_component=int(source_component))
        except (OSError, ValueError) as e:
            raise ParameterError(f"--mavlink {url!r}: cannot open: {e}") from None
        self.url = url
        self.datagram = url.startswith("udp")  # one recv = one whole datagram of whole packets
        self.mav = self.conn.mav
        self.mav.robust_parsing = True
        self.stats = stats if stats is not None else LinkStats()
        self.policy = None
        if key is not None:
            self.policy = SigningPolicy()
            self.conn.setup_signing(bytes(key), sign_outgoing=True,
                                    allow_unsigned_callback=self.policy, link_id=int(link_id))
            harden_signing(self.mav)
        self._closed = False

    @property
    def local_port(self) -> int:
        """The bound local port of a UDP/TCP link [-] (0 if none)."""
        port = getattr(self.conn, "port", None)
        try:
            return int(port.getsockname()[1])
        except (AttributeError, OSError, TypeError, IndexError):
            return 0

    def read_chunks(self, max_chunks: int = 64):
        """Yield received byte chunks until none is waiting (at most ``max_chunks``).

        The bound keeps one tick's work finite under a flood.
        """
        conn = self.conn
        for _ in range(max_chunks):
            try:
                data = conn.recv(4096)
            except OSError:
                return  # e.g. TCP reset: mavtcp reconnects on the next write
            if not data:
                return
            yield bytes(data) if not isinstance(data, bytes) else data

    def send(self, msg) -> None:
        """Send one message (signed if signing is on); errors on the wire are not fatal."""
        if self._closed:
            return
        try:
            self.mav.send(msg)
        except OSError:
            return
        st = self.stats
        st.msgs_out += 1
        st.bytes_out += len(msg.get_msgbuf())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self.conn.close()
            except OSError:
                pass

    def __enter__(self) -> "MavlinkLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
