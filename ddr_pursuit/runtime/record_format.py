"""The run record's format: channels, JSON schemas, the tick's fields and how a ring row becomes a message.

Shared by the writer (:mod:`ddr_pursuit.runtime.record_mcap`) and the reader (:mod:`ddr_pursuit.runtime.record_read`);
the layout with units is in docs/records.md; the 3D view's channels (Foxglove's well-known schemas) are in
:mod:`ddr_pursuit.runtime.record_foxglove`. A number with no valid value (NaN, an infinity) is left out of its
message: the schemas declare plain ``"type": "number"`` and an object's every field with its type, the one
JSON-schema form Foxglove's and Lichtblick's channel parser (``parseJsonSchema``) accepts (it refuses a list of
types such as ``["number", "null"]`` and an ``object`` without ``properties``, and then loads no channel).
"""
from __future__ import annotations

import json
import math

from ddr_pursuit.bridge.target.reasons import REASONS
from ddr_pursuit.controller.policies import code_name
from ddr_pursuit.controller.status import MODE_NAMES, REASON_NAMES

from .record_game import SCHEMA as _GAME
from .record_inputs import CAN_DETAIL, CAN_REFUSED, LINK_DETAIL, LINK_REFUSED
from .record_values import finite, jsonable, prune  # (re-exported: the writers and readers import them from here)

__all__ = ["TICK_FIELDS", "EVENTS", "TOPICS", "PROFILE", "SCHEMAS", "finite", "jsonable", "prune", "tick_message",
           "tick_json", "package_version"]

#: the floats one tick copies into the ring, in ring order (units in docs/records.md)
TICK_FIELDS = ("t", "xp", "yp", "thp", "xe", "ye", "ev_age", "cmd_l", "cmd_r", "sent_l", "sent_r", "mode", "code",
               "reason", "ttc", "true_xp", "true_yp", "true_thp", "true_xe", "true_ye")
#: event kinds (an index into this tuple travels through the event ring)
EVENTS = ("start", "arm", "capture", "resume", "halt", "signal", "end")
#: MCAP header profile: none of the well-known ones (no ROS messages), as the spec allows
PROFILE = ""
TOPICS = {"config": "/ddr/config", "tick": "/ddr/tick", "event": "/ddr/event", "inputs": "/ddr/inputs",
          "game": "/ddr/game"}

_ABSENT = " (left out where there is no valid value)"


def _num(description: str) -> dict:
    return {"type": "number", "description": description + _ABSENT}


def _obj(description: str, **props) -> dict:
    return {"type": "object", "description": description, "properties": props}


_WHEEL = "wheel speed [rad/s]"


def _counts(description: str, names) -> dict:
    """An object of counts [-], one integer member per name (a name with no count is left out)."""
    return _obj(description, **{k: {"type": "integer", "minimum": 0} for k in names})


_REFUSED = tuple(REASONS) + CAN_REFUSED + tuple(k for k in LINK_REFUSED if k not in REASONS)
#: JSON schemas of the run's channels (Foxglove and any JSON-schema tool read the fields and their meaning)
SCHEMAS = {
    "config": {"title": "ddr_pursuit.Config", "type": "object", "properties": {
        "version": {"type": "string"}, "transport": {"type": "string"}, "scenario": {"type": "string"},
        "rate_hz": {"type": "number", "description": "control rate [Hz]"}, "lockstep": {"type": "boolean"},
        "capture_distance_m": _num("the capture circle's radius [m] (absent: a game without capture)"),
        # every run option, nested as the options are: free-form, so no fields are declared (a viewer shows
        # the object as it is; declaring none is what lets Foxglove's parser accept it)
        "options": {"type": "object", "description": "every run option (RunOptions, the scenario's parameters "
                    "included; null: an option not set)", "properties": {}},
        "robot_file": {"type": "string", "description": "the robot file's path (absent: none)"},
        "robot_file_text": {"type": "string", "description": "the robot file's text, first MiB (absent: none)"}}},
    "tick": {"title": "ddr_pursuit.Tick", "type": "object", "properties": {
        "t": _num("game time since the drives armed [s]"),
        "pursuer": _obj("pose the controller used [m, m, rad]", x=_num("x [m]"), y=_num("y [m]"),
                        theta=_num("heading [rad]")),
        "evader": _obj("evader estimate [m, m] and its age [s]", x=_num("x [m]"), y=_num("y [m]"),
                       age=_num("age of the evader input [s]")),
        "command": _obj("the controller's wheel command [rad/s]", left=_num(_WHEEL), right=_num(_WHEEL)),
        "sent": _obj("the wheel command as sent (zeros while a gate held) [rad/s]", left=_num(_WHEEL),
                     right=_num(_WHEEL)),
        "mode": {"type": "string"}, "region": {"type": "string"},
        "reason": {"type": "string", "description": "why the command is what it is (ok, stale, ...)"},
        "ttc": _num("the policy's time to capture [s]"),
        "distance": _num("pursuer-evader distance as the controller saw it [m]"),
        "truth": _obj("simulated ground truth [m, m, rad, m, m] (absent on a real robot)",
                      pursuer=_obj("true pursuer pose", x=_num("x [m]"), y=_num("y [m]"), theta=_num("heading [rad]")),
                      evader=_obj("true evader position", x=_num("x [m]"), y=_num("y [m]")))}},
    "event": {"title": "ddr_pursuit.Event", "type": "object", "properties": {
        "t": _num("game time [s]"), "event": {"type": "string", "enum": list(EVENTS)},
        "detail": {"type": "string"}, "value": _num("the event's number (a distance [m], a signal number)")}},
    "inputs": {"title": "ddr_pursuit.Inputs", "type": "object", "properties": {
        "t": _num("game time of the tick the counts were read at [s]"),
        "surface": {"type": "string", "description": "the input surface (target udp, target mavlink, "
                    "target python, ros2 target, ros2 odometry, can bus, mavlink link)"},
        "final": {"type": "boolean", "description": "true: the counts at the end of the run (the summary's); "
                  "false: a periodic count while the run went on"},
        "accepted": {"type": "integer", "minimum": 0,
                     "description": "inputs accepted so far [-] (absent: the surface does not count them)"},
        "refused": {"type": "integer", "minimum": 0, "description": "inputs refused so far [-]: the sum of rejected"},
        "rejected": _counts("refusals so far by reason [-] (a reason with none left out)", _REFUSED),
        "detail": _counts("counters that are a part of one reason's (crc_errors of bad_data, ...) [-]",
                          CAN_DETAIL + LINK_DETAIL),
        "ages": _obj("the samples' ages from their stamps (CAN: the feedback's arrival interval, no stamp) [s]",
                     mode={"type": "string", "enum": ["free", "shared", "synced"],
                           "description": "the sender's clock: ours (shared), round-trip synced, or unknown "
                                          "(free: the ages are the jitter above the fastest sample)"},
                     n={"type": "integer", "minimum": 0, "description": "samples measured [-]"},
                     median_s=_num("median age (CAN: interval) [s]"), p95_s=_num("95th percentile [s]"),
                     max_s=_num("longest interval [s]"), offset_s=_num("our clock minus the sender's [s]"),
                     width_s=_num("the synced offset is good to half this [s]"), min_delay_s=_num("the fastest sample's age [s]"),
                     resets={"type": "integer", "minimum": 0, "description": "sender clock restarts [-]"},
                     backwards={"type": "integer", "minimum": 0, "description": "arrivals not after the last [-]"},
                     clock_mismatch={"type": "boolean", "description": "stamps ahead of our clock"},
                     refused=_counts("stamps refused by reason [-]", ("non_finite", "out_of_range", "stale",
                                                                       "future_stamp")))}},
    # the game actually played, once the drives arm (:mod:`ddr_pursuit.runtime.record_game`)
    "game": _GAME,
}


def tick_message(row: list) -> dict:
    """One ring row as the ``/ddr/tick`` JSON object (a NaN or infinite number left out)."""
    r = dict(zip(TICK_FIELDS, row))
    m = int(r["mode"])
    mode = MODE_NAMES[m] if 0 <= m < len(MODE_NAMES) else "none"
    reason = int(r["reason"])
    d = math.hypot(r["xe"] - r["xp"], r["ye"] - r["yp"])
    truth = None
    if r["true_xp"] == r["true_xp"]:
        truth = {"pursuer": {"x": finite(r["true_xp"]), "y": finite(r["true_yp"]), "theta": finite(r["true_thp"])},
                 "evader": {"x": finite(r["true_xe"]), "y": finite(r["true_ye"])}}
    return prune({"t": finite(r["t"]),
                  "pursuer": {"x": finite(r["xp"]), "y": finite(r["yp"]), "theta": finite(r["thp"])},
                  "evader": {"x": finite(r["xe"]), "y": finite(r["ye"]), "age": finite(r["ev_age"])},
                  "command": {"left": finite(r["cmd_l"]), "right": finite(r["cmd_r"])},
                  "sent": {"left": finite(r["sent_l"]), "right": finite(r["sent_r"])},
                  "mode": mode, "region": code_name(mode, int(r["code"])),
                  "reason": REASON_NAMES[reason] if 0 <= reason < len(REASON_NAMES) else str(reason),
                  "ttc": finite(r["ttc"]), "distance": finite(d), "truth": truth})


_INF = (math.inf, -math.inf)
_LABELS: dict = {}


def _n(key: str, v: float) -> str:
    """``"key":v`` as JSON writes it (``repr`` of the float), or "" for NaN and infinities (left out)."""
    return "" if v != v or v in _INF else f'"{key}":{v!r}'


def _o(*members: str) -> str:
    """A JSON object of the members that are there."""
    return "{" + ",".join(m for m in members if m) + "}"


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
    """``json.dumps(tick_message(row))`` (compact), written directly: the writer's per-row cost. The usual
    row (every number finite but perhaps ``ttc`` and the truth) takes one f-string; a row with a gap takes
    :func:`_tick_json_gaps`."""
    (t, xp, yp, thp, xe, ye, age, cl, cr, sl, sr, mode, code, reason, ttc, txp, typ, tth, txe, tye) = row
    d = math.hypot(xe - xp, ye - yp)
    core = t + xp + yp + thp + xe + ye + age + cl + cr + sl + sr + d
    if core - core != 0.0:  # a NaN or an infinity somewhere (or a sum that overflowed): the careful path
        return _tick_json_gaps(row, d)
    truth = ""
    if txp == txp:
        tt = txp + typ + tth + txe + tye
        if tt - tt != 0.0:
            return _tick_json_gaps(row, d)
        truth = (f',"truth":{{"pursuer":{{"x":{txp!r},"y":{typ!r},"theta":{tth!r}}},'
                 f'"evader":{{"x":{txe!r},"y":{tye!r}}}}}')
    return (f'{{"t":{t!r},"pursuer":{{"x":{xp!r},"y":{yp!r},"theta":{thp!r}}},'
            f'"evader":{{"x":{xe!r},"y":{ye!r},"age":{age!r}}},'
            f'"command":{{"left":{cl!r},"right":{cr!r}}},"sent":{{"left":{sl!r},"right":{sr!r}}},'
            f'{_labels(mode, code, reason)}{"," + _n("ttc", ttc) if ttc - ttc == 0.0 else ""},'
            f'"distance":{d!r}{truth}}}').encode()


def _tick_json_gaps(row: list, d: float) -> bytes:
    """:func:`tick_json` of a row with a NaN or an infinity: each such number left out."""
    (t, xp, yp, thp, xe, ye, age, cl, cr, sl, sr, mode, code, reason, ttc, txp, typ, tth, txe, tye) = row
    truth = "" if txp != txp else \
        '"truth":' + _o('"pursuer":' + _o(_n("x", txp), _n("y", typ), _n("theta", tth)),
                        '"evader":' + _o(_n("x", txe), _n("y", tye)))
    return _o(_n("t", t), '"pursuer":' + _o(_n("x", xp), _n("y", yp), _n("theta", thp)),
              '"evader":' + _o(_n("x", xe), _n("y", ye), _n("age", age)),
              '"command":' + _o(_n("left", cl), _n("right", cr)), '"sent":' + _o(_n("left", sl), _n("right", sr)),
              _labels(mode, code, reason), _n("ttc", ttc), _n("distance", d), truth).encode()


def package_version() -> str:
    try:
        from importlib.metadata import version
        return version("ddr-pursuit")
    except Exception:  # not installed: the record still opens
        return "unknown"
