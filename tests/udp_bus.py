"""Test-only: a CAN bus between two processes as unicast UDP datagrams on 127.0.0.1.

The kill -9 test needs the drive emulators to outlive the loop, so they run in
another process than it; python-can's virtual bus is in-process only and its
``udp_multicast`` joins a multicast group, which tests here must not do. One
frame is one datagram (id, flags, dlc, 8 data bytes); each side binds its own
port and sends to the peer's.
"""
from __future__ import annotations

import socket
import struct
import time

import can

__all__ = ["UdpPairBus", "free_port"]

_FRAME = struct.Struct("<IBB8s")  # arbitration id, flags (1 extended, 2 remote, 4 error), dlc, data


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class UdpPairBus(can.BusABC):
    """Receives on 127.0.0.1:``port``, sends to 127.0.0.1:``peer_port``."""

    def __init__(self, port: int, peer_port: int, **kwargs) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", int(port)))
        self._peer = ("127.0.0.1", int(peer_port))
        self.channel_info = f"udp 127.0.0.1:{port} -> {peer_port}"
        super().__init__(channel=self.channel_info, **kwargs)

    def send(self, msg: can.Message, timeout=None) -> None:
        flags = (1 if msg.is_extended_id else 0) | (2 if msg.is_remote_frame else 0) | (4 if msg.is_error_frame else 0)
        try:
            self._sock.sendto(_FRAME.pack(msg.arbitration_id, flags, msg.dlc, bytes(msg.data)), self._peer)
        except ConnectionRefusedError:
            pass  # nobody listens yet: like a frame on a bus with no other node

    def _recv_internal(self, timeout):
        self._sock.settimeout(timeout)
        try:
            raw = self._sock.recv(64)
        except (TimeoutError, BlockingIOError, ConnectionRefusedError):
            return None, False
        aid, flags, dlc, data = _FRAME.unpack(raw)
        return can.Message(timestamp=time.time(), arbitration_id=aid, is_extended_id=bool(flags & 1),
                           is_remote_frame=bool(flags & 2), is_error_frame=bool(flags & 4), dlc=dlc,
                           data=data[:dlc]), False

    def shutdown(self) -> None:
        super().shutdown()
        self._sock.close()
