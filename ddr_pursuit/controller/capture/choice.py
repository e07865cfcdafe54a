"""Which capture law a game gets: the laws by name, the options each takes and the default
(:func:`default_capture_policy`: robust where it is verified). The one factory that builds them,
:func:`controller.capture.robust.build_capture_policy`, sits beside the robust law it builds (and
re-exports these names)."""
from __future__ import annotations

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
