"""Who may send a target: a source-address allow-list and an optional shared-key HMAC tag.

**Allow-list.** A comma-separated list of IPv4 addresses or networks
(``"127.0.0.0/8"``, the default: this machine only; ``"192.168.1.20,
10.0.0.0/24"``; ``"0.0.0.0/0"`` anyone, an explicit choice). A datagram from
any other address is refused (``source_not_allowed``) before it is decoded.
An address is a source address: on a network anyone can forge one, so the
list keeps out the wrong machine, not an attacker; the tag does that.

**Tag.** With a key (32 bytes, from a file only the robot's user may read:
:func:`load_key`), every datagram ends with the HMAC-SHA256 of the rest::

    {"v":1,"t":1765812345.12,"frame":"odom","x":3.1,"y":-0.8,"tag":"<64 hex digits>"}

The tag is the object's last member, written exactly as ``,"tag":"`` + 64
lowercase hex digits + ``"}`` (:data:`TAG_SUFFIX_LEN` bytes); the signed bytes
are the datagram with that suffix replaced by ``}`` -- the JSON the sender
had before adding the tag, byte for byte, so nothing needs a canonical form.
A datagram without it is ``unsigned``, a wrong one ``bad_tag``. A replayed
genuine datagram carries its old stamp: older than the timeout it is stale,
within it it is not newer than the last accepted one (``reordered``).
"""
from __future__ import annotations

import hashlib
import hmac
import ipaddress
import socket

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["LOOPBACK", "AllowList", "parse_allow", "load_key", "sign", "verify", "TAG_SUFFIX_LEN"]

#: the default allow-list: this machine only
LOOPBACK = "127.0.0.0/8"
_PREFIX = b',"tag":"'
_HEX_LEN = 64
#: bytes of the tag suffix: ``,"tag":"`` + 64 hex digits + ``"}``
TAG_SUFFIX_LEN = len(_PREFIX) + _HEX_LEN + 2
_LOWER_HEX = frozenset(b"0123456789abcdef")


def parse_allow(text: str, name: str = "allow-list") -> tuple[tuple[int, int], ...]:
    """``"127.0.0.0/8, 192.168.1.20"`` -> ((network, mask) as 32-bit ints, ...); ParameterError naming ``name``
    (the robot-file key) and the bad item."""
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{name} = {text!r}: give IPv4 addresses or networks, comma-separated "
                             f"({LOOPBACK!r}: this machine only; '0.0.0.0/0': anyone)")
    nets = []
    for item in text.split(","):
        item = item.strip()
        try:
            net = ipaddress.IPv4Network(item, strict=False)
        except ValueError:
            raise ParameterError(f"{name} = {text!r}: {item!r} is not an IPv4 address or network "
                                 f"(e.g. 192.168.1.20 or 192.168.1.0/24)") from None
        nets.append((int(net.network_address), int(net.netmask)))
    return tuple(nets)


class AllowList:
    """The source addresses a listening socket takes datagrams from (``text`` as :func:`parse_allow`; ``name``
    the robot-file key its errors name)."""

    __slots__ = ("text", "nets", "everyone", "loopback_only")

    def __init__(self, text: str = LOOPBACK, name: str = "allow-list") -> None:
        self.nets = parse_allow(text, name)
        self.text = text
        self.everyone = any(mask == 0 for _, mask in self.nets)
        lo = (int(ipaddress.IPv4Address("127.0.0.0")), int(ipaddress.IPv4Address("255.0.0.0")))
        self.loopback_only = all((net & lo[1]) == lo[0] and mask >= lo[1] for net, mask in self.nets)

    def allows(self, host) -> bool:
        """True if ``host`` (a dotted IPv4 string, as recvfrom gives it) is in the list; False for anything else."""
        if self.everyone:
            return True
        try:
            a = int.from_bytes(socket.inet_aton(host), "big")
        except (OSError, TypeError, ValueError):
            return False
        for net, mask in self.nets:
            if a & mask == net:
                return True
        return False


def load_key(path: str) -> bytes:
    """The 32-byte key in file ``path`` (32 raw bytes or 64 hex digits, not readable by group/others: the
    MAVLink signing key file's rules, :func:`bridge.mavlink.signing.load_key`); ParameterError for a bad
    file and for an all-zero key (the well-known "no key" of MAVLink tools is not a secret: refused there)."""
    from ddr_pursuit.bridge.mavlink.signing import load_key as load_signing_key
    try:
        return load_signing_key(path)
    except ParameterError as e:
        raise ParameterError(str(e).replace("signing key file", "key file", 1)) from None


def _tag(key: bytes, body: bytes) -> bytes:
    return hmac.new(key, body, hashlib.sha256).hexdigest().encode("ascii")


def sign(key: bytes, datagram: bytes) -> bytes:
    """``datagram`` (a JSON object ending in ``}``) with its tag as the last member."""
    if not datagram.endswith(b"}"):
        raise ValueError("a datagram to sign must be a JSON object")
    return datagram[:-1] + _PREFIX + _tag(key, datagram) + b'"}'


def verify(key: bytes, datagram: bytes) -> str | None:
    """None if ``datagram`` ends in a tag that matches ``key``, else the reason: ``unsigned`` or ``bad_tag``."""
    n = len(datagram)
    cut = n - TAG_SUFFIX_LEN
    if cut < 1 or datagram[cut:cut + len(_PREFIX)] != _PREFIX or not datagram.endswith(b'"}'):
        return "unsigned"
    got = datagram[cut + len(_PREFIX):n - 2]
    if not all(b in _LOWER_HEX for b in got):
        return "bad_tag"
    return None if hmac.compare_digest(got, _tag(key, datagram[:cut] + b"}")) else "bad_tag"
