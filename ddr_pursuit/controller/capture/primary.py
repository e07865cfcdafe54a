"""Usable part, primary solution, switch time and the surfaces built from them.

Everything here is the *first quadrant* (``x >= 0, y >= 0``) of the reduced space
(thesis 6.2.2, eq. 6.4); the other quadrants follow from the symmetries in
:mod:`controller.capture.symmetry`. Pure scalar float math, no numpy.

Thesis equations implemented (with the corrections recorded in docs/thesis-notes.md (chapter 6)):

* Lemma 6.1  usable part: forward capture where ``cos s > rho_v``.
* eq. 6.26   primary solution (retro-time straight lines ending on the UP).
* eq. 6.30   switch retro-time ``tau_s = (b/Vp) cot s`` (the printed ``tan s`` is a slip).
* Lemma 6.15/6.16  ``tau_c = l/Ve``, ``y_c = l/rho_v``; Lemma 6.21 ``s_c = atan(rho_v rho_d)``.
* Lemma 6.17/Theorem 6.19  barrier = the ``s = S`` primary line up to ``tau_s(S)``; it
  splits the space iff ``tan S <= rho_v rho_d`` (i.e. ``S <= s_c``).
* Lemma 6.23 / eq. 6.69-6.73  transition surface ``TS(s) = primary(s, tau_s(s))``.
"""
from __future__ import annotations

import math

from ..params import CaptureParams

__all__ = [
    "usable_forward", "usable_backward", "switch_time", "primary_point", "primary_inverse",
    "ts_point", "barrier_splits", "barrier_end", "lambda_up",
]


def usable_forward(p: CaptureParams, s: float) -> bool:
    """Lemma 6.1: terminal point at angle ``s`` [rad] is on the forward UP (``cos s > rho_v``)."""
    return math.cos(s) > p.rho_v


def usable_backward(p: CaptureParams, s: float) -> bool:
    """Lemma 6.1: terminal point at angle ``s`` [rad] is on the backward UP (``cos s < -rho_v``)."""
    return math.cos(s) < -p.rho_v


def lambda_up(p: CaptureParams, s: float) -> float:
    """Gradient scale on the forward UP: ``grad V = lam (sin s, cos s)``, ``lam = 1/(Vp cos s - Ve)`` [s/m].

    From min-max H = 0 with H of eq. 6.10 (the thesis leaves ``lam`` unspecified).
    """
    return 1.0 / (p.vp_max * math.cos(s) - p.ve_max)


def switch_time(p: CaptureParams, s: float) -> float:
    """Retro-time [s] at which the forward primary line from ``s`` [rad] switches (``B = 0``).

    Corrected eq. 6.30: along 6.26 ``B = lam (Vp tau sin s / b - cos s)``, so
    ``tau_s = (b/Vp) cos s / sin s = (b/Vp) cot s``. ``inf`` for ``s <= 0`` (no switch).
    """
    sn = math.sin(s)
    if sn <= 0.0:
        return math.inf
    return p.b * math.cos(s) / (p.vp_max * sn)


def primary_point(p: CaptureParams, s: float, tau: float) -> tuple[float, float]:
    """Eq. 6.26 (forward sign): state [m] at retro-time ``tau`` [s] on the line ending at ``s`` [rad]."""
    k = p.l - p.ve_max * tau
    return k * math.sin(s), k * math.cos(s) + p.vp_max * tau


def primary_inverse(p: CaptureParams, x: float, y: float) -> tuple[float, float] | None:
    """Invert eq. 6.26 (forward): ``(s [rad], tau [s])`` of the straight line through ``(x, y)`` [m].

    ``x^2 + (y - Vp tau)^2 = (l - Ve tau)^2`` is a quadratic in ``tau``; the smaller
    non-negative root with ``l - Ve tau >= 0`` is the first arrival. ``None`` if no
    such line exists. Expects ``x >= 0``.
    """
    vp, ve, l = p.vp_max, p.ve_max, p.l
    a = vp * vp - ve * ve
    hb = y * vp - l * ve
    c = x * x + y * y - l * l
    disc = hb * hb - a * c
    if disc < 0.0:
        return None
    tau = (hb - math.sqrt(disc)) / a
    if tau < 0.0:
        if c <= 0.0:
            tau = 0.0
        else:
            return None
    if l - ve * tau < 0.0:
        return None
    return math.atan2(x, y - vp * tau), tau


def ts_point(p: CaptureParams, s: float) -> tuple[float, float]:
    """Transition surface (eq. 6.69/6.73, first quadrant) at UP angle ``s`` [rad] -> (x, y) [m]."""
    return primary_point(p, s, switch_time(p, s))


def barrier_splits(p: CaptureParams) -> bool:
    """Theorem 6.19: the barrier reaches the y-axis (splits the space) iff ``tau_c <= tau_s(S)``.

    Equivalent to ``tan S <= rho_v rho_d`` (Lemma 6.17 printed as ``rho_v >= |tan S|/rho_d``).
    """
    return math.tan(p.S) <= p.rho_v * p.rho_d


def barrier_end(p: CaptureParams) -> tuple[float, float]:
    """End point [m] of the first-quadrant barrier: on the y-axis (``(0, y_c)``) when it
    splits the space, else at the TS, ``primary(S, tau_s(S))`` (eq. 6.69)."""
    tau = min(p.l / p.ve_max, switch_time(p, p.S))
    return primary_point(p, p.S, tau)
