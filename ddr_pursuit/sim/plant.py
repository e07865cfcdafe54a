"""Software-in-the-loop differential-drive robot (DDR): wheel commands in, encoders and pose out.

Model (thesis 6.1 with wheel radius ``r``): left/right wheel angular speeds
``w1, w2`` [rad/s] give rim speeds ``u = r w`` [m/s], ``v = (u1 + u2) / 2`` [m/s],
``omega = (u2 - u1) / (2 b)`` [rad/s].

Wheel-speed pipeline, applied per wheel in this order:

1. command: NaN / inf is treated as 0 [rad/s] (a non-finite command means
   "no valid input", the safe reaction is to stop), then clipped to
   ``+-wheel_rate_max`` [rad/s];
2. optional first-order motor lag ``tau`` [s]: ``dw/dt = (w_cmd - w) / tau``;
3. optional acceleration limit ``accel_max`` [rad/s^2] on the resulting change.

The default :class:`PlantConfig` is the thesis's ideal kinematic robot: no lag,
no acceleration limit, wheel speed = command. Then the wheel speeds are constant
over a step and the pose is integrated exactly (straight line, circular arc or
rotation in place). With lag or an acceleration limit the step is split into
sub-steps of at most ``substep_s`` [s]; each sub-step integrates the wheel speed
and the wheel angle exactly (exponential, or linear ramp when the acceleration
bound is active) and moves the pose along the arc of the sub-step's mean wheel
speeds: exact for straight and in-place motion, second-order in ``substep_s``
when the curvature varies (both tested).

Encoders: ``ticks_per_rev`` ticks per wheel revolution, ``floor`` quantisation of
the true wheel angle, plus optional Gaussian tick noise (std ``encoder_noise_ticks``)
drawn once per :meth:`DDRPlant.step` from a generator seeded with ``seed``, so
reads are repeatable and the run is deterministic.

The plant is not thread-safe by itself; emulators that drive it from another
thread hold their own lock around ``set_wheel_command`` / ``step``.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

from ddr_pursuit.controller.errors import ParameterError, StateError
from ddr_pursuit.controller.params import check_positive

__all__ = ["PlantConfig", "DDRPlant", "arc_step"]


def _check_nonneg(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}={value!r}: must be a finite number >= 0") from None
    if not math.isfinite(v) or v < 0.0:
        raise ParameterError(f"{name}={value!r}: must be finite and >= 0")
    return v


@dataclass(frozen=True)
class PlantConfig:
    """Parameters of the simulated DDR.

    Attributes
    ----------
    b : float
        Half track, centre to each wheel [m].
    r : float
        Wheel radius [m] (thesis: 1).
    wheel_rate_max : float
        Wheel angular-speed bound [rad/s] (``vp_max / r``).
    tau : float
        First-order motor lag time constant [s]; 0 = none.
    accel_max : float
        Wheel angular acceleration bound [rad/s^2]; 0 = unlimited.
    ticks_per_rev : int
        Encoder ticks per wheel revolution [-].
    encoder_noise_ticks : float
        Std of Gaussian encoder noise [ticks]; 0 = none.
    seed : int
        Seed of the encoder-noise generator [-].
    substep_s : float
        Largest integration sub-step when lag/acceleration limits are on [s].
    """

    b: float = 1.0
    r: float = 1.0
    wheel_rate_max: float = 1.0
    tau: float = 0.0
    accel_max: float = 0.0
    ticks_per_rev: int = 4096
    encoder_noise_ticks: float = 0.0
    seed: int = 0
    substep_s: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", check_positive("b", self.b))
        object.__setattr__(self, "r", check_positive("r", self.r))
        object.__setattr__(self, "wheel_rate_max", check_positive("wheel_rate_max", self.wheel_rate_max))
        object.__setattr__(self, "tau", _check_nonneg("tau", self.tau))
        object.__setattr__(self, "accel_max", _check_nonneg("accel_max", self.accel_max))
        object.__setattr__(self, "encoder_noise_ticks", _check_nonneg("encoder_noise_ticks", self.encoder_noise_ticks))
        object.__setattr__(self, "substep_s", check_positive("substep_s", self.substep_s))
        if isinstance(self.ticks_per_rev, bool) or int(self.ticks_per_rev) != self.ticks_per_rev or self.ticks_per_rev < 1:
            raise ParameterError(f"ticks_per_rev={self.ticks_per_rev!r}: must be an integer >= 1")
        object.__setattr__(self, "ticks_per_rev", int(self.ticks_per_rev))

    @classmethod
    def ideal(cls, vp_max: float, b: float, r: float = 1.0, **kw) -> PlantConfig:
        """The thesis's kinematic robot with rim-speed bound ``vp_max`` [m/s]."""
        return cls(b=b, r=r, wheel_rate_max=check_positive("vp_max", vp_max) / check_positive("r", r), **kw)

    @property
    def ideal_dynamics(self) -> bool:
        """True when wheel speed = command (closed-form steps)."""
        return self.tau == 0.0 and self.accel_max == 0.0


def arc_step(x: float, y: float, th: float, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """Exact unicycle motion for constant ``v`` [m/s], ``omega`` [rad/s] over ``dt`` [s].

    Returns the new ``(x [m], y [m], theta [rad])``; theta is not wrapped.
    """
    dth = omega * dt
    if abs(dth) < 1e-9:
        # straight line; second-order term keeps the small-angle case smooth
        c = v * dt
        thm = th + 0.5 * dth
        return x + c * math.cos(thm), y + c * math.sin(thm), th + dth
    R = v / omega
    th1 = th + dth
    return x + R * (math.sin(th1) - math.sin(th)), y - R * (math.cos(th1) - math.cos(th)), th1


class DDRPlant:
    """The simulated robot. Deterministic for a given config, pose and command sequence.

    Parameters
    ----------
    config : PlantConfig
    pose : (x [m], y [m], theta [rad])
        Initial pose, theta counter-clockwise from the global x-axis.
    """

    __slots__ = ("config", "_x", "_y", "_th", "_w", "_cmd", "_ang", "_noise", "_rng", "t")

    def __init__(self, config: PlantConfig | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.config = config if config is not None else PlantConfig()
        self._rng = random.Random(self.config.seed)
        self.t = 0.0  #: simulated time since construction [s]
        self.reset(pose)

    def reset(self, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Put the robot at ``pose`` (x [m], y [m], theta [rad]) at rest, encoders at 0."""
        x, y, th = (float(p) for p in pose)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise StateError(f"pose={pose!r}: must be finite")
        self._x, self._y, self._th = x, y, th
        self._w = [0.0, 0.0]
        self._cmd = [0.0, 0.0]
        self._ang = [0.0, 0.0]
        self._noise = [0.0, 0.0]

    # -- inputs ---------------------------------------------------------------------------
    def set_wheel_command(self, left_rad_s: float, right_rad_s: float) -> None:
        """Command the wheel angular speeds [rad/s]; NaN/inf -> 0, then clipped to the bound."""
        m = self.config.wheel_rate_max
        cmd = self._cmd
        for i, w in enumerate((left_rad_s, right_rad_s)):
            w = float(w)
            if not math.isfinite(w):
                w = 0.0
            cmd[i] = m if w > m else (-m if w < -m else w)

    def set_rim_command(self, u1: float, u2: float) -> None:
        """Command left/right rim speeds [m/s] (the thesis's controls); same rules as wheels."""
        r = self.config.r
        self.set_wheel_command(u1 / r, u2 / r)

    # -- dynamics -------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance by ``dt_s`` [s] (>= 0; 0 holds the state)."""
        dt = float(dt_s)
        if not math.isfinite(dt) or dt < 0.0:
            raise StateError(f"dt_s={dt_s!r}: must be finite and >= 0")
        if dt == 0.0:
            return
        c = self.config
        w, cmd, ang = self._w, self._cmd, self._ang
        if c.ideal_dynamics:
            w[0], w[1] = cmd[0], cmd[1]
            self._move(w[0], w[1], dt)
            ang[0] += w[0] * dt
            ang[1] += w[1] * dt
        else:
            n = max(1, math.ceil(dt / c.substep_s - 1e-9))
            h = dt / n
            decay = math.exp(-h / c.tau) if c.tau > 0.0 else 0.0
            dmax = c.accel_max * h if c.accel_max > 0.0 else math.inf
            lag_int = c.tau * (1.0 - decay)  # integral of the exponential over one sub-step [s]
            inc = [0.0, 0.0]
            for _ in range(n):
                for i in (0, 1):
                    wi = w[i]
                    new = cmd[i] + (wi - cmd[i]) * decay if c.tau > 0.0 else cmd[i]
                    d = new - wi
                    if d > dmax:
                        new = wi + dmax
                    elif d < -dmax:
                        new = wi - dmax
                    elif c.tau > 0.0:
                        # exact angle of the exponential approach
                        inc[i] = cmd[i] * h + (wi - cmd[i]) * lag_int
                        w[i] = new
                        continue
                    inc[i] = 0.5 * (wi + new) * h  # linear ramp: trapezoid is exact
                    w[i] = new
                # pose along the arc of the sub-step's mean wheel speeds
                self._move(inc[0] / h, inc[1] / h, h)
                ang[0] += inc[0]
                ang[1] += inc[1]
        if c.encoder_noise_ticks > 0.0:
            s = c.encoder_noise_ticks
            self._noise[0] = self._rng.gauss(0.0, s)
            self._noise[1] = self._rng.gauss(0.0, s)
        self.t += dt

    def _move(self, wl: float, wr: float, h: float) -> None:
        r, b = self.config.r, self.config.b
        u1, u2 = wl * r, wr * r
        self._x, self._y, self._th = arc_step(self._x, self._y, self._th, 0.5 * (u1 + u2), (u2 - u1) / (2.0 * b), h)

    # -- outputs --------------------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], theta [rad]); theta wrapped to (-pi, pi]."""
        th = math.remainder(self._th, 2.0 * math.pi)
        return self._x, self._y, (math.pi if th == -math.pi else th)

    @property
    def heading_unwrapped(self) -> float:
        """Heading without wrapping [rad] (total rotation since reset)."""
        return self._th

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Actual left/right wheel angular speeds [rad/s]."""
        return self._w[0], self._w[1]

    @property
    def wheel_command(self) -> tuple[float, float]:
        """Last accepted (sanitised, clipped) left/right command [rad/s]."""
        return self._cmd[0], self._cmd[1]

    @property
    def rim_speeds(self) -> tuple[float, float]:
        """Actual left/right rim speeds (u1, u2) [m/s]."""
        r = self.config.r
        return self._w[0] * r, self._w[1] * r

    @property
    def wheel_angles(self) -> tuple[float, float]:
        """True (unquantised, noiseless) left/right wheel angles since reset [rad]."""
        return self._ang[0], self._ang[1]

    @property
    def encoder_ticks(self) -> tuple[int, int]:
        """Left/right encoder counts [ticks]: floor of angle * ticks_per_rev / 2pi, plus noise."""
        k = self.config.ticks_per_rev / (2.0 * math.pi)
        n = self._noise
        return (math.floor(self._ang[0] * k + n[0] + 1e-9), math.floor(self._ang[1] * k + n[1] + 1e-9))

    @property
    def encoder_angles(self) -> tuple[float, float]:
        """Encoder readings converted back to wheel angles [rad] (quantised)."""
        tl, tr = self.encoder_ticks
        k = 2.0 * math.pi / self.config.ticks_per_rev
        return tl * k, tr * k
