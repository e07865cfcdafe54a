"""Sampled-data boundary layer on the universal surface (the y-axis beyond ``y_c``).

On the US the optimal pursuer control is *singular* (docs/theory.md, "The singular arc"):
one wheel at ``+-Vp``, the other unsaturated, turning just enough to hold the evader on
the heading while the evader runs at ``atan(b/y)`` off it. A bang-bang law sampled every
``dt`` [s] approximates it by chattering FORWARD / rotate, and every chattering period
costs closing speed; at Ve/Vp = 0.9 the US closes at only 0.01-0.05 m/s, so the chattering
loss is 4 % of the value at 500 Hz and 28 % at 100 Hz (docs/theory-check.md, section 9).

This module sizes the layer from the parameters and the loop period and gives the
control inside it:

* :func:`us_band_for` -- half-width [rad] of the layer: ``LAYER_PERIODS`` periods of
  full-rate rotation, ``2 Vp dt / b``, so that one period of bang-bang rotation from
  outside can never hop over it (a narrower layer chatters, a wider one is harmless: the
  held bearing error inside is a few ``1e-3`` rad and its cost is second order);
* :func:`singular_turn` -- the turn rate [rad/s] inside the layer: the singular arc's
  ``omega = -(evader's sideways speed)/y`` (feed-forward of the measured evader velocity)
  plus a correction that removes the error from a *set point* ``OFFSET_PERIODS`` periods of
  the evader's sideways motion on its own side over ``GAIN_PERIODS`` periods; the outer
  wheel then stays saturated (``v = Vp - b |omega|``), as on the singular arc.

Why the set point, and why ``GAIN_PERIODS = 2`` (measured through the loop, the real
controller on the lockstep plant against the library's evader, docs/theory-check.md section 12):

* On the US the evader may leave on either side (the arc is symmetric) and picks the side
  of the bearing when it replans. Held at exactly zero, the bearing settles within 1e-6 m
  of the axis on whichever side the model's small biases put it; at 500 Hz that was the
  far side, the evader switched sides at every replan (0.1 s), and each switch cost the
  pursuer the velocity estimate's settling time turning the wrong way: +3.6 % of the value
  from (0, 1.73) at (1, 0.7, 1, 1), +33 % at (1, 0.9, 0.5, 1). A set point of
  ``OFFSET_PERIODS = 0.005`` periods of the evader's sideways motion (a few 1e-6 m at
  500 Hz) keeps the state on the evader's side. It must stay tiny: near the US the value
  is steep across the axis at fast evaders (a set point of one period cost +3.9 %, 0.1
  period +0.5 %, at (1, 0.9, 0.5, 1), 100 Hz).
* The loop's alpha-beta estimate lags a velocity that turns with the pursuer (on the US
  the evader's world velocity turns at the pursuer's rate) by about 5 periods, and the
  held error is ``GAIN_PERIODS dt`` times that lag error: with 3 periods, +1.0 % at 50 Hz
  at (1, 0.9, 0.5, 1) (1.3 mm off the axis); with 2, +0.5 %.

Pure scalar math, no allocation beyond floats: it runs inside the loop's step.
"""
from __future__ import annotations

import math

from ..errors import ParameterError
from ..params import CaptureParams

__all__ = ["us_band_for", "singular_turn", "LAYER_PERIODS", "GAIN_PERIODS", "OFFSET_PERIODS"]

#: layer half-width in periods of full-rate rotation [-]
LAYER_PERIODS = 2.0
#: the bearing error inside the layer is removed over this many periods [-] (module doc)
GAIN_PERIODS = 2.0
#: the bearing's set point, in periods of the evader's sideways motion on its side [-] (module doc)
OFFSET_PERIODS = 0.005
#: the layer never grows beyond this [rad] (a loop slower than ~16 Hz at Vp/b = 1)
BAND_MAX = 0.25


def us_band_for(params: CaptureParams, dt_s: float) -> float:
    """Half-width [rad] of the US boundary layer for a loop of period ``dt_s`` [s]:
    ``min(LAYER_PERIODS Vp dt / b, BAND_MAX)``."""
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"dt_s={dt_s!r}: loop period must be finite and > 0 [s]")
    band = LAYER_PERIODS * params.vp_max * dt_s / params.b
    return band if band < BAND_MAX else BAND_MAX


def singular_turn(omega_max: float, x: float, y: float, ex_dot: float, dt_s: float, delay_s: float = 0.0) -> float:
    """Turn rate [rad/s] (reduced-space ``omega = (u2 - u1)/2b``) inside the layer.

    ``x, y`` [m]: reduced state (``|x| << |y|``); ``ex_dot`` [m/s]: the evader's own
    contribution to ``dx/dt`` (its velocity along the pursuer's right; NaN = unknown,
    then feedback only); ``dt_s`` [s]: the loop period; ``delay_s`` [s]: how old the pose is
    beyond the period (the policy's ``latency``). Holds ``dx/dt = omega y + ex_dot`` at
    ``-(x - x_set) / T`` with the set point ``x_set = OFFSET_PERIODS dt ex_dot`` [m] (on the
    evader's side, see the module doc) and the correction time ``T = GAIN_PERIODS dt + 2 delay``
    [s]: with a pose ``n`` periods old the sampled hold is ``z^n (z - 1) + dt / T = 0``, damped
    (roots within 0.86 for ``n <= 5``) with ``T = (2 + 2 n) dt``, unstable with ``2 dt`` from
    ``n = 3`` on; clamped to ``+-omega_max`` [rad/s].
    """
    ff = ex_dot if ex_dot - ex_dot == 0.0 else 0.0
    w = -(ff + (x - OFFSET_PERIODS * dt_s * ff) / (GAIN_PERIODS * dt_s + 2.0 * delay_s)) / y
    if w > omega_max:
        return omega_max
    if w < -omega_max:
        return -omega_max
    return w

