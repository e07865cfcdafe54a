"""The robust capture law's choice and factory: which capture law a game gets
(:func:`default_capture_policy`) and the one place that builds it from the robot file's options
(:func:`build_capture_policy`). Re-exported by :mod:`controller.capture.robust`."""
from __future__ import annotations

import math

from ..errors import ParameterError
from .robust_model import RobotImperfections
from .robust_tuning import UNDECLARED

#: capture-law name -> what it is; ``build_capture_policy`` is the one factory
CAPTURE_POLICIES = {
    "robust": "latency-compensated continuous law (RobustCapturePolicy): for a real robot",
    "exact": "the thesis's bang-bang law with its sampled-data layers (controller.policies.CapturePolicy)",
}
_EXACT_OPTIONS = {"position_resolution", "heading_resolution", "latency", "steer_band"}
_ROBUST_OPTIONS = {"delay", "accel_max", "tau", "noise", "period", "monitor"}


#: the largest speed ratio Ve/Vp [-] at which the robust law is verified (docs/benchmarks.md: 0.5 to 0.9,
#: the ideal model and every imperfection row that any pursuer measured wins); above it the thesis's
#: law stays the default, unmeasured
ROBUST_VERIFIED_RATIO = 0.9


def default_capture_policy(params) -> str:
    """``"robust"`` where it is verified (Ve/Vp <= :data:`ROBUST_VERIFIED_RATIO`), else ``"exact"``."""
    return "robust" if params.ve_max <= ROBUST_VERIFIED_RATIO * params.vp_max + 1e-12 else "exact"


def build_capture_policy(table, params, time_to_capture=None, options: dict | None = None):
    """The capture policy named by ``options["policy"]`` (default :func:`default_capture_policy`) with
    the rest of ``options`` as its parameters (robust: ``delay`` [s], ``accel_max`` [rad/s^2], ``tau``
    [s], ``noise`` [m], ``period`` [s]; exact: see :class:`controller.policies.CapturePolicy`).

    When the default picks the exact law, the robot's imperfections meant for the robust one are
    not an error: the sensing ``delay`` becomes the exact law's pose ``latency`` [s] (at most the
    0.25 rad of rotation that law's hysteresis models) and the rest is dropped. Unknown names or options raise ``ParameterError``."""
    opts = dict(options or {})
    kind = opts.pop("policy", None)
    if kind is None:
        kind = default_capture_policy(params)
        if kind == "exact":
            delay = opts.get("delay", 0.0)
            opts = {k: v for k, v in opts.items() if k in _EXACT_OPTIONS}
            if delay and "latency" not in opts:
                # the exact law's hysteresis models at most 0.25 rad of rotation in the delay
                opts["latency"] = min(float(delay), 0.25 * params.b / params.vp_max)
    if kind not in CAPTURE_POLICIES:
        raise ParameterError(f"capture policy={kind!r}: unknown (one of: {', '.join(CAPTURE_POLICIES)})")
    allowed = _ROBUST_OPTIONS if kind == "robust" else _EXACT_OPTIONS
    unknown = set(opts) - allowed
    if unknown:
        raise ParameterError(f"capture_options for policy {kind!r}: unknown {sorted(unknown)} "
                             f"(allowed: {sorted(allowed)})")
    if kind == "exact":
        from ..policies import CapturePolicy
        return CapturePolicy(table, params, time_to_capture, **opts)
    period = opts.pop("period", 0.01)
    monitor = opts.pop("monitor", True)
    if not isinstance(monitor, bool):
        raise ParameterError(f"monitor={monitor!r}: must be true or false")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and 0.0 < period <= 0.1):
        raise ParameterError(f"period={period!r}: must be in (0, 0.1] [s]")
    from .robust import RobustCapturePolicy  # (robust.py re-exports this module: no import cycle)
    told = {k: opts.get(k, UNDECLARED[k]) for k in UNDECLARED}
    imp = RobotImperfections(**told, undeclared=[k for k in UNDECLARED if k not in opts])
    return RobustCapturePolicy(table, params, time_to_capture, imp, period=period,
                               monitor=monitor)
