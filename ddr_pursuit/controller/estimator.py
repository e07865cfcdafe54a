"""Fixed-gain alpha-beta estimator of the evader's planar velocity.

Chapter 3's tracking policy needs the evader velocity ``(vx, vy)`` [m/s]; the
sensors only give positions. A fixed-gain alpha-beta filter is the cheapest
estimator that is steady-state optimal for a constant-velocity target with
white acceleration (Kalata 1984), and it needs no matrices: four floats of
state, updated in place, nothing allocated that survives the call.

Per measurement ``z`` at ``t`` [ns], with ``dt = t - t_prev`` [s]::

    predicted = x + v dt
    residual  = z - predicted
    x         = predicted + alpha residual
    v         = v + (beta / dt) residual

Stable for ``0 < alpha < 2`` and ``0 < beta < 4 - 2 alpha`` (Jury test on the
characteristic polynomial); we accept only the usual ``0 < alpha <= 1``.

Edge cases (all count, none raise):

* first sample: position only, velocity not valid yet (``ready`` False);
* second sample: two-point velocity, ``ready`` True;
* then least-squares gains (a straight-line fit of all samples so far) until they fall
  to ``alpha, beta``: a noisy start does not leave a velocity metres per second off;
* same timestamp twice or time going back (``dt <= 0``): ignored, counted in
  ``held``; the estimate is held (a zero ``dt`` would divide by zero);
* a gap longer than ``reset_after_s`` [s]: restart from this sample, because a
  velocity extrapolated over a long blackout is worse than none;
* non-finite sample: ignored, counted in ``rejected``.
"""
from __future__ import annotations

import math

from .errors import ParameterError

__all__ = ["AlphaBetaEstimator", "critically_damped_beta"]


def _as_float(v) -> float:
    """``float(v)``, or NaN for a non-number (then refused with the field and the value)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def critically_damped_beta(alpha: float) -> float:
    """Beta [-] giving a critically damped filter for ``alpha`` [-].

    Critical damping (double real pole) of the alpha-beta filter's error
    dynamics: ``beta = (2 - alpha) - 2 sqrt(1 - alpha)``.
    """
    if not (0.0 < alpha <= 1.0):
        raise ParameterError(f"alpha={alpha!r}: must be in (0, 1]")
    return (2.0 - alpha) - 2.0 * math.sqrt(1.0 - alpha)


class AlphaBetaEstimator:
    """Planar alpha-beta filter; state in ``x, y`` [m] and ``vx, vy`` [m/s].

    Parameters
    ----------
    alpha : float
        Position gain [-], ``0 < alpha <= 1``.
    beta : float or None
        Velocity gain [-], ``0 < beta < 4 - 2 alpha``; ``None`` picks the
        critically damped value for ``alpha``.
    reset_after_s : float
        Restart the filter if two samples are further apart than this [s];
        ``0`` disables the restart.
    """

    __slots__ = ("alpha", "beta", "reset_after_ns", "x", "y", "vx", "vy", "t_ns",
                 "n", "held", "rejected", "restarts")

    def __init__(self, alpha: float = 0.5, beta: float | None = None, reset_after_s: float = 0.5) -> None:
        given = alpha
        alpha = _as_float(alpha)
        if not (0.0 < alpha <= 1.0):
            raise ParameterError(f"alpha={given!r}: must be in (0, 1]")
        given_beta = beta
        beta = critically_damped_beta(alpha) if beta is None else _as_float(beta)
        if not (0.0 < beta < 4.0 - 2.0 * alpha):
            raise ParameterError(f"beta={beta if given_beta is None else given_beta!r}: must be in (0, 4 - 2 alpha) = (0, {4.0 - 2.0 * alpha!r}) for stability")
        given = reset_after_s
        reset_after_s = _as_float(reset_after_s)
        if not (math.isfinite(reset_after_s) and reset_after_s >= 0.0):
            raise ParameterError(f"reset_after_s={given!r}: must be finite and >= 0 (0 disables)")
        self.alpha = alpha
        self.beta = beta
        self.reset_after_ns = int(reset_after_s * 1e9)
        self.held = 0
        self.rejected = 0
        self.restarts = 0
        self.reset()

    def reset(self) -> None:
        """Forget the track: position and velocity become NaN (no valid estimate)."""
        self.x = math.nan
        self.y = math.nan
        self.vx = math.nan
        self.vy = math.nan
        self.t_ns = 0
        self.n = 0

    @property
    def ready(self) -> bool:
        """True once the velocity estimate is valid (two samples seen)."""
        return self.n >= 2

    def update(self, zx: float, zy: float, t_ns: int) -> bool:
        """Fuse one position sample ``(zx, zy)`` [m] taken at ``t_ns`` [ns].

        Returns True if the sample was used, False if ignored (non-finite,
        ``dt <= 0``). Never raises on data; never allocates a surviving object.
        """
        if not (zx - zx == 0.0 and zy - zy == 0.0):  # NaN or inf: x - x is NaN
            self.rejected += 1
            return False
        n = self.n
        if n == 0:
            self.x = zx
            self.y = zy
            self.t_ns = t_ns
            self.n = 1
            return True
        dt_ns = t_ns - self.t_ns
        if dt_ns <= 0:
            self.held += 1
            return False
        if self.reset_after_ns and dt_ns > self.reset_after_ns:
            self.restarts += 1
            self.vx = math.nan
            self.vy = math.nan
            self.x = zx
            self.y = zy
            self.t_ns = t_ns
            self.n = 1
            return True
        dt = dt_ns * 1e-9
        if n == 1:
            self.vx = (zx - self.x) / dt
            self.vy = (zy - self.y) / dt
            self.x = zx
            self.y = zy
            self.t_ns = t_ns
            self.n = 2
            return True
        px = self.x + self.vx * dt
        py = self.y + self.vy * dt
        rx = zx - px
        ry = zy - py
        a = self.alpha
        b = self.beta
        if n < 1000:
            # least-squares start: the first samples' gains 2(2m-1)/(m(m+1)), 6/(m(m+1)) for m samples
            # until they fall to the steady-state ones (a two-point velocity of noisy positions is metres
            # per second off, and a small beta keeps that error for seconds: fig3.8 with 5 cm noise
            # left the rod by 0.33 L in its first second)
            m = n + 1
            la = 2.0 * (2 * m - 1) / (m * (m + 1))
            if la > a:
                a = la
                b = 6.0 / (m * (m + 1))
            self.n = m
        self.x = px + a * rx
        self.y = py + a * ry
        k = b / dt
        self.vx += k * rx
        self.vy += k * ry
        self.t_ns = t_ns
        return True
