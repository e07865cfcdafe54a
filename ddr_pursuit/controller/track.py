"""Chapter 3: tracking an omnidirectional evader at constant distance ``L``.

Geometry (thesis Fig. 3.1, eq. 3.9): the pursuer sits at ``p = e + L (cos phi, sin phi)``;
``phi`` [rad] is the rod angle seen from the evader, ``theta`` [rad] the pursuer heading,
both counter-clockwise from the global x-axis; ``delta = theta - phi`` [rad]. The evader
moves at speed ``u1`` [m/s] with heading ``u2`` [rad]; the pursuer with ``u3`` [m/s]
(forward speed) and ``u4`` [rad/s] (turn rate).

Conventions fixed here (see docs/thesis-notes.md (chapters 3-4) for the evidence):

* ``M`` is the *speed margin* (4.4) ``Ve g* - Vp |cos delta|`` [m/s]. The thesis's
  (3.47) is the *rate margin* ``|phi_dot| - max|theta_dot|`` [rad/s]; the two differ by the
  positive factor ``b |cos delta|`` so they have the same sign, but only (4.4) stays
  finite at ``delta = +-pi/2`` (det A = 0, eq. 3.14). :meth:`TrackingGame.M_rate` gives (3.47).
* ``psi_1..psi_4`` (3.37-3.40) are two-argument arctangents: the printed one-argument
  ``arctan`` loses the half plane and ``psi_4 = psi_1 + pi`` would not hold.
* ``s(theta, phi)`` (3.30) is ``-sgn(sin 2 delta)``; it is 0 on the boundaries, where the
  thesis leaves it undefined.

The hot-path functions (:func:`tracking_unicycle`, :meth:`TrackingGame.pursuer_control`,
:meth:`TrackingGame.wheel_speeds`, :meth:`TrackingGame.evader_control`) are pure-Python
scalar math and return ``(0.0, 0.0)`` on non-finite input.
"""
from __future__ import annotations

import math

from .errors import ParameterError, StateError
from .params import TrackParams
from .wheels import saturate_rims, unicycle_to_rims

__all__ = [
    "COS_EPS", "DEFAULT_ALIGN_GAIN", "wrap_angle", "align_error", "s_sign", "psi",
    "g_value", "g_max", "optimal_heading", "u3_star", "phi_dot", "phi_dot_general",
    "omega_budget", "tracking_unicycle", "TrackingGame", "TURN_RESERVE",
]

#: |cos delta| below this counts as det A = 0 (3.14): the rod is perpendicular to the wheels.
COS_EPS = 1e-9
#: Default gain [1/s] of the boundary layer that lands the heading on the rod without chatter.
DEFAULT_ALIGN_GAIN = 5.0
#: share of L within which the drift correction only takes the wheel bound the hold and the turn leave
HOLD_FIRST = 0.06
#: share of the wheel bound the band game keeps for turning onto the rod once the wheels cannot follow it
TURN_RESERVE = 0.5
_PI = math.pi
_TWO_PI = 2.0 * math.pi


def wrap_angle(a: float) -> float:
    """Angle ``a`` [rad] wrapped to ``(-pi, pi]`` [rad]."""
    a = math.fmod(a + _PI, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - _PI


def align_error(delta: float) -> float:
    """``delta`` [rad] minus the nearest multiple of ``pi``, in ``[-pi/2, pi/2]`` [rad].

    Zero when the wheels are parallel to the rod (``theta = phi`` or ``phi + pi``),
    which is where the pursuer's strategy leads (Remark 3.10).
    """
    e = wrap_angle(delta)
    if e > 0.5 * _PI:
        e -= _PI
    elif e < -0.5 * _PI:
        e += _PI
    return e


def s_sign(theta: float, phi: float) -> float:
    """Rotation sign ``s(theta, phi)`` of (3.30) [-]: -1 cw, +1 ccw, 0 on the quadrant boundaries.

    -1 for ``theta - phi`` in (0, pi/2) u (pi, 3pi/2), +1 in (pi/2, pi) u (3pi/2, 2pi):
    that is ``-sgn(sin 2 delta)``, the direction that turns the wheels towards the rod.
    """
    v = math.sin(2.0 * (theta - phi))
    if abs(v) < 2.0 * COS_EPS:  # on a boundary up to rounding (sin(2 * pi/2) is 1.2e-16, not 0)
        return 0.0
    return -1.0 if v > 0.0 else 1.0


def psi(i: int, theta: float, phi: float, gamma: float) -> float:
    """``psi_i`` of (3.37)-(3.40) [rad], the maximiser of ``g_i = A_i sin psi + B_i cos psi``.

    ``gamma = b / L`` [-]. Uses ``atan2(A_i, B_i)`` (see module docstring).
    """
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    if i == 1:
        return math.atan2(sp - gamma * ct, cp + gamma * st)
    if i == 2:
        return math.atan2(sp + gamma * ct, cp - gamma * st)
    if i == 3:
        return math.atan2(-sp - gamma * ct, -cp + gamma * st)
    if i == 4:
        return math.atan2(-sp + gamma * ct, -cp - gamma * st)
    raise ValueError(f"i={i!r}: must be 1, 2, 3 or 4")


def g_value(theta: float, phi: float, u2: float, gamma: float) -> float:
    """``g(phi, theta, u2) = |cos(phi - u2)| + gamma |sin(theta - u2)|`` of Lemma 3.1 [-]."""
    return abs(math.cos(phi - u2)) + gamma * abs(math.sin(theta - u2))


def g_max(delta: float, gamma: float) -> float:
    """``max over u2 of g = sqrt(1 + gamma^2 + 2 gamma |sin delta|)`` [-] (A.54-A.57)."""
    return math.sqrt(1.0 + gamma * gamma + 2.0 * gamma * abs(math.sin(delta)))


def optimal_heading(theta: float, phi: float, gamma: float) -> float:
    """``K(theta, phi)`` of (3.42) = ``u2*`` [rad] (Remark 3.5), wrapped to ``(-pi, pi]``.

    ``psi_4`` when ``theta - phi`` lies in [0, pi] (mod 2 pi), else ``psi_3``.
    """
    d = theta - phi
    if d - d != 0.0:  # two finite angles whose difference overflows (1.8e308 - -1e292)
        d = wrap_angle(theta) - wrap_angle(phi)
    i = 4 if wrap_angle(d) >= 0.0 else 3
    return psi(i, theta, phi, gamma)


def u3_star(theta: float, phi: float, u1: float, u2: float) -> float:
    """(3.23) pursuer speed [m/s] that keeps ``L`` constant: ``u1 cos(u2 - phi) / cos(theta - phi)``.

    Raises :class:`StateError` when ``|cos(theta - phi)| < COS_EPS`` (det A = 0).
    """
    c = math.cos(theta - phi)
    if abs(c) < COS_EPS:
        raise StateError(f"theta-phi={theta - phi!r} rad: rod perpendicular to the wheels (det A = 0)")
    return u1 * math.cos(u2 - phi) / c


def phi_dot(theta: float, phi: float, u1: float, u2: float, L: float) -> float:
    """(3.24) rod rate [rad/s] while tracking: ``u1 sin(theta - u2) / (L cos(theta - phi))``.

    ``L`` [m]. Raises :class:`StateError` at det A = 0.
    """
    c = math.cos(theta - phi)
    if abs(c) < COS_EPS:
        raise StateError(f"theta-phi={theta - phi!r} rad: rod perpendicular to the wheels (det A = 0)")
    return u1 * math.sin(theta - u2) / (L * c)


def phi_dot_general(theta: float, phi: float, u3: float, evader_vx: float, evader_vy: float,
                    L: float) -> float:
    """(A.11) rod rate [rad/s] for any pursuer speed ``u3`` [m/s]; evader velocity [m/s], ``L`` [m].

    ``(u3 sin(theta - phi) - (vy cos phi - vx sin phi)) / L``; equals (3.24) when ``u3 = u3*``.
    """
    return (u3 * math.sin(theta - phi) - (evader_vy * math.cos(phi) - evader_vx * math.sin(phi))) / L


def omega_budget(u3: float, vp_max: float, b: float) -> float:
    """(3.28) largest turn rate [rad/s] left at forward speed ``u3`` [m/s]: ``(Vp - |u3|) / b``, >= 0."""
    w = (vp_max - abs(u3)) / b
    return w if w > 0.0 else 0.0


def tracking_unicycle(theta: float, phi: float, evader_vx: float, evader_vy: float, L: float,
                      vp_max: float, b: float, align_gain: float = DEFAULT_ALIGN_GAIN,
                      L_ref: float = math.nan, dist_gain: float = 0.0, reserve: float = 0.0) -> tuple[float, float]:
    """Pursuer control ``(u3 [m/s], u4 [rad/s])`` keeping the distance while turning onto the rod.

    Parameters
    ----------
    theta, phi : heading and rod angle [rad].
    evader_vx, evader_vy : evader velocity [m/s].
    L : current distance [m] (> 0).
    vp_max, b : pursuer max speed [m/s] and half track [m].
    align_gain : boundary-layer gain [1/s].
    L_ref : distance to hold [m]; NaN (default) holds the current one.
    dist_gain : gain [1/s] pulling ``L`` back to ``L_ref`` (cancels integration drift).
    reserve : share [-] of the wheel bound kept for turning once the wheels cannot follow the rod
        (0, the default: the thesis's law; the band game passes ``TURN_RESERVE``, and TrackPolicy
        from a won start).

    ``u3`` is (3.23) (plus the drift correction) clamped to ``+-vp_max``. ``u4`` is
    ``phi_dot - align_gain * align_error(delta)`` clamped to the (3.28) budget: outside a
    thin boundary layer this is exactly the thesis's bang-bang ``u4* = s max|theta_dot|``
    (3.29); inside it the wheels land on the rod and then follow it (``u4 = phi_dot``,
    Remark 3.10) instead of chattering. At det A = 0 the pursuer rotates in place at
    ``vp_max / b`` towards ``delta = 0`` (clockwise at exactly ``+pi/2``): no bounded speed
    keeps the distance there. Non-finite input gives ``(0.0, 0.0)``.

    Two priorities for wheels that answer late (issue 21): within ``HOLD_FIRST`` of ``L_ref`` the
    drift correction takes only the wheel bound the hold and the turn leave (measured: at full gain it
    ate the turn of a 3 % margin and fig3.8 with 4 rad/s^2 went 0.74 L off; now 0.05 L), and with
    ``reserve > 0``, once the wheels cannot even follow the rod at the hold speed
    (``|phi_dot| b >= vp_max - |u3|``: the exact hold is lost whatever the pursuer does) that share of
    the bound is kept for turning onto the rod, where the margin comes back, and the distance gives
    for a while. That gives up the constant distance the thesis's chapter 3 asks for (its fig3.9 and
    fig3.11, where the evader wins, would be held within 5 %), so the band game, whose distance may
    vary, always uses it and chapter 3's :class:`controller.policies.TrackPolicy` only where the start
    is won. Neither is active along the ideal game's play from a winning start.
    """
    delta = theta - phi
    if not (math.isfinite(delta) and math.isfinite(evader_vx) and math.isfinite(evader_vy)
            and math.isfinite(L) and L > 0.0):
        return 0.0, 0.0
    err = align_error(delta)
    c = math.cos(delta)
    if abs(c) < COS_EPS:
        return 0.0, (-vp_max if err >= 0.0 else vp_max) / b
    cp, sp = math.cos(phi), math.sin(phi)
    radial = evader_vx * cp + evader_vy * sp  # evader velocity along the rod, towards the pursuer [m/s]
    tang = evader_vy * cp - evader_vx * sp  # and across it [m/s]
    sd = math.sin(delta)
    hold = radial / c  # (3.23): the speed that keeps the distance [m/s]
    u3 = hold
    if dist_gain > 0.0 and math.isfinite(L_ref):
        u3 = (radial - dist_gain * (L - L_ref)) / c
        if abs(L - L_ref) < HOLD_FIRST * L_ref:  # the correction from what the hold and the turn leave
            spare = vp_max - abs(hold) - b * abs((hold * sd - tang) / L - align_gain * err)
            if spare <= 0.0:
                u3 = hold
            elif abs(u3 - hold) > spare:
                u3 = hold + (spare if u3 > hold else -spare)
    lim = vp_max
    if reserve > 0.0 and b * abs((hold * sd - tang) / L) >= vp_max - abs(hold):  # cannot follow the rod
        lim = vp_max * (1.0 - reserve)
    if u3 > lim:
        u3 = lim
    elif u3 < -lim:
        u3 = -lim
    pd = (u3 * sd - tang) / L
    w = omega_budget(u3, vp_max, b)
    u4 = pd - align_gain * err
    if u4 > w:
        u4 = w
    elif u4 < -w:
        u4 = -w
    return u3, u4


def band_hold_unicycle(theta: float, phi: float, evader_vx: float, evader_vy: float, L: float,
                       vp_max: float, b: float, align_gain: float, L_ref: float, band: float) -> tuple[float, float]:
    """``(u3 [m/s], u4 [rad/s])`` that bring the distance ``L`` [m] back into ``L_ref +- band`` [m].

    The graceful fallback of :class:`controller.policies.TrackPolicy` when the constant-distance
    law has lost its margin. The turn comes first: ``u4 = -align_gain * align_error(delta)``
    (wheels onto the rod, the nearer direction), up to the full rate ``vp_max / b``; the speed
    along the heading then makes the rod speed the evader's radial speed minus
    ``(vp_max / band) (L - L_ref)`` (full speed at one band of error), within what the turn
    leaves of the wheel bound (3.28) and only while the heading is within 60 deg of the rod
    (else the robot turns in place). Non-finite input gives ``(0.0, 0.0)``.
    """
    delta = theta - phi
    if not (math.isfinite(delta) and math.isfinite(evader_vx) and math.isfinite(evader_vy)
            and math.isfinite(L) and L > 0.0 and band > 0.0):
        return 0.0, 0.0
    wmax = vp_max / b  # (measured: capping it at 0.5 or 0.3 of the rate to keep closing is no better)
    u4 = -align_gain * align_error(delta)
    if u4 > wmax:
        u4 = wmax
    elif u4 < -wmax:
        u4 = -wmax
    c = math.cos(delta)
    if -0.5 < c < 0.5:
        return 0.0, u4
    rod = (evader_vx * math.cos(phi) + evader_vy * math.sin(phi)) - (vp_max / band) * (L - L_ref)
    u3 = rod / c
    lim = vp_max - abs(u4) * b
    if u3 > lim:
        u3 = lim
    elif u3 < -lim:
        u3 = -lim
    return u3, u4


class TrackingGame:
    """The chapter-3 game for fixed :class:`~controller.params.TrackParams`.

    Parameters
    ----------
    params : TrackParams
        ``vp_max``, ``ve_max`` [m/s], ``b``, ``L`` [m].
    align_gain : float
        Boundary-layer gain [1/s] of :meth:`pursuer_control` (> 0).

    Angles are [rad]; every query depends on ``theta - phi`` only, except the evader's
    heading which is absolute.
    """

    __slots__ = ("params", "vp", "ve", "b", "L", "gamma", "rho", "align_gain")

    def __init__(self, params: TrackParams, align_gain: float = DEFAULT_ALIGN_GAIN) -> None:
        if not isinstance(params, TrackParams):
            raise ParameterError(f"params={params!r}: must be a TrackParams")
        if not (math.isfinite(align_gain) and align_gain > 0.0):
            raise ParameterError(f"align_gain={align_gain!r}: must be finite and > 0 [1/s]")
        self.params = params
        self.vp, self.ve, self.b, self.L = params.vp_max, params.ve_max, params.b, params.L
        self.gamma = params.b / params.L
        self.rho = params.ve_max / params.vp_max
        self.align_gain = float(align_gain)

    # -- decision (Theorem 3.8, Remark 3.11) ---------------------------------------------
    def _delta(self, theta: float, phi: float) -> float:
        d = theta - phi
        if not math.isfinite(d):
            raise StateError(f"theta={theta!r}, phi={phi!r}: must be finite [rad]")
        return d

    def M(self, theta: float, phi: float) -> float:
        """Speed margin (4.4) ``Ve g(u2*) - Vp |cos(theta - phi)|`` [m/s]; > 0: the evader wins."""
        d = self._delta(theta, phi)
        return self.ve * g_max(d, self.gamma) - self.vp * abs(math.cos(d))

    def M_rate(self, theta: float, phi: float) -> float:
        """(3.47) ``|phi_dot(u1*, u2*)| - (Vp - |u3**|) / b`` [rad/s]; StateError at det A = 0."""
        d = self._delta(theta, phi)
        c = abs(math.cos(d))
        if c < COS_EPS:
            raise StateError(f"theta-phi={d!r} rad: M_rate is unbounded at det A = 0; use M")
        return self.M(theta, phi) / (self.b * c)

    def pursuer_wins(self, theta: float, phi: float) -> bool:
        """Theorem 3.8: ``M <= 0``, the pursuer keeps distance ``L`` for ever [-]."""
        return self.M(theta, phi) <= 0.0

    def critical_ratio(self, theta: float, phi: float) -> float:
        """Remark 3.11 ``rho_c = |cos(theta - phi)| / g(u2*)`` [-]: the pursuer wins iff ``Ve/Vp <= rho_c``."""
        d = self._delta(theta, phi)
        c = abs(math.cos(d))
        return c / g_max(d, self.gamma) if c >= COS_EPS else 0.0

    def min_pursuer_speed(self, theta: float, phi: float) -> float:
        """Least ``vp_max`` [m/s] with which the pursuer wins against ``ve_max`` (inf at det A = 0)."""
        rc = self.critical_ratio(theta, phi)
        return self.ve / rc if rc > 0.0 else math.inf

    def max_evader_speed(self, theta: float, phi: float) -> float:
        """Largest ``ve_max`` [m/s] the pursuer (at ``vp_max``) still beats from this state."""
        return self.vp * self.critical_ratio(theta, phi)

    def best_ratio(self) -> float:
        """``1 / sqrt(1 + gamma^2)`` [-]: critical ratio at alignment, the largest over all states."""
        return 1.0 / math.sqrt(1.0 + self.gamma * self.gamma)

    # -- closed forms of section 3.1 -----------------------------------------------------
    def alpha(self, theta: float, phi: float) -> float:
        """(3.21) largest ``|u3|`` [m/s] an evader at ``ve_max`` can demand: ``Ve / |cos delta|``."""
        c = abs(math.cos(self._delta(theta, phi)))
        return self.ve / c if c >= COS_EPS else math.inf

    def beta(self, theta: float, phi: float) -> float:
        """(3.22) largest ``|phi_dot|`` [rad/s] an evader at ``ve_max`` can cause: ``Ve / (L |cos delta|)``."""
        return self.alpha(theta, phi) / self.L

    def u3_star_star(self, theta: float, phi: float) -> float:
        """(3.43) ``u3*`` [m/s] against the optimal evader ``(ve_max, K)``; StateError at det A = 0."""
        return u3_star(theta, phi, self.ve, optimal_heading(theta, phi, self.gamma))

    def u4_star_star(self, theta: float, phi: float) -> float:
        """(3.44) ``s (Vp - |u3**|) / b`` [rad/s], 0 when the budget (3.28) is exhausted."""
        return s_sign(theta, phi) * omega_budget(self.u3_star_star(theta, phi), self.vp, self.b)

    def u4_star(self, theta: float, phi: float, u3: float) -> float:
        """(3.29) ``s (Vp - |u3|) / b`` [rad/s] for the speed ``u3`` [m/s] actually needed."""
        return s_sign(theta, phi) * omega_budget(u3, self.vp, self.b)

    def phi_dot_star(self, theta: float, phi: float) -> float:
        """Rod rate (3.24) [rad/s] under the optimal evader; StateError at det A = 0."""
        return phi_dot(theta, phi, self.ve, optimal_heading(theta, phi, self.gamma), self.L)

    # -- hot path ------------------------------------------------------------------------
    def evader_control(self, theta: float, phi: float) -> tuple[float, float]:
        """Optimal evader ``(u1* [m/s], u2* [rad])`` = ``(ve_max, K(theta, phi))`` (3.45-3.46)."""
        if not (math.isfinite(theta) and math.isfinite(phi)):
            return 0.0, 0.0
        return self.ve, optimal_heading(theta, phi, self.gamma)

    def pursuer_control(self, theta: float, phi: float, evader_vx: float,
                        evader_vy: float) -> tuple[float, float]:
        """``(u3 [m/s], u4 [rad/s])`` keeping distance ``L`` (see :func:`tracking_unicycle`)."""
        return tracking_unicycle(theta, phi, evader_vx, evader_vy, self.L, self.vp, self.b,
                                 self.align_gain)

    def wheel_speeds(self, theta: float, phi: float, evader_vx: float,
                     evader_vy: float) -> tuple[float, float]:
        """(left, right) rim speeds [m/s] of :meth:`pursuer_control`, within ``+-vp_max``, finite."""
        u3, u4 = tracking_unicycle(theta, phi, evader_vx, evader_vy, self.L, self.vp, self.b,
                                   self.align_gain)
        left, right = unicycle_to_rims(u3, u4, self.b)
        return saturate_rims(left, right, self.vp)
