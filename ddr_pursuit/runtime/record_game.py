"""The record's ``/ddr/game`` message: the game the run actually played, written once when the drives arm.

``/ddr/config`` is written when the run starts, before the transport connects; what a connect changes (a
MAVLink vehicle whose WP_SPEED or ATC_STR_RAT_MAX differ from the robot file's model makes the run rebuild
the capture law for the vehicle's Vp' and b': :func:`ddr_pursuit.runtime.mavlink.fit_law_to_vehicle`) is
not in it. By the first tick every configure-time change is done and the controller cannot be
reconfigured while it runs, so the controller's parameters read then are the game played: the players'
speeds [m/s], the half track [m], the wheel radius [m], the capture or tracking distance [m], the robust
law's robot model, and the transport's ``fit`` (what the vehicle fit did and why; absent where there was
none). A replay and its plots read the game from here (``replay``), not from the robot file.

Each number with no valid value is left out, as on every channel (:mod:`ddr_pursuit.runtime.record_format`).
"""
from __future__ import annotations

import math

__all__ = ["SCHEMA", "game_message"]

_ABSENT = " (left out where the game has none)"


def _num(description: str) -> dict:
    return {"type": "number", "description": description + _ABSENT}


#: the fields of the vehicle fit (:func:`ddr_pursuit.runtime.mavlink.fit_law_to_vehicle`'s dict, the summary's
#: ``law_model``); a field it gains later is written too, undeclared (a viewer shows it, a plot panel does not)
_FIT = {"type": "object", "description": "what the vehicle fit at connect did (absent: no fit, the robot file's "
        "game)", "properties": {
            "rebuilt": {"type": "boolean", "description": "true: the law was rebuilt for the vehicle's model"},
            "vp": _num("the speed the law plans with [m/s]"), "b": _num("the half track the law plans with [m]"),
            "track_width": _num("2 b [m]"), "file_vp": _num("the robot file's speed [m/s]"),
            "file_b": _num("the robot file's half track [m]"),
            "why": {"type": "array", "items": {"type": "string"},
                    "description": "one sentence per change from the robot file's model (the parameter behind it)"},
            "vehicle_accel_max": _num("the vehicle's wheel acceleration bound, reported [rad/s^2]"),
            "accel_max": _num("the wheel acceleration bound the law was told [rad/s^2]"),
            "accel_source": {"type": "string", "description": "where the law's bound came from (robot file, "
                             "undeclared)"},
            "build_s": _num("wall time the rebuild took [s]")}}

SCHEMA = {"title": "ddr_pursuit.Game", "type": "object", "properties": {
    "t": _num("game time the drives armed at [s]"),
    "mode": {"type": "string", "description": "the controller's mode (capture, track, band)"},
    "vp_max": _num("the pursuer's top speed the law plays with [m/s]"),
    "ve_max": _num("the evader's top speed [m/s]"),
    "b": _num("half track the law plays with [m]"), "track_width": _num("2 b [m]"),
    "r": _num("wheel radius [m]"), "wheel_rate_max": _num("top wheel speed vp_max / r [rad/s]"),
    "l": _num("capture distance [m]"), "L": _num("tracking distance [m]"),
    "L_min": _num("band's inner distance [m]"), "L_max": _num("band's outer distance [m]"),
    "robot": {"type": "object", "description": "the robust capture law's robot model (absent: the exact law)",
              "properties": {
                  "accel_max": _num("wheel acceleration bound [rad/s^2]"), "delay": _num("observation age [s]"),
                  "tau": _num("wheel lag [s]"), "noise": _num("pose noise [m]"),
                  "undeclared": {"type": "array", "items": {"type": "string"},
                                 "description": "values nobody declared (the law's defaults)"}}},
    "fit": _FIT}}

_PARAMS = ("vp_max", "ve_max", "b", "r", "l", "L", "L_min", "L_max")


def _f(v) -> float | None:
    """``v`` as a finite float, else None (left out)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _robot(controller) -> dict | None:
    """The robust law's robot model of the controller's capture policy, or None (the exact law, no capture)."""
    from ddr_pursuit.controller.status import MODE_CAPTURE
    policies = getattr(controller, "policies", ())
    imp = getattr(policies[MODE_CAPTURE], "imp", None) if len(policies) > MODE_CAPTURE else None
    if imp is None:
        return None
    out = {k: _f(getattr(imp, k, None)) for k in ("accel_max", "delay", "tau", "noise")}
    return {**{k: v for k, v in out.items() if v is not None}, "undeclared": sorted(getattr(imp, "undeclared", ()))}


def game_message(controller, fit: dict | None, t: float) -> dict:
    """The ``/ddr/game`` message of ``controller`` (configured) at arm time ``t`` [s], with the transport's
    ``fit`` dict (None: none). Reads public fields only; the numbers not there are left out."""
    from .record_values import jsonable, prune
    p = getattr(controller, "params", None)
    out: dict = {"t": _f(t), "mode": getattr(controller, "mode_name", None)}
    for k in _PARAMS:
        out[k] = _f(getattr(p, k, None))
    if out["b"] is not None:
        out["track_width"] = 2.0 * out["b"]
    if out["vp_max"] is not None and out["r"]:
        out["wheel_rate_max"] = out["vp_max"] / out["r"]
    out["robot"] = _robot(controller)
    out["fit"] = jsonable(fit) if isinstance(fit, dict) else None
    return prune(out)
