"""Reading a run record back: the ``mcap`` package's stream reader, every chunk's CRC checked.

Anything that is not a complete ddr-pursuit record (not MCAP, truncated, a broken chunk, a message
that is not JSON, no ``/ddr/config``) is one :class:`RecordError` with one line of text. With
``recover=True`` a record that ends early (a ``.part`` a SIGKILL or a power cut left) is read up to its
last complete chunk instead, and the :class:`Record` says how much was recovered (``recovered``).
"""
from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field

from .record_format import TOPICS

__all__ = ["Record", "RecordError", "read_record", "being_written"]


class RecordError(ValueError):
    """A file that is not a complete ddr-pursuit run record (bad magic, truncated, a broken chunk)."""


@dataclass
class Record:
    """A run record read back: ``config`` (the ``/ddr/config`` message), ``ticks`` (``/ddr/tick`` messages
    in order), ``events`` (``/ddr/event`` messages), ``inputs`` (``/ddr/inputs`` messages in order: every
    input surface's refusals by reason), ``game`` (the ``/ddr/game`` message: the game played, {} in a record
    from before it or of a run that never armed), ``channels`` topic -> message count (every channel,
    the 3D view's included). ``recovered`` is None for a complete record, else what a recovering read
    kept of an incomplete one: ``bytes_used`` / ``bytes_total`` [byte], ``messages`` [-] and ``why`` (the
    reading's verdict on the rest)."""

    config: dict = field(default_factory=dict)
    ticks: list = field(default_factory=list)
    events: list = field(default_factory=list)
    inputs: list = field(default_factory=list)
    game: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    recovered: dict | None = None

    def refusals(self) -> dict:
        """Surface name -> its last ``/ddr/inputs`` message (``final`` true: the end of the run's counts, the
        summary's; false: the last periodic count a record that ends early kept), in the order first seen."""
        out: dict = {}
        for m in self.inputs:
            name = m.get("surface")
            if isinstance(name, str):
                out[name] = m
        return out

    def end(self) -> dict:
        """The ``end`` event's detail (``end``, ``exit_status``, ``ticks_recorded``, ``dropped``), {} if none."""
        for e in reversed(self.events):
            if e.get("event") == "end":
                try:
                    return json.loads(e.get("detail") or "{}")
                except ValueError:
                    return {}
        return {}


def being_written(path) -> bool:
    """True if a live process holds the record writer's lock (flock) on ``path``: a ``.part`` being written
    now, as opposed to one a crash left. False where it cannot be opened or there is no flock."""
    try:
        import fcntl
    except ImportError:
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


_TRUNCATED = "truncated MCAP record: it ends before its footer (the run did not end cleanly)"


class _Counting:
    """A binary stream that counts the bytes read from it (where the last whole record ended)."""

    def __init__(self, stream) -> None:
        self.stream, self.n = stream, 0

    def read(self, size: int = -1) -> bytes:
        b = self.stream.read(size)
        self.n += len(b)
        return b


def read_record(source, recover: bool = False) -> Record:
    """Read a record (a path or a binary stream) with the ``mcap`` reader, every chunk's CRC checked.

    RecordError (one line) for anything that is not a complete record: not MCAP, truncated (no footer:
    the run did not end cleanly), a broken chunk, a message that is not JSON, or no ``/ddr/config``.
    ``recover``: a record that starts right but breaks off (truncated, or garbage after the last whole
    chunk) is returned with what came before the break and ``recovered`` set; still a RecordError when
    not even the ``/ddr/config`` message is there."""
    if isinstance(source, (str, os.PathLike)):
        try:
            stream = open(source, "rb")
        except OSError as e:
            raise RecordError(f"cannot read: {e.strerror or e}") from None
    else:
        stream = source
    try:
        return _read(stream, recover)
    finally:
        if isinstance(source, (str, os.PathLike)):
            stream.close()


def _read(stream, recover: bool) -> Record:
    rec, state = Record(), {"config": False, "footer": False, "used": 0, "messages": 0}
    counted = _Counting(stream)
    why = _walk(counted, rec, state)
    if why is None and not state["footer"]:
        why = _TRUNCATED
    if why is not None and not (recover and state["config"] and state["used"] > 0):
        raise RecordError(why)
    if not state["config"]:
        raise RecordError("not a ddr-pursuit run record: no /ddr/config message")
    if why is not None:
        total = counted.n + _rest(stream)
        rec.recovered = {"bytes_used": state["used"], "bytes_total": total, "messages": state["messages"],
                         "why": why}
    return rec


def _rest(stream) -> int:
    """Bytes left unread in ``stream`` (counted, not kept)."""
    n = 0
    try:
        while True:
            b = stream.read(1 << 20)
            if not b:
                return n
            n += len(b)
    except (OSError, ValueError):
        return n


def _walk(counted, rec: Record, state: dict) -> str | None:
    """Read records into ``rec``; None at a clean end, else the one-line reason reading stopped."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Footer, Message
    from mcap.stream_reader import StreamReader
    topics: dict = {}
    try:
        for r in StreamReader(counted, skip_magic=False, validate_crcs=True, record_size_limit=1 << 28).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                _take(rec, topics.get(r.channel_id), r.data, state)
            elif isinstance(r, Footer):
                state["footer"] = True
            state["used"] = counted.n  # a whole record (a chunk: all of its messages) is in
    except RecordError as e:
        return str(e)
    except (EndOfFile, struct.error):  # the bytes ran out inside a record
        return _TRUNCATED
    except (McapError, EOFError, ValueError, KeyError, IndexError, OverflowError, MemoryError) as e:
        return f"not a readable MCAP record: {type(e).__name__}: {e}"
    except Exception as e:  # a decompressor's own error type (zstd, lz4): the same verdict
        return f"not a readable MCAP record: {type(e).__name__}: {e}"
    return None


def _take(rec: Record, topic: str | None, data: bytes, state: dict) -> None:
    if topic is None:
        raise RecordError("a message on an undeclared channel")
    try:
        obj = json.loads(data)
    except ValueError as e:
        raise RecordError(f"{topic}: a message that is not JSON ({e})") from None
    if not isinstance(obj, dict):
        raise RecordError(f"{topic}: a message that is not a JSON object")
    rec.channels[topic] = rec.channels.get(topic, 0) + 1
    state["messages"] += 1
    if topic == TOPICS["config"]:
        rec.config, state["config"] = obj, True
    elif topic == TOPICS["tick"]:
        rec.ticks.append(obj)
    elif topic == TOPICS["event"]:
        rec.events.append(obj)
    elif topic == TOPICS["inputs"]:
        rec.inputs.append(obj)
    elif topic == TOPICS["game"]:
        rec.game = obj
