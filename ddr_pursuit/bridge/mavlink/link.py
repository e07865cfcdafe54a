"""A MAVLink 2 link from a pymavlink URL: open, drain received bytes, send, close.

Accepted URLs: ``udpin:HOST:PORT`` (listen; see "Who a listening link answers"),
``udpout:HOST:PORT``, ``udp:HOST:PORT`` (= udpin), ``tcp:HOST:PORT``,
``tcpin:HOST:PORT``, or a serial device ``/dev/ttyX[,BAUD]`` / ``COMn[,BAUD]``.
Anything else is a ParameterError (mavutil would silently open it as a log file).

We read raw bytes with ``conn.recv`` and parse them ourselves instead of
``recv_msg``: ``mavudp.recv_msg`` parses at most one datagram per call and
returns None after a partial packet even while more datagrams wait, which
would let injected junk stall a tick's draining.

Who a listening link answers (``udpin``/``udp``): pymavlink's ``mavudp`` sends
every datagram to *every* address that ever sent it one, so one spoofed
datagram per source port multiplies our output (amplification) and hands the
setpoint stream to anyone. Here the link sends only to its *peer*, locked once:
the configured ``peer`` (``HOST:PORT``, resolved at open), else the source of the
first datagram that brought an accepted autopilot heartbeat
(:meth:`MavlinkLink.confirm_peer`, called by the bridge; on a signed link that
heartbeat had to be signed). Until then nothing is sent. Once locked, the peer
never moves, and datagrams from any other address are dropped unread
(``foreign_datagrams``): a relay re-sending a genuine signed heartbeat from
another port can neither take the setpoint stream nor make the original look
like a replay. An autopilot that restarts on a new source port is therefore not
followed (heartbeat lost, the run halts); pin its port with ``peer`` if it
changes. Run behind a router (mavlink-router, MAVProxy), every message comes from
the router's one address.

The listening socket is exclusive: bound without SO_REUSEADDR (pymavlink sets
it), so no other socket can bind the same port and take the autopilot's
datagrams.
"""
from __future__ import annotations

import operator
import re
import socket

from ddr_pursuit.controller.errors import ParameterError

from .dialect import mavlink, mavutil
from .signing import KEY_LEN, SigningPolicy, harden_signing, refuse_zero_key
from .stats import LinkStats

__all__ = ["MavlinkLink", "check_url", "check_id", "parse_peer", "ONBOARD_COMPONENT"]

ONBOARD_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
_NET = re.compile(r"^(udpin|udpout|udp|tcp|tcpin):[A-Za-z0-9.\-]+:\d{1,5}$")
_SERIAL = re.compile(r"^(/dev/[^,]+|COM\d+)(,\d+)?$")
_PEER = re.compile(r"^([A-Za-z0-9.\-]+):(\d{1,5})$")
#: the largest datagram we read [byte] (a MAVLink 2 packet is at most 280)
_DATAGRAM_MAX = 65535


def check_id(name: str, value, lo: int = 0, hi: int = 255) -> int:
    """``value`` as an int if it is an integer in ``lo..hi`` (MAVLink ids are one byte), else ParameterError."""
    try:
        v = operator.index(value)  # ints (and numpy ints) only: 1.5 or "1" is not an id
    except TypeError:
        v = None
    if v is None or isinstance(value, bool):
        raise ParameterError(f"{name}={value!r}: must be an integer in {lo}..{hi}")
    if not lo <= v <= hi:
        raise ParameterError(f"{name}={value!r}: must be in {lo}..{hi}")
    return v


def parse_peer(peer: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), else ParameterError."""
    m = _PEER.match(peer) if isinstance(peer, str) else None
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise ParameterError(f"peer={peer!r}: expected HOST:PORT with PORT in 1..65535")
    return m.group(1), int(m.group(2))


def check_url(url: str) -> str:
    """Return ``url`` if it is a supported pymavlink URL, else raise ParameterError."""
    if not isinstance(url, str) or not (_NET.match(url) or _SERIAL.match(url)):
        raise ParameterError(
            f"--mavlink {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "tcpin:HOST:PORT or a serial device /dev/ttyX[,BAUD]")
    if _NET.match(url) and not 0 <= int(url.rsplit(":", 1)[1]) <= 65535:
        raise ParameterError(f"--mavlink {url!r}: port out of range")
    return url


def _exclusive_udp(host: str, port: int) -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port`` without SO_REUSEADDR / SO_REUSEPORT (exclusive)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
    except OSError:
        s.close()
        raise
    s.set_inheritable(False)
    s.setblocking(False)
    return s


def _resolve(peer: tuple[str, int]) -> tuple[str, int]:
    """(host, port) -> (IPv4 address, port), as received datagrams name their source."""
    info = socket.getaddrinfo(peer[0], peer[1], socket.AF_INET, socket.SOCK_DGRAM)
    return str(info[0][4][0]), int(info[0][4][1])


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
    require_signed_inputs : bool
        With a key: refuse unsigned / wrongly signed / replayed pose, evader,
        heartbeat and origin messages (default; see :mod:`.signing`).
    peer : str, optional
        ``HOST:PORT`` a listening UDP link sends to (default: the autopilot's
        address, learnt from its heartbeat).
    """

    __slots__ = ("url", "conn", "mav", "stats", "policy", "datagram", "listening", "peer", "fixed_peer",
                 "_rx_addr", "_sock", "_closed")

    def __init__(self, url: str, source_system: int = 1, source_component: int = ONBOARD_COMPONENT,
                 key: bytes | None = None, link_id: int = 1, stats: LinkStats | None = None,
                 require_signed_inputs: bool = True, peer: str | None = None) -> None:
        check_url(url)
        source_system = check_id("source_system", source_system, 1)
        source_component = check_id("source_component", source_component)
        link_id = check_id("link_id", link_id)
        if key is not None and len(key) != KEY_LEN:
            raise ParameterError(f"signing key: must be {KEY_LEN} bytes, got {len(key)}")
        if key is not None:
            refuse_zero_key(key, "signing key")
        listening = url.startswith(("udpin:", "udp:"))
        fixed = parse_peer(peer) if peer is not None else None
        if fixed is not None and not listening:
            raise ParameterError(f"peer={peer!r}: only a listening UDP link (udpin:) takes a peer")
        dev, baud = url, 115200
        if _SERIAL.match(url) and "," in url:
            dev, b = url.split(",", 1)
            baud = int(b)
        try:
            if listening:  # a sending mavudp (it binds nothing), then our own exclusive socket
                host, port = url.split(":", 1)[1].rsplit(":", 1)
                self.conn = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=int(source_system),
                                                       source_component=int(source_component))
                self.conn.port.close()
                self.conn.port = _exclusive_udp(host, int(port))
                self.conn.fd = self.conn.port.fileno()
            else:
                self.conn = mavutil.mavlink_connection(dev, baud=baud, source_system=int(source_system),
                                                       source_component=int(source_component))
            fixed = _resolve(fixed) if fixed is not None else None
        except (OSError, ValueError) as e:
            if getattr(self, "conn", None) is not None:
                self.conn.close()
            raise ParameterError(f"--mavlink {url!r}: cannot open: {e}") from None
        self.url = url
        self.datagram = url.startswith("udp")  # one recv = one whole datagram of whole packets
        self.mav = self.conn.mav
        self.mav.robust_parsing = True
        self.stats = stats if stats is not None else LinkStats()
        self.policy = None
        if key is not None:
            self.policy = SigningPolicy(require_signed_inputs)
            self.conn.setup_signing(bytes(key), sign_outgoing=True,
                                    allow_unsigned_callback=self.policy, link_id=link_id)
            harden_signing(self.mav, self.policy)
        self.listening = listening
        self.fixed_peer = fixed is not None
        self.peer = fixed           # (host, port) we send to; None: nobody yet
        self._rx_addr = None        # source of the datagram read last
        self._sock = self.conn.port if listening else None
        if listening:
            self.mav.file = self  # pymavlink's MAVLink.send writes through file.write: ours, to the peer only
        self._closed = False

    @property
    def local_port(self) -> int:
        """The bound local port of a UDP/TCP link [-] (0 if none)."""
        port = getattr(self.conn, "port", None)
        if port is None:
            return 0
        try:
            return int(port.getsockname()[1])
        except (AttributeError, OSError, TypeError, IndexError):
            return 0

    def read_chunks(self, max_chunks: int = 64):
        """Yield received byte chunks until none is waiting (at most ``max_chunks``).

        The bound keeps one tick's work finite under a flood.
        """
        if self._sock is not None:
            yield from self._read_datagrams(self._sock, max_chunks)
            return
        conn = self.conn
        for _ in range(max_chunks):
            try:
                data = conn.recv(4096)
            except OSError:
                return  # e.g. TCP reset: mavtcp reconnects on the next write
            if not data:
                return
            yield bytes(data) if not isinstance(data, bytes) else data

    def _read_datagrams(self, sock, max_chunks: int):
        """A listening UDP link's socket ``sock``: datagrams and their sources (pymavlink's recv would add
        every sender)."""
        for _ in range(max_chunks):
            try:
                data, addr = sock.recvfrom(_DATAGRAM_MAX)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ECONNREFUSED from an earlier send: nothing to read now
            peer = self.peer
            if peer is not None and addr[:2] != peer:
                self.stats.foreign_datagrams += 1  # not the locked peer: never parsed (see the module doc)
                continue
            self._rx_addr = addr
            if data:
                yield data

    def confirm_peer(self) -> None:
        """The datagram read last brought an accepted autopilot heartbeat: lock the peer on its source,
        once (a later heartbeat from elsewhere never arrives here: it is dropped unread)."""
        if self.listening and self.peer is None and self._rx_addr is not None:
            self.peer = self._rx_addr[:2]

    def write(self, buf) -> None:
        """The byte sink of a listening link's encoder: one datagram to the peer, or nothing."""
        sock = self._sock  # set on every listening link, the only kind that installs this sink
        if self.peer is not None and sock is not None:
            sock.sendto(buf, self.peer)

    def send(self, msg) -> None:
        """Send one message (signed if signing is on); errors on the wire are not fatal."""
        if self._closed:
            return
        if self.listening and self.peer is None:
            self.stats.unsent_no_peer += 1   # nobody to answer yet (see the module doc)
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

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
