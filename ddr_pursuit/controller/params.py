"""Validated parameters of the players and the robot, with derived constants.

Validation happens once, here, at configure time; the hot path trusts these
objects. Every bad value raises :class:`~controller.errors.ParameterError`
naming the field, the value and the rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import ParameterError

__all__ = ["RobotParams", "CaptureParams", "TrackParams", "BandParams", "check_positive"]


def check_positive(name: str, value: float) -> float:
    """Return ``float(value)`` or raise if it is not finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}={value!r}: must be a finite number > 0") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ParameterError(f"{name}={value!r}: must be finite and > 0")
    return v


def _check_speeds(vp: float, ve: float) -> tuple[float, float]:
    vp = check_positive("vp_max", vp)
    ve = check_positive("ve_max", ve)
    if not ve < vp:
        raise ParameterError(f"ve_max={ve!r}: must be < vp_max={vp!r} (the pursuer must be faster)")
    return vp, ve


@dataclass(frozen=True)
class RobotParams:
    """The differential-drive robot.

    Attributes
    ----------
    vp_max : float
        Maximum wheel rim speed = maximum translational speed [m/s].
    b : float
        Half track: distance from the robot centre to each wheel [m].
    r : float
        Wheel radius [m]; the thesis uses ``r = 1``.
    """

    vp_max: float
    b: float
    r: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "vp_max", check_positive("vp_max", self.vp_max))
        object.__setattr__(self, "b", check_positive("b", self.b))
        object.__setattr__(self, "r", check_positive("r", self.r))

    @property
    def wheel_rate_max(self) -> float:
        """Maximum wheel angular speed ``vp_max / r`` [rad/s]."""
        return self.vp_max / self.r

    @property
    def omega_max(self) -> float:
        """Maximum rotation rate in place ``vp_max / b`` [rad/s] (thesis 3.8)."""
        return self.vp_max / self.b


@dataclass(frozen=True)
class CaptureParams:
    """Chapter 6: time-optimal capture at distance ``l``.

    Attributes
    ----------
    vp_max, ve_max : float
        Maximum speeds of pursuer and evader [m/s], ``ve_max < vp_max``.
    b : float
        Half track [m].
    l : float
        Capture distance [m], ``l >= b``.
    r : float
        Wheel radius [m].

    Derived (computed once): ``rho_v = ve/vp`` [-], ``rho_d = b/l`` [-],
    ``S = acos(rho_v)`` [rad] (usable-part boundary), ``s_c = atan(rho_v*rho_d)``
    [rad], ``y_c = l/rho_v`` [m].
    """

    vp_max: float
    ve_max: float
    b: float
    l: float
    r: float = 1.0
    rho_v: float = field(init=False)
    rho_d: float = field(init=False)
    S: float = field(init=False)
    s_c: float = field(init=False)
    y_c: float = field(init=False)

    def __post_init__(self) -> None:
        vp, ve = _check_speeds(self.vp_max, self.ve_max)
        b = check_positive("b", self.b)
        l = check_positive("l", self.l)
        r = check_positive("r", self.r)
        if not l >= b:
            raise ParameterError(f"l={l!r}: capture distance must be >= b={b!r} (else it lies inside the robot)")
        for k, v in (("vp_max", vp), ("ve_max", ve), ("b", b), ("l", l), ("r", r)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "rho_v", ve / vp)
        object.__setattr__(self, "rho_d", b / l)
        object.__setattr__(self, "S", math.acos(ve / vp))
        object.__setattr__(self, "s_c", math.atan((ve / vp) * (b / l)))
        object.__setattr__(self, "y_c", l / (ve / vp))

    @property
    def robot(self) -> RobotParams:
        return RobotParams(self.vp_max, self.b, self.r)

    def key(self) -> dict:
        """The defining parameters, for tables that must refuse other ones."""
        return {"vp_max": self.vp_max, "ve_max": self.ve_max, "b": self.b, "l": self.l, "r": self.r}


@dataclass(frozen=True)
class TrackParams:
    """Chapter 3: tracking at constant distance ``L``.

    Attributes
    ----------
    vp_max, ve_max : float
        Maximum speeds [m/s], ``ve_max < vp_max``.
    b : float
        Half track [m].
    L : float
        Tracking distance (rod length) [m], ``L >= b``.
    r : float
        Wheel radius [m].
    """

    vp_max: float
    ve_max: float
    b: float
    L: float
    r: float = 1.0

    def __post_init__(self) -> None:
        vp, ve = _check_speeds(self.vp_max, self.ve_max)
        b = check_positive("b", self.b)
        L = check_positive("L", self.L)
        r = check_positive("r", self.r)
        if not L >= b:
            raise ParameterError(f"L={L!r}: tracking distance must be >= b={b!r}")
        for k, v in (("vp_max", vp), ("ve_max", ve), ("b", b), ("L", L), ("r", r)):
            object.__setattr__(self, k, v)

    @property
    def robot(self) -> RobotParams:
        return RobotParams(self.vp_max, self.b, self.r)

    @property
    def rho_v(self) -> float:
        """Speed ratio ``ve_max / vp_max`` [-]."""
        return self.ve_max / self.vp_max


@dataclass(frozen=True)
class BandParams:
    """Chapter 4: tracking at a bounded variable distance ``L in [L_min, L_max]``.

    Attributes
    ----------
    vp_max, ve_max : float
        Maximum speeds [m/s], ``ve_max < vp_max``.
    b : float
        Half track [m].
    L_min, L_max : float
        Band of allowed distances [m], ``b <= L_min <= L_max``.
    r : float
        Wheel radius [m].
    """

    vp_max: float
    ve_max: float
    b: float
    L_min: float
    L_max: float
    r: float = 1.0

    def __post_init__(self) -> None:
        vp, ve = _check_speeds(self.vp_max, self.ve_max)
        b = check_positive("b", self.b)
        lo = check_positive("L_min", self.L_min)
        hi = check_positive("L_max", self.L_max)
        r = check_positive("r", self.r)
        if not lo >= b:
            raise ParameterError(f"L_min={lo!r}: must be >= b={b!r}")
        if not hi >= lo:
            raise ParameterError(f"L_max={hi!r}: must be >= L_min={lo!r}")
        for k, v in (("vp_max", vp), ("ve_max", ve), ("b", b), ("L_min", lo), ("L_max", hi), ("r", r)):
            object.__setattr__(self, k, v)

    @property
    def robot(self) -> RobotParams:
        return RobotParams(self.vp_max, self.b, self.r)
