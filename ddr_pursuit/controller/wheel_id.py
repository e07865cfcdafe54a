"""The wheel response, identified from commanded vs measured wheel speeds (pure: no I/O, no clock).

The drive is modelled as the plant models it: the command ``c`` reaches the wheel after a dead
time ``d`` [s], the wheel speed ``w`` follows it with a first-order lag ``tau`` [s] whose slope
is bounded by ``a`` [rad/s^2]: ``dw/dt = clip((c(t - d) - w) / tau, -a, a)``. Two estimators
run side by side, sample by sample, and never allocate a container:

* **steps**: a command step of at least ``step_min`` [rad/s] from a settled wheel opens an
  episode; the times at which the response covers 10, 20, 50, 80 and 90 % of the step
  (interpolated between samples) tell its shape. A ramp covers 20->50 % as fast as 50->80 %
  (the accel bound is reached: saturated), a pure lag twice as fast (ratio 0.51). A saturated
  step gives ``a`` (the slope from 10 to 50 %), the dead time (where that line leaves the
  start) and ``tau`` from its exponential tail (or only a bound when the ramp hides it); an
  unsaturated one gives ``tau`` (the 20->80 % time / ln 4), the dead time and a lower bound on
  ``a`` (the mean slope from 10 to 50 %). A command that leaves the step ends the episode unused (counted), so does a wheel that
  has not covered the step after ``timeout_s`` (counted: stuck or much slower than asked).
* **ramps** (on line, where steps rarely settle): over windows of a few samples where the
  wheel is far behind its command the wheel's slope is ``min(a, e / tau)``; equal slopes at
  mid and large errors say the bound is reached, and their mean is ``a``.

Each value has a state: :data:`NOT_SEEN`, :data:`BOUND` (only a bound), :data:`ESTIMATED`
(from one episode or unconfirmed ramps) or :data:`CONFIDENT` (``min_episodes`` agreeing).
NaN / inf samples are ignored and counted; nothing here raises after construction.
"""
from __future__ import annotations

import math

from .params import check_positive

__all__ = ["WheelResponseId", "WheelAxisId", "NOT_SEEN", "BOUND", "ESTIMATED", "CONFIDENT", "STATE_NAMES",
           "LEVELS", "tail_time"]

NOT_SEEN, BOUND, ESTIMATED, CONFIDENT = 0, 1, 2, 3
STATE_NAMES = ("not seen", "bound", "estimated", "confident")
#: fractions of a step whose crossing times are recorded [-]
LEVELS = (0.1, 0.2, 0.5, 0.8, 0.9)
_LN4 = math.log(4.0)
_LN125 = math.log(1.25)
#: (t50 - t20) / (t80 - t50): 1 for a ramp through 80 %, 0.51 for a pure lag
_SATURATED_RATIO = 0.66
_LAG_RATIO = 0.62
_IDLE, _HOLD, _EPISODE = 0, 1, 2


def tail_time(x: float) -> float:
    """The 80 -> 90 % time of a saturated step, times its normalised slope ``alpha = a / |S|`` [-], as a
    function of ``x = alpha * tau`` [-] (increasing for x > 0.1; the ramp ends at 1 - x of the step)."""
    if x <= 0.1:
        return 0.1
    if x <= 0.2:
        return 0.2 - x + x * math.log(10.0 * x)
    return x * math.log(2.0)


def _tail_x(f: float) -> float:
    """Inverse of :func:`tail_time` on (0.1, 1] by bisection (fixed 40 halvings, no allocation)."""
    lo, hi = 0.1, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if tail_time(mid) < f:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class _Stat:
    """Running count, mean and spread of one identified value (no container)."""

    __slots__ = ("n", "s", "ss")

    def __init__(self) -> None:
        self.n, self.s, self.ss = 0, 0.0, 0.0

    def add(self, v: float) -> None:
        self.n += 1
        self.s += v
        self.ss += v * v

    @property
    def mean(self) -> float:
        return self.s / self.n if self.n else math.nan

    @property
    def spread(self) -> float:
        """Standard deviation (inf for fewer than two values)."""
        if self.n < 2:
            return math.inf
        m = self.s / self.n
        return math.sqrt(max(self.ss / self.n - m * m, 0.0))

    def agrees(self, rel: float, floor: float) -> bool:
        """Spread within ``rel`` of the mean or within ``floor`` (a value near 0, e.g. a dead time)."""
        return self.spread <= max(rel * abs(self.mean), floor)


class WheelAxisId:
    """One wheel's identifier; :class:`WheelResponseId` runs one per wheel and pools their episodes.

    ``step_min`` [rad/s]: smallest command step used; ``ramp_error`` [rad/s]: the error from which a
    window counts as far behind (the mid bin, twice it the large bin); ``settle_s`` [s] a command must be
    held before a step counts; ``timeout_s`` [s] for a step to be covered; ``window`` samples per ramp window.
    """

    __slots__ = ("step_min", "ramp_error", "settle_s", "timeout_s", "window", "noise_k", "state", "c_hold",
                 "t_hold", "wf", "sigma", "_t_prev", "_m_prev", "t0", "w0", "c1", "S", "_p_prev", "_next", "tc",
                 "rt", "rm", "re", "rk", "rsign", "rfirst", "ramp_mid", "ramp_big", "results", "samples", "rejected", "dt_s")

    def __init__(self, step_min: float, ramp_error: float, *, settle_s: float = 0.3, timeout_s: float = 3.0,
                 window: int = 4, noise_k: float = 10.0, dt_s: float = 0.01) -> None:
        self.step_min = check_positive("step_min", step_min)
        self.ramp_error = check_positive("ramp_error", ramp_error)
        self.settle_s = check_positive("settle_s", settle_s)
        self.timeout_s = check_positive("timeout_s", timeout_s)
        self.window = max(2, int(window))
        self.noise_k = float(noise_k)
        self.dt_s = check_positive("dt_s", dt_s)
        self.tc = [math.nan] * len(LEVELS)     # crossing times of the open episode [s]
        self.ramp_mid, self.ramp_big = _Stat(), _Stat()
        #: per finished episode, pooled by the owner: [kind, d, tau, a, bound] overwritten in place
        self.results = [0, math.nan, math.nan, math.nan, math.nan]
        self.samples = 0
        #: rejections by reason: nan (a non-finite sample), time (not after the last), interrupted (the command
        #: left the step), timeout (not covered in time: stuck or slow), unsettled, mixed (shape neither), too_small
        self.rejected = dict.fromkeys(("nan", "time", "interrupted", "timeout", "unsettled", "mixed", "too_small"), 0)
        self.reset()

    def reset(self) -> None:
        """Forget the open episode and the hold (the pooled estimates stay with the owner)."""
        self.state = _IDLE
        self.c_hold = self.t_hold = self.wf = math.nan
        self.sigma = 0.0
        self._t_prev = self._m_prev = math.nan
        self.t0 = self.w0 = self.c1 = self.S = self._p_prev = math.nan
        self._next = 0
        self.rt = self.rm = math.nan
        self.re = 0.0
        self.rk = 0
        self.rsign = 0.0
        self.rfirst = True

    def update(self, t: float, c: float, m: float) -> int:
        """Take the command ``c`` [rad/s] and measurement ``m`` [rad/s] at time ``t`` [s]; returns 1 when
        an episode finished with a result in :attr:`results`, else 0."""
        if not (math.isfinite(t) and math.isfinite(c) and math.isfinite(m)):
            self.rejected["nan"] += 1
            return 0
        if t <= self._t_prev:  # a repeated or earlier stamp carries no new slope (NaN compares False)
            self.rejected["time"] += 1
            return 0
        self.samples += 1
        self._ramp(t, c, m)
        done = 0
        if self.state == _EPISODE:
            done = self._episode(t, c, m)
        else:
            done = self._hold(t, c, m)  # a step covered at its first sample finishes here too
        self._t_prev, self._m_prev = t, m
        return done

    # -- settled holds and the step that opens an episode -----------------------------------------
    def _hold(self, t: float, c: float, m: float) -> int:
        ch = self.c_hold
        if ch == ch and abs(c - ch) >= self.step_min and self.state == _HOLD:
            return self._open(t, c, m)
        if not ch == ch or abs(c - ch) > 0.25 * self.step_min:
            self.state, self.c_hold, self.t_hold, self.wf, self.sigma = _HOLD, c, t, m, 0.0
            return 0
        if t - self.t_hold >= 0.5 * self.settle_s and self._m_prev == self._m_prev:
            # noise from successive differences once the wheel should have settled [rad/s]
            dm = (m - self._m_prev) * 0.7071067811865476
            self.sigma = math.sqrt(0.9 * self.sigma * self.sigma + 0.1 * dm * dm)
        self.wf += 0.2 * (m - self.wf)
        return 0

    def _open(self, t: float, c: float, m: float) -> int:
        S = c - self.wf
        rej = self.rejected
        if t - self.t_hold < self.settle_s or abs(self.wf - self.c_hold) > 0.1 * abs(c - self.c_hold):
            rej["unsettled"] += 1
        elif abs(S) < self.noise_k * self.sigma or abs(S) < 0.5 * self.step_min:
            rej["too_small"] += 1
        else:
            self.state, self.t0, self.w0, self.c1, self.S = _EPISODE, self._t_prev, self.wf, c, S
            self._p_prev, self._next = 0.0, 0
            tc = self.tc
            for i in range(len(tc)):
                tc[i] = math.nan
            return self._episode(t, c, m)
        self.state, self.c_hold, self.t_hold, self.wf, self.sigma = _HOLD, c, t, m, 0.0
        return 0

    # -- the open episode -------------------------------------------------------------------------
    def _episode(self, t: float, c: float, m: float) -> int:
        S = self.S
        if abs(c - self.c1) > 0.1 * abs(S):
            self.rejected["interrupted"] += 1
            self._close(t, c, m)
            return 0
        p = (m - self.w0) / S
        tc, n = self.tc, len(LEVELS)
        pp, tp = self._p_prev, self._t_prev
        first = self._next
        while self._next < n and p >= LEVELS[self._next]:
            lv = LEVELS[self._next]
            tc[self._next] = tp + (lv - pp) / (p - pp) * (t - tp) if p > pp else t
            self._next += 1
        self._p_prev = p
        if self._next == n:
            ok = self._within_one_sample(t - tp) if first == 0 else self._analyse()
            self._close(t, c, m)
            return ok
        if t - self.t0 > self.timeout_s:
            self.rejected["timeout"] += 1
            self._close(t, c, m)
        return 0

    def _close(self, t: float, c: float, m: float) -> None:
        self.state, self.c_hold, self.t_hold, self.wf, self.sigma = _HOLD, c, t, m, 0.0

    def _within_one_sample(self, dt: float) -> int:
        """A step covered from 0 to 90 % between two samples ``dt`` [s] apart: no shape to read, only bounds
        (the pure-lag kind: ``a`` at least ``|S| / dt``, ``tau`` under one sample, no dead time) -> 1."""
        res = self.results
        res[0], res[1], res[2], res[3], res[4] = 2, math.nan, 0.0, math.nan, abs(self.S) / dt
        return 1

    def _analyse(self) -> int:
        """The finished episode's shape -> :attr:`results` = [kind, d, tau, a, bound]; 1 if usable.

        kind 1 saturated (a, d, tau or its upper bound), kind 2 a pure lag (tau, d, a's lower bound)."""
        t0, S, tc, res = self.t0, abs(self.S), self.tc, self.results
        t10, t20, t50, t80, t90 = tc[0] - t0, tc[1] - t0, tc[2] - t0, tc[3] - t0, tc[4] - t0
        if not (t80 > t50 > t20 > t10):
            self.rejected["mixed"] += 1
            return 0
        r = (t50 - t20) / (t80 - t50)
        if r >= _SATURATED_RATIO:
            alpha = 0.4 / (t50 - t10)  # [1/s]: the ramp's slope over the step
            f = alpha * (t90 - t80)
            res[0], res[1], res[3] = 1, t10 - 0.1 / alpha, alpha * S
            res[2] = res[4] = math.nan
            if f > 0.115:
                res[2] = _tail_x(f) / alpha
            elif t90 - t80 >= 4.0 * self.dt_s:  # the ramp runs (almost) to 90 %, over enough samples to say
                res[4] = _tail_x(0.13) / alpha  # so: only an upper bound on the lag (kept on the safe side)
            return 1
        if r <= _LAG_RATIO:
            tau = (t80 - t20) / _LN4
            # the mean slope seen from 10 to 50 % is one the drive reached: a lower bound on its accel bound
            res[0], res[1], res[2], res[3], res[4] = 2, t20 - _LN125 * tau, tau, math.nan, 0.4 * S / (t50 - t10)
            return 1
        self.rejected["mixed"] += 1
        return 0

    # -- ramps far behind the command ---------------------------------------------------------------
    def _ramp(self, t: float, c: float, m: float) -> None:
        e = c - m
        big = abs(e) >= self.ramp_error and abs(e) >= self.noise_k * self.sigma
        sign = 1.0 if e > 0 else -1.0
        if not big or (self.rk and sign != self.rsign):
            self.rk = 0
            if not big:
                return
        if self.rk == 0:
            self.rt, self.rm, self.re, self.rk, self.rsign, self.rfirst = t, m, 0.0, 1, sign, True
            return
        self.re += abs(e)
        self.rk += 1
        if self.rk > self.window:
            if not self.rfirst:  # the first window of a run may hold the dead time: not a slope of the wheel
                slope = sign * (m - self.rm) / (t - self.rt)
                (self.ramp_big if self.re / (self.rk - 1) >= 2.0 * self.ramp_error else self.ramp_mid).add(slope)
            self.rt, self.rm, self.re, self.rk, self.rfirst = t, m, 0.0, 1, False


class WheelResponseId:
    """Both wheels' response, pooled: feed :meth:`update` each tick, read :meth:`estimate`.

    ``wheel_rate_max`` [rad/s] scales the defaults: steps of at least 3 % of it count, ramp windows from
    10 % of it behind the command. ``min_episodes``: agreeing episodes (relative spread under
    ``max_spread``) for :data:`CONFIDENT`. ``dt_s`` [s] the expected sample period (ramp windows of
    about 40 ms). Raises ParameterError for a bad argument (configure time only).
    """

    __slots__ = ("axes", "min_episodes", "max_spread", "d", "tau", "accel", "tau_bound", "accel_bound",
                 "episodes", "_w")

    def __init__(self, wheel_rate_max: float, *, dt_s: float = 0.01, step_min_fraction: float = 0.03,
                 ramp_fraction: float = 0.1, settle_s: float = 0.3, timeout_s: float = 3.0, min_episodes: int = 3,
                 max_spread: float = 0.15) -> None:
        w = check_positive("wheel_rate_max", wheel_rate_max)
        window = max(2, int(round(0.04 / check_positive("dt_s", dt_s))))
        self.axes = tuple(WheelAxisId(step_min_fraction * w, ramp_fraction * w, settle_s=settle_s, timeout_s=timeout_s,
                                      window=window, dt_s=dt_s) for _ in (0, 1))
        self.min_episodes, self.max_spread = max(1, int(min_episodes)), float(max_spread)
        self.d, self.tau, self.accel = _Stat(), _Stat(), _Stat()
        self.tau_bound = math.inf    # smallest upper bound on tau seen [s]
        self.accel_bound = 0.0       # largest lower bound on the accel bound seen [rad/s^2]
        self.episodes = 0
        self._w = w

    def update(self, t: float, cmd_left: float, cmd_right: float, meas_left: float, meas_right: float) -> None:
        """One tick: commanded and measured wheel speeds [rad/s] at time ``t`` [s]; NaN ignored, counted."""
        for i in (0, 1):
            ax = self.axes[i]
            if ax.update(t, cmd_left if i == 0 else cmd_right, meas_left if i == 0 else meas_right):
                self._pool(ax.results)

    def _pool(self, res) -> None:
        self.episodes += 1
        if res[1] == res[1]:
            self.d.add(res[1])
        dt = self.axes[0].dt_s
        if res[2] == res[2]:
            if res[2] >= dt:
                self.tau.add(res[2])
            elif dt < self.tau_bound:  # a lag under one sample period is not resolved: only a bound
                self.tau_bound = dt
        if res[0] == 1:
            self.accel.add(res[3])
            if res[4] == res[4] and res[4] < self.tau_bound:
                self.tau_bound = res[4]
        elif res[4] > self.accel_bound:
            self.accel_bound = res[4]

    # -- reading ------------------------------------------------------------------------------------
    def _state(self, st: _Stat, bound: bool, floor: float = 0.0) -> int:
        if st.n >= self.min_episodes and st.agrees(self.max_spread, floor):
            return CONFIDENT
        if st.n:
            return ESTIMATED
        return BOUND if bound else NOT_SEEN

    def _ramp_accel(self) -> tuple[float, int]:
        """The accel bound from ramps far behind the command [rad/s^2] and its state."""
        # the wheel with more windows speaks (both wheels share the drive model; no pooling container)
        l, r = self.axes
        mid = l.ramp_mid if l.ramp_mid.n >= r.ramp_mid.n else r.ramp_mid
        big = l.ramp_big if l.ramp_big.n >= r.ramp_big.n else r.ramp_big
        n = mid.n + big.n
        if n == 0:
            return math.nan, NOT_SEEN
        mean = (mid.s + big.s) / n
        if mid.n >= 3 and big.n >= 3 and mid.mean > 0 and 0.8 * mid.mean < big.mean < 1.25 * mid.mean:
            return mean, CONFIDENT if n >= 4 * self.min_episodes else ESTIMATED
        return max(mid.mean if mid.n else 0.0, big.mean if big.n else 0.0), BOUND

    @property
    def accel_max(self) -> float:
        """Best accel bound [rad/s^2] (steps first, then ramps); NaN when not identified (no allocation)."""
        if self.accel.n:
            return self.accel.mean
        a, st = self._ramp_accel()
        return a if st >= ESTIMATED else math.nan

    @property
    def accel_state(self) -> int:
        st = self._state(self.accel, self.accel_bound > 0.0)
        return st if st >= ESTIMATED else max(st, self._ramp_accel()[1])

    def estimate(self) -> dict:
        """The current estimate, for the run record, the status and the bring-up (allocates: not per tick).

        ``dead_time`` [s], ``motor_lag`` [s], ``max_wheel_accel`` [rad/s^2] (NaN if not identified),
        their states (:data:`STATE_NAMES`), ``motor_lag_max`` [s] / ``max_wheel_accel_min`` [rad/s^2]
        bounds (inf / 0 if none), ``episodes``, ``samples`` and the rejections by reason."""
        a_ramp, st_ramp = self._ramp_accel()
        st_a = self._state(self.accel, self.accel_bound > 0.0)
        a = self.accel.mean
        if st_a < ESTIMATED and st_ramp >= ESTIMATED:
            a, st_a = a_ramp, st_ramp
        a_min = self.accel_bound
        if st_ramp == BOUND and a_ramp == a_ramp:
            a_min = max(a_min, a_ramp)
        rej = dict.fromkeys(self.axes[0].rejected, 0)
        for ax in self.axes:
            for k, v in ax.rejected.items():
                rej[k] += v
        return {
            "dead_time": self.d.mean, "dead_time_state": STATE_NAMES[self._state(self.d, False, self.axes[0].dt_s)],
            "motor_lag": self.tau.mean,
            "motor_lag_state": STATE_NAMES[self._state(self.tau, self.tau_bound < math.inf)],
            "motor_lag_max": self.tau_bound,
            "max_wheel_accel": a, "max_wheel_accel_state": STATE_NAMES[st_a], "max_wheel_accel_min": a_min,
            "episodes": self.episodes, "samples": self.axes[0].samples + self.axes[1].samples, "rejected": rej,
        }
