"""Bus factory: ``"iface:channel"`` text -> a context-managed, counting CAN bus.

``socketcan:vcan0``, ``socketcan:can0``, ``virtual:NAME`` or any python-can
interface name and channel. :class:`CanBus` wraps the python-can bus (it is
itself a ``can.BusABC``, so ``canopen.Network`` and ``can.Notifier`` accept it):

* receive filters for the configured nodes only: kernel-side on SocketCAN, in
  software otherwise (frames dropped there are counted in ``stats.filtered``);
* error frames always pass the filters and are counted; bus-off is *inferred*
  from them (SocketCAN and virtual report ``BusState.ACTIVE`` whatever happens);
* ``send`` raises :class:`CanSendError` (a ``can.CanOperationError``) after
  counting the failure (``stats.tx_failed``), so library users (canopen's NMT
  and SDO) see it; the drives' hot path uses :func:`send_ok` (False instead
  of an exception) and decides what a lost frame means;
* ``shutdown()`` is idempotent.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import can

from ddr_pursuit.controller.errors import ParameterError

from .stats import BusStats

__all__ = ["BusSpecError", "BusSpec", "parse_bus_spec", "open_bus", "CanBus", "CanSendError", "send_ok",
           "CAN_ERR_BUSOFF"]

#: SocketCAN error class bit in an error frame's id (linux/can/error.h).
CAN_ERR_BUSOFF = 0x00000040


class BusSpecError(ParameterError):
    """A bus specification is malformed or names an interface python-can does not have.

    Examples: ``"vcan0"`` (no interface), ``"socketcan:"`` (no channel),
    ``"nosuch:x"``.
    """


class CanSendError(can.CanOperationError):
    """A frame could not be sent.

    Examples: the bus was shut down, the kernel's transmit queue is full
    (ENOBUFS), the interface went down, the backend refused the frame.
    """


def send_ok(bus, msg: can.Message) -> bool:
    """Send ``msg`` on ``bus``; False (instead of an exception) when it could not be sent."""
    try:
        bus.send(msg)
    except (can.CanError, OSError, ValueError):
        return False
    return True


@dataclass(frozen=True)
class BusSpec:
    """A bus to open: python-can ``interface`` and ``channel``, nominal ``bitrate`` [bit/s]."""

    interface: str
    channel: str
    bitrate: int = 1_000_000

    def __str__(self) -> str:
        return f"{self.interface}:{self.channel}"


def parse_bus_spec(text: str, bitrate: int = 1_000_000) -> BusSpec:
    """Parse ``"iface:channel"``; raises :class:`BusSpecError` on anything else."""
    if not isinstance(text, str) or ":" not in text:
        raise BusSpecError(f"bus={text!r}: expected INTERFACE:CHANNEL, e.g. socketcan:vcan0 or virtual:sil")
    iface, _, channel = text.partition(":")
    iface, channel = iface.strip(), channel.strip()
    if not iface or not channel:
        raise BusSpecError(f"bus={text!r}: both INTERFACE and CHANNEL must be non-empty")
    if iface not in can.interfaces.VALID_INTERFACES:
        raise BusSpecError(f"bus={text!r}: unknown python-can interface {iface!r}")
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or not 10_000 <= bitrate <= 8_000_000:
        raise BusSpecError(f"bitrate={bitrate!r}: must be an int in [10000, 8000000] [bit/s]")
    return BusSpec(iface, channel, bitrate)


def _filters(ids: Iterable[tuple[int, int]]) -> list[dict]:
    return [{"can_id": int(i), "can_mask": int(m), "extended": False} for i, m in ids]


class CanBus(can.BusABC):
    """A python-can bus with filters, counters and non-raising send.

    Parameters
    ----------
    inner : can.BusABC
        The opened backend bus (owned: shut down with this one).
    accept : iterable of (can_id, can_mask)
        Standard-id receive filters; empty = accept everything.
    stats : BusStats
        Counters to fill (one per endpoint).
    native_filters : bool
        True when ``inner`` already filters in the kernel/hardware.
    """

    def __init__(self, inner: can.BusABC, accept: Iterable[tuple[int, int]] = (), *,
                 stats: BusStats | None = None, native_filters: bool = False, spec: BusSpec | None = None) -> None:
        self.inner = inner
        self.spec = spec
        self.stats = stats if stats is not None else BusStats(spec.bitrate if spec else 1_000_000)
        self.channel_info = f"CanBus({inner.channel_info})"
        self._accept = tuple((int(i) & int(m), int(m)) for i, m in accept)
        self._native = bool(native_filters and self._accept)
        # BusABC only names the channel (it stores nothing of it): the inner bus's, else our description
        super().__init__(channel=getattr(inner, "channel", None) or self.channel_info, can_filters=None)

    def accepts(self, arbitration_id: int) -> bool:
        """True if a standard frame with this id [-] passes the configured filters."""
        if not self._accept:
            return True
        for cid, mask in self._accept:
            if arbitration_id & mask == cid:
                return True
        return False

    def _recv_internal(self, timeout):
        st = self.stats
        msg = self.inner.recv(timeout)
        while msg is not None:
            if msg.is_error_frame:
                st.error_frames += 1
                if msg.arbitration_id & CAN_ERR_BUSOFF:
                    st.bus_off += 1
                return msg, True
            if self._native or (not msg.is_extended_id and self.accepts(msg.arbitration_id)):
                st.count_frame(msg, sent=False)
                return msg, True
            st.filtered += 1
            # look at what else is already queued before giving the timeout back
            msg = self.inner.recv(0.0)
        return None, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg``; raises :class:`CanSendError` (counted in ``tx_failed``) when it cannot."""
        if self._is_shutdown:
            self.stats.tx_failed += 1
            raise CanSendError("send on a bus that was shut down")
        try:
            self.inner.send(msg, timeout)
        except (can.CanError, OSError, ValueError) as e:
            self.stats.tx_failed += 1
            raise CanSendError(f"send failed: {e}") from e
        self.stats.count_frame(msg, sent=True)

    def drain(self, limit: int = 256):
        """Yield up to ``limit`` frames already waiting, without blocking."""
        recv = self.recv
        for _ in range(limit):
            msg = recv(0.0)
            if msg is None:
                return
            yield msg

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        super().shutdown()
        self.inner.shutdown()


def open_bus(spec: BusSpec | str, accept: Iterable[tuple[int, int]] = (), *,
             stats: BusStats | None = None, receive_own_messages: bool = False) -> CanBus:
    """Open the bus described by ``spec`` with receive filters ``accept`` [(can_id, mask)].

    Raises :class:`BusSpecError` for a bad spec and when the interface cannot
    be opened (e.g. no vcan0, or no SocketCAN in the kernel).
    """
    if isinstance(spec, str):
        spec = parse_bus_spec(spec)
    accept = list(accept)
    kwargs: dict = {"receive_own_messages": receive_own_messages}
    native = spec.interface == "socketcan"
    if native and accept:
        kwargs["can_filters"] = _filters(accept)
    if spec.interface not in ("socketcan", "virtual"):
        kwargs["bitrate"] = spec.bitrate  # real adapters need it; vcan/virtual have none
    try:
        inner = can.Bus(interface=spec.interface, channel=spec.channel, **kwargs)
    except (can.CanInterfaceNotImplementedError, ImportError) as e:
        raise BusSpecError(f"bus={spec}: interface not available here ({e})") from None
    except (can.CanInitializationError, OSError) as e:
        # e.g. no vcan0, or no SocketCAN at all in this kernel: a configuration problem
        raise BusSpecError(f"bus={spec}: cannot open ({e})") from None
    return CanBus(inner, accept, stats=stats, native_filters=native, spec=spec)
