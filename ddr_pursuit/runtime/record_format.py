"""The run record's format: channels, JSON schemas, the tick's fields and how a ring row becomes a message.

Shared by the writer (:mod:`ddr_pursuit.runtime.record_mcap`) and the reader (:mod:`ddr_pursuit.runtime.record_read`);
the layout with units is in docs/records.md. NaN (no valid value) and infinities are written as JSON null.
"""
from __future__ import annotations

import json
import math
from dataclasses import fields, is_dataclass

from ddr_pursuit.controller.policies import code_name
from ddr_pursuit.controller.status import MODE_NAMES, REASON_NAMES

__all__ = ["TICK_FIELDS", "EVENTS", "TOPICS", "PROFILE", "SCHEMAS", "finite", "jsonable", "tick_message", "tick_json",
           "package_version"]

#: the floats one tick copies into the ring, in ring order (units in docs/records.md)
TICK_FIELDS = ("t", "xp", "yp", "thp", "xe", "ye", "ev_age", "cmd_l", "cmd_r", "sent_l", "sent_r", "mode", "code",
               "reason", "ttc", "true_xp", "true_yp", "true_thp", "true_xe", "true_ye")
#: event kinds (an index into this tuple travels through the event ring)
EVENTS = ("start", "arm", "capture", "resume", "halt", "signal", "end")
#: MCAP header profile: none of the well-known ones (no ROS messages), as the spec allows
PROFILE = ""
TOPICS = {"config": "/ddr/config", "tick": "/ddr/tick", "event": "/ddr/event"}

_NUM = {"type": ["number", "null"]}
_XY = {"type": "object", "properties": {"x": _NUM, "y": _NUM}}
_WHEELS = {"type": "object", "properties": {"left": _NUM, "right": _NUM}}
#: JSON schemas of the three channels (Foxglove and any JSON-schema tool read the fields and their meaning)
SCHEMAS = {
    "config": {"title": "ddr_pursuit.Config", "type": "object", "properties": {
        "version": {"type": "string"}, "transport": {"type": "string"}, "scenario": {"type": "string"},
        "rate_hz": {"type": "number"}, "lockstep": {"type": "boolean"},
        "capture_distance_m": _NUM, "options": {"type": "object"},
        "robot_file": {"type": ["string", "null"]}, "robot_file_text": {"type": ["string", "null"]}}},
    "tick": {"title": "ddr_pursuit.Tick", "type": "object", "properties": {
        "t": {"type": "number", "description": "game time since the drives armed [s]"},
        "pursuer": {"type": "object", "description": "pose the controller used [m, m, rad]",
                    "properties": {"x": _NUM, "y": _NUM, "theta": _NUM}},
        "evader": {"type": "object", "description": "evader estimate [m, m] and its age [s]",
                   "properties": {"x": _NUM, "y": _NUM, "age": _NUM}},
        "command": dict(_WHEELS, description="the controller's wheel command [rad/s]"),
        "sent": dict(_WHEELS, description="the wheel command as sent (zeros while a gate held) [rad/s]"),
        "mode": {"type": "string"}, "region": {"type": "string"},
        "reason": {"type": "string", "description": "why the command is what it is (ok, stale, ...)"},
        "ttc": dict(_NUM, description="the policy's time to capture [s]"),
        "distance": dict(_NUM, description="pursuer-evader distance as the controller saw it [m]"),
        "truth": {"type": ["object", "null"], "description": "simulated ground truth [m, m, rad, m, m]",
                  "properties": {"pursuer": {"type": "object"}, "evader": _XY}}}},
    "event": {"title": "ddr_pursuit.Event", "type": "object", "properties": {
        "t": dict(_NUM, description="game time [s]"), "event": {"type": "string", "enum": list(EVENTS)},
        "detail": {"type": "string"}, "value": _NUM}},
}


def finite(v: float):
    return v if v == v and v not in (math.inf, -math.inf) else None


def jsonable(obj, depth: int = 0):
    """Options / scenario objects as plain JSON values (dataclasses by field, NaN as null, the rest as str)."""
    if depth > 8:
        return str(obj)
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name), depth + 1) for f in fields(obj)}
    if isinstance(obj, dict):
        return {str(k): jsonable(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, depth + 1) for v in obj]
    if isinstance(obj, float):
        return finite(obj)
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    return str(obj)


def tick_message(row: list) -> dict:
    """One ring row as the ``/ddr/tick`` JSON object (NaN -> null)."""
    r = dict(zip(TICK_FIELDS, row))
    m = int(r["mode"])
    mode = MODE_NAMES[m] if 0 <= m < len(MODE_NAMES) else "none"
    reason = int(r["reason"])
    d = math.hypot(r["xe"] - r["xp"], r["ye"] - r["yp"])
    truth = None
    if r["true_xp"] == r["true_xp"]:
        truth = {"pursuer": {"x": finite(r["true_xp"]), "y": finite(r["true_yp"]), "theta": finite(r["true_thp"])},
                 "evader": {"x": finite(r["true_xe"]), "y": finite(r["true_ye"])}}
    return {"t": finite(r["t"]), "pursuer": {"x": finite(r["xp"]), "y": finite(r["yp"]), "theta": finite(r["thp"])},
            "evader": {"x": finite(r["xe"]), "y": finite(r["ye"]), "age": finite(r["ev_age"])},
            "command": {"left": finite(r["cmd_l"]), "right": finite(r["cmd_r"])},
            "sent": {"left": finite(r["sent_l"]), "right": finite(r["sent_r"])},
            "mode": mode, "region": code_name(mode, int(r["code"])),
            "reason": REASON_NAMES[reason] if 0 <= reason < len(REASON_NAMES) else str(reason),
            "ttc": finite(r["ttc"]), "distance": finite(d), "truth": truth}


_INF = (math.inf, -math.inf)
_LABELS: dict = {}


def _n(v: float) -> str:
    """A float as JSON (``repr``, as ``json.dumps`` writes it; NaN and infinities as null)."""
    return "null" if v != v or v in _INF else repr(v)


def _labels(mode: float, code: float, reason: float) -> str:
    """The mode, region and reason members of a tick, encoded once per combination."""
    key = (mode, code, reason)
    text = _LABELS.get(key)
    if text is None:
        m = tick_message([0.0] * 11 + [mode, code, reason] + [math.nan] * 6)
        text = ",".join(f'"{k}":{json.dumps(m[k])}' for k in ("mode", "region", "reason"))
        if len(_LABELS) < 4096:
            _LABELS[key] = text
    return text


def tick_json(row: list) -> bytes:
    """``json.dumps(tick_message(row))`` (compact), written directly: the writer's per-row cost."""
    (t, xp, yp, thp, xe, ye, age, cl, cr, sl, sr, mode, code, reason, ttc, txp, typ, tth, txe, tye) = row
    d = math.hypot(xe - xp, ye - yp)
    truth = "null" if txp != txp else (f'{{"pursuer":{{"x":{_n(txp)},"y":{_n(typ)},"theta":{_n(tth)}}},'
                                       f'"evader":{{"x":{_n(txe)},"y":{_n(tye)}}}}}')
    return (f'{{"t":{_n(t)},"pursuer":{{"x":{_n(xp)},"y":{_n(yp)},"theta":{_n(thp)}}},'
            f'"evader":{{"x":{_n(xe)},"y":{_n(ye)},"age":{_n(age)}}},'
            f'"command":{{"left":{_n(cl)},"right":{_n(cr)}}},"sent":{{"left":{_n(sl)},"right":{_n(sr)}}},'
            f'{_labels(mode, code, reason)},"ttc":{_n(ttc)},"distance":{_n(d)},"truth":{truth}}}').encode()


def package_version() -> str:
    try:
        from importlib.metadata import version
        return version("ddr-pursuit")
    except Exception:  # not installed: the record still opens
        return "unknown"
