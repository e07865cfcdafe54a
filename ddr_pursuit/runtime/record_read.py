"""Reading a run record back: the ``mcap`` package's stream reader, every chunk's CRC checked.

Anything that is not a complete ddr-pursuit record (not MCAP, truncated, a broken chunk, a message
that is not JSON, no ``/ddr/config``) is one :class:`RecordError` with one line of text.
"""
from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field

from .record_format import TOPICS

__all__ = ["Record", "RecordError", "read_record"]

class RecordError(ValueError):
    """A file that is not a complete ddr-pursuit run record (bad magic, truncated, a broken chunk)."""


@dataclass
class Record:
    """A run record read back: ``config`` (the ``/ddr/config`` message), ``ticks`` (``/ddr/tick`` messages
    in order), ``events`` (``/ddr/event`` messages), ``channels`` topic -> message count."""

    config: dict = field(default_factory=dict)
    ticks: list = field(default_factory=list)
    events: list = field(default_factory=list)
    channels: dict = field(default_factory=dict)

    def end(self) -> dict:
        """The ``end`` event's detail (``end``, ``exit_status``, ``ticks_recorded``, ``dropped``), {} if none."""
        for e in reversed(self.events):
            if e.get("event") == "end":
                try:
                    return json.loads(e.get("detail") or "{}")
                except ValueError:
                    return {}
        return {}


_TRUNCATED = "truncated MCAP record: it ends before its footer (the run did not end cleanly)"


def read_record(source) -> Record:
    """Read a record (a path or a binary stream) with the ``mcap`` reader, every chunk's CRC checked.

    RecordError (one line) for anything that is not a complete record: not MCAP, truncated (no footer:
    the run did not end cleanly), a broken chunk, a message that is not JSON, or no ``/ddr/config``."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Footer, Message
    if isinstance(source, (str, os.PathLike)):
        try:
            stream = open(source, "rb")
        except OSError as e:
            raise RecordError(f"cannot read: {e.strerror or e}") from None
    else:
        stream = source
    rec, topics, footer = Record(), {}, False
    try:
        for r in StreamReader(stream, skip_magic=False, validate_crcs=True, record_size_limit=1 << 28).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                _take(rec, topics.get(r.channel_id), r.data)
            elif isinstance(r, Footer):
                footer = True
    except RecordError:
        raise
    except (EndOfFile, struct.error):  # the bytes ran out inside a record
        raise RecordError(_TRUNCATED) from None
    except (McapError, EOFError, ValueError, KeyError, IndexError, OverflowError, MemoryError) as e:
        raise RecordError(f"not a readable MCAP record: {type(e).__name__}: {e}") from None
    except Exception as e:  # a decompressor's own error type (zstd, lz4): the same verdict
        raise RecordError(f"not a readable MCAP record: {type(e).__name__}: {e}") from None
    finally:
        if isinstance(source, (str, os.PathLike)):
            stream.close()
    if not footer:
        raise RecordError(_TRUNCATED)
    if not rec.config:
        raise RecordError("not a ddr-pursuit run record: no /ddr/config message")
    return rec


def _take(rec: Record, topic: str | None, data: bytes) -> None:
    if topic is None:
        raise RecordError("a message on an undeclared channel")
    try:
        obj = json.loads(data)
    except ValueError as e:
        raise RecordError(f"{topic}: a message that is not JSON ({e})") from None
    if not isinstance(obj, dict):
        raise RecordError(f"{topic}: a message that is not a JSON object")
    rec.channels[topic] = rec.channels.get(topic, 0) + 1
    if topic == TOPICS["config"]:
        rec.config = obj
    elif topic == TOPICS["tick"]:
        rec.ticks.append(obj)
    elif topic == TOPICS["event"]:
        rec.events.append(obj)
