"""What the robust capture law measures about the robot (:mod:`controller.capture.robust`, module doc 6):
the evader noise from the filter's residuals, the observation's age from the heading against the wheel
model, the first turn / move from rest, the wheel response windows (a bound too loose or too tight, a lag
too long) and whether the heading follows each command at once; and what each finding changes in the
model (the bound, the lag, the age, the noise's sizes, the ideal robot's hand-over).

:class:`_RobotIdentification` is a mixin of :class:`controller.capture.robust.RobustCapturePolicy` (no
state of its own: the policy's slots); the attributes it uses are annotated on a base the type checkers
alone see (``_PolicyState``: at run time the mixin adds no lookup, layout or per-tick cost).
Its constants are this module's globals (from :mod:`.robust_tuning`): patch them here, not on robust.py.
"""
from __future__ import annotations

import math
from math import sqrt
from typing import TYPE_CHECKING

from .robust_model import RobotImperfections, kalata_gains
from .robust_tuning import (
    BRAKE,
    DELAY_ID_CONTRAST,
    DELAY_ID_EVERY,
    DELAY_ID_MAX,
    DELAY_ID_MIN_S,
    DELAY_ID_POWER,
    DELAY_ID_TC,
    FIRST_ANSWER,
    FIRST_REST,
    LAG_K,
    LAYER,
    MODEL_SUBSTEP,
    NOISE_IDEAL,
    PP_GAIN,
    PROMPT_MAX,
    PROMPT_TOL,
    RESP_FAST,
    RESP_FIRST,
    RESP_IDEAL,
    RESP_MIN,
    RESP_SLOW,
    RESP_WINDOW,
    START_AGE,
    START_DEAD,
    START_DEAD_SHARE,
    START_MOVE,
    START_SHARE,
    START_TURN,
)

_NAN = math.nan


if TYPE_CHECKING:
    class _PolicyState:
        """The policy's state this side reads and writes, for the type checkers only (the policy's slots, set
        in its __init__ / reset; at run time the mixin's base is object: no state, no layout)."""

        imp: RobotImperfections
        wmax: float            # [rad/s] the wheels' top speed (_Policy)
        omega_max: float       # [rad/s] the body's top turn rate
        l2: float              # [m^2] the capture test's squared radius
        pose_t_ns: int         # [ns] the pose's stamp (-1: unknown)
        accel_seen: float      # [rad/s^2]
        delay_seen: float      # [s]
        noise_seen: float      # [m]
        _period: float
        _l: float
        _ve: float
        _ve_delay: float
        _delay: float
        _noise: float
        _tau: float
        _k_tau: float
        _amax: float
        _accel_told: bool
        _alpha_rot: float
        _alpha_real: float
        _r_over_b: float
        _flip_hold: float
        _ideal_ok: bool
        _fa: float
        _fb: float
        _gate: float
        _hyst: float
        _eps: float
        _r2: float
        _ring: list[float]
        _head: int
        _rate_prev: float
        _mrate_prev: float
        _pk: list[float]
        _pr: list[float]
        _st_m: float
        _st_o: float
        _st_on: bool
        _st_mv: list[float]
        _th_prev: float
        _id_m: int
        _id_k: int
        _id_min_n: int
        _id_mod: list[float]
        _id_err: list[float]
        _id_cnt: int
        _id_oacc: float
        _id_macc: float
        _id_head: int
        _id_pow: float
        _id_n: int
        _id_be: float
        _id_best: int
        _id_tot: float
        _id_o: float
        _id_h: int
        _id_w: float
        _id_span: float
        _id_kspan: float
        _id_kmax: int
        _fsg: bool
        _id_t: int
else:
    _PolicyState = object


class _RobotIdentification(_PolicyState):
    """The measurement side of :class:`controller.capture.robust.RobustCapturePolicy` (module doc, 6)."""

    __slots__ = ()

    def _set_noise(self, noise: float) -> None:
        """Everything sized from the evader position noise ``noise`` [m]: the filter's gains and gate,
        the front / back hysteresis, the US boundary layer and the capture margin (configure time,
        and when the measured noise moves; floats only)."""
        self._noise = noise
        alpha, beta = kalata_gains(noise, self._period)
        self._fa = alpha
        self._fb = beta if alpha < 1.0 else 1.0
        self._fsg = False  # the filter compares its least-squares gains with the new ones again
        self._gate = 6.0 * noise  # [m]: a residual beyond it (and two periods of motion) restarts the track
        self._hyst = 3.0 * noise
        # what the prediction cannot know [m]: the evader's turn inside the delay, the noise
        unc = self._ve_delay + 3.0 * noise
        self._eps = LAYER * unc
        # stop only when the estimate is inside the circle by more than it can be wrong: a stop
        # on a wrong "captured" lets an evader at the edge wait there for ever
        lc = self._l - unc
        self.l2 = lc * lc if lc > 0.0 else 0.0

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
        self._id_kspan = -1.0  # the span the ages compared (``_id_kmax``) were counted for
        self._id_kmax = 1
        self._id_t = -1  # the stamp [ns] of the pose that closed the last grid sample
        self._st_m = 0.0
        self._st_o = 0.0
        self._st_on = START_TURN > 0.0
        # the first move from rest (:meth:`_start_move`): the model's travel [m], the first pose's x, y [m], on (1) / off
        if not hasattr(self, "_st_mv"):
            self._st_mv = [0.0] * 5
        for k in range(3):
            self._st_mv[k] = 0.0
        self._st_mv[3] = 1.0 if START_MOVE > 0.0 else 0.0
        self._st_mv[4] = _NAN  # the first pose's heading [rad] until the next pose judged it (:meth:`_first_answer`)

    def _reset_response(self) -> None:
        """The wheel response's state back to rest (:meth:`reset`; the lag back to the declared)."""
        # the turn rates [rad/s] start at rest, the wheel model's and the robot's (a robot that jumps to its
        # full rate inside the first step shows that jump; from NaN it showed none while the model ramped)
        self._rate_prev = 0.0
        self._mrate_prev = 0.0
        # the response windows (module doc, 6) in a list (an array's item is a generic look-up and a new float, 7 %
        # of the step measured; tests/test_robust_alloc.py holds either way): largest model / observed
        # turn-rate change per step this window [rad/s], the same last window, time into it [s], the grid step
        # to judge it with [s] (-1: none due)
        if not hasattr(self, "_pk"):
            self._pk = [0.0] * 8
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
        # the commanded turn rate held over the last period [rad/s]] (a list: see _reset_response)
        if not hasattr(self, "_pr"):
            self._pr = [0.0] * 3
        self._pr[0] = 0.0
        self._pr[1] = 1.0
        self._pr[2] = 0.0
        self._alpha_rot = self._alpha_real

    def _seed_pose(self, xp: float, yp: float, th: float = _NAN) -> None:
        """The first step's position [m]: the first move from rest is measured from it (:meth:`_start_move`); its
        heading ``th`` [rad], the first command's answer (:meth:`_first_answer`)."""
        self._st_mv[1] = xp
        self._st_mv[2] = yp
        self._st_mv[4] = th

    def _first_answer(self, th: float, dt: float, new: bool) -> None:
        """The next pose after the first, the robot's answer to the first command (held ``dt`` [s]; ``th`` [rad] its
        heading; ``new``: a pose not seen before). A command the assumed bound's braking held under the full rate (at least
        FIRST_ANSWER of it) that the heading followed within PROMPT_TOL of the full rate is the ideal robot's (no age, wheels
        at their command at once): its first turn is not braked, as a robot told ideal (the prompt judgement,
        :meth:`_seen_accel`, comes a sample later: the heading's first increment, from the first pose, is not one it sees;
        measured, B told nothing, ideal robot, from (-0.8, -0.9) l: three ticks braked cost 2 % of the value). A robot with
        an age, a lag or a bound shows less at once and keeps the braking (its first ticks as before)."""
        th0 = self._st_mv[4]
        self._st_mv[4] = _NAN
        want = self._pr[2] * dt  # [rad] the first command's turn
        d = th - th0
        if d > math.pi:
            d -= 2.0 * math.pi
        elif d < -math.pi:
            d += 2.0 * math.pi
        full = self.omega_max * dt
        if (new and not self._accel_told and self._ideal_ok and self._amax > 0.0
                and FIRST_ANSWER * full <= (want if want > 0.0 else -want) < (1.0 - PROMPT_TOL) * full
                and (d - want if d > want else want - d) <= PROMPT_TOL * full):
            self._alpha_rot = math.inf  # until the first turn is over (robust.py, _law): then PROMPT_MAX's braking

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
        on, and an undeclared age not yet measured is START_AGE [s] (:meth:`_start_lag`, :meth:`_dead_start`,
        :meth:`_start_move`)."""
        if not self._ideal_ok:
            return
        self._not_ideal()
        if "delay" in self.imp.undeclared and self._delay == 0.0 and not self.delay_seen == self.delay_seen:
            self._use_delay(START_AGE)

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

    def _identify(self, th: float, new: bool, t: int) -> None:
        """Measure the observation's age (module doc, 6) from the observed heading ``th`` [rad]
        (``new``: a pose this step has not seen before; ``t`` [ns]: its stamp, -1 unknown).

        The observed heading's increment over a grid step is compared with the model's increment
        (the wheel model run on the commands) ``k`` grid steps earlier, for every ``k`` up to
        ``DELAY_ID_MAX``; the ``k`` with the least mean squared mismatch is the age, believed once it
        is clearly the best while the robot turns. It replaces an undeclared delay, and a declared
        one that is off by more than half (the prediction then runs too short or too far)."""
        # the model's increments every step, the observed heading's on a new pose only (a repeated one is no zero increment)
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
            self._id_t = t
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
        if self._id_span != self._id_kspan:  # (poses on the loop's grid: once)
            self._id_kspan = self._id_span
            sample = self._id_span * self._period
            self._id_kmax = min(self._id_k, max(1, int(DELAY_ID_MAX / sample + 0.5)))
            self._id_min_n = self._id_kmax + int(DELAY_ID_MIN_S / sample + 0.5)
        K = self._id_kmax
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
        if (self._st_o if self._st_o > 0.0 else -self._st_o) < START_SHARE * m:
            self._late_start()

    def _dead_start(self, m: float) -> None:
        """The first turn's dead time (:data:`START_DEAD`): ``m`` [rad] the model's turn so far; an observed
        turn under START_DEAD_SHARE of it is an observation that old, as :meth:`_start_lag` judges."""
        if (self._st_o if self._st_o > 0.0 else -self._st_o) < START_DEAD_SHARE * m:
            self._late_start()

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
