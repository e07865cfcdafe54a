"""Chapter 6 capture law for a real robot: late, noisy observations and wheels with inertia.

The thesis's law (:class:`controller.policies.CapturePolicy`) is bang-bang: rotate in
place towards the nearer end of the y-axis (front or back) until the evader is in
region I or on the US, then drive straight. Every in-place correction reverses one
wheel. With a late, noisy estimate or wheels that cannot jump from ``+wmax`` to
``-wmax`` it switches back and forth on the switching lines and stops closing in.
:class:`RobustCapturePolicy` keeps the game's decisions and makes them continuous:

1. **Prediction across the known delay.** The observation (pose and evader) is
   ``delay`` [s] old. The policy integrates its own commanded wheel history through
   the robot's wheel model (lag ``tau`` [s], acceleration bound ``accel_max``
   [rad/s^2]) over that window to predict the pose *now*, and moves the evader
   estimate by its estimated velocity. ``noise`` [m] (the evader position's sigma)
   sets the gains of the alpha-beta filter on the evader position (Kalata's
   steady-state gains for the tracking index ``a_e dt^2 / noise``).
2. **One continuous law between the two optimal motions.** With ``e`` [rad] the
   bearing of the evader from the chosen end of the y-axis, less the half-width
   ``e_I(rho)`` [rad] of region I at that range (tabulated from the partition at
   configure time: inside region I the optimal motion is straight, ``e = 0``), the
   turn rate is ``omega = omega_max sat(...)`` of the time-optimal braking curve
   ``min(k |e|, sqrt(alpha |e|))`` and the speed ``v = +-(Vp - |omega| b)``: one wheel
   always at full speed, the other swept from ``+wmax`` (straight) to ``-wmax``
   (rotation in place). At ``|omega| = omega_max`` it is the thesis's rotation, at
   ``e = 0`` its straight motion; in between it is an arc, never a reversal.
3. **Gains from the imperfection model, not constants.** ``k = 1 / dt`` (dead-beat:
   the sampled loop's own limit, the exact law in the ideal model), lowered to
   ``1 / (4 tau)`` (critical damping of the lagged heading loop); ``alpha =
   accel_max r / (4 b)`` [rad/s^2] (half of the body's angular acceleration when one
   wheel is at its bound: braking in time); the front/back choice flips only when
   the evader is ``3 noise`` [m] past the x-axis (hysteresis sized from the noise), and not again
   before the wheels could have reversed, ``2 wmax / accel_max`` [s] (before the noise is measured a
   noisy evader on the x axis flipped it every 10-30 ms).

4. **Near the y-axis, the game's end.** On the US beyond ``y_c`` (within the exact law's layer,
   :func:`controller.capture.layer.us_band_for`) and within ``APEX_ZONE`` [rad] of the axis below
   it (region I's apex, a wedge that vanishes at ``(0, y_c)``) the continuous turn above held the
   evader a degree or two off the axis, where at Ve/Vp >= 0.6 the closing speed is gone (it
   stalled at ``y_c``). There the ideal robot plays the exact law
   (:class:`controller.policies.CapturePolicy`, its singular arc and forward wedge) on the
   predicted state; a real robot (any delay, noise, lag or acceleration bound) pursues the
   evader directly, gain ``ZONE_K / dt`` [1/s] (not lowered for the lag); inside the apex an in-place
   rotation of the exact law is left to that pursuit's arc (``APEX_ARC``: an evader running across the
   heading line reversed a wheel there at each correction). Region I's half-width in the radial bin that
   holds the capture circle is the circle's (a 0 there turned the robot away 2 mm before capture). On
   the DS (the x axis) the exact law tosses the table's coin each tick: while the observation has not
   left it (an age not yet measured), its first toss holds.

5. **A progress monitor for what nobody declared.** Every law above leans on the declared robot;
   an undeclared delay, noise, lag or acceleration bound can hold it on a switching line where it
   stops closing in. Under optimal play the predicted time to capture (the table's value at the
   predicted state) falls by one second per second; when over ``MON_WINDOW`` it falls by less
   than ``MON_PROGRESS`` of that, a reversing pure pursuit (:meth:`RobustCapturePolicy._pursue`,
   which needs no model and always closes in) takes the robot for ``FALLBACK_HOLD`` [s], doubled
   each time the law stalls again soon after getting it back (hysteresis: no chatter between the
   two), and then hands it back. ``fallbacks`` counts the hand-overs, ``fallback`` says who drives.

6. **Measured, not asked: the evader noise and the observation's age.** The evader filter's mean
   squared residual gives the position noise (``noise_seen`` [m]), which then sizes the filter, the
   hysteresis and the margins whatever was declared. The observed heading's increments, compared
   with the wheel model's increments some grid steps earlier, give the observation's age relative to
   that model (``delay_seen`` [s]; it includes any lag the model lacks): it replaces an undeclared
   delay, and a declared one that is off by more than half. Where the observation is stamped on
   arrival this is the only way to know it. A wheel acceleration bound the observed heading visibly
   beats (``accel_seen`` [rad/s^2]) is raised towards what was seen (a declared one; the undeclared
   default stays). The largest turn-rate change per step of the observed heading and of the wheel
   model, over 0.2 s windows, say more: a declared bound the robot visibly fails to reach is lowered
   to what it showed, a declared lag it visibly beats is shortened in their ratio, and the age
   measured against the old model starts again. Before any age is measured, the first turn from rest
   judges: a heading that shows under a quarter of the model's first turn is no ideal robot's, and
   its age is taken as ``START_AGE`` [s] until one is measured (so is one that shows no turn at all once
   the model turned ``START_DEAD`` [rad]: a dead time); a start straight on is judged by its first move
   likewise (``START_MOVE`` [m] of the model's travel). The first response window ends once the robot
   visibly turned for ``RESP_FIRST`` [s] (a bound declared 4x too loose is lowered within 0.1 s, not
   after 0.2 s), and a bound the robot visibly beat is never lowered. While the heading follows each command at
   once (ideal wheels, no age: :data:`PROMPT_TOL`), an undeclared bound the robot visibly beats brakes as the
   robot showed (and no age is believed), until one increment is not the commanded one or the robot shows it
   is not the ideal one. Missing keys get :data:`UNDECLARED`'s values, and an
   undeclared robot is played as ideal (the exact law near the axis, once a few samples measured the
   noise) until a stall, a measured noise or a burst of wheel reversals says otherwise.

``code`` is the nearest bang-bang command (forward / backward while the turn is
below half the maximum rate, else cw / ccw), so summaries and telemetry keep their
names; ``ttc`` [s] the table's value at the predicted state.
"""
from __future__ import annotations

import math
from array import array
from functools import lru_cache
from math import atan2, cos, exp, sin, sqrt

from ..errors import ParameterError
from ..policies import CODE_CAPTURED, CapturePolicy, _Policy
from ..wheels import BACKWARD, CCW, CW, FORWARD, STOP
from .layer import us_band_for

__all__ = ["RobustCapturePolicy", "RobotImperfections", "region1_halfwidths", "kalata_gains", "build_capture_policy",
           "default_capture_policy", "ROBUST_VERIFIED_RATIO"]

_NAN = math.nan
_HALF_PI = 0.5 * math.pi
#: rough bound on the evader's acceleration [m/s^2] used for the filter's tracking index
_EVADER_ACCEL = 2.0
#: boundary-layer width in units of the prediction's uncertainty [-] (measured, see docs/benchmarks.md)
LAYER = 2.0
#: evader speeds [x Ve] for which region I is tabulated; the seen speed picks the next above
SPEED_LEVELS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)
#: radial bins of the region-I half-width tables [-]
HW_BINS = 256
#: time constants of the evader's seen speed [s], rising and falling (a faster evader
#: than assumed must be believed at once: next to the circle a capture takes under a second)
SPEED_RISE = 0.05
SPEED_TC = 0.3
#: the braking curve's angular acceleration is ``accel_max r / (BRAKE b)`` [rad/s^2] (both wheels
#: counter-accelerating: BRAKE = 1; measured better than 2 or 4, docs/benchmarks.md)
BRAKE = 1.0
#: the sampled loop's gain limit ``SAMPLED_K / dt`` [1/s]: 1 is dead-beat; 0.3 keeps the heading
#: loop damped with up to three periods of delay nobody told the policy about (measured: 1 lost
#: every run with a pose one period old; 0.5 cost +5 % with odometry; 0.2 cost +2.6 % ideal)
SAMPLED_K = 0.3
LAG_K = 2.0
#: straight-on wedge below y_c [periods of full-rate rotation]
APEX_PERIODS = 1.0
#: ... and up to this fraction above y_c [-] (also where the axis zone switches from the US layer to
#: the apex wedge): the evader flipping sides at the US's end (the dispersal line) held a singular
#: arc tried here 1-2 mm above y_c for ever (B, Ve/Vp = 0.9)
APEX_MARGIN = 0.01
#: above this Ve/Vp [-] the ideal robot plays the exact law everywhere (see ``_exact_everywhere``)
EXACT_EVERYWHERE_RATIO = 0.5
#: half-width of the axis zone below y_c [rad] (region I's apex; module doc, 4)
APEX_ZONE = 0.2
#: ... where the exact law's in-place rotation there (one period each time an evader running across the
#: heading line leaves the forward wedge: a wheel reversed and back) is left to the continuous law aimed at
#: the evader, on an arc (measured, B told nothing, juke evader: 2.48 -> 1.16 reversals/s ideal, 2.13 ->
#: 1.17 with 50 ms, mean 0.701 -> 0.699 / 0.782 -> 0.756 x the value); not where the exact law plays
#: everywhere (the ideal robot above Ve/Vp 0.5: +0.1 % of the value there, B0.7)
APEX_ARC = True
#: gain of the pursuit near the axis for a real robot ``ZONE_K / dt`` [1/s], not the lag's limit; the
#: braking curve stays (without it: +6 % at b = 0.25, Ve/Vp = 0.8, 4 rad/s^2; -11 % at 0.9) (measured, 6 starts: 0.3 / 0.4 / 0.5 / 1.0 -> b = 0.25 at Ve/Vp = 0.9 with a
#: 50 ms lag 1.35 / 1.24 / 1.21 / lost, at 0.8 1.14 / 1.15 / 1.17 / 2 of 6; pure pursuit 1.24 / 1.15)
ZONE_K = 0.4
#: in the axis zone, where the US barely closes at y_c (below FF_CLOSING Vp [-] for the declared Ve), FF_SHARE [-] of
#: the turn rate that holds the evader's bearing is fed forward (``_bearing_ff``) and the evader is held FF_BIAS [rad]
#: off the axis on the side it keeps (``_biased``). Without it the law's steady offset (the turn rate it needs over its
#: gain) held the evader 1.7 deg off the axis at 1.1 l, outside region I's apex, for ever (B at Ve/Vp = 0.9, told
#: 50 ms + 4 rad/s^2: 0 of 11 captured); with the whole rate and no bias the evader crossed the axis at each correction
#: and its heading on the US flipped with it (none captured). Measured at B0.9, 11 starts, told / told nothing:
#: 50 ms + 4 rad/s^2 0 / 9 -> 11 / 11 (1.38 / 1.44 x the value); 50 ms lag 1.24 / 1.34 -> 1.22 / 1.31; share 0.8-0.9 with
#: a bias of 0.009-0.012 all capture both rows; a share of 1 or a bias of 0.006-0.007 lose the lag row. At B0.8 and A0.7
#: (closing 0.14-0.15 Vp) a share of 0.4 without bias cost 1-3 %: off there
FF_SHARE = 0.85
FF_CLOSING = 0.1
FF_BIAS = 0.01
#: ... where the US's closing speed at y_c, ``Vp - Ve sqrt(1 + b^2 / y_c^2)``, is below this share of Vp [-]
ZONE_CLOSING = 0.2
#: longest sub-step of the wheel model [s]
MODEL_SUBSTEP = 0.002
#: what the law assumes for a key the robot file leaves out: an acceleration bound [rad/s^2] that keeps
#: braking in time on a 4 rad/s^2 drive (it costs +0.3 % (A) and +3 % (B) in the ideal model, measured,
#: docs/benchmarks.md); no delay, lag or noise (measured instead; the progress monitor carries the rest)
UNDECLARED = {"delay": 0.0, "accel_max": 6.0, "tau": 0.0, "noise": 0.0}
#: the evader position noise is measured from the filter's residuals [m] (time constant NOISE_TC [s],
#: applied every NOISE_EVERY [s] once NOISE_MIN_N samples are in): the declaration is only its start
NOISE_TC = 1.0
NOISE_EVERY = 0.1
NOISE_MIN_N = 6
NOISE_JUMP = 0.1
#: an undeclared robot is played as ideal (the exact law near the axis) until it shows it is not: a
#: stall, a measured noise above NOISE_IDEAL [m], or more than REV_LATCH wheel reversals within about
#: REV_TC [s] (a leaky count; the ideal robot makes 0.2 per second, an unknown 30 ms delay 3; 5 let the
#: exact law chatter 0.5 s on an undeclared 50 ms: B, lookahead evader, 2.05 reversals/s against 1.34)
NOISE_IDEAL = 0.003
REV_LATCH = 2.5
REV_TC = 1.0
#: progress monitor (module doc, 5): over each window of MON_WINDOW [s] the predicted time to capture
#: must fall by MON_PROGRESS of the window [-] (optimal play: by all of it), else the pursuit takes over
MON_WINDOW = 1.0
MON_PROGRESS = 0.5
#: the observation's age is measured (module doc, 6): the observed heading's increments against the
#: model's, on a grid of about DELAY_ID_GRID [s], for ages up to DELAY_ID_MAX [s], each squared
#: mismatch averaged over DELAY_ID_TC [s]; the best age is believed once it beats the mean mismatch by
#: DELAY_ID_CONTRAST [-] while the robot turns (mean square increment above DELAY_ID_POWER [rad^2])
DELAY_ID_GRID = 0.01
DELAY_ID_MAX = 0.15
DELAY_ID_TC = 0.5
DELAY_ID_CONTRAST = 0.5
DELAY_ID_POWER = 1e-7
#: ... and once DELAY_ID_MIN_S [s] of samples follow the history's DELAY_ID_MAX (measured, b = 0.25 with an
#: undeclared 50 ms and 4 rad/s^2 at Ve/Vp 0.6/0.7/0.8: 0.3 s believed the age at 0.49 s, 1.62 / 1.62 / 1.61 x
#: the value; 0.05 s at 0.2-0.3 s, 1.45 / 1.46 / 1.47; the first 0.3 s at a zero age overshot the axis. 0 was
#: 1.40 but lowered a declared 4x-too-loose bound twice, below what the robot showed)
DELAY_ID_MIN_S = 0.05
DELAY_ID_EVERY = 3
#: the first turn from rest (module doc, 6): once the wheel model turned START_TURN [rad], an observed turn
#: below START_SHARE [-] of it says the robot is not the ideal one (an unseen age or a slower drive: 50 ms
#: shows none of the model's first 0.05 rad; one period of pose latency shows about half). Measured, b = 0.25,
#: undeclared 50 ms + 4 rad/s^2 at Ve/Vp 0.6/0.7/0.8: 1.45 / 1.46 / 1.47 -> 1.34 / 1.38 / 1.40 x the value
#: (the exact law's full-rate rotation ran 0.2 s on the late heading and overshot the axis); ideal rows unchanged
START_TURN = 0.05
START_SHARE = 0.25
#: ... and until an age is measured, an undeclared one is START_AGE [s] from then on, not 0 (a heading that
#: showed under a quarter of the turn is at least half the turn's 0.07 s late; 0.08 s is what 50 ms reads
#: against the default 6 rad/s^2 model on a 4 rad/s^2 drive, 0.07-0.10 s). Measured on the row above:
#: 0 / 0.03 / 0.05 / 0.08 s -> 1.34 / 1.30 / 1.30 / 1.30 at 0.6, 1.38 / 1.35 / 1.34 / 1.32 at 0.7,
#: 1.40 / 1.37 / 1.35 / 1.33 at 0.8; at 0.9 8 / 8 / 8 / 9 of 11 captured
START_AGE = 0.08
#: ... and already once the model turned START_DEAD [rad] (3 periods of a start on the default bound at b = 0.25 m, 6 at 1 m),
#: a heading that shows under START_DEAD_SHARE [-] of it is as late: a dead time no ideal robot has. (Ideal wheels
#: beat the default model, so the share test passed 50 ms nobody declared and the exact law overshot the axis
#: three times before the reversals showed it: measured, B told nothing, minimax evader, 50 ms: 0.925 -> 0.886 x
#: the value. Measured, best-response, 11 starts: it says so on 7 of 11 B runs with 50 ms, 4 of 11 B runs on a
#: 4 rad/s^2 drive (no ideal robot either: 0.977 -> 0.974 x the tuned pure pursuit, capture-optimal), 1 of 11 A
#: runs with 30 ms; on none with the ideal robot, 20 ms, a 50 ms lag or 5 cm of noise)
START_DEAD = 0.01
START_DEAD_SHARE = 0.1
#: ... and the first move from rest likewise, once the wheel model travelled START_MOVE [m] (a start straight on turns
#: too little to judge by the turn: :meth:`RobustCapturePolicy._start_move`)
START_MOVE = 0.01
#: the wheel response compared with the model's (module doc, 6): over RESP_WINDOW [s] the largest turn-rate
#: change per grid step the observed heading shows against the model's; where the model's reached RESP_MIN
#: of its bound and the robot's stays below RESP_SLOW of the model's, a declared acceleration bound is
#: lowered to what was seen (at most 4x); where the robot's beats the model's by RESP_FAST and the model
#: is lag-limited, a declared lag is shortened in the ratio of the two (at most 4x)
RESP_WINDOW = 0.2
RESP_MIN = 0.5
RESP_SLOW = 0.75
RESP_FAST = 1.5
#: ... and the first window ends once the robot visibly turned for RESP_FIRST [s] (:meth:`RobustCapturePolicy._first_window`)
RESP_FIRST = 0.05
#: the first turn-rate sample after rest spans 1.5 steps of a ramp: its change counts 2/3 of its rate (1 - FIRST_REST)
FIRST_REST = 1.0 / 3.0
#: ... and an undeclared robot is not the ideal one when the model's change reached RESP_IDEAL of the default's
RESP_IDEAL = 0.9
#: an undeclared bound the robot beats by half brakes as seen (module doc, 6) only while every observed heading
#: increment was the commanded one within PROMPT_TOL [-] of the full turn rate over the step (ideal wheels, no
#: age: measured, told nothing, B on ideal wheels 1.031 (max 1.116) -> 1.003 (max 1.029) of the value, A 1.002 ->
#: 0.999; raised on any robot that beat it, an unseen 50 ms went from 0.975 to 0.999 of the tuned pure pursuit, B)
PROMPT_TOL = 0.05
#: ... up to PROMPT_MAX [-] times the assumed bound's braking (measured, B told nothing, ideal robot: uncapped
#: (about 17x) / 4x / 3x / 2x -> 1.003 / 1.003 / 1.004 / 1.008 of the value, juke evader 1.83 / 1.58 / 1.47 /
#: 1.49 reversals/s, 1.16 with the default's braking)
PROMPT_MAX = 4.0
#: the monitor runs up to this Ve/Vp [-] (beyond it a pure pursuit loses where the law wins)
MON_MAX_RATIO = 0.8
#: ... over MON_NEAR_WINDOWS windows [-] within MON_NEAR l [-] of the robot
MON_NEAR = 1.15
MON_NEAR_WINDOWS = 3.0
#: the pursuit holds at least FALLBACK_HOLD [s], doubled at each hand-over that follows a return
#: within FALLBACK_FORGET [s] (up to FALLBACK_HOLD_MAX [s]): the hysteresis between the two laws
FALLBACK_HOLD = 1.0
FALLBACK_HOLD_MAX = 8.0
FALLBACK_FORGET = 4.0
#: heading gain of the reversing pursuit [1/s] (told nothing, it is the law that always closes in)
PP_GAIN = 5.0
#: on the US an evader seen faster than the assumed Ve is aimed at the middle of the US layer, not at its edge: one
#: that plays another game drifts off the axis there, and the law's steady turn after it cost speed
FASTER_ON_US = True
#: ... at this share of the layer's half-width (0: on the axis cost the best-response evader +0.2 %, inside
#: the layer it runs straight; measured A at +20 %: 0 -> 0.992, 0.5 -> 0.997 x the tuned pure pursuit)
FASTER_US_SHARE = 0.5
#: the pursuit changes ends (front / back) only past a right angle by this much [rad]: no chatter at 90 deg
PP_END_HYST = 0.35


class RobotImperfections:
    """What the robot description says about the robot's deviations from the thesis's model.

    Parameters
    ----------
    delay : float
        Age of the observation (pose and evader) when it reaches the policy [s], 0..0.5.
    accel_max : float
        Wheel angular-acceleration bound [rad/s^2]; 0 = unlimited.
    tau : float
        First-order motor lag time constant [s]; 0 = none.
    noise : float
        Standard deviation of the evader position measurement [m]; 0 = exact.
    undeclared : iterable of str
        The names above that nobody declared (their values are then :data:`UNDECLARED`'s defaults):
        the policy treats the robot as ideal only until it measures otherwise (module doc, 5).
    """

    __slots__ = ("delay", "accel_max", "tau", "noise", "undeclared")

    def __init__(self, delay: float = 0.0, accel_max: float = 0.0, tau: float = 0.0, noise: float = 0.0,
                 undeclared=()) -> None:
        for name, v, hi in (("delay", delay, 0.5), ("accel_max", accel_max, math.inf), ("tau", tau, 1.0),
                            ("noise", noise, 1.0)):
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= hi):
                raise ParameterError(f"{name}={v!r}: must be finite, >= 0 and <= {hi:g}")
        self.delay = float(delay)
        self.accel_max = float(accel_max)
        self.tau = float(tau)
        self.noise = float(noise)
        self.undeclared = frozenset(undeclared)
        if not self.undeclared <= set(UNDECLARED):
            raise ParameterError(f"undeclared={sorted(self.undeclared)!r}: names among {sorted(UNDECLARED)}")

    def __repr__(self) -> str:
        return (f"RobotImperfections(delay={self.delay!r}, accel_max={self.accel_max!r}, tau={self.tau!r}, "
                f"noise={self.noise!r})")


def kalata_gains(noise: float, dt: float, accel: float = _EVADER_ACCEL) -> tuple[float, float]:
    """Steady-state alpha-beta gains [-] (Kalata 1984) for position noise ``noise`` [m], period
    ``dt`` [s] and a target acceleration ``accel`` [m/s^2]; ``(1, 1)`` (two-point differencing,
    no lag) when ``noise`` is 0."""
    if noise <= 0.0:
        return 1.0, 1.0
    lam = accel * dt * dt / noise  # tracking index
    r = sqrt(lam * lam + 8.0 * lam)
    alpha = -(lam * lam + 8.0 * lam - (lam + 4.0) * r) / 8.0
    beta = (lam * lam + 4.0 * lam - lam * r) / 4.0
    return min(1.0, max(alpha, 1e-3)), min(1.0, max(beta, 1e-6))


def region1_halfwidths(params, rho_max: float, us_band: float = 0.0, n: int = 256,
                       n_angle: int = 720) -> tuple[float, ...]:
    """Half-width [rad] of the straight set around the +y axis at ``n`` radii up to ``rho_max`` [m].

    Entry ``i`` is the largest bearing ``phi`` [rad] (from +y towards +x) such that every sampled
    bearing ``p <= phi`` at ``rho = (i + 0.5) rho_max / n`` lies in region I of ``params``
    (:func:`controller.capture.rotation.region1_mask`, the test the policy table's cells use),
    and at least ``us_band`` [rad] (the US wedge): region I as an interval of bearings per
    range. The other quadrants follow by symmetry. Configure time (numpy).
    """
    import numpy as np

    from .rotation import region1_mask
    # radii below the circle are evaluated on it: the bin that holds the circle (its centre may lie
    # inside) must say "straight" there, not "rotate" (measured: with 0 there the law turned away
    # 2 mm before the circle and never captured at Ve/Vp >= 0.6); inside it (an estimate that may
    # be wrong by the noise) straight on is right too
    rho = np.maximum((np.arange(n) + 0.5) * (rho_max / n), params.l)
    phi = np.arange(1, n_angle + 1) * (0.5 * math.pi / n_angle)
    R, P = np.meshgrid(rho, phi, indexing="ij")
    inside, _ = region1_mask(params, R * np.sin(P), R * np.cos(P))
    k = np.where(inside.all(axis=1), n_angle, np.argmin(inside, axis=1))  # first bearing outside
    w = np.where(k > 0, phi[np.maximum(k - 1, 0)], 0.0)
    return tuple(float(v) for v in np.maximum(w, us_band))


def _wheel(w: float, cmd: float, n: int, h: float, decay: float, lag_int: float, amax: float):
    """One wheel over ``n`` sub-steps of ``h`` [s] towards ``cmd`` [rad/s] from ``w`` [rad/s]: the
    lag's exponential (``decay``, ``lag_int = tau (1 - decay)`` [s]) then the rate clip ``amax``
    [rad/s per sub-step], as the plant's drives apply them. Returns (speed [rad/s], angle [rad]).

    Closed forms where the sub-steps have one (the step's cost, docs/benchmarks.md): a wheel at its
    command stays there; an exponential whose first sub-step is within the clip stays within it (its
    steps shrink), so ``n`` sub-steps are one of ``decay ** n``; without a lag the clip is a ramp."""
    d0 = cmd - w
    if -1e-12 < d0 < 1e-12:
        return cmd * 1.0, cmd * h * n
    if -amax <= d0 * (1.0 - decay) <= amax:
        dn = decay ** n
        return cmd + (w - cmd) * dn, cmd * h * n + (w - cmd) * lag_int * (1.0 - dn) / (1.0 - decay)
    if decay == 0.0:
        # the ramp: m clipped sub-steps of +-amax (a trapezoid), then the command for the rest
        s = amax if d0 > 0.0 else -amax
        q = (d0 if d0 > 0.0 else -d0) / amax
        m = int(q)
        if m == q:
            m -= 1  # the last sub-step lands on the command exactly: the loop does not clip it
        if m >= n:
            return w + s * n, h * n * (w + 0.5 * s * n)
        return cmd * 1.0, h * m * (w + 0.5 * s * m) + cmd * h * (n - m)
    ang = 0.0
    for _ in range(n):
        nw = cmd + (w - cmd) * decay
        d = nw - w
        if d > amax or d < -amax:
            nw = w + (amax if d > 0.0 else -amax)
            ang += 0.5 * (w + nw) * h  # linear ramp: the trapezoid is exact
        else:
            ang += cmd * h + (w - cmd) * lag_int  # exact angle of the exponential approach
        w = nw
    return w, ang


@lru_cache(maxsize=16)
def _halfwidth_levels(params, rho_max: float, band: float, apex: float = 0.0) -> tuple[float, ...]:
    """:func:`region1_halfwidths` for each evader speed of ``SPEED_LEVELS`` below ``0.98 vp_max``,
    concatenated (``HW_BINS + 1`` each: the last is 0, beyond the table); cached: a configure-time product shared by every policy."""
    from ..params import CaptureParams
    hw: list[float] = []
    for m in SPEED_LEVELS:
        ve = params.ve_max * m
        if ve >= 0.98 * params.vp_max:
            break
        p = params if m == 1.0 else CaptureParams(params.vp_max, ve, params.b, params.l, params.r)
        w = region1_halfwidths(p, rho_max, band, HW_BINS)
        y_c = p.l * p.vp_max / p.ve_max * (1.0 + APEX_MARGIN)
        # below y_c (region I's apex: a wedge that vanishes at (0, y_c)) straight on within ``apex``
        hw.extend(max(v, apex) if (i + 0.5) * rho_max / HW_BINS < y_c else v for i, v in enumerate(w))
        hw.append(0.0)  # beyond the table
    return tuple(hw)


class RobustCapturePolicy(_Policy):
    """Capture law with latency compensation and a continuous turn (see the module doc).

    Parameters
    ----------
    table : CapturePolicyTable
        ``control(x, y) -> int``; its partition gives region I's half-widths.
    params : CaptureParams
        ``vp_max`` [m/s], ``b`` [m], ``r`` [m], ``l`` [m].
    time_to_capture : callable ``(x, y) -> float`` [s], optional
    imperfections : RobotImperfections, optional
        The robot's delay [s], acceleration bound [rad/s^2], lag [s] and evader noise [m];
        default: the thesis's ideal robot.
    period : float
        Nominal loop period [s] (sizes the evader filter's gains; the law itself uses the
        measured time between steps).

    ``pose_t_ns``, ``ev_t_ns`` [ns]: the observations' stamps, written by the loop before each step
    (-1: unknown, every step a new observation). A stamp seen before is no new observation: the
    evader is fused once, at its stamp, and a repeated pose is predicted over its age.
    """

    __slots__ = ("_ttc", "_control", "l2", "b", "omega_max", "imp", "_fa", "_fb", "_fx", "_fy", "_fvx", "_fvy", "_fn", "_ft", "_fss", "_gate", "_hw", "_inv_hw", "_nhw",
                 "_wl", "_wr", "_ring", "_cap", "_head", "_count", "_last_ns", "_side", "_hyst",
                 "_alpha_rot", "_k_tau", "_eps", "_nlev", "_lev", "_ve", "_ve_seen", "_band", "_px", "_py", "_pth", "x", "y",
                 "_y_c", "_us_k", "_exact", "_apex_k", "in_apex", "_handover", "handovers", "_zone_on", "_exact_everywhere",
                 "monitor", "fallback", "fallbacks", "_mon_ns", "_mon_ttc", "_fb_until", "_fb_hold", "_fb_left_ns",
                 "_pp_side", "_period", "_l", "_ve_delay", "_r2", "_r2_n", "_noise", "_noise_ns", "_rev", "_lsign",
                 "_rsign", "_ideal_ok", "noise_seen", "_mon_near2", "_ox", "_oy", "_delay", "delay_seen",
                 "_id_m", "_id_k", "_st_m", "_st_o", "_st_on", "_st_mv", "_id_cnt", "_id_oacc", "_id_macc", "_id_mod", "_id_head", "_id_err", "_id_pow",
                 "_id_n", "_th_prev", "_id_min_n", "_alpha_real", "_amax", "_rate_prev",
                 "accel_seen", "_r_over_b", "_accel_told", "pose_t_ns", "ev_t_ns", "_pose_seen",
                 "_pose_at", "_ev_seen", "_id_span", "_id_t", "_id_be", "_id_best", "_id_tot", "_side_t", "_flip_hold", "_mrate_prev", "_pk", "_tau", "_id_o", "_id_h", "_id_w", "_ff_on", "_ff_sx", "_pr")

    def __init__(self, table, params, time_to_capture=None, imperfections: RobotImperfections | None = None,
                 period: float = 0.01, monitor: bool = True) -> None:
        self._ttc = time_to_capture
        # above MON_MAX_RATIO the pursuit is no rescue (measured: B at Ve/Vp = 0.9 with 50 ms of delay,
        # the law alone 1.53 x the value, handing over 4 times a timeout)
        self.monitor = bool(monitor) and params.ve_max <= MON_MAX_RATIO * params.vp_max + 1e-12
        self._control = table.control  # bound once: the DS coin of the first decision
        self.b = params.b
        self.omega_max = params.vp_max / params.b
        imp = imperfections if imperfections is not None else RobotImperfections()
        if not isinstance(imp, RobotImperfections):
            raise ParameterError(f"imperfections={imp!r}: must be a RobotImperfections")
        self.imp = imp
        self._period = float(period)
        self._l = params.l
        self._mon_near2 = (MON_NEAR * params.l) ** 2
        self._delay = imp.delay
        self._ve = params.ve_max
        self._ve_delay = params.ve_max * imp.delay
        m = max(1, int(round(DELAY_ID_GRID / self._period)))
        self._id_m = m
        self._id_k = max(1, int(DELAY_ID_MAX / (m * self._period)))
        self._id_min_n = self._id_k + int(DELAY_ID_MIN_S / (m * self._period))
        # (DELAY_ID_EVERY more than the ages: a cycle's comparison ends on its first sample, see _compare)
        self._id_mod = array("d", bytes(8 * (self._id_k + 1 + DELAY_ID_EVERY)))
        self._id_err = array("d", bytes(8 * (self._id_k + 1)))
        rho_max = float(getattr(table, "half_width", 0.0)) or 3.0 * (params.l + params.b)
        band = float(getattr(table, "us_band", 0.0))
        # region I for the assumed evader and for faster ones (the straight set shrinks with Ve):
        # the policy uses the one for the speed it sees, so a faster evader than assumed cannot
        # sit at the edge of a region I that is not one (measured: it circles at 1.23 l for ever)
        hw = _halfwidth_levels(params, rho_max, band, APEX_PERIODS * params.vp_max * float(period) / params.b)
        self._hw = array("d", hw)
        self._nlev = len(hw) // (HW_BINS + 1)
        self._nhw = HW_BINS
        self._inv_hw = HW_BINS / rho_max
        self._ve = params.ve_max
        self._band = band * 1.0001
        # history of (dt [s], ds [m], dth [rad]) per period, newest at _head, enough for the delay at 1 kHz
        self._cap = max(8, int(math.ceil(max(imp.delay, DELAY_ID_MAX) / 0.001)) + 4)
        self._ring = array("d", bytes(8 * 3 * self._cap))
        self._amax = imp.accel_max
        self._flip_hold = 2.0 * params.vp_max / params.r / imp.accel_max if imp.accel_max > 0.0 else 0.0
        self._accel_told = "accel_max" not in imp.undeclared
        self._r_over_b = params.r / params.b
        self._alpha_rot = imp.accel_max * params.r / (BRAKE * params.b) if imp.accel_max > 0.0 else math.inf
        # (applying an undeclared bound only once the robot shows it is not ideal cost +40 % on
        # b = 0.25 with 4 rad/s^2: 1.84 against 1.33 x the value; it saved 3 % in the ideal model)
        self._alpha_real = self._alpha_rot
        # (never below the pursuit's gain, which closes in on every row told nothing: a lag declared 4x too
        # long lowered it to 2.5 1/s, measured 1.95 x the tuned pure pursuit at b = 0.25)
        self._tau = imp.tau
        self._k_tau = max(1.0 / (LAG_K * imp.tau), PP_GAIN) if imp.tau > 0.0 else math.inf
        self._set_noise(imp.noise)
        # the axis zone (module doc, 4): y_c per speed level, the exact law's US layer beyond it
        self._y_c = array("d", (params.l * params.vp_max * (1.0 + APEX_MARGIN) / (params.ve_max * SPEED_LEVELS[i]) for i in range(self._nlev)))
        self._us_k = math.tan(max(us_band_for(params, float(period)), band))
        self._exact = CapturePolicy(table, params, None)
        self._apex_k = math.tan(APEX_ZONE)
        # a real robot's axis zone only where the US closes slowly at y_c (below ZONE_CLOSING Vp):
        # elsewhere the continuous law is faster (measured: b = 0.25 with a 50 ms lag at Ve/Vp = 0.6,
        # 1.10 without the zone against 1.22 with it)
        self._zone_on = array("b", (1 if params.vp_max - params.ve_max * m * math.sqrt(1.0 + (params.b / y) ** 2)
                                   < ZONE_CLOSING * params.vp_max else 0
                                   for m, y in zip(SPEED_LEVELS, self._y_c)))
        # (for the declared evader speed: a noisy seen speed at Ve/Vp = 0.5 reached the levels where it is on)
        self._ff_on = (params.vp_max - params.ve_max * math.sqrt(1.0 + (params.b / self._y_c[0]) ** 2)
                       < FF_CLOSING * params.vp_max)
        # the exact law is exact for the ideal robot only (measured: with a 50 ms lag its in-place
        # rotations went back and forth at y_c for ever, A at Ve/Vp = 0.7; with 2 cm noise +13 %
        # over the pursuit below, with 50 ms delay 3 of 6 captured at Ve/Vp = 0.9 against 6 of 6)
        # (an undeclared key counts as ideal here until the robot shows otherwise: ``_ideal_ok``)
        self._handover = all(getattr(imp, k) == 0.0 or k in imp.undeclared for k in UNDECLARED)
        # ... and everywhere, not only on the axis, where the continuous law's sampled play costs more than
        # 1 % in the ideal model (measured through the loop, `check self-play`: +1.3 % at 50 Hz with Ve/Vp 0.5,
        # b/l 0.25; +38 % at Ve/Vp 0.7, b/l 1; +26 % at 0.9, b/l 0.5 on the US; at <= 0.5 and 100 Hz it is within
        # 1 % and keeps its margin against a pose latency nobody declared)
        self._exact_everywhere = self._handover and (params.ve_max > EXACT_EVERYWHERE_RATIO * params.vp_max + 1e-12
                                                     or float(period) >= 0.02 - 1e-12)
        super().__init__(params.vp_max, params.r)  # last: it calls reset()

    def _set_noise(self, noise: float) -> None:
        """Everything sized from the evader position noise ``noise`` [m]: the filter's gains and gate,
        the front / back hysteresis, the US boundary layer and the capture margin (configure time,
        and when the measured noise moves; floats only)."""
        self._noise = noise
        alpha, beta = kalata_gains(noise, self._period)
        self._fa = alpha
        self._fb = beta if alpha < 1.0 else 1.0
        self._gate = 6.0 * noise  # [m]: a residual beyond it (and two periods of motion) restarts the track
        self._hyst = 3.0 * noise
        # what the prediction cannot know [m]: the evader's turn inside the delay, the noise
        unc = self._ve_delay + 3.0 * noise
        self._eps = LAYER * unc
        # stop only when the estimate is inside the circle by more than it can be wrong: a stop
        # on a wrong "captured" lets an evader at the edge wait there for ever
        lc = self._l - unc
        self.l2 = lc * lc if lc > 0.0 else 0.0

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "_fa") and self._noise != self.imp.noise:
            self._set_noise(self.imp.noise)
        self._r2 = 0.0
        self._ox = self._oy = _NAN
        self._reset_identification()
        # the observations' stamps [ns] (set by the loop before each step; -1: unknown, every step is new)
        self.pose_t_ns = -1
        self.ev_t_ns = -1
        self._pose_seen = self._ev_seen = -2   # the stamp of the last pose / evader taken as new
        self._pose_at = 0                      # now [ns] of the step that first saw the pose
        self.delay_seen = _NAN
        self._reset_response()
        if hasattr(self, "_amax") and self._amax != self.imp.accel_max:
            self._use_accel(self.imp.accel_max)
        self._reset_prompt()
        self._r2_n = 0
        self._noise_ns = -(1 << 62)  # the first measurement as soon as NOISE_MIN_N samples are in
        self.noise_seen = _NAN
        self._rev = 0.0
        self._lsign = 0.0
        self._rsign = 0.0
        self._ideal_ok = True
        self._fn = 0
        self._fss = False
        self._fx = self._fy = self._fvx = self._fvy = _NAN
        self._ft = 0
        self._wl = 0.0
        self._wr = 0.0
        self._head = 0
        self._count = 0
        self._last_ns = None
        self._side = 0.0
        self._side_t = 0.0  # [s] left of the hold after a front / back flip
        self._lev = 0
        self._ve_seen = 0.0
        self.x = _NAN
        self.y = _NAN
        self._px = self._py = self._pth = _NAN
        self.in_apex = False
        self.handovers = 0
        self.fallback = False
        self.fallbacks = 0
        self._mon_ns = -1
        self._mon_ttc = _NAN
        self._fb_until = 0
        self._fb_hold = FALLBACK_HOLD
        self._fb_left_ns = -(1 << 62)
        self._pp_side = 1.0
        self._ff_sx = 0.0
        if hasattr(self, "_exact"):
            self._exact.reset()

    def _reset_identification(self) -> None:
        """The age measurement's state back to nothing seen (:meth:`reset`; the delay back to the declared)."""
        if hasattr(self, "_id_err"):
            for k in range(self._id_k + 1):
                self._id_err[k] = 0.0
            for k in range(len(self._id_mod)):
                self._id_mod[k] = 0.0
            if self._delay != self.imp.delay:
                self._use_delay(self.imp.delay)
        self._id_cnt = 0
        self._id_oacc = 0.0
        self._id_macc = 0.0
        self._id_head = 0
        self._id_pow = 0.0
        self._id_n = 0
        self._id_be = math.inf
        self._id_best = 0
        self._id_tot = 0.0
        self._id_o = 0.0
        self._id_h = 0
        self._id_w = 0.0
        self._th_prev = _NAN
        self._id_span = 0.0
        self._id_t = -1  # the stamp [ns] of the pose that closed the last grid sample
        self._st_m = 0.0
        self._st_o = 0.0
        self._st_on = START_TURN > 0.0
        # the first move from rest (:meth:`_start_move`): the model's travel [m], the first pose's x, y [m], on (1) / off
        if not hasattr(self, "_st_mv"):
            self._st_mv = array("d", bytes(8 * 4))
        for k in range(3):
            self._st_mv[k] = 0.0
        self._st_mv[3] = 1.0 if START_MOVE > 0.0 else 0.0

    def _reset_response(self) -> None:
        """The wheel response's state back to rest (:meth:`reset`; the lag back to the declared)."""
        # the turn rates [rad/s] start at rest, the wheel model's and the robot's (a robot that jumps to its
        # full rate inside the first step shows that jump; from NaN it showed none while the model ramped)
        self._rate_prev = 0.0
        self._mrate_prev = 0.0
        # the response windows (module doc, 6) in an array, not float slots: a slot's float object would change
        # the live-float count at the window's end (tests/test_robust_alloc.py): largest model / observed
        # turn-rate change per step this window [rad/s], the same last window, time into it [s], the grid step
        # to judge it with [s] (-1: none due)
        if not hasattr(self, "_pk"):
            self._pk = array("d", bytes(8 * 8))
        for k in range(5):
            self._pk[k] = 0.0
        self._pk[5] = -1.0
        self._pk[6] = 0.0  # [s] the robot visibly turned in the first window (-1: that window is over)
        self._pk[7] = 1.0  # the next turn-rate sample is the first from rest (see _seen_accel)
        self.accel_seen = 0.0
        if hasattr(self, "_tau") and self._tau != self.imp.tau:
            self._use_tau(self.imp.tau)

    def _reset_prompt(self) -> None:
        """Nothing seen yet of how promptly the heading follows the commands (:meth:`_prompt`): the braking
        back to the assumed bound's."""
        # [commanded heading increment over the grid sample [rad], 1: every increment was the commanded one,
        # the commanded turn rate held over the last period [rad/s]] (an array: see _reset_response)
        if not hasattr(self, "_pr"):
            self._pr = array("d", bytes(8 * 3))
        self._pr[0] = 0.0
        self._pr[1] = 1.0
        self._pr[2] = 0.0
        self._alpha_rot = self._alpha_real

    def _advance_model(self, dt: float) -> None:
        """Wheel model over the period ``dt`` [s] just ended, the last command held; push its motion.

        Sub-steps of at most ``MODEL_SUBSTEP`` [s]: lag and acceleration bound as the motor
        drivers apply them (exponential approach, then the rate clip; the angle of each exactly).
        """
        tau = self._tau
        n = int(dt / MODEL_SUBSTEP) + 1
        h = dt / n
        amax = self._amax * h if self._amax > 0.0 else math.inf
        decay = exp(-h / tau) if tau > 0.0 else 0.0
        lag_int = tau * (1.0 - decay)
        wl, il = _wheel(self._wl, self.left, n, h, decay, lag_int, amax)
        wr, ir = _wheel(self._wr, self.right, n, h, decay, lag_int, amax)
        self._wl = wl
        self._wr = wr
        r = self.r
        il *= r  # rim travel [m]
        ir *= r
        k = (self._head + 1) % self._cap
        ring = self._ring
        ring[3 * k] = dt
        ring[3 * k + 1] = 0.5 * (il + ir)
        ring[3 * k + 2] = (ir - il) / (2.0 * self.b)
        self._head = k
        if self._count < self._cap:
            self._count += 1

    def _filter(self, zx: float, zy: float, t_ns: int) -> None:
        """Alpha-beta filter on the evader position [m] at ``t_ns`` [ns]: least-squares gains
        ``2(2n-1)/(n(n+1))``, ``6/(n(n+1))`` for the first samples (a two-point velocity of noisy
        samples is metres per second off), then the steady-state ``(alpha, beta)``. A residual
        beyond ``6 noise`` plus two periods at ``vp_max`` [m] restarts the track at this sample."""
        if not (zx - zx == 0.0 and zy - zy == 0.0):
            return  # NaN / inf: no measurement (the estimate coasts)
        n = self._fn
        if n > 0 and not t_ns > self._ft:
            return
        dt = (t_ns - self._ft) * 1e-9
        px = self._fx + self._fvx * dt
        py = self._fy + self._fvy * dt
        rx = zx - px
        ry = zy - py
        g = self._gate + 2.0 * self.umax * dt
        r2 = rx * rx + ry * ry
        if n > 0:
            # the residuals measure the noise (module doc, 6); a jump (a new or re-acquired target, more
            # than NOISE_JUMP [m] beyond the gate) is no noise
            j = g + NOISE_JUMP
            if r2 < j * j:
                self._r2_n += 1
                w = dt / NOISE_TC
                if w < 1.0 / self._r2_n:
                    w = 1.0 / self._r2_n  # the plain mean of the first samples: no slow rise from 0
                self._r2 += (r2 - self._r2) * (w if w < 1.0 else 1.0)
        if n == 0 or r2 > g * g:
            # the first sample, or no evader moves like that: a new target (re-acquired, or
            # another one) and the track starts again here
            self._fx = zx
            self._fy = zy
            self._fvx = 0.0
            self._fvy = 0.0
            self._ft = t_ns
            self._fn = 1
            self._fss = False
            if n > 0 and r2 > (g + NOISE_JUMP) ** 2:
                self._mon_ns = -1  # a new target: the progress monitor starts again
            return
        n += 1
        a = 2.0 * (2 * n - 1) / (n * (n + 1))
        b = 6.0 / (n * (n + 1))
        if a <= self._fa:
            a = self._fa * 1.0  # fresh floats on both branches (see _law)
            b = self._fb * 1.0
            self._fss = True
        self._fx = px + a * rx
        self._fy = py + a * ry
        self._fvx += b / dt * rx
        self._fvy += b / dt * ry
        self._ft = t_ns
        self._fn = n if n < 1000 else 1000

    def _seen_speed(self, speed: float, dt: float) -> None:
        """Low-pass the evader's estimated speed [m/s] and pick region I for the level above it."""
        v = self._ve_seen
        a = dt / (SPEED_RISE if speed > v else SPEED_TC)
        v += (speed - v) * (a if a < 1.0 else 1.0)
        self._ve_seen = v
        ratio = v / self._ve
        lev = 0
        n = self._nlev
        while lev < n - 1 and SPEED_LEVELS[lev] * 1.02 < ratio:
            lev += 1
        self._lev = lev

    def _predict_pose(self, xp: float, yp: float, th: float, age: float = 0.0) -> None:
        """Pose ``delay`` plus ``age`` [s] (since the step that first saw it: a loop faster than its poses
        repeats one) after the observed one [m, m, rad] into ``_px, _py, _pth``, from the modelled motion
        since then (slots, not a tuple: nothing built per tick)."""
        left = self._delay + age
        if left > 0.0 and self._count > 0:
            ring = self._ring
            cap = self._cap
            # walk back to the oldest period inside the window, then forward from the observed pose
            n = 0
            h = self._head
            while n < self._count and left > 1e-12:
                left -= ring[3 * h]
                n += 1
                h = (h - 1) % cap
            frac = 1.0 if left >= -1e-12 else 1.0 + left / ring[3 * ((h + 1) % cap)]  # part of the oldest one
            for _ in range(n):
                h = (h + 1) % cap
                ds = ring[3 * h + 1] * frac
                dth = ring[3 * h + 2] * frac
                frac = 1.0
                a = th + 0.5 * dth
                xp += ds * cos(a)
                yp += ds * sin(a)
                th += dth
        self._px = xp
        self._py = yp
        self._pth = th

    def step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        last = self._last_ns
        t = self.pose_t_ns
        new = t < 0 or t != self._pose_seen  # a loop faster than its poses repeats one: no new observation
        if new:
            self._pose_seen = t
            self._pose_at = now_ns
        if self._pk[5] > 0.0:
            self._judge_response()
        self._pr[2] = 0.5 * (self.right - self.left) * self._r_over_b  # the turn rate held until now [rad/s]
        self._step(xp, yp, th, xe, ye, vx, vy, now_ns)
        if last is not None and now_ns > last:
            self._watch((now_ns - last) * 1e-9)
            self._identify(th, new)
            if self._st_mv[3] > 0.0:
                self._start_move(xp, yp)
            if self._r2_n >= NOISE_MIN_N and (now_ns - self._noise_ns) * 1e-9 >= NOISE_EVERY:
                self._noise_ns = now_ns
                self._measure_noise()
        elif last is None:
            self._seed_pose(xp, yp)

    def _seed_pose(self, xp: float, yp: float) -> None:
        """The first step's position [m]: the first move from rest is measured from it (:meth:`_start_move`)."""
        self._st_mv[1] = xp
        self._st_mv[2] = yp

    def _start_move(self, xp: float, yp: float) -> None:
        """The first move from rest (module doc, 6), the first turn's twin for a start straight on: once the wheel model
        travelled START_MOVE [m], an observed pose ``(xp, yp)`` [m] that moved under START_SHARE of it is an age
        or a drive the ideal robot has not (measured, B at Ve/Vp 0.6 with 50 ms and 4 rad/s^2 undeclared, from
        (0, 2.1) l: the exact law's singular arc played 0.22 s on the late pose, then the late turn was undone)."""
        mv = self._st_mv
        ds = self._ring[3 * self._head + 1]
        mv[0] += ds if ds > 0.0 else -ds
        if mv[0] < START_MOVE:
            return
        mv[3] = 0.0
        dx = xp - mv[1]
        dy = yp - mv[2]
        if dx * dx + dy * dy < (START_SHARE * mv[0]) ** 2:
            self._late_start()

    def _late_start(self) -> None:
        """The first turn or move from rest showed an age or a drive the ideal robot has not: no exact law from then
        on, and an undeclared age not yet measured is START_AGE [s] (:meth:`_start_lag`, :meth:`_start_move`)."""
        if not self._ideal_ok:
            return
        self._not_ideal()
        if "delay" in self.imp.undeclared and self._delay == 0.0 and not self.delay_seen == self.delay_seen:
            self._use_delay(START_AGE)

    def _watch(self, dt: float) -> None:
        """Leaky count of wheel-command reversals (past half the wheel rate, either way) over the
        period ``dt`` [s]; past ``REV_LATCH`` the robot is not the ideal one (module doc, 5)."""
        half = 0.5 * self.wmax
        v = self.left
        sg = 1.0 if v > half else (-1.0 if v < -half else 0.0)
        if sg != 0.0:
            if sg != self._lsign and self._lsign != 0.0:
                self._rev += 1.0
            self._lsign = sg
        v = self.right
        sg = 1.0 if v > half else (-1.0 if v < -half else 0.0)
        if sg != 0.0:
            if sg != self._rsign and self._rsign != 0.0:
                self._rev += 1.0
            self._rsign = sg
        k = dt / REV_TC
        self._rev -= self._rev * (k if k < 1.0 else 1.0)
        if self._rev > REV_LATCH:
            self._not_ideal()

    def _not_ideal(self) -> None:
        """The robot is not the ideal one (a stall, measured noise, a burst of reversals, a heading that
        lags the model): no exact-law hand-over any more."""
        self._ideal_ok = False
        self._alpha_rot = self._alpha_real

    def _use_accel(self, a: float) -> None:
        """Model and brake with the wheel acceleration bound ``a`` [rad/s^2] (0: none) from now on; the
        front / back choice is held for the time the wheels need to reverse, ``2 wmax / a`` [s] (a flip
        back sooner reverses wheels that never got there: measured on the x axis with 5 cm of noise
        nobody declared, a flip every 10-30 ms before the noise was measured)."""
        self._amax = a
        self._flip_hold = 2.0 * self.wmax / a if a > 0.0 else 0.0
        self._alpha_rot = a * self._r_over_b / BRAKE if a > 0.0 else math.inf
        self._alpha_real = self._alpha_rot

    def _seen_accel(self, o: float, step: float) -> None:
        """The wheel acceleration [rad/s^2] the observed heading shows (``o`` [rad]: its increment over the
        last grid step, ``step`` [s] long): a body turn-rate change ``dw`` [rad/s] in a step needs wheels counter-accelerating
        at ``dw / step * b / r``. A bound the robot visibly beats by half is wrong: it is raised by a
        quarter at each such step, up to what was seen (a bound declared 4x too low braked far too early:
        1.5 x the tuned pure pursuit at b = 0.25). Never lowered."""
        rate = o / step
        # the first sample from rest spans the second step (the first pose opens it): 1.5 steps of a ramp after the
        # rest, not one (a 4 rad/s^2 drive read as 6, and a bound declared 4x too loose was lowered to 6, not 4)
        prev = self._rate_prev if self._pk[7] == 0.0 else rate * FIRST_REST
        self._rate_prev = rate
        if not prev - prev == 0.0:
            return
        d = rate - prev
        if d < 0.0:
            d = -d
        if d > self._pk[1]:
            self._pk[1] = d  # the window's largest (module doc, 6; :meth:`_response`)
        seen = d / step / self._r_over_b
        if seen > self.accel_seen:
            self.accel_seen = seen
        a = self._amax
        # (a declared bound only: raising the undeclared default on a chattering robot chattered more,
        # 5 cm of noise at b = 0.25: 5.2 reversals/s against 3.4)
        if a > 0.0 and seen > 1.5 * a and self._accel_told:
            up = 1.25 * a
            self._use_accel(up if up < seen else seen)
        elif a > 0.0 and seen > 1.5 * a and self._ideal_ok and self._pr[1] > 0.0:
            # the undeclared default on wheels that follow each command at once: brake as they showed, the model
            # and the default kept (_not_ideal brakes with the default again; module doc, 6)
            a = seen * self._r_over_b / BRAKE
            if a > PROMPT_MAX * self._alpha_real:
                a = PROMPT_MAX * self._alpha_real
            if a > self._alpha_rot:
                self._alpha_rot = a

    def _prompt(self, o: float, step: float) -> None:
        """Whether the heading follows each command at once (:data:`PROMPT_TOL`): ``o`` [rad] the observed
        increment over the last grid sample, ``step`` [s] long, against the commanded one; one that is not
        says an age, a lag or a bound, for the rest of the run (until :meth:`reset`): the assumed bound's braking
        again, and ages measured from then on."""
        d = o - self._pr[0]
        if d < 0.0:
            d = -d
        if d > PROMPT_TOL * self.omega_max * step:
            self._pr[1] = 0.0
            self._alpha_rot = self._alpha_real  # (raised only while prompt: :meth:`_seen_accel`)

    def _response(self, o: float, mo: float, step: float) -> None:
        """The wheel response the observed heading shows against the model's (module doc, 6): ``o``, ``mo``
        [rad] the observed and modelled heading increments over the last grid step, ``step`` [s] long.
        Over each ``RESP_WINDOW`` the largest turn-rate change per step of each; a model that asked for
        a change the robot visibly fails to follow has a declared acceleration bound too loose (lowered to
        what was seen, at most 4x: told 4x the bound it braked too late, 1.28 x the tuned pure pursuit at
        b = 0.25); a robot that visibly beats a lag-limited model has a declared lag too long (shortened in
        the ratio of the two, at most 4x: told 4x the lag, 1.42 x). The raise of a bound the robot beats is :meth:`_seen_accel`."""
        rate = mo / step
        if self._pk[7] != 0.0:
            self._pk[7] = 0.0
            self._mrate_prev = rate * FIRST_REST  # (the model's first sample likewise: see _seen_accel)
        d = rate - self._mrate_prev  # (few temporaries: tests/test_robust_alloc.py counts the high-water mark)
        self._mrate_prev = rate
        if not (d - d == 0.0 and self._rate_prev - self._rate_prev == 0.0):
            return
        if d < 0.0:
            d = -d
        if d > self._pk[0]:
            self._pk[0] = d
        if self._pk[6] >= 0.0:
            self._first_window(o, mo, step)
        self._pk[4] += step
        if self._pk[4] >= RESP_WINDOW:
            self._pk[5] = step  # judged at the next step's start, where few floats are alive (see step)

    def _first_window(self, o: float, mo: float, step: float) -> None:
        """The first response window ends once the robot visibly turned (``o`` [rad] over a grid step of ``step``
        [s] beyond a tenth of the model's ``mo`` [rad]) for RESP_FIRST [s]: its answer to the start is in by then, and
        a bound declared 4x too loose, judged only after RESP_WINDOW, turned the robot at full rate past the
        evader (module doc, 6)."""
        if (o if o > 0.0 else -o) > 0.1 * (mo if mo > 0.0 else -mo):
            self._pk[6] += step
            if self._pk[6] >= RESP_FIRST:
                self._pk[6] = -1.0
                self._pk[4] = RESP_WINDOW  # (judged like any window's end)

    def _judge_response(self) -> None:
        """The end of a :meth:`_response` window (``_pk_step`` [s]: its last grid step)."""
        step = self._pk[5]
        self._pk[5] = -1.0
        # each judged over this window and the last: the robot's answer to a change the model made late in
        # one window comes in the next (the observation's age, up to DELAY_ID_MAX < RESP_WINDOW)
        pk_m = self._pk[0] if self._pk[0] > self._pk[2] else self._pk[2]
        pk_o = self._pk[1] if self._pk[1] > self._pk[3] else self._pk[3]
        self._pk[2] = self._pk[0]
        self._pk[3] = self._pk[1]
        self._pk[4] = 0.0
        self._pk[0] = 0.0
        self._pk[1] = 0.0
        a = self._amax
        # the model reached RESP_MIN of its largest change per step [rad/s] at its bound
        clipped = a > 0.0 and pk_m >= RESP_MIN * a * self._r_over_b * step
        # (a declared bound only: lowering the undeclared default to the 4 rad/s^2 seen lost B at Ve/Vp = 0.9
        # with 50 ms, 0 of 11 against 8, and cost 4 % at 0.6-0.8; judging the ideal robot by it lost 5 of 11
        # ideal runs at 0.9)
        # (nor one that visibly beat the default before: the model's ramp after a change ideal wheels made at once
        # falls in a later window than the robot's, and read as slow once the law braked as the robot showed)
        if (not self._accel_told and self._ideal_ok and pk_m >= RESP_IDEAL * a * self._r_over_b * step
                and 0.1 * pk_m < pk_o < RESP_SLOW * pk_m and self.accel_seen < RESP_SLOW * a):
            # an undeclared robot that cannot follow the default's full change is not the ideal one (the exact
            # law overshot the axis 0.5 s on an undeclared 4 rad/s^2, B at Ve/Vp = 0.6; at half the change the
            # exact law's singular arc on ideal wheels read as slow)
            self._not_ideal()
        # (nor a bound the robot visibly beat before, ``accel_seen``: a model slower than the robot still ramps where the
        # robot is there already, and read as one that fails to follow: x0.25 lowered 3.05 to 1.45 on a 4 rad/s^2 drive)
        if (self._accel_told and clipped and 0.1 * pk_m < pk_o < RESP_SLOW * pk_m  # (no change says nothing)
                and self.accel_seen < RESP_SLOW * a):
            pk_o = pk_o / step / self._r_over_b  # the bound it showed [rad/s^2]
            self._use_accel(0.25 * a if 0.25 * a > pk_o else pk_o)
            self._restart_age()
        elif self._tau > 0.0 and pk_m > 0.0 and pk_o > RESP_FAST * pk_m and not clipped:
            # a lag-limited change per step is about step / tau of the step: the lag the robot shows
            pk_o = self._tau * pk_m / pk_o
            if pk_o < 0.25 * self._tau:
                pk_o = 0.25 * self._tau
            self._use_tau(pk_o if pk_o >= MODEL_SUBSTEP else 0.0)  # shorter than a sub-step: no lag
            self._restart_age()

    def _restart_age(self) -> None:
        """A new wheel model: the ages measured against the old one are void (measured: a bound declared 4x
        too loose read as 0.11-0.14 s of age, kept after the bound was right); back to the declared age."""
        for k in range(self._id_k + 1):
            self._id_err[k] = 0.0
        self._id_n = 0
        self._pk[2] = 0.0  # and the response's last window
        self._pk[3] = 0.0
        self.delay_seen = _NAN
        if self._delay != self.imp.delay:
            self._use_delay(self.imp.delay)

    def _use_tau(self, tau: float) -> None:
        """Model the wheels with the lag ``tau`` [s] from now on (and the heading gain it limits)."""
        self._tau = tau
        self._k_tau = max(1.0 / (LAG_K * tau), PP_GAIN) if tau > 0.0 else math.inf

    def _use_delay(self, delay: float) -> None:
        """Predict across ``delay`` [s] from now on (and size what depends on it)."""
        self._delay = delay
        self._ve_delay = self._ve * delay
        self._set_noise(self._noise)

    def tell(self, *, accel_max: float | None = None, delay: float | None = None) -> None:
        """Declare what a measurement outside the law found: the wheel acceleration bound ``accel_max``
        [rad/s^2] (e.g. the autopilot's own limit read at connect, or a bring-up step response) and the
        observation's age ``delay`` [s] (e.g. measured from honest stamps). None leaves a value as it
        is. The values count as declared from now on and survive :meth:`reset`. Configure time only
        (at connect, never per tick): it allocates. Raises ``ParameterError`` on a value out of range."""
        imp = self.imp
        undeclared = set(imp.undeclared)
        new = {"delay": imp.delay, "accel_max": imp.accel_max, "tau": imp.tau, "noise": imp.noise}
        for name, v in (("accel_max", accel_max), ("delay", delay)):
            if v is not None:
                new[name] = v
                undeclared.discard(name)
        if new["delay"] > DELAY_ID_MAX and new["delay"] > imp.delay:
            # the motion history is sized at configure time for the largest age it can measure
            raise ParameterError(f"delay={new['delay']!r}: at most {DELAY_ID_MAX} s once the law is built")
        self.imp = imp = RobotImperfections(**new, undeclared=undeclared)
        self._accel_told = "accel_max" not in imp.undeclared
        if accel_max is not None:
            self._use_accel(imp.accel_max)
        if delay is not None:
            self._use_delay(imp.delay)
        ideal = all(getattr(imp, k) == 0.0 or k in imp.undeclared for k in UNDECLARED)
        self._exact_everywhere = self._exact_everywhere and ideal
        self._handover = ideal

    def _identify(self, th: float, new: bool) -> None:
        """Measure the observation's age (module doc, 6) from the observed heading ``th`` [rad]
        (``new``: a pose this step has not seen before).

        The observed heading's increment over a grid step is compared with the model's increment
        (the wheel model run on the commands) ``k`` grid steps earlier, for every ``k`` up to
        ``DELAY_ID_MAX``; the ``k`` with the least mean squared mismatch is the age, believed once it
        is clearly the best while the robot turns. It replaces an undeclared delay, and a declared
        one that is off by more than half (the prediction then runs too short or too far)."""
        # the model's increments on every step, the observed heading's on a new pose only (a repeated one
        # is no zero increment): both then span the same steps
        self._id_macc += self._ring[3 * self._head + 2]
        self._pr[0] += self._pr[2] * self._ring[3 * self._head]
        self._id_cnt += 1
        if not new:
            return
        tp = self._th_prev
        self._th_prev = th
        d = th - tp
        if not d - d == 0.0:
            self._id_macc = 0.0
            self._pr[0] = 0.0
            self._id_cnt = 0
            self._id_t = self.pose_t_ns
            return
        if d > math.pi:
            d -= 2.0 * math.pi
        elif d < -math.pi:
            d += 2.0 * math.pi
        self._id_oacc += d
        cnt = self._id_cnt
        if cnt < self._id_m:
            return
        # a sample's mean length in steps (the grid's, unless the poses come slower than the loop)
        span = self._id_span
        self._id_span = span + (cnt - span) * 0.05 if span > 0.0 else cnt * 1.0
        o = self._id_oacc
        t = self.pose_t_ns
        tp = self._id_t
        self._id_t = t
        # the observed increment spans the poses' stamps (the steps' count, when unstamped)
        step = (t - tp) * 1e-9 if tp >= 0 and t > tp else cnt * self._period
        self._prompt(o, step)
        self._seen_accel(o, step)
        self._response(o, self._id_macc, step)
        if self._st_on:
            self._start_lag(o, self._id_macc)
        # the ages compared end at DELAY_ID_MAX, and are believed after DELAY_ID_MIN_S, whatever a sample
        # spans (40 Hz poses on a 100 Hz loop, 2.5 steps a sample: Rover's turn-rate slew read as 0.36 s
        # of age, not 0.12 s, believed after 0.5 s, not 0.2 s; capture 5.43 s against 4.50 s at 40 Hz)
        sample = self._id_span * self._period
        K = self._id_k
        kmax = int(DELAY_ID_MAX / sample + 0.5)
        if kmax < K:
            K = kmax if kmax > 1 else 1
        self._id_min_n = K + int(DELAY_ID_MIN_S / sample + 0.5)
        h = self._id_head + 1
        if h >= len(self._id_mod):
            h = 0
        mod = self._id_mod
        mod[h] = self._id_macc
        self._id_head = h
        self._id_oacc = 0.0
        self._id_macc = 0.0
        self._pr[0] = 0.0
        self._id_cnt = 0
        self._id_n += 1
        if not self._compare(o, h, K):
            return
        # (wheels that beat the assumed bound and followed each command at once, braking as seen, have no age,
        # whatever the default bound's model makes of it: measured, they read as 10 ms now and then at 1 kHz,
        # tests/test_robust_alloc.py; not merely while prompt: a robot late by 20 ms looks prompt on a straight)
        best = self._id_best if not (self._pr[1] > 0.0 and self._alpha_rot > self._alpha_real) else 0
        seen = best * self._id_span * self._period
        self.delay_seen = seen
        if best > 1 and self._ideal_ok:
            self._not_ideal()  # the heading lags the model: a delay, lag or bound the model lacks
        told = self.imp.delay
        use = seen if ("delay" in self.imp.undeclared or seen > 1.5 * told + 0.5 * self._period
                       or seen < told / 1.5 - 0.5 * self._period) else told
        if use != self._delay:
            self._use_delay(use)

    def _start_lag(self, o: float, mo: float) -> None:
        """The first turn from rest (module doc, 6): ``o``, ``mo`` [rad] the observed and modelled heading
        increments of a grid step, summed until the model turned START_TURN [rad]; an observed turn below
        START_SHARE of it is an age or a bound the ideal robot has not: no exact law from then on (its
        full-rate rotation, told nothing, overshot the axis before the age was measured), and an undeclared age
        not yet measured is START_AGE [s] (at zero the continuous law overshot it too)."""
        self._st_m += mo
        self._st_o += o
        m = self._st_m if self._st_m > 0.0 else -self._st_m
        if m >= START_DEAD and (self._st_m - mo if self._st_m - mo > 0.0 else mo - self._st_m) < START_DEAD:
            self._dead_start(m)  # the model's turn just passed START_DEAD
        if m < START_TURN:
            return
        self._st_on = False
        if (self._st_o if self._st_o > 0.0 else -self._st_o) < START_SHARE * m and self._ideal_ok:
            self._not_ideal()
            if "delay" in self.imp.undeclared and self._delay == 0.0 and not self.delay_seen == self.delay_seen:
                self._use_delay(START_AGE)

    def _dead_start(self, m: float) -> None:
        """The first turn's dead time (:data:`START_DEAD`): ``m`` [rad] the model's turn so far; an observed
        turn under START_DEAD_SHARE of it is an observation that old, as :meth:`_start_lag` judges."""
        if (self._st_o if self._st_o > 0.0 else -self._st_o) < START_DEAD_SHARE * m and self._ideal_ok:
            self._not_ideal()
            if "delay" in self.imp.undeclared and self._delay == 0.0 and not self.delay_seen == self.delay_seen:
                self._use_delay(START_AGE)

    def _compare(self, o: float, h: int, K: int) -> bool:
        """One share of the age comparison (:meth:`_identify`): the observed increment ``o`` [rad] of a
        cycle's first grid sample (slot ``h``) against the model's ``k`` samples earlier, for every
        ``DELAY_ID_EVERY``-th ``k`` up to ``K``; the cycle's next samples take the other ``k`` on the
        same sample (the ring holds ``DELAY_ID_EVERY`` more): the step's cost spread, not its spikes.
        True at the cycle's end when the best age (``_id_best``) is clearly the best."""
        g = self._id_n % DELAY_ID_EVERY
        if g == 0:
            w = DELAY_ID_EVERY * self._id_span * self._period / DELAY_ID_TC
            self._id_w = w
            self._id_pow += (o * o - self._id_pow) * w
            self._id_o = o
            self._id_h = h
            self._id_be = math.inf * 1.0  # fresh floats (see _response)
            self._id_best = 0
            self._id_tot = 0.0 * o
        w = self._id_w
        o = self._id_o
        err = self._id_err
        mod = self._id_mod
        n_ring = len(mod)
        best = self._id_best
        be = self._id_be
        tot = self._id_tot
        j = self._id_h - g
        if j < 0:
            j += n_ring
        for k in range(g, K + 1, DELAY_ID_EVERY):
            r = o - mod[j]
            e = err[k]
            e += (r * r - e) * w
            err[k] = e
            tot += e
            if e < be:
                be = e * 1.0
                best = k
            j -= DELAY_ID_EVERY
            if j < 0:
                j += n_ring
        self._id_best = best
        self._id_be = be
        self._id_tot = tot
        if g != DELAY_ID_EVERY - 1:
            return False
        return not (self._id_n < self._id_min_n or self._id_pow < DELAY_ID_POWER
                    or be > DELAY_ID_CONTRAST * tot / (K + 1))

    def _measure_noise(self) -> None:
        """The evader position noise [m] from the filter's mean squared residual: for the steady-state
        gain ``alpha`` the residual's variance is ``noise^2 / (1 - alpha)`` per axis (two-point
        differencing, alpha = 1: ``6 noise^2``). Replaces the declared value once it moves."""
        a = self._fa
        f = 6.0 if a >= 5.0 / 6.0 else 1.0 / (1.0 - a)
        sig = sqrt(self._r2 / (2.0 * f))
        self.noise_seen = sig
        if sig > NOISE_IDEAL:
            self._not_ideal()
        new = sig if sig >= 1e-3 else 0.0 * sig
        if new > 1.0:
            new = 1.0 * 1.0
        cur = self._noise
        if new - cur > 0.2 * cur + 5e-4 or cur - new > 0.2 * cur + 5e-4:
            self._set_noise(new)

    def _step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        vx0 = vx
        vy0 = vy
        last = self._last_ns
        self._last_ns = now_ns
        dt = 0.0
        if last is not None and now_ns > last:
            dt = (now_ns - last) * 1e-9
            if dt > 0.1:
                dt = 0.1
            self._advance_model(dt)
        te = self.ev_t_ns
        if te < 0 or te != self._ev_seen:
            # fused once, when first seen: a repeated sample fused at a later tick reads as a stop and a jump
            self._ev_seen = te
            self._filter(xe, ye, te if te >= 0 else now_ns)  # at its stamp: the ticks' jitter is no noise
        delay = self._delay
        if self._fn >= 2:
            vx = self._fvx * 1.0  # fresh floats on both branches (see _law)
            vy = self._fvy * 1.0
            sp = sqrt(vx * vx + vy * vy)
            if sp > self.umax:  # no evader the pursuer can catch is faster
                vx *= self.umax / sp
                vy *= self.umax / sp
                sp = self.umax * 1.0
            ahead = delay + (now_ns - self._ft) * 1e-9  # the delay and the estimate's age [s]
            ex = self._fx + vx * ahead
            ey = self._fy + vy * ahead
            if dt > 0.0 and self._fss:  # a speed from the least-squares start is noise-dominated
                self._seen_speed(sp, dt)
        else:
            ex = xe
            ey = ye
        self._predict_pose(xp, yp, th, (now_ns - self._pose_at) * 1e-9)
        dx = ex - self._px
        dy = ey - self._py
        s = sin(self._pth)
        c = cos(self._pth)
        x = dx * s - dy * c  # reduced space, thesis eq. 6.2
        y = dx * c + dy * s
        self.x = x
        self.y = y
        if not (x - x == 0.0 and y - y == 0.0):  # no valid input (NaN pose, no evader yet): stop
            self._halt(STOP, _NAN)
            return
        seen = self.monitor and self._observe(xp, yp, th, xe, ye)
        if x * x + y * y <= self.l2:
            ox = self._ox
            oy = self._oy
            if not seen or ox * ox + oy * oy <= self.l2:
                self._halt(CODE_CAPTURED, 0.0)
                return
            # the prediction says caught, the observation does not (a delay or lag declared too long
            # predicts too far: a stop there let the evader wait at the edge for ever): close in on it
            self._pursue(ox, oy)
            self.ttc = 0.0 * ox
            return
        ay = y if y > 0.0 else -y
        ax = x if x > 0.0 else -x
        # the exact law knows the assumed Ve only: an evader seen faster gets the pursuit (measured: 62 reversals/s
        # and a timeout, A at 0.6, the evader 20 % faster, start (0.3, 1.3) l)
        # (near the axis once the noise is measured: 5 cm undeclared reversed the wheels 3-9 times before, B;
        # everywhere from the start: 60 ms of the continuous law cost +5.7 % of the value at Ve/Vp 0.7)
        exact = self._handover and self._lev == 0 and self._ideal_ok and (self._r2_n >= NOISE_MIN_N or self._exact_everywhere)
        zone = (exact and self._exact_everywhere) or (
            ax <= ay * (self._apex_k if ay <= self._y_c[self._lev] else self._us_k)
            and (exact or (self._zone_on[self._lev] == 1 and not (self._handover and self._ideal_ok))))
        if self._handover:  # every tick: the exact law's layer and hysteresis state stay current
            self._exact.step(self._px, self._py, self._pth, ex, ey, vx0, vy0, now_ns)
        ttc = self._ttc(x, y) if self._ttc is not None else sqrt(x * x + y * y) / self.umax
        if seen and self._observed_stall(now_ns, ttc):
            self.in_apex = False
            self.ttc = ttc
            return
        if zone and exact and self._exact_zone(x, y):
            return
        self.in_apex = False
        ff = FF_SHARE * self._bearing_ff(x, y, vx, vy, s, c) if zone and self._ff_on else 0.0 * x
        self._law(x, y, dt, zone, ff)
        self.ttc = ttc

    def _observe(self, xp: float, yp: float, th: float, xe: float, ye: float) -> bool:
        """The *observed* reduced state [m] into ``_ox, _oy`` (pose as seen, evader as filtered, nothing
        predicted); False when it is not valid. The monitor and the pursuit use it: a declared delay or
        lag that is wrong makes the prediction wrong, and the law that always closes in must not lean
        on it (measured: told 4x the delay, the robot stopped on a predicted capture 0.1 l short)."""
        if self._fn >= 1:
            xe = self._fx * 1.0
            ye = self._fy * 1.0
        dx = xe - xp
        dy = ye - yp
        s = sin(th)
        c = cos(th)
        x = dx * s - dy * c
        y = dx * c + dy * s
        self._ox = x
        self._oy = y
        return x - x == 0.0 and y - y == 0.0

    def _observed_stall(self, now_ns: int, ttc_now: float) -> bool:
        """The monitor on the observed state (:meth:`_observe`); True (command set) while the pursuit drives.
        ``ttc_now`` [s]: the value at the predicted state, the same when nothing is predicted (no delay)."""
        x = self._ox
        y = self._oy
        if x == self.x and y == self.y:
            ttc = ttc_now  # (the table's look-up once: the step's cost)
        else:
            ttc = self._ttc(x, y) if self._ttc is not None else sqrt(x * x + y * y) / self.umax
        if self._stalled(x, y, ttc, now_ns):
            self._pursue(x, y)
            return True
        return False

    def _stalled(self, x: float, y: float, ttc: float, now_ns: int) -> bool:
        """The progress monitor (module doc, 5): True while the pursuit has the robot.

        Over each ``MON_WINDOW`` [s] the predicted time to capture ``ttc`` [s] must fall by
        ``MON_PROGRESS`` of the elapsed time, else the pursuit takes over for a hold [s] that
        doubles when the law stalls again soon after getting the robot back (no chatter between
        the two). ``(x, y)`` [m] is the reduced state (the pursuit's first end), ``now_ns`` [ns]."""
        if self.fallback:
            if now_ns < self._fb_until:
                return True
            self.fallback = False  # back to the law; a fresh window judges it
            self._fb_left_ns = now_ns
            self._mon_ns = now_ns
            self._mon_ttc = ttc
            return False
        if not ttc - ttc == 0.0:
            self._mon_ns = -1  # no prediction: no judgement (the window starts again)
            return False
        if self._mon_ns < 0:
            # the first window passes: at the start (and off the DS) the table's value jumps up as
            # the evader picks its side (measured: 2.1 -> 3.3 s in 0.3 s from (1.08, 0) l)
            self._mon_ns = now_ns
            self._mon_ttc = math.inf
            return False
        el = (now_ns - self._mon_ns) * 1e-9
        # next to the circle the table's value is not the time left (measured 1.2 s at 1.006 l, captured
        # 15 ms later): a longer window there
        if el < (MON_WINDOW * MON_NEAR_WINDOWS if x * x + y * y < self._mon_near2 else MON_WINDOW):
            return False
        if self._mon_ttc - ttc >= MON_PROGRESS * el:
            self._mon_ns = now_ns
            self._mon_ttc = ttc
            return False
        hold = self._fb_hold * 2.0 if (now_ns - self._fb_left_ns) * 1e-9 < FALLBACK_FORGET else FALLBACK_HOLD
        if hold > FALLBACK_HOLD_MAX:
            hold = FALLBACK_HOLD_MAX * 1.0
        self._fb_hold = hold
        self._fb_until = now_ns + int(hold * 1e9)
        self.fallback = True
        self.fallbacks += 1
        self._not_ideal()
        side = self._side
        self._pp_side = side if side != 0.0 else (1.0 if y >= 0.0 else -1.0)
        return True

    def _pursue(self, x: float, y: float) -> None:
        """Reversing pure pursuit at the reduced state ``(x, y)`` [m]: ``omega = PP_GAIN e`` [rad/s]
        with ``e`` [rad] the evader's bearing from the chosen end, ``v = +-Vp max(cos e, 0)`` [m/s],
        rims scaled together (curvature kept). It changes ends only ``PP_END_HYST`` [rad] past a
        right angle. Always closes in: needs no model of the robot or the evader."""
        side = self._pp_side
        e = atan2(-x, y) if side > 0.0 else atan2(x, -y)  # ccw-positive bearing from the front / back
        if e > _HALF_PI + PP_END_HYST or e < -_HALF_PI - PP_END_HYST:
            side = -side
            self._pp_side = side
            e = atan2(-x, y) if side > 0.0 else atan2(x, -y)
        c = cos(e)
        v = side * self.umax * c if c > 0.0 else 0.0 * c
        w = PP_GAIN * e
        b = self.b
        self._set_rims(v - w * b, v + w * b)
        if -0.5 * self.umax < w * b < 0.5 * self.umax:
            self.code = FORWARD if side > 0.0 else BACKWARD
        else:
            self.code = CW if w < 0.0 else CCW

    def _apex_rotation(self, x: float, y: float) -> bool:
        """True where the exact law rotates in place inside region I's apex wedge below ``y_c`` (reduced
        ``(x, y)`` [m]) and :data:`APEX_ARC` gives that correction to the continuous law."""
        code = self._exact.code
        if not APEX_ARC or self._exact_everywhere or (code != CW and code != CCW):
            return False  # (where the exact law plays everywhere its rotations are the ideal robot's optimum)
        ay = y if y > 0.0 else -y
        return ay <= self._y_c[self._lev] and (x if x > 0.0 else -x) <= ay * self._apex_k

    def _exact_zone(self, x: float, y: float) -> bool:
        """Take the command of the exact law (:class:`controller.policies.CapturePolicy`, stepped this
        tick on the predicted pose and evader with the loop's velocity estimate, smoother than the
        filter's two-point one) at the reduced state ``(x, y)`` [m] in the axis zone: inside its US
        layer beyond ``y_c`` and within ``APEX_ZONE`` of the axis below it (region I's apex), where
        the continuous turn holds the evader a degree or two off the axis and at Ve/Vp >= 0.6 loses
        the closing speed (measured: stalls at ``y_c``). False when it says captured."""
        pol = self._exact
        if pol.code == CODE_CAPTURED:
            return False  # (the exact law's stop on the circle: this law's margin decides that)
        if self._apex_rotation(x, y):
            return False  # the continuous law aimed at the evader corrects it on an arc (APEX_ARC)
        if y == 0.0 and self.in_apex and (self.code == CW or self.code == CCW):
            return True  # on the DS still (an unseen age): the first coin holds, not one a tick (module doc, 4)
        if not self.in_apex:
            self.in_apex = True
            self.handovers += 1
        self.left = pol.left * 1.0
        self.right = pol.right * 1.0
        self.code = pol.code
        self.ttc = self._ttc(x, y) if self._ttc is not None else _NAN
        return True

    def _bearing_ff(self, x: float, y: float, vx: float, vy: float, s: float, c: float) -> float:
        """The turn rate [rad/s] that holds the evader's bearing at the reduced state ``(x, y)`` [m]: its
        velocity ``(vx, vy)`` [m/s] (world; the frame's ``s, c`` = sin, cos of the predicted heading) and the
        robot's modelled forward speed move the bearing at ``-omega`` (0 without a velocity)."""
        if not (vx - vx == 0.0 and vy - vy == 0.0):
            return 0.0 * x
        v = 0.5 * self.r * (self._wl + self._wr)
        r2 = x * x + y * y
        return -(y * (vx * s - vy * c) - x * (vx * c + vy * s - v)) / r2

    def _biased(self, x: float, e: float) -> tuple[float, float]:
        """(bearing error [rad] >= 0, turn sense [-]) to hold the evader ``FF_BIAS`` off the axis on the side it
        held (``_ff_sx``), from its reduced ``x`` [m] and bearing ``e`` [rad] >= 0: a sense of -1 turns away from
        the axis. The side changes only once the evader is past the mirrored target (no flip at each crossing)."""
        sg = 1.0 if x >= 0.0 else -1.0
        sx = self._ff_sx
        if sx == 0.0 or (sg != sx and e > FF_BIAS):
            sx = sg
            self._ff_sx = sx
        d = sg * e - sx * FF_BIAS
        return (d if d >= 0.0 else -d), (sg if d >= 0.0 else -sg)

    def _faster_on_us(self, w: float, rho: float) -> bool:
        """True where region I's half-width ``w`` [rad] says the US, the evader at range ``rho`` [m] is seen faster
        than the assumed Ve (a speed level above 0) and the US boundary layer is narrower than the US layer: the
        law then aims inside it (:data:`FASTER_ON_US`, :data:`FASTER_US_SHARE`; a noisy evader keeps the layer's
        dead band)."""
        return FASTER_ON_US and self._lev > 0 and 0.0 < w <= self._band and self._eps < w * rho

    def _law(self, x: float, y: float, dt: float, zone: bool = False, ff: float = 0.0) -> None:
        """The continuous turn / speed law at the reduced state ``(x, y)`` [m] (module doc, 2-3).

        Every branch leaves the same number of fresh float objects alive (``abs``, ``* 1.0``
        on the clamps): the float free list's high-water mark then does not depend on which
        branches a run has met, and a branch first taken late does not show as an allocation.
        """
        side = self._side
        if side == 0.0 or (y * side < -self._hyst and self._side_t <= 0.0):
            # the nearer end of the y-axis (the table's rotation sense); on the DS (the x-axis) the
            # table's seeded coin, the thesis's mixed strategy (6.6.3): CW turns the front to x > 0
            if y == 0.0:
                new = 1.0 if (self._control(x, y) == CW) == (x > 0.0) else -1.0
            else:
                new = 1.0 if y > 0.0 else -1.0
            if side != 0.0 and new != side:
                self._side_t = self._flip_hold * 1.0
            side = new
            self._side = side
        self._side_t -= dt
        e = atan2(abs(x), y * side)  # bearing from that end [rad], >= 0
        rho = sqrt(x * x + y * y)
        i = int(rho * self._inv_hw)
        if i > HW_BINS:
            i = HW_BINS  # the last bin of each level is 0: beyond the table, no straight set
        w = self._hw[self._lev * (HW_BINS + 1) + i] if not zone else 0.0  # near the axis: at the evader
        if self._faster_on_us(w, rho):
            w *= FASTER_US_SHARE
        wom = self.omega_max
        k = self._k_tau * 1.0 if not zone else math.inf
        sk = SAMPLED_K if not zone else ZONE_K
        if dt > 0.0 and sk / dt < k:
            k = sk / dt
        if self._eps > 0.0 and w <= self._band:  # on the US (or beyond the table)
            kb = wom * rho / self._eps  # boundary layer e < eps / rho [rad] on the US
            if kb < k:
                k = kb * 1.0
        e -= w
        away = 1.0
        if ff != 0.0:
            e, away = self._biased(x, e)
        if e < 0.0:
            e -= e  # 0.0
        om = k * e if k < math.inf else (wom * 1.0 if e > 0.0 else e * 1.0)
        if om > wom:
            om = wom * 1.0
        alpha = self._alpha_rot
        if alpha < math.inf:
            brake = sqrt(alpha * e)
            if brake < om:
                om = brake * 1.0
        # turn towards the axis end: right (cw, omega < 0) for an evader right of the front
        # end or left of the back end
        omega = (-side if x >= 0.0 else side) * om * away
        if ff != 0.0:  # (FF_SHARE)
            omega += ff
            om = omega if omega > 0.0 else -omega
            if om > wom:
                om = wom * 1.0
                omega = wom * 1.0 if omega > 0.0 else -wom
        b = self.b
        v = side * (self.umax - om * b)
        u1 = v - omega * b
        u2 = v + omega * b
        r = self.r
        self.left = u1 / r
        self.right = u2 / r
        if om * b < 0.5 * self.umax:
            self.code = FORWARD if side > 0.0 else BACKWARD
        else:
            self.code = CW if omega < 0.0 else CCW


#: capture-law name -> what it is; ``build_capture_policy`` is the one factory
CAPTURE_POLICIES = {
    "robust": "latency-compensated continuous law (RobustCapturePolicy): for a real robot",
    "exact": "the thesis's bang-bang law with its sampled-data layers (controller.policies.CapturePolicy)",
}
_EXACT_OPTIONS = {"position_resolution", "heading_resolution", "latency", "steer_band"}
_ROBUST_OPTIONS = {"delay", "accel_max", "tau", "noise", "period", "monitor"}


#: the largest speed ratio Ve/Vp [-] at which the robust law is verified (docs/benchmarks.md: 0.5 to 0.9,
#: the ideal model and every imperfection row that any pursuer measured wins); above it the thesis's
#: law stays the default, unmeasured
ROBUST_VERIFIED_RATIO = 0.9


def default_capture_policy(params) -> str:
    """``"robust"`` where it is verified (Ve/Vp <= :data:`ROBUST_VERIFIED_RATIO`), else ``"exact"``."""
    return "robust" if params.ve_max <= ROBUST_VERIFIED_RATIO * params.vp_max + 1e-12 else "exact"


def build_capture_policy(table, params, time_to_capture=None, options: dict | None = None):
    """The capture policy named by ``options["policy"]`` (default :func:`default_capture_policy`) with
    the rest of ``options`` as its parameters (robust: ``delay`` [s], ``accel_max`` [rad/s^2], ``tau``
    [s], ``noise`` [m], ``period`` [s]; exact: see :class:`controller.policies.CapturePolicy`).

    When the default picks the exact law, the robot's imperfections meant for the robust one are
    not an error: the sensing ``delay`` becomes the exact law's pose ``latency`` [s] (at most the
    0.25 rad of rotation that law's hysteresis models) and the rest is dropped. Unknown names or options raise ``ParameterError``."""
    opts = dict(options or {})
    kind = opts.pop("policy", None)
    if kind is None:
        kind = default_capture_policy(params)
        if kind == "exact":
            delay = opts.get("delay", 0.0)
            opts = {k: v for k, v in opts.items() if k in _EXACT_OPTIONS}
            if delay and "latency" not in opts:
                # the exact law's hysteresis models at most 0.25 rad of rotation in the delay
                opts["latency"] = min(float(delay), 0.25 * params.b / params.vp_max)
    if kind not in CAPTURE_POLICIES:
        raise ParameterError(f"capture policy={kind!r}: unknown (one of: {', '.join(CAPTURE_POLICIES)})")
    allowed = _ROBUST_OPTIONS if kind == "robust" else _EXACT_OPTIONS
    unknown = set(opts) - allowed
    if unknown:
        raise ParameterError(f"capture_options for policy {kind!r}: unknown {sorted(unknown)} "
                             f"(allowed: {sorted(allowed)})")
    if kind == "exact":
        from ..policies import CapturePolicy
        return CapturePolicy(table, params, time_to_capture, **opts)
    period = opts.pop("period", 0.01)
    monitor = opts.pop("monitor", True)
    if not isinstance(monitor, bool):
        raise ParameterError(f"monitor={monitor!r}: must be true or false")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and 0.0 < period <= 0.1):
        raise ParameterError(f"period={period!r}: must be in (0, 0.1] [s]")
    told = {k: opts.get(k, UNDECLARED[k]) for k in UNDECLARED}
    imp = RobotImperfections(**told, undeclared=[k for k in UNDECLARED if k not in opts])
    return RobustCapturePolicy(table, params, time_to_capture, imp, period=period,
                               monitor=monitor)
