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
   is not the ideal one; a first command the assumed bound braked that the next pose shows followed at once is
   not braked at all until that first turn is over (:data:`FIRST_ANSWER`, :data:`PROMPT_K`). Missing keys get :data:`UNDECLARED`'s values, and an
   undeclared robot is played as ideal (the exact law near the axis, once a few samples measured the
   noise) until a stall, a measured noise or a burst of wheel reversals says otherwise.

``code`` is the nearest bang-bang command (forward / backward while the turn is
below half the maximum rate, else cw / ccw), so summaries and telemetry keep their
names; ``ttc`` [s] the table's value at the predicted state.

Files: this one holds the law (1-5: the prediction, the continuous turn, the axis zone, the monitor and
its pursuit); :mod:`.robust_ident` what is measured about the robot (6, a mixin of the policy);
:mod:`.robust_model` the imperfections, the filter's gains, region I's tables and the wheel model;
:mod:`.robust_tuning` every tuning constant with why it has its value; :mod:`.choice` which capture law
a game gets (the factory, :func:`build_capture_policy`, is here, beside the law it builds). Every name
keeps its place here too (``robust.NAME``); a constant patched here changes the methods of this file,
one the identification reads is patched on :mod:`.robust_ident`.
"""
from __future__ import annotations

import math
from math import atan2, cos, exp, sin, sqrt

from ..errors import ParameterError
from ..policies import CODE_CAPTURED, CapturePolicy, _Policy
from ..wheels import BACKWARD, CCW, CW, FORWARD, STOP
from .choice import _EXACT_OPTIONS, _ROBUST_OPTIONS, CAPTURE_POLICIES, ROBUST_VERIFIED_RATIO, default_capture_policy
from .layer import us_band_for
from .robust_ident import _RobotIdentification
from .robust_model import RobotImperfections, _halfwidth_levels, _wheel, kalata_gains, region1_halfwidths

# every tuning constant stays readable as robust.NAME (those the methods here read patchable here too)
from .robust_tuning import *  # noqa: F403
from .robust_tuning import (
    APEX_ARC,
    APEX_MARGIN,
    APEX_PERIODS,
    APEX_ZONE,
    BRAKE,
    DELAY_ID_EVERY,
    DELAY_ID_GRID,
    DELAY_ID_MAX,
    DELAY_ID_MIN_S,
    EXACT_EVERYWHERE_RATIO,
    FALLBACK_FORGET,
    FALLBACK_HOLD,
    FALLBACK_HOLD_MAX,
    FASTER_ON_US,
    FASTER_US_SHARE,
    FF_BIAS,
    FF_CLOSING,
    FF_SHARE,
    HW_BINS,
    LAG_K,
    MODEL_SUBSTEP,
    MON_MAX_RATIO,
    MON_NEAR,
    MON_NEAR_WINDOWS,
    MON_PROGRESS,
    MON_WINDOW,
    NOISE_EVERY,
    NOISE_IDEAL,
    NOISE_JUMP,
    NOISE_MIN_N,
    NOISE_TC,
    PP_END_HYST,
    PP_GAIN,
    PROMPT_K,
    PROMPT_MAX,
    REV_LATCH,
    REV_TC,
    SAMPLED_K,
    SPEED_LEVELS,
    SPEED_RISE,
    SPEED_TC,
    UNDECLARED,
    WINDOW_TOL,
    ZONE_CLOSING,
    ZONE_K,
)

__all__ = ["RobustCapturePolicy", "RobotImperfections", "region1_halfwidths", "kalata_gains", "build_capture_policy",
           "default_capture_policy", "ROBUST_VERIFIED_RATIO"]

_NAN = math.nan
_HALF_PI = 0.5 * math.pi


class RobustCapturePolicy(_RobotIdentification, _Policy):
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
                 "_pose_at", "_ev_seen", "_id_span", "_id_t", "_id_be", "_id_best", "_id_tot", "_side_t", "_flip_hold", "_mrate_prev", "_pk", "_tau", "_id_o", "_id_h", "_id_w", "_ff_on", "_ff_sx", "_pr", "_cum", "_pn", "_fsg", "_id_kspan", "_id_kmax", "_lev_up",
                 "_hk", "_hk_new", "_hk_t", "_hk_now", "_hk_last", "_hk_due")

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
        self._id_mod = [0.0] * (self._id_k + 1 + DELAY_ID_EVERY)  # (lists, not arrays, on the hot path: see _reset_response)
        self._id_err = [0.0] * (self._id_k + 1)
        rho_max = float(getattr(table, "half_width", 0.0)) or 3.0 * (params.l + params.b)
        band = float(getattr(table, "us_band", 0.0))
        # region I for the assumed evader and for faster ones (the straight set shrinks with Ve):
        # the policy uses the one for the speed it sees, so a faster evader than assumed cannot
        # sit at the edge of a region I that is not one (measured: it circles at 1.23 l for ever)
        hw = _halfwidth_levels(params, rho_max, band, APEX_PERIODS * params.vp_max * float(period) / params.b)
        self._hw = tuple(hw)
        self._nlev = len(hw) // (HW_BINS + 1)
        self._lev_up = tuple(SPEED_LEVELS[i] * 1.02 for i in range(self._nlev))  # a level's seen speed ratio [-] to go above it
        self._nhw = HW_BINS
        self._inv_hw = HW_BINS / rho_max
        self._ve = params.ve_max
        self._band = band * 1.0001
        self._size_history(imp.delay)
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
        self._y_c = tuple(params.l * params.vp_max * (1.0 + APEX_MARGIN) / (params.ve_max * SPEED_LEVELS[i]) for i in range(self._nlev))
        self._us_k = math.tan(max(us_band_for(params, float(period)), band))
        self._exact = CapturePolicy(table, params, None)
        self._apex_k = math.tan(APEX_ZONE)
        # a real robot's axis zone only where the US closes slowly at y_c (below ZONE_CLOSING Vp):
        # elsewhere the continuous law is faster (measured: b = 0.25 with a 50 ms lag at Ve/Vp = 0.6,
        # 1.10 without the zone against 1.22 with it)
        self._zone_on = tuple((1 if params.vp_max - params.ve_max * m * math.sqrt(1.0 + (params.b / y) ** 2)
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
        self._init_housekeep()
        super().__init__(params.vp_max, params.r)  # last: it calls reset()

    def _init_housekeep(self) -> None:
        """The inputs of the last command's measurements (:meth:`housekeep`), none due (configure time)."""
        self._hk = [0.0, 0.0, 0.0]  # the pose: x, y [m], heading [rad]
        self._hk_due = False
        self._hk_new = False        # a pose not seen before
        self._hk_t = -1             # its stamp [ns]
        self._hk_now = 0            # the command's now [ns]
        self._hk_last: int | None = None  # the tick before it [ns]

    def _size_history(self, delay: float) -> None:
        """The motion history for a delay up to ``delay`` [s] (and the ages measured) at 1 kHz (configure time)."""
        # (dt [s], ds [m], dth [rad]) per period, newest at _head
        self._cap = max(8, int(math.ceil(max(delay, DELAY_ID_MAX) / 0.001)) + 4)
        self._ring = [0.0] * (3 * self._cap)
        # and the modelled motion summed since reset, at each slot's end: (time [s], heading [rad], x, y [m]) in
        # the model's own frame; a window of it is one difference, not a walk of its periods (the step's cost)
        self._cum = [0.0] * (4 * self._cap)

    def reset(self) -> None:
        if self._hk_due:
            self.housekeep()  # the last tick's measurements first, as an unsplit step made them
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
        self._fsg = False  # the steady gains in use (:meth:`_filter`; cleared when they change)
        self._fx = self._fy = self._fvx = self._fvy = _NAN
        self._ft = 0
        self._wl = 0.0
        self._wr = 0.0
        self._head = 0
        self._count = 0
        self._pn = 1  # the last prediction's periods (the next one's first guess)
        if hasattr(self, "_cum"):
            cum = self._cum
            cum[0] = cum[1] = cum[2] = cum[3] = 0.0  # slot 0 starts the sums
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
        j = 4 * self._head
        k = (self._head + 1) % self._cap
        ring = self._ring
        ds = 0.5 * (il + ir)
        dth = (ir - il) / (2.0 * self.b)
        ring[3 * k] = dt
        ring[3 * k + 1] = ds
        ring[3 * k + 2] = dth
        cum = self._cum
        h0 = cum[j + 1]
        a = h0 + 0.5 * dth
        i = 4 * k
        cum[i] = cum[j] + dt
        cum[i + 1] = h0 + dth
        cum[i + 2] = cum[j + 2] + ds * cos(a)
        cum[i + 3] = cum[j + 3] + ds * sin(a)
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
            self._fsg = False
            if n > 0 and r2 > (g + NOISE_JUMP) ** 2:
                self._mon_ns = -1  # a new target: the progress monitor starts again
            return
        n += 1
        if self._fsg:  # (the least-squares gain only falls with n: below alpha once, below it from then on)
            a = self._fa * 1.0
            b = self._fb * 1.0
        else:
            a = 2.0 * (2 * n - 1) / (n * (n + 1))
            b = 6.0 / (n * (n + 1))
            if a <= self._fa:
                a = self._fa * 1.0  # fresh floats on both branches (see _law)
                b = self._fb * 1.0
                self._fss = True
                self._fsg = True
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
        up = self._lev_up
        n = self._nlev - 1
        while lev < n and up[lev] < ratio:
            lev += 1
        self._lev = lev

    def _predict_pose(self, xp: float, yp: float, th: float, age: float = 0.0) -> None:
        """Pose ``delay`` plus ``age`` [s] (since the step that first saw it: a loop faster than its poses
        repeats one) after the observed one [m, m, rad] into ``_px, _py, _pth``, from the modelled motion
        since then (slots, not a tuple: nothing built per tick). The window's oldest period counts in
        part; the others are one difference of the running sums (``_cum``), turned onto the pose."""
        left = self._delay + age
        count = self._count
        if left > 0.0 and count > 0:
            ring = self._ring
            cum = self._cum
            cap = self._cap
            head = self._head
            t = cum[4 * head]
            n = self._pn if self._pn <= count else count
            o = head - n + 1
            if o < 0:
                o += cap
            dt = ring[3 * o]
            rest = left - (t - cum[4 * o] + dt)  # the window's time beyond n periods [s]
            if rest > WINDOW_TOL or (n > 1 and left - (t - cum[4 * o]) <= WINDOW_TOL):  # (n - 1 would span it)
                n = self._window(left, count, n, o, t)  # (not the last step's periods)
                o = head - n + 1
                if o < 0:
                    o += cap
                dt = ring[3 * o]
                rest = left - (t - cum[4 * o] + dt)
            self._pn = n
            frac = 1.0 if rest >= -WINDOW_TOL else 1.0 + rest / dt  # the part of the oldest one inside it
            ds = ring[3 * o + 1] * frac
            dth = ring[3 * o + 2] * frac
            a = th + 0.5 * dth
            xp += ds * cos(a)
            yp += ds * sin(a)
            th += dth
            if n > 1:
                o *= 4
                h0 = cum[o + 1]
                dx = cum[4 * head + 2] - cum[o + 2]
                dy = cum[4 * head + 3] - cum[o + 3]
                a = th - h0
                c = cos(a)
                s = sin(a)
                xp += c * dx - s * dy
                yp += s * dx + c * dy
                th += cum[4 * head + 1] - h0
        self._px = xp
        self._py = yp
        self._pth = th

    def _window(self, left: float, count: int, n: int, o: int, t: float) -> int:
        """The fewest periods back from the newest that span ``left`` [s] (all ``count`` of them if they do not),
        searched from ``n`` periods (the last prediction's: the same, or one more or less, per step), whose oldest
        is slot ``o``, the newest ending at ``t`` [s] of the running sums."""
        cum = self._cum
        ring = self._ring
        cap = self._cap
        if left - (t - cum[4 * o] + ring[3 * o]) > WINDOW_TOL:
            while n < count:
                n += 1
                o = o - 1 if o > 0 else cap - 1
                if left - (t - cum[4 * o] + ring[3 * o]) <= WINDOW_TOL:
                    break
            return n
        while n > 1 and left - (t - cum[4 * o]) <= WINDOW_TOL:  # (n - 1 periods span it)
            o = o + 1 if o < cap - 1 else 0
            n -= 1
        return n

    def step(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        """One tick: :meth:`command`, then :meth:`housekeep` (for callers that do not split the two)."""
        self.command(xp, yp, th, xe, ye, vx, vy, now_ns)
        self.housekeep()

    def command(self, xp, yp, th, xe, ye, vx, vy, now_ns) -> None:
        """The wheel command for the observation ``(xp, yp, th)`` [m, m, rad], evader ``(xe, ye)`` [m] (velocity
        ``(vx, vy)`` [m/s], NaN: none) at ``now_ns`` [ns] into ``left``, ``right`` [rad/s], ``code``, ``ttc`` [s].

        What the law measures from this tick (the wheel reversals, the observation's age, the wheel response,
        the noise) is :meth:`housekeep`'s, run once the command is out (the loop's ``after_update``): it only
        shapes the next tick's command, so it need not stand between an observation and its command. A caller
        that does not call it gets it here, before this tick's work, in the same order."""
        if self._hk_due:
            self.housekeep()
        last = self._last_ns
        t = self.pose_t_ns
        new = t < 0 or t != self._pose_seen  # a loop faster than its poses repeats one: no new observation
        if new:
            self._pose_seen = t
            self._pose_at = now_ns
        if self._pk[5] > 0.0:
            self._judge_response()
        self._pr[2] = 0.5 * (self.right - self.left) * self._r_over_b  # the turn rate held until now [rad/s]
        if self._st_mv[4] == self._st_mv[4] and last is not None and now_ns > last:
            self._first_answer(th, (now_ns - last) * 1e-9, new)
        self._step(xp, yp, th, xe, ye, vx, vy, now_ns)
        hk = self._hk
        hk[0] = xp
        hk[1] = yp
        hk[2] = th
        self._hk_new = new
        self._hk_t = t  # (the loop writes the next tick's stamp before the next command)
        self._hk_now = now_ns
        self._hk_last = last
        self._hk_due = True

    def housekeep(self) -> None:
        """The measurements of the last :meth:`command`'s tick (see there); nothing when none is due."""
        if not self._hk_due:
            return
        self._hk_due = False
        last = self._hk_last
        now_ns = self._hk_now
        hk = self._hk
        if last is not None and now_ns > last:
            self._watch((now_ns - last) * 1e-9)
            self._identify(hk[2], self._hk_new, self._hk_t)
            if self._st_mv[3] > 0.0:
                self._start_move(hk[0], hk[1])
            if self._r2_n >= NOISE_MIN_N and (now_ns - self._noise_ns) * 1e-9 >= NOISE_EVERY:
                self._noise_ns = now_ns
                self._measure_noise()
        elif last is None:
            self._seed_pose(hk[0], hk[1], hk[2])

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

    def tell(self, *, accel_max: float | None = None, delay: float | None = None) -> None:
        """Declare what a measurement outside the law found: the wheel acceleration bound ``accel_max``
        [rad/s^2] (e.g. the autopilot's own limit read at connect, or a bring-up step response) and the
        observation's age ``delay`` [s] (e.g. measured from honest stamps). None leaves a value as it
        is. The values count as declared from now on and survive :meth:`reset`. Configure time only
        (at connect, never per tick): it allocates. Raises ``ParameterError`` on a value out of range."""
        if self._hk_due:
            self.housekeep()  # (the last tick's measurements come first, as in an unsplit step)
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
        if self._handover and self._ideal_ok:  # every tick: the exact law's layer and hysteresis state stay current
            # (not once the robot showed it is not the ideal one: nothing reads the exact law again until reset)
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
            if self._alpha_rot == math.inf and self._alpha_real < math.inf:
                self._alpha_rot = PROMPT_MAX * self._alpha_real  # the first turn is over (_first_answer)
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
        if self._alpha_rot == math.inf and self._alpha_real < math.inf and not zone and self.noise_seen <= NOISE_IDEAL:
            sk = PROMPT_K  # the first turn of a robot shown ideal (_first_answer): no age to damp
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
        elif e <= 0.0 and self._alpha_real < math.inf:
            self._alpha_rot = PROMPT_MAX * self._alpha_real  # the first turn is over: brake as seen, capped (_first_answer)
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
