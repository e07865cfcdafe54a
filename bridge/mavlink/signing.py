"""MAVLink 2 signing policy: sign everything we send, accept unsigned data only.

Policy (docs/notes/mavlink.md): with a key configured, any *command-type*
message (anything that changes the vehicle: ``COMMAND_*`` requests, every
``SET_*``/``SETUP_SIGNING``, ``SET_MODE``, parameter and mission writes, manual
/ RC overrides, ...) must carry a valid signature; unsigned or wrongly signed
ones are rejected and counted. Non-command traffic (telemetry, heartbeats,
acks) may arrive unsigned, so that unsigned routers and ground stations still
interoperate. The set is built from the dialect by name rules, so new
messages of the same families are covered.

The key is 32 bytes read from a file (raw 32 bytes, or 64 hex digits), never
from the command line (it would leak through ``ps`` and shell history).
"""
from __future__ import annotations

import hashlib
import hmac
import os
import re
import stat
import struct
import types

from controller.errors import ParameterError

from .dialect import mavlink

__all__ = ["COMMAND_MSG_IDS", "is_command_msg", "SigningPolicy", "load_key", "harden_signing"]

_WRITE_NAME = re.compile(
    r"^(COMMAND_(INT|LONG|CANCEL)(_STAMPED)?|SET_.*|SETUP_SIGNING|CHANGE_OPERATOR_CONTROL"
    r"|PARAM_(SET|EXT_SET|MAP_RC)|MISSION_(ITEM|ITEM_INT|COUNT|CLEAR_ALL|SET_CURRENT|WRITE_PARTIAL_LIST)"
    r"|FENCE_POINT|RALLY_POINT|SAFETY_SET_ALLOWED_AREA|MANUAL_CONTROL|MANUAL_SETPOINT"
    r"|RC_CHANNELS_OVERRIDE|FILE_TRANSFER_PROTOCOL|LOG_ERASE|SECURE_COMMAND|.*_CONTROL$"
    r"|.*_SET_.*|.*_CONFIGURE$|HIL_.*|GPS_INJECT_DATA|GPS_RTCM_DATA|BUTTON_CHANGE)"
)
#: Message ids that need a valid signature when signing is on.
COMMAND_MSG_IDS = frozenset(
    mid for mid, cls in mavlink.mavlink_map.items() if _WRITE_NAME.fullmatch(cls.msgname) and not cls.msgname.endswith(("_ACK", "_RESPONSE", "_REPLY"))
)


def is_command_msg(msg_id: int) -> bool:
    """True if ``msg_id`` is a command-type (vehicle-changing) message."""
    return msg_id in COMMAND_MSG_IDS


class SigningPolicy:
    """The ``allow_unsigned_callback`` for ``setup_signing``, counting what it rejects.

    pymavlink calls it for every unsigned packet and every packet whose signature
    (or timestamp) check failed; returning False makes the parser drop it.
    """

    __slots__ = ("rejected", "accepted_unsigned")

    def __init__(self) -> None:
        self.rejected = 0            # command-type messages refused [-]
        self.accepted_unsigned = 0   # non-command messages let through unsigned [-]

    def __call__(self, mav, msg_id: int) -> bool:
        if msg_id in COMMAND_MSG_IDS:
            self.rejected += 1
            return False
        self.accepted_unsigned += 1
        return True


def load_key(path: str) -> bytes:
    """Read a 32-byte signing key from ``path`` (32 raw bytes or 64 hex digits).

    Raises ParameterError for a missing, unreadable or malformed file, and for
    a file others can read (a shared key is no key).
    """
    try:
        st = os.stat(path)
        with open(path, "rb") as f:
            data = f.read(200)
    except OSError as e:
        raise ParameterError(f"signing key file {path!r}: {e.strerror}") from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ParameterError(f"signing key file {path!r}: readable by group/others (chmod 600 it)")
    if len(data) == 32:
        return bytes(data)
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise ParameterError(f"signing key file {path!r}: need 32 raw bytes or 64 hex digits, got {len(data)} bytes")


_TS = struct.Struct("<IH")


def _check_signature(self, msgbuf, src_system: int, src_component: int) -> bool:
    """pymavlink's ``MAVLink.check_signature`` with the HMAC verified *before* the timestamp is stored.

    pymavlink 2.4.50 records a packet's timestamp for its (link, system, component)
    stream before it compares the signature, so one forged packet with a far-future
    timestamp makes every genuine packet of that stream "old" (a denial of service).
    The C library checks the signature first; so does this.
    """
    tlow, thigh = _TS.unpack(msgbuf[-12:-6])
    timestamp = tlow + (thigh << 32)
    h = hashlib.sha256()
    h.update(self.signing.secret_key)
    h.update(msgbuf[:-6])
    if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
        return False
    key = (msgbuf[-13], src_system, src_component)
    last = self.signing.stream_timestamps.get(key)
    if last is not None:
        if timestamp <= last:
            return False  # replay or reordering
    elif timestamp + 6000 * 1000 < self.signing.timestamp:
        return False      # a new stream more than 60 s in the past (10 us units)
    self.signing.stream_timestamps[key] = timestamp
    if timestamp > self.signing.timestamp:
        self.signing.timestamp = timestamp
    return True


def harden_signing(mav) -> None:
    """Replace ``mav.check_signature`` (one parser instance) by :func:`_check_signature`."""
    mav.check_signature = types.MethodType(_check_signature, mav)
