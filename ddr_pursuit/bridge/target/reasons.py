"""Rejected inputs of one surface, counted by reason; the first few logged at debug with what was wrong.

Every target source (udp, mavlink, python, ROS 2) keeps one :class:`Rejections`:
its decoder and its admission (:class:`bridge.target.gate.TargetGate`) both
count there, so "0 accepted, 114 stale, 456 malformed" becomes "114 stale,
400 not_json, 56 out_of_range" and, at ``--log-level debug``, the first
:data:`LOG_FIRST` refusals (and the first of every new reason) name the field
and the rule. The reason names are :data:`REASONS`; a count is an int in one
dict, so counting costs the loop one dict update.
"""
from __future__ import annotations

import logging

__all__ = ["Rejections", "REASONS", "LOG_FIRST", "words"]

log = logging.getLogger("ddr_pursuit.inputs")

#: refusals logged at debug per surface (then only the first of a reason not seen before)
LOG_FIRST = 10

#: reason -> what it means (docs/security.md lists the same words)
REASONS = {
    "too_big": "the datagram is longer than the format allows",
    "not_json": "not UTF-8 JSON, or not a JSON object",
    "bad_version": "the format version field is missing or not ours",
    "missing_field": "a required field is missing (or neither position form is given)",
    "unknown_field": "a field this format does not have (a typo is refused, not ignored)",
    "bad_form": "both position forms at once (range/bearing and x/y)",
    "bad_type": "a field of the wrong type (a string where a number belongs)",
    "non_finite": "a number that is NaN, infinite or too large for a float",
    "out_of_range": "a finite number outside what a target can be (a negative range, a position beyond the field)",
    "wrong_frame": "a frame this source does not take",
    "unsigned": "no authentication tag, and a key is configured",
    "bad_tag": "the authentication tag (a MAVLink signature) does not match the datagram",
    "source_not_allowed": "the sender's address is not in the allow-list",
    "stale": "stamped longer ago than the input timeout",
    "future_stamp": "stamped further in the future than the input timeout (a clock mismatch or a forgery)",
    "no_pose": "a robot-frame target while the robot's own pose is unknown",
    "jump": "moved faster than the evader can since the last accepted target",
    "reordered": "not newer than the last accepted target (a duplicate, a replay, or reordered)",
    "undecodable": "bytes that do not decode (a ROS 2 sample of another type, MAVLink garbage)",
    "bad_crc": "a MAVLink packet whose checksum is wrong",
}


class Rejections:
    """Refusals of one input surface ``surface`` (``target udp``, ...), by reason [-].

    ``add(reason, detail)`` counts one; ``detail`` (a callable returning the sentence, or a str) is only
    evaluated when it is logged, so the loop builds no string for a refusal it does not log.
    """

    __slots__ = ("surface", "counts", "logged", "log_first")

    def __init__(self, surface: str, log_first: int = LOG_FIRST) -> None:
        self.surface = str(surface)
        self.counts: dict[str, int] = {}
        self.logged = 0
        self.log_first = int(log_first)

    def add(self, reason: str, detail=None) -> None:
        """Count one refusal for ``reason`` (a :data:`REASONS` key); log it at debug if among the first."""
        counts = self.counts
        n = counts.get(reason, 0)
        counts[reason] = n + 1
        if (self.logged < self.log_first or n == 0) and log.isEnabledFor(logging.DEBUG):
            self.logged += 1
            try:
                text = detail() if callable(detail) else detail
            except Exception as e:  # a debug line must never cost the run: say what failed instead
                text = f"(detail not available: {type(e).__name__})"
            log.debug("%s: refused (%s)%s", self.surface, reason, f": {text}" if text else "")

    @property
    def total(self) -> int:
        """All refusals [-]."""
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        """Reason -> count, the most frequent first (for the summary and the record)."""
        counts = self.counts.copy()  # one C call: the loop may add a reason meanwhile (the tap's thread reads)
        return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))

    def words(self, most: int = 4) -> str:
        """:func:`words` of these counts."""
        return words(self.as_dict(), most)


def words(counts: dict, most: int = 4) -> str:
    """``not_json=400 stale=114`` of the ``most`` most frequent reasons of ``counts`` (``...`` if more), or ``""``."""
    items = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    text = " ".join(f"{k}={v}" for k, v in items[:most])
    return text + (" ..." if len(items) > most else "")
