"""Value outside region I as a max over the evader's straight-line escapes (first quadrant).

Independent of the arc families in :mod:`controller.capture.arcs`: the pursuer plays the
partition's control (rotate clockwise until the state enters region I or reaches the
positive y-axis (the US), then go straight, Lemma 6.13 / 6.27), the evader holds one realistic-space heading (Lemma 6.13: its optimal
motions are straight lines), and we maximise the capture time over that heading. Forward
in time the rotation phase is (inverse of eq. 6.43)::

    p(t) = Rot(-Vp t / b) [ p0 + Ve t u(psi) ]

with ``psi`` the evader's reduced-space heading [rad] at ``t = 0``. Once in region I the
remaining time is the primary solution's ``tau`` (eq. 6.26).

Used (1) to cross-check the arc inversions, (2) where no TS arc reaches a state (the
pocket behind the barrier end when ``tan S`` is close to ``rho_v rho_d``), (3) to settle
states reached by two TS arcs. Configure-time/reference code: numpy, a few ms per call.
"""
from __future__ import annotations

import math

import numpy as np

from ..params import CaptureParams
from .arcs import us_value

__all__ = ["region1_mask", "rotation_escape_value"]


def region1_mask(p: CaptureParams, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised region-I test in the first quadrant and the primary retro-time ``tau`` [s].

    Same rule as :func:`controller.capture.primary.primary_inverse` plus ``s in [0, S]`` and
    ``tau <= tau_s(s)`` (corrected eq. 6.30); ``x`` [m] is folded to ``|x|``.
    """
    x = np.abs(x)
    vp, ve, l = p.vp_max, p.ve_max, p.l
    a = vp * vp - ve * ve
    hb = y * vp - l * ve
    c = x * x + y * y - l * l
    disc = hb * hb - a * c
    ok = disc >= 0.0
    tau = (hb - np.sqrt(np.where(ok, disc, 0.0))) / a
    tau = np.where(c <= 0.0, np.maximum(tau, 0.0), tau)
    k = l - ve * tau
    ok &= (tau >= 0.0) & (k >= 0.0)
    s = np.arctan2(x, y - vp * tau)
    ok &= (s >= 0.0) & (s <= p.S) & (tau * np.sin(s) * vp <= p.b * np.cos(s))
    return ok, tau


def _times(p: CaptureParams, x0: float, y0: float, psi: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Capture time [s] for each heading ``psi`` [rad] given the rotation-time grid ``t`` [s]."""
    w = p.vp_max / p.b
    P, T = np.meshgrid(psi, t, indexing="ij")
    qx = x0 + p.ve_max * T * np.sin(P)
    qy = y0 + p.ve_max * T * np.cos(P)
    a = -w * T
    ca, sa = np.cos(a), np.sin(a)
    px, py = qx * ca + qy * sa, -qx * sa + qy * ca
    inside, tau = region1_mask(p, px, py)
    # reaching the positive y-axis = reaching the US (Lemma 6.25): its value from there
    on_us = (px <= 0.0) & (py > p.l) & ~inside
    if on_us.any():
        tau = tau.copy()
        tau[on_us] = [us_value(p, float(v)) for v in py[on_us]]
    inside = inside | on_us
    hit = inside.any(axis=1)
    first = np.argmax(inside, axis=1)
    rows = np.arange(len(psi))
    out = t[first] + tau[rows, first]
    return np.where(hit, out, np.inf)


def rotation_escape_value(p: CaptureParams, x: float, y: float, n_psi: int = 181, dt: float | None = None) -> tuple[float, float]:
    """``(max capture time [s], maximising initial heading psi [rad])`` from ``(x, y)`` [m], ``x, y >= 0``.

    ``inf`` if some straight escape never enters region I within the horizon (the
    evader wins against this pursuer policy). ``dt`` [s] is the rotation-time grid step.
    """
    w = p.vp_max / p.b
    dt = dt if dt is not None else 0.004 * p.b / p.vp_max
    horizon = 2.5 * math.pi / w + math.hypot(x, y) / (p.vp_max - p.ve_max)
    t = np.arange(0.0, horizon, dt)
    psi = np.linspace(-math.pi, math.pi, n_psi)
    T = _times(p, x, y, psi, t)
    k = int(np.argmax(T))
    if not math.isfinite(T[k]):
        return math.inf, float(psi[k])
    # refine the maximising heading on a finer local grid
    lo, hi = psi[max(k - 1, 0)], psi[min(k + 1, n_psi - 1)]
    psi2 = np.linspace(lo, hi, 41)
    T2 = _times(p, x, y, psi2, t)
    k2 = int(np.argmax(T2))
    return float(T2[k2]), float(psi2[k2])
