"""Hot-path adaptors: each game's policy -> left/right wheel angular speeds [rad/s].

All adaptors share one call, ``step(xp, yp, th, xe, ye, vx, vy, now_ns)``:
pursuer pose ``xp, yp`` [m], ``th`` [rad]; evader position ``xe, ye`` [m] and
estimated velocity ``vx, vy`` [m/s] (NaN when not yet known); ``now_ns`` [ns].
A step writes ``left``, ``right`` [rad/s] (saturated to ``vp_max / r`` with one
common factor, so the path's curvature is kept), ``code`` (the region or
phase, an int) and ``ttc`` (time to capture [s], NaN if unknown) into slots:
nothing allocated survives a step. The game objects themselves are built at
configure time (:class:`controller.loop.PursuitController`).

Exceptions from a game (e.g. ``StateError`` at a singular configuration) pass
through: the loop turns them into a zero command and a fault count.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from math import atan2, cos, sin, sqrt, tan

from .band import PHASES
from .capture.layer import singular_turn, us_band_for
from .errors import ParameterError
from .wheels import BACKWARD, CCW, CONTROL_NAMES, CONTROL_SIGNS, CW, FORWARD

__all__ = ["CapturePolicy", "TrackPolicy", "BandPolicy", "CODE_NONE", "CODE_CAPTURED", "CODE_LABELS",
           "code_name"]

#: ``code`` when a policy has not decided anything yet.
CODE_NONE = -1
#: Capture mode: ``code`` once the evader is inside the capture circle (a STOP).
CODE_CAPTURED = 100

_NAN = math.nan

#: mode -> names of the codes ``0..n-1`` its policy publishes (band: the phases of
#: :class:`controller.band.BandStrategy`, in the order of ``controller.band.PHASES``).
CODE_LABELS = {
    "capture": CONTROL_NAMES,
    "track": ("evader-wins", "pursuer-wins"),
    "band": PHASES,
}


def code_name(mode: str, code: int) -> str:
    """Readable name of a policy ``code`` in ``mode`` (for summaries, logs, telemetry).

    Not for the hot path (it may build a string).
    """
    if code == CODE_NONE:
        return "none"
    if code == CODE_CAPTURED:
        return "captured"
    labels = CODE_LABELS.get(mode, ())
    return labels[code] if 0 <= code < len(labels) else str(code)


class _Policy:
    __slots__ = ("wmax", "umax", "r", "left", "right", "code", "ttc")

    def __init__(self, vp_max: float, r: float) -> None:
        self.umax = vp_max
        self.r = r
        self.wmax = vp_max / r
        self.reset()

    def reset(self) -> None:
        """Forget the last decision: zero command, no code."""
        self.left = 0.0
        self.right = 0.0
        self.code = CODE_NONE
        self.ttc = _NAN

    def _halt(self, code: int, ttc: float) -> None:
        """Zero command with ``code`` and ``ttc`` [s] (captured: 0.0; no valid input: NaN)."""
        self.left = 0.0
        self.right = 0.0
        self.code = code
        self.ttc = ttc

    def _set_rims(self, u1: float, u2: float) -> None:
        # One common factor keeps the curvature (thesis 3.28's wheel bound); NaN -> stop.
        if not (u1 - u1 == 0.0 and u2 - u2 == 0.0):
            self.left = 0.0
            self.right = 0.0
            return
        a1 = -u1 if u1 < 0.0 else u1
        a2 = -u2 if u2 < 0.0 else u2
        m = a1 if a1 > a2 else a2
        umax = self.umax
        if m > umax:
            k = umax / m
            u1 *= k
            u2 *= k
        r = self.r
        self.left = u1 / r
        self.right = u2 / r


class CapturePolicy(_Policy):
    """Chapter 6: bang-bang control from the partition table in the reduced space.

    Parameters
    ----------
    table : object with ``control(x, y) -> int``
        :class:`controller.capture.CapturePolicyTable` (a code of :mod:`controller.wheels`).
    params : CaptureParams
        ``vp_max`` [m/s], ``b`` [m], ``r`` [m] and the capture distance ``l`` [m].
    time_to_capture : callable ``(x, y) -> float`` [s], optional
        Fills ``ttc`` when the table offers a value function.

    Sampled-data boundary layer on the universal surface (the y-axis, thesis
    6.5.1.2, where the optimal control is to drive straight at the evader):
    a continuous-time bang-bang law slides along it, but a loop that holds each
    command for ``dt`` [s] turns the bearing by ``omega_max dt`` per cycle and
    overshoots for ever (CW, CCW, CW, ... and never FORWARD, measured in the SIL
    harness). So when the table says "rotate" and the evader's bearing from the
    +y (or -y) axis is below what one cycle of rotation covers,
    ``|x| <= |y| omega_max dt``, the adaptor drives FORWARD (BACKWARD) instead.
    ``dt`` is the time since the previous step (capped at 0.1 s); the first step
    after a reset has no layer.

    Beyond ``y_c`` (the singular US) the layer is sized and played by
    :mod:`controller.capture.layer` (``singular_layer=True``, the default): within
    ``|x| <= |y| tan(us_band_for(params, dt))`` (or the table's own ``us_band`` wedge if
    wider) the outer wheel stays saturated and the turn rate is the singular arc's
    (feed-forward of the evader's sideways velocity ``vx, vy``, feedback only while it is
    NaN). Self-play at Ve/Vp = 0.9 from (0, 1.45): +0.06 % of the value at 100 Hz instead
    of +28 % with the FORWARD / rotate chattering (docs/theory-check.md, section 9).

    Hysteresis against reversing across a switching line (quantised / delayed
    pose): when the last command was FORWARD or BACKWARD and the table (with the
    layer above) now says "rotate" in the sense *opposite* to the last rotation
    (the signature of an overshoot: a rotation that lands on the far side of the
    line and is then undone), the straight command is kept while some state within
    ``delta = rho (omega_max (dt + latency) + heading_resolution) + position_resolution`` [m]
    of the measured one (``rho = |(x, y)|`` [m]; the four neighbours ``(x +- delta, y)``,
    ``(x, y +- delta)``) still gets that straight command. ``rho omega_max dt`` is how
    far one cycle of rotation moves the state in the reduced plane, so a pose error
    of about one cycle (one period of feedback latency, or an encoder step) cannot
    flip the command back and forth; leaving the straight path is delayed by at
    most that. Without it a pose one period old turned the sliding on the US into a
    CW / straight / CCW limit cycle (capture-default at 100 Hz: 399 switches, 14.4 s
    instead of 6.55 s; docs/notes/loop.md "Integration round"). The rotate -> straight
    direction is never delayed (the forward wedge above keeps acting at once), nor
    a rotation in the same sense as the last one (the evader pushing the state off
    the line on the side it came from: the exact law's re-rotation, undelayed).

    ``latency`` [s] is the age of the pose when it reaches the policy beyond one
    period (bus feedback); it widens the band by ``rho omega_max latency``
    (``omega_max latency <= 0.25`` rad, else ``ParameterError``).
    Steering near the y-axis for wheels with an acceleration limit (opt-in,
    ``steer_band`` [-], ~[rad], default 0 = the thesis's law): where the table says
    rotate and ``|x| < |y| steer_band``, the outer wheel keeps ``+-wmax`` and the inner one
    goes linearly from ``+-wmax`` (on the axis) to ``-+wmax`` (at the band's edge), an arc
    instead of an in-place rotation; ``code`` stays the table's CW/CCW. A wheel limited to
    ``a`` [rad/s^2] needs ``2 wmax / a`` [s] to reverse, and every in-place correction on the
    US reverses one: with ``a = 4`` the exact law never captured in fig6.13 / fig6.15
    (timeout; 3.87 s / 7.79 s with ``steer_band = 0.3``, values 3.71 / 7.46 s). Clean plant
    cost with 0.3: +0.5 % / +1.3 % / +1.0 % (fig6.13 / fig6.15 / capture-default).

    ``position_resolution`` [m] and ``heading_resolution`` [rad] are the pose
    measurement's resolution (e.g. one encoder tick of rim travel ``2 pi r / ticks``
    and ``2 pi r / (ticks 2 b)``); 0 by default, ``omega_max dt`` dominates them
    for encoders of 1000+ ticks per revolution at <= 1 kHz.
    """

    __slots__ = ("_control", "_ttc", "l2", "omega_max", "_last_ns", "_rot", "pos_res", "head_res", "lat_angle",
                 "steer_band", "singular_layer", "_params", "_b", "_y_c", "_table_band", "_latency", "_lk_dt", "_lk")

    def __init__(self, table, params, time_to_capture=None, position_resolution: float = 0.0,
                 heading_resolution: float = 0.0, latency: float = 0.0, steer_band: float = 0.0,
                 singular_layer: bool = True) -> None:
        super().__init__(params.vp_max, params.r)
        # US boundary layer (controller.capture.layer): width us_band_for(params, dt) per step
        self.singular_layer = bool(singular_layer)
        self._params = params
        self._b = params.b
        self._y_c = params.l * params.vp_max / params.ve_max
        self._table_band = math.tan(float(getattr(table, "us_band", 0.0)))
        self._control = table.control  # bound once, not per tick
        self._ttc = time_to_capture
        self.l2 = params.l * params.l
        self.omega_max = params.vp_max / params.b
        for name, v in (("position_resolution", position_resolution), ("heading_resolution", heading_resolution),
                        ("latency", latency)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"{name}={v!r}: must be finite and >= 0")
        self.pos_res = float(position_resolution)
        self.head_res = float(heading_resolution)
        self.lat_angle = self.omega_max * float(latency)
        self._latency = float(latency)  # [s]: slows the US layer's correction (layer.singular_turn)
        if not (isinstance(steer_band, (int, float)) and 0.0 <= steer_band <= 1.0):
            raise ParameterError(f"steer_band={steer_band!r}: must be in [0, 1] (|x| / |y|, ~ rad)")
        self.steer_band = float(steer_band)
        if self.lat_angle > 0.25:
            # a wider band holds a straight path far off the line (measured: capture-default
            # never captured with latency = 0.25 s, i.e. 1 rad); the layer is for a few periods
            raise ParameterError(f"latency={latency!r}: omega_max * latency = {self.lat_angle:.3g} rad, "
                                 "must be <= 0.25 rad (a few loop periods of feedback delay)")

    def reset(self) -> None:
        super().reset()
        self._last_ns = None
        self._rot = CODE_NONE
        self._lk_dt = -1.0  # the period [s] the layer's width ``_lk`` [-] was last worked out for
        self._lk = 0.0

    def step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        last = self._last_ns
        self._last_ns = now_ns
        dx = xe - xp
        dy = ye - yp
        s = sin(th)
        c = cos(th)
        x = dx * s - dy * c  # reduced space, thesis eq. 6.2
        y = dx * c + dy * s
        if x * x + y * y <= self.l2:
            # Inside the capture circle the game is over (and the table undefined).
            self._halt(CODE_CAPTURED, 0.0)
            return
        if self.singular_layer and last is not None and now_ns > last and self._layer(x, y, s, c, vx, vy, now_ns - last):
            return
        control = self._control
        code = control(x, y)
        if (code == CW or code == CCW) and last is not None and now_ns > last:
            dt = (now_ns - last) * 1e-9
            k = self.omega_max * (dt if dt < 0.1 else 0.1)
            ax = -x if x < 0.0 else x
            ay = -y if y < 0.0 else y
            if ax <= ay * k:
                code = FORWARD if y > 0.0 else BACKWARD
            else:
                prev = self.code
                if (prev == FORWARD or prev == BACKWARD) and self._rot >= 0 and code != self._rot:
                    d = sqrt(x * x + y * y) * (k + self.lat_angle + self.head_res) + self.pos_res
                    # the US wedge as an interval (a point test with a large d would hop over it),
                    # then the table's own straight cells (region I) at the four neighbours
                    if ((ax - d <= ay * k and prev == (FORWARD if y > 0.0 else BACKWARD))
                            or _straight(control, x + d, y, k) == prev or _straight(control, x - d, y, k) == prev
                            or _straight(control, x, y + d, k) == prev or _straight(control, x, y - d, k) == prev):
                        code = prev
        if code == CW or code == CCW:
            self._rot = code
        sl, sr = CONTROL_SIGNS[code]
        w = self.wmax
        sb = self.steer_band
        if sb > 0.0 and (code == CW or code == CCW):
            ax = -x if x < 0.0 else x
            ay = -y if y < 0.0 else y
            if ax < ay * sb:  # small bearing error: steer on an arc, never reverse a wheel
                f = 1.0 - 2.0 * ax / (ay * sb)  # inner wheel: +w at the axis ... -w at the band edge
                fwd = 1.0 if y > 0.0 else -1.0
                if (code == CW) == (y > 0.0):
                    sl, sr = fwd, fwd * f
                else:
                    sl, sr = fwd * f, fwd
        self.left = sl * w
        self.right = sr * w
        self.code = code
        # NaN without a value function: never keep the 0.0 of an earlier capture
        self.ttc = self._ttc(x, y) if self._ttc is not None else _NAN


    def _layer(self, x, y, s, c, vx, vy, dt_ns) -> bool:
        """Singular control in the US boundary layer (:mod:`controller.capture.layer`);
        ``False`` (nothing written) outside it."""
        ay = -y if y < 0.0 else y
        if ay <= self._y_c:
            return False
        dt = dt_ns * 1e-9
        dt = dt if dt < 0.1 else 0.1
        if dt != self._lk_dt:  # (a steady loop: once)
            k = tan(us_band_for(self._params, dt))
            if k < self._table_band:  # the table's own FORWARD wedge is wider: take it into the layer
                k = self._table_band
            self._lk = k
            self._lk_dt = dt
        k = self._lk
        if (-x if x < 0.0 else x) > ay * k:
            return False
        w = singular_turn(self.omega_max, x, y, vx * s - vy * c, dt, self._latency)
        b = self._b
        v = self.umax - b * (-w if w < 0.0 else w)
        if y < 0.0:
            v = -v
        self._set_rims(v - b * w, v + b * w)
        self.code = FORWARD if y > 0.0 else BACKWARD
        self.ttc = self._ttc(x, y) if self._ttc is not None else _NAN
        return True


def _straight(control, x: float, y: float, k: float) -> int:
    """The capture command at ``(x, y)`` [m] with the forward wedge ``k`` [rad] applied."""
    code = control(x, y)
    if code == CW or code == CCW:
        ax = -x if x < 0.0 else x
        ay = -y if y < 0.0 else y
        if ax <= ay * k:
            return FORWARD if y > 0.0 else BACKWARD
    return code



def _no_wheel_law(*args) -> tuple[float, float]:
    """The stand-in of a game without ``wheel_speeds``: never called (its step takes the rod's law)."""
    raise AssertionError("tracking step without a wheel law")

class TrackPolicy(_Policy):
    """Chapter 3: constant-distance tracking; needs the evader velocity.

    Parameters
    ----------
    game : :class:`controller.track.TrackingGame`
        With ``L`` [m], ``vp`` [m/s], ``b`` [m] and ``align_gain`` [1/s] (a TrackingGame),
        the step calls :func:`controller.track.tracking_unicycle` with the **measured**
        distance and pulls it back to ``L_ref = game.L`` with ``dist_gain``; any other
        object needs ``wheel_speeds(theta, phi, vx, vy) -> (u1, u2)`` [m/s] (which assumes
        the distance is ``L``). If it has ``M(theta, phi)`` [m/s] too, ``code`` is 1 where
        the pursuer wins (``M <= 0``, Theorem 3.8) and 0 where the evader can escape.
    params : TrackParams
        ``vp_max`` [m/s], ``r`` [m].
    dist_gain : float
        Gain [1/s] on the distance error ``L - L_ref`` (> 0; 0 disables): the sampled loop
        and the estimator's lag drift the rod length by O(dt) per step otherwise
        (measured: 5 % in 10 s at 100 Hz; docs/notes/loop.md "Integration round").
    band : float
        Graceful degradation [-], a share of ``L_ref``: once ``|L - L_ref| > band L_ref`` the
        step holds a band instead (:func:`controller.track.band_hold_unicycle`: turn the
        wheels onto the rod first, then close or open the distance along it) until the error is
        back under half of that. Exactly constant distance has no margin: with wheels that
        cannot follow the law's demands the rod error grows until the law asks for full speed
        with no turn left (3.28) across the rod, and the robot stands still while the evader
        leaves (measured: fig3.8 lost after 1.8 s with 4 rad/s^2). 0 disables.
    """

    __slots__ = ("_wheel_speeds", "_M", "_unicycle", "_L", "_vp", "_b", "_align", "dist_gain", "band",
                 "_hold", "_chase")

    def __init__(self, game, params, dist_gain: float = 2.0, band: float = 0.1) -> None:
        super().__init__(params.vp_max, params.r)
        if not (isinstance(dist_gain, (int, float)) and math.isfinite(dist_gain) and dist_gain >= 0.0):
            raise ParameterError(f"dist_gain={dist_gain!r}: must be finite and >= 0 [1/s]")
        if not (isinstance(band, (int, float)) and math.isfinite(band) and 0.0 <= band <= 1.0):
            raise ParameterError(f"band={band!r}: must be in [0, 1] (a share of L)")
        self.dist_gain = float(dist_gain)
        self.band = float(band)
        self._chase = False
        wheel_speeds = getattr(game, "wheel_speeds", None)
        self._unicycle: Callable[..., tuple[float, float]] | None = None  # a band game without the rod
        self._M = getattr(game, "M", None)
        if all(hasattr(game, a) for a in ("L", "vp", "b", "align_gain")):
            from .track import band_hold_unicycle, tracking_unicycle
            self._unicycle = tracking_unicycle
            self._hold = band_hold_unicycle
            self._L, self._vp, self._b, self._align = game.L, game.vp, game.b, game.align_gain
        if wheel_speeds is None and self._unicycle is None:
            raise ParameterError(f"{type(game).__name__}: neither a wheel_speeds law nor the rod (L, vp, b, "
                                 "align_gain) to track with")
        # the game's own law, or (a game with the rod only) one step never takes: the unicycle branch runs
        self._wheel_speeds: Callable[..., tuple[float, float]] = wheel_speeds or _no_wheel_law

    def step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        dx = xp - xe
        dy = yp - ye
        phi = atan2(dy, dx)  # rod from evader to pursuer, thesis eq. 3.9
        f = self._unicycle
        if f is not None:
            b = self._b
            L = sqrt(dx * dx + dy * dy)
            err = L - self._L
            if err < 0.0:
                err = -err
            band = self.band * self._L
            if self._chase:
                self._chase = err > 0.5 * band
            else:
                self._chase = band > 0.0 and err > band
            if self._chase:
                u3, u4 = self._hold(th, phi, vx, vy, L, self._vp, b, self._align, self._L, band)
            else:
                u3, u4 = f(th, phi, vx, vy, L, self._vp, b, self._align, self._L, self.dist_gain)
            u1 = u3 - u4 * b  # unicycle -> rims (controller.wheels.unicycle_to_rims, inlined)
            u2 = u3 + u4 * b
        else:
            u1, u2 = self._wheel_speeds(th, phi, vx, vy)
        self._set_rims(u1, u2)
        M = self._M
        self.code = (1 if M(th, phi) <= 0.0 else 0) if M is not None else 0


class BandPolicy(_Policy):
    """Chapter 4: bounded-distance tracking through Theorem 4.3's state machine.

    Parameters
    ----------
    strategy : :class:`controller.band.BandStrategy`
        ``step(L, theta, phi, vx, vy, dt) -> (u1, u2)`` [m/s] and ``phase`` (a
        name in ``controller.band.PHASES``); ``code`` is the phase's index there.
    params : BandParams
        ``vp_max`` [m/s], ``r`` [m].
    phases : tuple of str
        Phase names in code order (``controller.band.PHASES``).

    ``dt`` [s] is the time since the previous step (0 on the first step after a
    reset, and when ``now_ns`` repeats: the phase timer then does not advance).
    """

    __slots__ = ("_strategy", "_step", "_phases", "_last_ns")

    def __init__(self, strategy, params, phases) -> None:
        self._strategy = strategy
        self._step = strategy.step
        self._phases = tuple(phases)
        super().__init__(params.vp_max, params.r)

    def reset(self) -> None:
        super().reset()
        self._strategy.reset()
        self._last_ns = None

    def step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        last = self._last_ns
        dt = 0.0 if last is None or now_ns <= last else (now_ns - last) * 1e-9
        self._last_ns = now_ns
        dx = xp - xe
        dy = yp - ye
        L = sqrt(dx * dx + dy * dy)
        u1, u2 = self._step(L, th, atan2(dy, dx), vx, vy, dt)
        self._set_rims(u1, u2)
        self.code = self._phases.index(self._strategy.phase)
