"""MAVLink 2 signing policy: sign everything we send, trust only signed input.

Policy (docs/notes/mavlink.md): with a key configured,

* any *command-type* message (anything that changes the vehicle: ``COMMAND_*``
  requests, every ``SET_*``/``SETUP_SIGNING``, ``SET_MODE``, parameter and
  mission writes, manual / RC overrides, ...) must carry a valid signature;
* so must every message that *steers the robot* (:data:`STEERING_MSG_IDS`: the
  autopilot's heartbeat and mode, its pose, the EKF origin, the evader's
  position), unless the link is explicitly opened with
  ``require_signed_inputs=False`` (interop with an unsigned router);
* other traffic (status text, acks, radio status, ...) may arrive unsigned.

Unsigned, wrongly signed and replayed packets of the first two kinds are
dropped by the parser and counted. "Valid" is the MAVLink 2 signing rule: the
HMAC matches, and the 48-bit timestamp is newer than the last one accepted on
the same ``(link_id, sysid, compid)`` stream; a stream never seen before may
not start more than 60 s behind our own signing clock. The command set is built
from the dialect by name rules, so new messages of the same families are covered.

The key is read from a file (:func:`load_key`), never from the command line
(it would leak through ``ps`` and shell history).
"""
from __future__ import annotations

import hashlib
import hmac
import os
import re
import stat
import struct

from ddr_pursuit.controller.errors import ParameterError

from .dialect import mavlink

__all__ = ["COMMAND_MSG_IDS", "STEERING_MSG_IDS", "is_command_msg", "SigningPolicy", "load_key",
           "refuse_zero_key", "harden_signing", "KEY_LEN"]

#: signing key length [byte]
KEY_LEN = 32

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


#: Message ids whose content steers the robot (read by :class:`~.inputs.InputState`).
STEERING_MSG_IDS = frozenset((
    mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_FOLLOW_TARGET, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
))


def is_command_msg(msg_id: int) -> bool:
    """True if ``msg_id`` is a command-type (vehicle-changing) message."""
    return msg_id in COMMAND_MSG_IDS


class SigningPolicy:
    """The ``allow_unsigned_callback`` for ``setup_signing``, counting what it rejects.

    pymavlink calls it for every unsigned packet and every packet whose signature
    (or timestamp) check failed; returning False makes the parser drop it.
    :func:`harden_signing` adds why a signature failed (``bad_signatures``: the
    HMAC does not match; ``replays``: the timestamp is not newer than the
    stream's last, or a new stream starts more than 60 s in the past).

    Parameters
    ----------
    require_signed_inputs : bool
        Also refuse :data:`STEERING_MSG_IDS` without a valid signature (default).
    """

    __slots__ = ("require_inputs", "rejected", "rejected_inputs", "accepted_unsigned", "bad_signatures",
                 "replays")

    def __init__(self, require_signed_inputs: bool = True) -> None:
        self.require_inputs = bool(require_signed_inputs)
        self.rejected = 0            # command-type messages refused [-]
        self.rejected_inputs = 0     # steering messages refused [-]
        self.accepted_unsigned = 0   # other messages let through without a valid signature [-]
        self.bad_signatures = 0      # signed packets whose HMAC is wrong [-]
        self.replays = 0             # correctly signed packets with an old timestamp [-]

    def __call__(self, mav, msg_id: int) -> bool:
        if msg_id in COMMAND_MSG_IDS:
            self.rejected += 1
            return False
        if self.require_inputs and msg_id in STEERING_MSG_IDS:
            self.rejected_inputs += 1
            return False
        self.accepted_unsigned += 1
        return True


#: the longest accepted key file: 64 hex digits and a CR LF [byte]
_KEY_FILE_MAX = 2 * KEY_LEN + 2
_HEX = frozenset(b"0123456789abcdefABCDEF")


def load_key(path: str) -> bytes:
    """Read the 32-byte signing key from the regular file ``path``.

    Accepted formats (nothing else):

    * **raw**: exactly 32 bytes, the key itself, unless all 32 are hex digits
      (that is 32 hex digits, i.e. a 16-byte key typed by hand: refused as ambiguous);
    * **hex**: exactly 64 hex digits (either case), optionally followed by one
      ``\\n`` or ``\\r\\n``.

    An all-zero key is refused (:func:`refuse_zero_key`).

    Raises ParameterError for a missing, unreadable or malformed file, for
    anything but a regular file (a FIFO or device is refused without reading
    it, so it cannot block), and for a file group or others may access (a
    shared key is no key).
    """
    try:
        # O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise ParameterError(f"signing key file {path!r}: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError(f"signing key file {path!r}: not a regular file")
        if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise ParameterError(f"signing key file {path!r}: readable by group/others (chmod 600 it)")
        if st.st_size > _KEY_FILE_MAX:
            raise ParameterError(f"signing key file {path!r}: {st.st_size} bytes; need 32 raw bytes or 64 hex digits")
        try:
            data = os.read(fd, _KEY_FILE_MAX + 1)
        except OSError as e:
            raise ParameterError(f"signing key file {path!r}: {e.strerror}") from None
    finally:
        os.close(fd)
    return refuse_zero_key(_parse_key(path, data), f"signing key file {path!r}", path)


def refuse_zero_key(key: bytes, what: str, path: str = "FILE") -> bytes:
    """``key`` [32 byte], or ParameterError naming ``what`` if it is all zeros: the well-known "no key" of
    MAVLink tools, which anyone can sign with; the message says how to make a key file at ``path``."""
    if not any(key):
        raise ParameterError(f"{what}: the key is all zeros, which is no secret; make one with "
                             f"`head -c 32 /dev/urandom > {path} && chmod 600 {path}`")
    return key


def _parse_key(path: str, data: bytes) -> bytes:
    """The key in ``data`` (see :func:`load_key` for the formats), else ParameterError."""
    if len(data) == KEY_LEN:
        if all(b in _HEX for b in data):
            raise ParameterError(f"signing key file {path!r}: 32 hex digits are a 16-byte key; "
                                 "need 64 hex digits or 32 raw bytes")
        return bytes(data)
    text = data[:-2] if data.endswith(b"\r\n") else data[:-1] if data.endswith(b"\n") else data
    if len(text) == 2 * KEY_LEN and all(b in _HEX for b in text):
        return bytes.fromhex(text.decode("ascii"))
    raise ParameterError(f"signing key file {path!r}: need 32 raw bytes or 64 hex digits, got {len(data)} bytes")


_TS = struct.Struct("<IH")


#: a new signed stream may start at most this far behind our signing clock [10 us] (60 s)
_NEW_STREAM_MAX_AGE = 6_000_000


def _check_signature(mav, policy, msgbuf, src_system: int, src_component: int) -> bool:
    """pymavlink's ``MAVLink.check_signature`` with the HMAC verified *before* the timestamp is stored.

    pymavlink 2.4.50 records a packet's timestamp for its (link, system, component)
    stream before it compares the signature, so one forged packet with a far-future
    timestamp makes every genuine packet of that stream "old" (a denial of service).
    The C library checks the signature first; so does this. Failures are counted
    in ``policy`` (a :class:`SigningPolicy`, or None).
    """
    tlow, thigh = _TS.unpack(msgbuf[-12:-6])
    timestamp = tlow + (thigh << 32)
    signing = mav.signing
    h = hashlib.sha256()
    h.update(signing.secret_key)
    h.update(msgbuf[:-6])
    if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
        if policy is not None:
            policy.bad_signatures += 1
        return False
    key = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(key)
    if (timestamp <= last) if last is not None else (timestamp + _NEW_STREAM_MAX_AGE < signing.timestamp):
        if policy is not None:
            policy.replays += 1   # replayed / reordered, or a new stream from the past
        return False
    signing.stream_timestamps[key] = timestamp
    if timestamp > signing.timestamp:
        signing.timestamp = timestamp
    return True


def harden_signing(mav, policy: SigningPolicy | None = None) -> None:
    """Replace ``mav.check_signature`` (one parser instance) by :func:`_check_signature`."""
    def check(msgbuf, src_system, src_component):
        return _check_signature(mav, policy, msgbuf, src_system, src_component)
    mav.check_signature = check
