"""Chapter 4: tracking / capture at a bounded variable distance ``L in [L_min, L_max]``.

The game lives in the plane ``(L [m], delta [rad])`` with ``delta = theta - phi``
(chapter-3 geometry, :mod:`controller.track`). :class:`BandGame` holds the closed forms
(4.7), (B.3), (4.8); :class:`BandStrategy` is Theorem 4.3 as a state machine:

``align`` (turn the wheels onto the rod at constant ``L``) -> ``move`` (drive along the
rod for ``T_hat`` [s]) -> ``align`` ... -> ``hold`` (track at constant ``L`` once
``|L - L_goal| <= hold_tol``, default ``eps``). Findings are in docs/thesis-notes.md (chapters 3-4):

* (4.7) as printed (``sin delta``, ``cos delta``) is only right on ``[0, pi/2]``; here
  ``M(L, delta)`` uses ``|sin delta|`` and ``|cos delta|``, which is the chapter-3 margin
  (4.4) for every ``delta`` and reproduces the symmetry of Fig. 4.1.
* ``delta*(L)`` has a closed form: ``sin delta* = sqrt((1 - rho^2)(1 - gamma^2 rho^2)) - gamma rho^2``
  with ``gamma = b / L``, ``rho = Ve / Vp``.
* Theorem 4.3 step 2 prints ``V = sgn(L - L_G) Vp``; with ``delta = 0`` (wheels along
  ``phi``, pointing away from the evader) that *increases* ``L`` when ``L > L_G``. The
  speed that closes the gap is ``sgn(L_G - L) sgn(cos delta) Vp``.
"""
from __future__ import annotations

import math

from .errors import ParameterError, StateError
from .params import BandParams
from .track import DEFAULT_ALIGN_GAIN, TURN_RESERVE, align_error, tracking_unicycle
from .wheels import saturate_rims, unicycle_to_rims

__all__ = ["ALIGN", "MOVE", "HOLD", "PHASES", "BandGame", "BandStrategy"]

#: Phase names of :class:`BandStrategy` (public: logs and tests compare against these).
ALIGN, MOVE, HOLD = "align", "move", "hold"
PHASES = (ALIGN, MOVE, HOLD)


class BandGame:
    """Closed forms of chapter 4 for fixed speeds and half track (``BandParams``).

    ``L`` arguments are [m], ``delta`` [rad], ``eps`` [m], times [s].
    """

    __slots__ = ("params", "vp", "ve", "b", "rho")

    def __init__(self, params: BandParams) -> None:
        if not isinstance(params, BandParams):
            raise ParameterError(f"params={params!r}: must be a BandParams")
        self.params = params
        self.vp, self.ve, self.b = params.vp_max, params.ve_max, params.b
        self.rho = params.ve_max / params.vp_max

    def _check_L(self, L: float) -> float:
        if not (math.isfinite(L) and L > 0.0):
            raise StateError(f"L={L!r}: distance must be finite and > 0 [m]")
        return L

    def M(self, L: float, delta: float) -> float:
        """(4.7) ``Ve sqrt(1 + 2 (b/L)|sin delta| + (b/L)^2) - Vp |cos delta|`` [m/s]; < 0: the DDR controls."""
        self._check_L(L)
        if not math.isfinite(delta):
            raise StateError(f"delta={delta!r}: must be finite [rad]")
        g = self.b / L
        return self.ve * math.sqrt(1.0 + 2.0 * g * abs(math.sin(delta)) + g * g) - self.vp * abs(math.cos(delta))

    def pursuer_controls(self, L: float, delta: float) -> bool:
        """Theorem 4.3 hypothesis ``M(L, delta) < 0`` [-]."""
        return self.M(L, delta) < 0.0

    def delta_star(self, L: float) -> float:
        """Boundary ``delta*(L)`` in ``[0, acos(rho))`` [rad] with ``M(L, delta*) = 0``; 0 for ``L <= L_o*``.

        Closed form from squaring (4.7) (valid since ``Vp cos delta* = Ve g > 0``).
        """
        g = self.b / self._check_L(L)
        r2 = self.rho * self.rho
        s = math.sqrt((1.0 - r2) * max(0.0, 1.0 - g * g * r2)) - g * r2
        if s <= 0.0:
            return 0.0
        return math.asin(min(1.0, s))

    def L_o_star(self, clamped: bool = True) -> float:
        """(B.3) ``rho b / sqrt(1 - rho^2)`` [m], where ``delta*`` reaches 0; ``max(., b)`` if clamped (Remark 4.2)."""
        L0 = self.rho * self.b / math.sqrt(1.0 - self.rho * self.rho)
        return max(L0, self.b) if clamped else L0

    def L_B_star(self, eps: float) -> float:
        """``L_B* = L_o* + eps`` [m] (Theorem 4.3), with the clamped ``L_o*``."""
        return self.L_o_star() + self._check_eps(eps)

    @staticmethod
    def _check_eps(eps: float) -> float:
        if not (math.isfinite(eps) and eps > 0.0):
            raise ParameterError(f"eps={eps!r}: tolerance must be finite and > 0 [m]")
        return eps

    def T_star(self, eps: float) -> float:
        """(4.8) ``min(eps / (2 Vp), L_B* sin(delta*(L_B*)) / Ve)`` [s]."""
        lb = self.L_B_star(eps)
        return min(eps / (2.0 * self.vp), lb * math.sin(self.delta_star(lb)) / self.ve)

    def T_hat(self, L: float, L_goal: float, eps: float) -> float:
        """Move time ``min(T*, |L - L_goal| / (2 Vp))`` [s] of Theorem 4.3 step 2."""
        return min(self.T_star(eps), abs(self._check_L(L) - L_goal) / (2.0 * self.vp))

    def guaranteed(self, L_goal: float, eps: float) -> bool:
        """Theorem 4.3 hypothesis on the goal: ``L_goal > L_o* + 2 eps`` [-] (clamped ``L_o*``)."""
        return L_goal > self.L_B_star(eps) + eps


class BandStrategy:
    """Theorem 4.3 as an explicit state machine, plus band keeping.

    Parameters
    ----------
    params : BandParams
    L_goal : float, optional
        Distance to reach [m]; default the middle of ``[L_min, L_max]``.
    eps : float, optional
        Tolerance [m]; default a quarter of the band width (band keeping then never
        leaves the band, since a move starting inside it ends between ``L`` and ``L_goal``).
        Must satisfy ``L_goal - eps > L_o*`` (clamped), else ParameterError.
    hold_tol : float, optional
        ``|L - L_goal|`` [m] at which align/move cycles stop and ``hold`` starts; default
        ``eps`` (the theorem). A smaller value keeps cycling closer to the goal (a move
        leaves at most ``max(gap - (Vp - Ve) T*, gap (Vp + Ve) / (2 Vp))`` of the gap);
        ``hold`` is left only when the gap exceeds ``eps`` again.
    align_tol : float
        ``|delta|`` (mod pi) [rad] below which the wheels count as on the rod.
    align_gain, dist_gain : float
        Heading boundary-layer gain and distance-hold gain [1/s] of the align/hold phases.

    :meth:`step` is the hot path: scalar math on ``__slots__``, nothing kept per call.
    """

    __slots__ = ("game", "vp", "b", "L_goal", "eps", "hold_tol", "T_star", "align_tol", "align_gain",
                 "dist_gain", "phase", "t_phase", "T_move", "V_move", "L_ref", "n_moves")

    def __init__(self, params: BandParams, L_goal: float | None = None, eps: float | None = None,
                 hold_tol: float | None = None, align_tol: float = 0.01, align_gain: float = DEFAULT_ALIGN_GAIN,
                 dist_gain: float = 2.0) -> None:
        self.game = BandGame(params)
        self.vp, self.b = params.vp_max, params.b
        lo, hi = params.L_min, params.L_max
        if L_goal is None:
            L_goal = 0.5 * (lo + hi)
        if eps is None:
            if not hi > lo:
                raise ParameterError(f"L_max={hi!r}: must be > L_min={lo!r} when eps is not given")
            eps = 0.25 * (hi - lo)
        L_goal, eps = float(L_goal), BandGame._check_eps(float(eps))
        if not (math.isfinite(L_goal) and lo <= L_goal <= hi):
            raise ParameterError(f"L_goal={L_goal!r}: must lie in [L_min, L_max]=[{lo!r}, {hi!r}]")
        if not L_goal - eps > self.game.L_o_star():
            raise ParameterError(f"L_goal={L_goal!r}, eps={eps!r}: need L_goal - eps > L_o*={self.game.L_o_star()!r}")
        for name, v in (("align_tol", align_tol), ("align_gain", align_gain), ("dist_gain", dist_gain)):
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"{name}={v!r}: must be finite and > 0")
        hold_tol = eps if hold_tol is None else float(hold_tol)
        if not (math.isfinite(hold_tol) and 0.0 < hold_tol <= eps):
            raise ParameterError(f"hold_tol={hold_tol!r}: must be in (0, eps={eps!r}] [m]")
        self.L_goal, self.eps, self.hold_tol = L_goal, eps, hold_tol
        self.T_star = self.game.T_star(eps)
        self.align_tol, self.align_gain, self.dist_gain = float(align_tol), float(align_gain), float(dist_gain)
        self.reset()

    def reset(self) -> None:
        """Back to ``align`` with no distance reference (the next step takes the current ``L``)."""
        self.phase = ALIGN
        self.t_phase = 0.0
        self.T_move = 0.0
        self.V_move = 0.0
        self.L_ref = math.nan
        self.n_moves = 0

    def _track(self, L: float, theta: float, phi: float, vx: float, vy: float) -> tuple[float, float]:
        # the band lets the distance give: once the wheels cannot follow the rod (an evader faster than
        # assumed, late wheels) part of the bound stays for turning onto it (measured: fig4.2 with every
        # imperfection and a 20 % faster evader never aligned, full speed along a heading 40-90 deg off
        # the rod, and lost it at 12.3 m)
        u3, u4 = tracking_unicycle(theta, phi, vx, vy, L, self.vp, self.b, self.align_gain,
                                   self.L_ref, self.dist_gain, TURN_RESERVE)
        left, right = unicycle_to_rims(u3, u4, self.b)
        return saturate_rims(left, right, self.vp)

    def step(self, L: float, theta: float, phi: float, evader_vx: float, evader_vy: float,
             dt: float) -> tuple[float, float]:
        """Advance by ``dt`` [s] (time since the previous call) and return (left, right) rim speeds [m/s].

        Inputs: distance ``L`` [m], heading ``theta`` and rod angle ``phi`` [rad], evader
        velocity [m/s]. Non-finite input, ``L <= 0`` or ``dt < 0`` returns ``(0.0, 0.0)`` and
        leaves the state untouched; ``dt = 0`` recomputes without advancing time.
        """
        if not (math.isfinite(L) and L > 0.0 and math.isfinite(theta) and math.isfinite(phi)
                and math.isfinite(evader_vx) and math.isfinite(evader_vy)
                and math.isfinite(dt) and dt >= 0.0):
            return 0.0, 0.0
        if self.phase == MOVE:
            self.t_phase += dt
            if self.t_phase < self.T_move:
                return self.V_move, self.V_move
            self._enter(ALIGN, L)
        elif self.phase == HOLD:
            if abs(L - self.L_goal) > self.eps:
                self._enter(ALIGN, L)
        if self.phase == ALIGN:
            if self.L_ref != self.L_ref:  # NaN: first call after reset
                self.L_ref = L
            if abs(L - self.L_goal) <= self.hold_tol:
                self._enter(HOLD, L)
            elif abs(align_error(theta - phi)) <= self.align_tol:
                T = min(self.T_star, abs(L - self.L_goal) / (2.0 * self.vp))
                c = math.cos(theta - phi)
                # delta ~ 0: wheels point away from the evader, so +Vp lengthens the rod.
                self.V_move = self.vp * (1.0 if (self.L_goal > L) == (c > 0.0) else -1.0)
                self.T_move = T
                self._enter(MOVE, L)
                self.n_moves += 1
                return self.V_move, self.V_move
        return self._track(L, theta, phi, evader_vx, evader_vy)

    def _enter(self, phase: str, L: float) -> None:
        self.phase = phase
        self.t_phase = 0.0
        self.L_ref = L
