"""Chapter 6 game object: configure once, then classify states of the reduced space.

``CaptureGame(params)`` does the configure-time work (barrier decision, surface
constants); ``classify`` / ``value`` / ``control`` / ``evader_heading`` answer for any
state by folding it into the first quadrant (:mod:`controller.capture.symmetry`) and
solving it there (:mod:`controller.capture.quadrant1`).

The US (the y-axis beyond ``y_c``) is a sliding surface: approached by rotation
arcs from both sides, so an exact bang-bang law sampled at a finite rate would rotate
back and forth across it forever and never drive forward. ``us_band`` [rad] widens it to
the wedge ``|bearing| <= us_band`` around the y-axis where the control is FORWARD
(BACKWARD behind); a loop running at period ``dt`` [s] needs ``us_band >= Vp dt / b``. The
loop's :class:`~controller.policies.CapturePolicy` sizes its own layer from the period
(:func:`controller.capture.layer.us_band_for`) and plays the singular control inside it.
In the band the evader heading is the US's (``atan(b/y)`` off the axis, see
:func:`~controller.capture.arcs.us_value`); the value is unchanged.

On the dispersal surface (the x-axis, thesis 6.6.3) both rotation senses are optimal;
the thesis prescribes an instantaneous mixed strategy. Each query on the DS draws one
fair coin from a ``random.Random(seed)`` owned by the game (pursuer and evader draws
are independent), so a run is reproducible from its seed.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from ..errors import ParameterError, StateError
from ..params import CaptureParams
from ..wheels import CCW, CONTROL_NAMES, CW, FORWARD, STOP
from .arcs import us_gradient_angle
from .primary import barrier_splits
from .quadrant1 import control_q1, solve_q1
from .symmetry import quadrant, unfold_control, unfold_heading

__all__ = ["CaptureGame", "CaptureDecision"]


@dataclass(frozen=True)
class CaptureDecision:
    """Answer of :meth:`CaptureGame.classify` for one state.

    Attributes
    ----------
    region : str
        ``"I"``, ``"II"``, ``"III"``, ``"captured"`` (on/inside the capture circle) or ``"escape"``.
    quadrant : int or None
        1..4 (axes belong to the quadrant with ``>= 0``); ``None`` when captured.
    surface : str or None
        ``"US"``, ``"DS"``, ``"TS"``, ``"BS"`` if the state lies on one (to 1e-9), else ``None``.
    control : int
        Bang-bang code of :mod:`controller.wheels` (``STOP`` when captured).
    time_to_capture : float or None
        Value of the game [s]; ``None`` where the evader escapes.
    pursuer_wins : bool
        ``True`` iff capture is guaranteed from this state.
    """

    region: str
    quadrant: int | None
    surface: str | None
    control: int
    time_to_capture: float | None
    pursuer_wins: bool

    @property
    def control_name(self) -> str:
        """``"forward"``, ``"backward"``, ``"cw"``, ``"ccw"`` or ``"stop"``."""
        return CONTROL_NAMES[self.control]


class CaptureGame:
    """Time-optimal capture game (thesis chapter 6) for one set of parameters.

    Parameters
    ----------
    params : CaptureParams
        Validated speeds [m/s], half track ``b`` [m], capture distance ``l`` [m].
    seed : int
        Seed of the dispersal-surface coin flips.
    us_band : float
        Half-width [rad] of the wedge around the y-axis treated as the US (see module doc);
        0 gives the exact law. For a loop, ``CapturePolicy`` widens it to
        ``us_band_for(params, dt)`` [rad] itself.
    """

    def __init__(self, params: CaptureParams, seed: int = 0, us_band: float = 0.01) -> None:
        if not isinstance(params, CaptureParams):
            raise TypeError(f"params must be CaptureParams, not {type(params).__name__}")
        self.params = params
        self.barrier_splits_space = barrier_splits(params)
        self._l2 = params.l * params.l
        self._rng = random.Random(seed)
        if not (math.isfinite(us_band) and 0.0 <= us_band < 0.5):
            raise ParameterError(f"us_band={us_band!r}: must be in [0, 0.5) rad")
        self.us_band = float(us_band)
        self._tan_band = math.tan(self.us_band)

    # -- helpers -------------------------------------------------------------------
    @staticmethod
    def _check(x: float, y: float) -> tuple[float, float]:
        try:
            x, y = float(x), float(y)
        except (TypeError, ValueError):
            raise StateError(f"state ({x!r}, {y!r}): coordinates must be numbers [m]") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise StateError(f"state ({x!r}, {y!r}): coordinates must be finite [m]")
        return x, y

    def _captured(self, x: float, y: float) -> bool:
        return x * x + y * y <= self._l2

    def _solve(self, x: float, y: float):
        ax, ay = abs(x), abs(y)
        q = solve_q1(self.params, self.barrier_splits_space, ax, ay)
        if q.control == CW and ay > 0.0 and ax <= ay * self._tan_band:
            # sliding band around the US: the DDR drives forward (chattering with the rotation
            # outside the band approximates the singular control), the evader plays the US's heading
            if q.region != "escape":  # beyond a splitting barrier the evader keeps its escape heading
                h = us_gradient_angle(self.params, ay) if ay > self.params.y_c else 0.0
                q = replace(q, control=FORWARD, surface="US", heading=h)
            else:
                q = replace(q, control=FORWARD)
        return q

    # -- public API ----------------------------------------------------------------
    def classify(self, x: float, y: float) -> CaptureDecision:
        """Region, surface, control and time to capture [s] at the state ``(x, y)`` [m]."""
        x, y = self._check(x, y)
        if self._captured(x, y):
            return CaptureDecision("captured", None, None, STOP, 0.0, True)
        q = self._solve(x, y)
        control = unfold_control(q.control, x, y)
        if q.surface == "DS":
            control = CW if self._rng.getrandbits(1) else CCW
        wins = math.isfinite(q.value)
        return CaptureDecision(q.region, quadrant(x, y), q.surface, control,
                               q.value if wins else None, wins)

    def value(self, x: float, y: float) -> float:
        """Time to capture [s] under optimal play; 0.0 on/inside the capture circle,
        ``math.inf`` where the evader escapes."""
        x, y = self._check(x, y)
        if self._captured(x, y):
            return 0.0
        return self._solve(x, y).value

    def control(self, x: float, y: float) -> int:
        """The exact classifier's bang-bang control code at ``(x, y)`` [m] (as :meth:`classify`
        gives it, without solving for the value: region I or not decides it)."""
        x, y = self._check(x, y)
        if self._captured(x, y):
            return STOP
        ax, ay = abs(x), abs(y)
        c = control_q1(self.params, ax, ay)
        if c == CW:
            if ay > 0.0 and ax <= ay * self._tan_band:
                return unfold_control(FORWARD, x, y)
            if y == 0.0:  # dispersal surface: the instantaneous mixed strategy
                return CW if self._rng.getrandbits(1) else CCW
        return unfold_control(c, x, y)

    def evader_heading(self, x: float, y: float, pursuer_control: int | None = None) -> float:
        """Optimal evader direction [rad] in the reduced space, from +y towards +x (v2* of 6.13).

        On the DS the branch is a coin flip, unless ``pursuer_control`` tells which
        rotation the pursuer has already chosen (CW or CCW): the evader's best reply is
        then the branch that rotation leads into (the pairing of :meth:`optimal`), since
        an evader that guesses against an observed rotation is caught sooner than the value.
        On/inside the circle the evader runs radially away; in the escape region it keeps
        the barrier (:func:`~controller.capture.quadrant1.escape_heading`).
        """
        x, y = self._check(x, y)
        if self._captured(x, y):
            return math.atan2(x, y)
        ay = -y if y < 0.0 else y
        if ay > self.params.y_c and (-x if x < 0.0 else x) <= ay * self._tan_band and not self.barrier_splits_space:
            # in the US band the heading is the singular arc's whatever the arcs give (see _solve):
            # skip their root search (2 ms a call next to the axis)
            return unfold_heading(us_gradient_angle(self.params, ay), x, y)
        q = self._solve(x, y)
        h = q.heading
        if q.surface == "DS":
            if pursuer_control == CW:
                return unfold_heading(h, x, y)
            if pursuer_control == CCW:
                return unfold_heading(h, x, -1.0)
            if self._rng.getrandbits(1):
                return unfold_heading(h, x, -1.0)  # the other (backward-capture) branch
        return unfold_heading(h, x, y)

    def optimal(self, x: float, y: float) -> tuple[int, float]:
        """``(control code, evader heading [rad])`` from one solve: both players' optimal
        actions at ``(x, y)`` [m], as :meth:`control` and :meth:`evader_heading` give them."""
        x, y = self._check(x, y)
        if self._captured(x, y):
            return STOP, math.atan2(x, y)
        q = self._solve(x, y)
        if q.surface == "DS":
            if self._rng.getrandbits(1):
                return CW, unfold_heading(q.heading, x, y)
            return CCW, unfold_heading(q.heading, x, -1.0)
        return unfold_control(q.control, x, y), unfold_heading(q.heading, x, y)

    def table(self, half_width: float | None = None, resolution: float | None = None):
        """Build a :class:`~controller.capture.table.CapturePolicyTable` for this game."""
        from .table import CapturePolicyTable
        return CapturePolicyTable.build(self, half_width=half_width, resolution=resolution)
