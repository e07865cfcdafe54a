"""The record's 3D view: the chase in Foxglove's well-known message schemas (JSON encoding).

Foxglove and Lichtblick know a message by its schema name (``foxglove.SceneUpdate`` ...) and then draw it in
their 3D panel. Three channels, written every :data:`VIEW_PERIOD_S` of game time (and at the last tick):

- ``/ddr/scene`` ``foxglove.SceneUpdate``: the robot (a box with a heading arrow and a label: game time,
  mode, region, distance), the evader (a sphere) and the capture circle around it, in frame ``world``;
- ``/ddr/tf`` ``foxglove.FrameTransform``: ``world`` -> ``robot``, the pose the controller used (so a
  viewer can follow the robot);
- ``/ddr/pose`` ``foxglove.PoseInFrame``: the same pose as a pose.

The schemas are ours, written from the fields Foxglove defines for these types, each field we write with
its type; only the members we use are declared (an unused primitive list is written empty, as Foxglove's
schema requires it present). ``tests/test_record_foxglove.py`` checks every message against Foxglove's
own published JSON schemas and loads the file with Foxglove Studio's own MCAP reader. Positions [m] in the
plane z = 0 (x, y as in ``/ddr/tick``), rotations as unit quaternions about z (heading [rad]), colours
RGBA in [0, 1], timestamps the message's log time [s, ns].

Not the real-time path: the writer thread calls :func:`view_messages` at 10 Hz of game time.
"""
from __future__ import annotations

import json
import math
import re

__all__ = ["TOPICS", "SCHEMAS", "VIEW_PERIOD_S", "FRAME", "ROBOT_FRAME", "view_messages"]

#: game time between two view messages [s] (the full-rate data is on /ddr/tick)
VIEW_PERIOD_S = 0.1
FRAME, ROBOT_FRAME = "world", "robot"
TOPICS = {"scene": "/ddr/scene", "tf": "/ddr/tf", "pose": "/ddr/pose"}

#: sizes [m] of what is drawn (a generic robot; the record does not know the robot's body)
ROBOT_BOX = (0.40, 0.30, 0.15)
EVADER_DIAMETER = 0.25
CIRCLE_POINTS = 48
_BLUE, _RED, _ORANGE, _WHITE = (0.12, 0.47, 0.71, 1.0), (0.84, 0.15, 0.16, 1.0), (1.0, 0.5, 0.05, 0.9), \
    (1.0, 1.0, 1.0, 1.0)


def _nums(*names: str) -> dict:
    return {n: {"type": "number"} for n in names}


def _o(title: str | None, props: dict, description: str = "") -> dict:
    s = {"type": "object", "properties": props}
    if title:
        s["title"] = title
    if description:
        s["description"] = description
    return s


def _enum(**values: int) -> dict:
    return {"oneOf": [{"title": k, "const": v} for k, v in values.items()]}


_TIME = _o("time", {"sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})
_DURATION = _o("duration", {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0,
                                                                  "maximum": 999_999_999}})
_VEC3 = _o("foxglove.Vector3", _nums("x", "y", "z"))
_POINT3 = _o("foxglove.Point3", _nums("x", "y", "z"))
_QUAT = _o("foxglove.Quaternion", _nums("x", "y", "z", "w"))
_POSE = _o("foxglove.Pose", {"position": _VEC3, "orientation": _QUAT})
_COLOR = _o("foxglove.Color", _nums("r", "g", "b", "a"))
_ARROW = _o("foxglove.ArrowPrimitive", {"pose": _POSE, **_nums("shaft_length", "shaft_diameter", "head_length",
                                                               "head_diameter"), "color": _COLOR})
_CUBE = _o("foxglove.CubePrimitive", {"pose": _POSE, "size": _VEC3, "color": _COLOR})
_SPHERE = _o("foxglove.SpherePrimitive", {"pose": _POSE, "size": _VEC3, "color": _COLOR})
_LINE = _o("foxglove.LinePrimitive", {
    "type": _enum(LINE_STRIP=0, LINE_LOOP=1, LINE_LIST=2), "pose": _POSE, "thickness": {"type": "number"},
    "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": _POINT3}, "color": _COLOR,
    "colors": {"type": "array", "items": _COLOR}, "indices": {"type": "array", "items": {"type": "integer"}}})
_TEXT = _o("foxglove.TextPrimitive", {"pose": _POSE, "billboard": {"type": "boolean"},
                                      "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"},
                                      "color": _COLOR, "text": {"type": "string"}})
_ENTITY = _o("foxglove.SceneEntity", {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": _DURATION,
    "frame_locked": {"type": "boolean"},
    "metadata": {"type": "array", "items": _o("foxglove.KeyValuePair", {"key": {"type": "string"},
                                                                       "value": {"type": "string"}})},
    "arrows": {"type": "array", "items": _ARROW}, "cubes": {"type": "array", "items": _CUBE},
    "spheres": {"type": "array", "items": _SPHERE}, "lines": {"type": "array", "items": _LINE},
    "texts": {"type": "array", "items": _TEXT}})
_DELETION = _o("foxglove.SceneEntityDeletion", {"timestamp": _TIME, "type": _enum(MATCHING_ID=0, ALL=1),
                                                "id": {"type": "string"}})

#: the JSON schemas, by channel (title = the well-known schema name the viewer looks for)
SCHEMAS = {
    "scene": dict(_o("foxglove.SceneUpdate", {"deletions": {"type": "array", "items": _DELETION},
                                              "entities": {"type": "array", "items": _ENTITY}},
                     "the chase: robot, evader and capture circle [m]")),
    "tf": _o("foxglove.FrameTransform", {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                                         "child_frame_id": {"type": "string"}, "translation": _VEC3,
                                         "rotation": _QUAT}, "world -> robot: the pose the controller used [m]"),
    "pose": _o("foxglove.PoseInFrame", {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
               "the robot's pose the controller used, in world [m]"),
}


# -- the messages: each drawn once as JSON objects with named holes, then filled in per message -------------
# The builders below say what a message holds; they run once, with "@name@" in place of each number that
# changes, and the JSON they give becomes a %-template (no "%" in it: colours, sizes and names only). A
# message is then one string fill (tens of microseconds, not hundreds as json.dumps of the objects took).

def _pose(x, y, z, qz=0.0, qw=1.0) -> dict:
    """A pose at (x, y, z) [m] turned about z by the unit quaternion (0, 0, qz, qw)."""
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": qz, "w": qw}}


def _rgba(c) -> dict:
    return dict(zip("rgba", c))


_STAMP = {"sec": "@sec@", "nsec": "@nsec@"}


def _entity(eid: str, **prims) -> dict:
    e = {"timestamp": _STAMP, "frame_id": FRAME, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
         "frame_locked": False, "metadata": []}
    for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        e[k] = prims.get(k, [])
    return e


def _robot() -> dict:
    lx, ly, lz = ROBOT_BOX
    return _entity("robot",
                   cubes=[{"pose": _pose("@x@", "@y@", lz / 2, "@qz@", "@qw@"), "size": {"x": lx, "y": ly, "z": lz},
                           "color": _rgba(_BLUE)}],
                   arrows=[{"pose": _pose("@x@", "@y@", lz + 0.02, "@qz@", "@qw@"), "shaft_length": lx * 0.8,
                            "shaft_diameter": 0.03, "head_length": lx * 0.3, "head_diameter": 0.08,
                            "color": _rgba(_WHITE)}],
                   texts=[{"pose": _pose("@x@", "@y@", lz + 0.35), "billboard": True, "font_size": 14.0,
                           "scale_invariant": True, "color": _rgba(_WHITE), "text": "@label@"}])


def _evader() -> dict:
    d = EVADER_DIAMETER
    return _entity("evader", spheres=[{"pose": _pose("@x@", "@y@", d / 2), "size": {"x": d, "y": d, "z": d},
                                       "color": _rgba(_RED)}])


def _circle() -> dict:
    return _entity("capture_circle", lines=[{
        "type": 1, "pose": _pose("@x@", "@y@", 0.01), "thickness": 0.03, "scale_invariant": False,
        "points": "@points@", "color": _rgba(_ORANGE), "colors": [], "indices": []}])


def _template(obj: dict) -> str:
    text = json.dumps(obj, separators=(",", ":"))
    assert "%" not in text
    return re.sub(r'"@(\w+)@"', r"%(\1)s", text)


_T_ROBOT, _T_EVADER, _T_CIRCLE = _template(_robot()), _template(_evader()), _template(_circle())
_T_DELETION = _template({"timestamp": _STAMP, "type": 0, "id": "@id@"})
_T_TF = _template({"timestamp": _STAMP, "parent_frame_id": FRAME, "child_frame_id": ROBOT_FRAME,
                   "translation": {"x": "@x@", "y": "@y@", "z": 0.0},
                   "rotation": {"x": 0.0, "y": 0.0, "z": "@qz@", "w": "@qw@"}})
_T_POSE = _template({"timestamp": _STAMP, "frame_id": FRAME, "pose": _pose("@x@", "@y@", 0.0, "@qz@", "@qw@")})

_CIRCLE = [(math.cos(2 * math.pi * k / CIRCLE_POINTS), math.sin(2 * math.pi * k / CIRCLE_POINTS))
           for k in range(CIRCLE_POINTS)]
_POINTS: dict = {}


def _circle_json(radius: float) -> str:
    """The circle's points [m] relative to its centre: the same in every message, encoded once per radius."""
    text = _POINTS.get(radius)
    if text is None:
        text = json.dumps([{"x": radius * c, "y": radius * s, "z": 0.0} for c, s in _CIRCLE],
                          separators=(",", ":"))
        if len(_POINTS) < 16:
            _POINTS[radius] = text
    return text


def _ok(*v) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)


def view_messages(tick: dict, log_ns: int, capture_m: float | None) -> list:
    """``[(channel, JSON bytes)]`` of one ``/ddr/tick`` message at ``log_ns`` [ns]: the scene, and the
    robot's transform and pose where the pose is known. ``capture_m`` the circle's radius [m] (None: none).
    What has no valid value is not drawn (and deleted from the scene, so no stale robot or evader stays)."""
    v = {"sec": str(log_ns // 1_000_000_000), "nsec": str(log_ns % 1_000_000_000)}
    p, e = tick.get("pursuer", {}), tick.get("evader", {})
    xp, yp, th = p.get("x"), p.get("y"), p.get("theta")
    xe, ye = e.get("x"), e.get("y")
    entities, gone = [], []
    robot = _ok(xp, yp, th)
    if robot:
        d = tick.get("distance")
        label = (f"t={tick.get('t', 0.0):.2f} s {tick.get('mode', '')}/{tick.get('region', '')}"
                 + ("" if d is None else f" d={d:.2f} m"))
        # a turn by th about z: (0, 0, sin(th/2), cos(th/2))
        r = dict(v, x=repr(float(xp)), y=repr(float(yp)), qz=repr(math.sin(th / 2.0)), qw=repr(math.cos(th / 2.0)))
        entities.append(_T_ROBOT % dict(r, label=json.dumps(label)))
    else:
        gone.append("robot")
    if _ok(xe, ye):
        ev = dict(v, x=repr(float(xe)), y=repr(float(ye)))
        entities.append(_T_EVADER % ev)
        if capture_m is not None and capture_m > 0:
            entities.append(_T_CIRCLE % dict(ev, points=_circle_json(capture_m)))
    else:
        gone += ["evader", "capture_circle"]
    dels = [_T_DELETION % dict(v, id=json.dumps(i)) for i in gone]
    out = [("scene", f'{{"deletions":[{",".join(dels)}],"entities":[{",".join(entities)}]}}')]
    if robot:
        out += [("tf", _T_TF % r), ("pose", _T_POSE % r)]
    return [(k, text.encode()) for k, text in out]
