"""The pursuit controller: lifecycle, modes, inputs, safety gates, wheel command.

Lifecycle (ros2_control style)::

    UNCONFIGURED --configure()--> INACTIVE --activate()--> ACTIVE
         ^                          |  ^                     |
         +------(reconfigure)-------+  +----deactivate()-----+

* ``configure()`` validates the parameters (one robot for every mode), builds
  the games and the capture partition table (or takes prebuilt ones), and
  allocates every buffer. The only place that may be slow.
* ``activate(sink=None)`` binds the output sink ``sink(left, right)`` [rad/s]
  and resets the state to "no valid input yet" (NaN).
* ``read_inputs()`` / ``update(now_ns)`` / ``write_outputs()`` are the three
  stages of a cycle (:class:`controller.rate.RateRunner` calls them). They
  allocate nothing that survives the call. ``update`` never raises once
  active: any exception becomes a zero command, ``faults += 1`` and
  ``reason = REASON_EXCEPTION``. ``write_outputs`` ends with ``after_update()``:
  the policy's measurements of the tick (the robust capture law's ``housekeep``),
  once the command is out; a caller with its own send calls it after the send.
* ``deactivate()`` commands zero exactly once through the sink and resets.

Calling a method in the wrong state raises :class:`~controller.errors.LifecycleError`
(that includes ``update`` before ``activate``: a wiring bug, not a runtime fault).

Inputs arrive through single-slot :class:`LatestBox` es written by I/O threads:
``pose_box`` (xp [m], yp [m], theta [rad]), ``evader_box`` (xe [m], ye [m]) or,
with ``source="relative"``, ``relative_box`` (range [m], bearing [rad] CCW from
the pursuer heading), each with a timestamp [ns] on the loop's monotonic clock.
"""
from __future__ import annotations

import math
from array import array
from math import cos, sin

from .boxes import LatestBox
from .configure import build_policies as _build_policies
from .configure import mode_index as _mode_index
from .configure import validate as _validate
from .errors import LifecycleError, ParameterError
from .estimator import AlphaBetaEstimator
from .policies import CODE_CAPTURED, CODE_NONE
from .status import (  # noqa: F401
    ACTIVE,
    COUNTER_NAMES,
    INACTIVE,
    MODE_BAND,
    MODE_CAPTURE,
    MODE_NAMES,
    MODE_TRACK,
    REASON_BAD_OUTPUT,
    REASON_CLOCK,
    REASON_ESTIMATING,
    REASON_EXCEPTION,
    REASON_INACTIVE,
    REASON_MODE_CHANGE,
    REASON_NAMES,
    REASON_NO_INPUT,
    REASON_OK,
    REASON_STALE,
    STATE_NAMES,
    UNCONFIGURED,
    ControllerStatus,
)

__all__ = [
    "LatestBox", "PursuitController", "ControllerStatus",
    "MODE_TRACK", "MODE_BAND", "MODE_CAPTURE", "MODE_NAMES",
    "UNCONFIGURED", "INACTIVE", "ACTIVE", "STATE_NAMES",
    "REASON_OK", "REASON_NO_INPUT", "REASON_STALE", "REASON_ESTIMATING", "REASON_MODE_CHANGE",
    "REASON_EXCEPTION", "REASON_BAD_OUTPUT", "REASON_CLOCK", "REASON_INACTIVE", "REASON_NAMES",
]

def _finite(a: float) -> bool:
    return a - a == 0.0


class PursuitController:
    """Fixed-rate pursuit controller for one differential-drive robot.

    Parameters
    ----------
    mode : str
        Initial mode: ``"track"`` (chapter 3), ``"band"`` (chapter 4) or ``"capture"`` (chapter 6).
    capture, track, band : CaptureParams, TrackParams, BandParams, optional
        Parameters of each mode to make available. They must describe one
        robot (same ``vp_max`` [m/s], ``b`` [m], ``r`` [m]).
    capture_table : object with ``control(x, y) -> int``, optional
        A prebuilt (or loaded) :class:`controller.capture.CapturePolicyTable` for ``capture``
        (a table built for other parameters is a ``TableMismatchError``);
        otherwise ``configure()`` builds one with ``table_kwargs``.
    track_game : object with ``wheel_speeds(theta, phi, vx, vy)``, optional
        Prebuilt :class:`controller.track.TrackingGame`.
    band_strategy : object, optional
        Prebuilt :class:`controller.band.BandStrategy`; otherwise built with ``band_kwargs``.
    capture_options : dict, optional
        ``policy``: ``"robust"`` (default, :class:`controller.capture.robust.RobustCapturePolicy`, for a
        real robot: its sensing ``delay`` [s], wheel ``accel_max`` [rad/s^2], motor lag ``tau`` [s],
        evader-position ``noise`` [m] and loop ``period`` [s]; 0 = ideal) or ``"exact"`` (the thesis's
        bang-bang law, :class:`controller.policies.CapturePolicy`: hysteresis sizing
        ``position_resolution`` [m], ``heading_resolution`` [rad] and ``latency`` [s] of the pose;
        ``steer_band`` [-], arcs instead of in-place rotations near the y-axis). Chosen by
        :func:`controller.capture.robust.build_capture_policy`.
    input_timeout_s : float
        An input older than this [s] (or stamped more than this in the future of
        ``now_ns``: a clock mismatch) commands zero; 0 disables the check.
    source : str
        ``"global"`` (pose + evader position) or ``"relative"`` (range/bearing;
        the pose is still needed in track and band to estimate a world-frame velocity).
    estimator_alpha, estimator_beta, estimator_reset_s :
        Gains [-] and restart gap [s] of :class:`controller.estimator.AlphaBetaEstimator`.
    """

    last_now_ns: int  # the last tick's now [ns] (set in _reset_inputs, advanced by _tick)

    def __init__(self, *, mode: str = "capture", capture=None, track=None, band=None,
                 capture_table=None, track_game=None, band_strategy=None,
                 table_kwargs: dict | None = None, band_kwargs: dict | None = None,
                 capture_options: dict | None = None,
                 input_timeout_s: float = 0.25, source: str = "global",
                 estimator_alpha: float = 0.5, estimator_beta: float | None = None,
                 estimator_reset_s: float = 0.5) -> None:
        self._cfg = dict(mode=mode, capture=capture, track=track, band=band,
                         capture_table=capture_table, track_game=track_game, band_strategy=band_strategy,
                         table_kwargs=dict(table_kwargs or {}), band_kwargs=dict(band_kwargs or {}),
                         capture_options=dict(capture_options or {}),
                         input_timeout_s=input_timeout_s, source=source, estimator_alpha=estimator_alpha,
                         estimator_beta=estimator_beta, estimator_reset_s=estimator_reset_s)
        self.state = UNCONFIGURED
        self.mode = -1
        self._pending = -1
        self.reason = REASON_INACTIVE
        self.code = CODE_NONE
        self.ttc = math.nan
        self.fault_type = ""
        self.status = ControllerStatus(self)
        self._reset_counters()

    # -- lifecycle ----------------------------------------------------------------------
    def configure(self) -> PursuitController:
        """Validate, build games/tables, allocate buffers. UNCONFIGURED|INACTIVE -> INACTIVE."""
        if self.state == ACTIVE:
            raise LifecycleError("configure: deactivate first (the controller is active)")
        c = self._cfg
        mode, timeout, p0 = _validate(c)
        estimator = AlphaBetaEstimator(c["estimator_alpha"], c["estimator_beta"], c["estimator_reset_s"])
        policies = _build_policies(c)
        if policies[mode] is None:
            raise ParameterError(f"mode={c['mode']!r}: no {MODE_NAMES[mode]} parameters given")
        # Everything the hot path touches is allocated here.
        self.params = p0
        self.wheel_rate_max = p0.vp_max / p0.r
        # a positive timeout never rounds to 0 ns, which would disable the check
        self.timeout_ns = max(1, int(round(timeout * 1e9))) if timeout > 0.0 else 0
        self.relative = c["source"] == "relative"
        self.estimator = estimator
        self.policies = tuple(policies)
        self.wheel_cmd = array("d", (0.0, 0.0))
        if self.state == UNCONFIGURED:
            # Kept across reconfigure: I/O threads may hold these boxes' put methods.
            self.pose_box = LatestBox()
            self.evader_box = LatestBox()
            self.relative_box = LatestBox()
        self._in = array("d", (0.0, 0.0, 0.0))
        self._in_t = array("q", (0,))
        self._sink = None
        self._steps: tuple = ()   # per mode: its policy's bound step, None where the mode has no policy
        self._posts: tuple = ()   # per mode: its policy's bound work after the command (housekeep), or None
        self._post = None         # that of this tick's policy, until after_update runs it
        self._post_fault = False  # it raised: the next tick commands zero (as a fault in the step would)
        self._stamped: tuple = ()
        self.mode = mode
        self._pending = mode
        self.state = INACTIVE
        self._reset_inputs()
        return self

    def reconfigure(self, **changes) -> PursuitController:
        """Change constructor parameters (same names, e.g. ``capture`` and ``capture_table`` for a
        vehicle whose wheel model differs from the robot file's) and :meth:`configure` again. Configure
        time only: UNCONFIGURED|INACTIVE -> INACTIVE; the input boxes are kept, so a bridge feeding them
        meanwhile is safe. Unknown names raise ``ParameterError``; on any error the old configuration
        is kept."""
        if self.state == ACTIVE:
            raise LifecycleError("reconfigure: deactivate first (the controller is active)")
        unknown = set(changes) - set(self._cfg)
        if unknown:
            raise ParameterError(f"reconfigure: unknown {sorted(unknown)} (known: {sorted(self._cfg)})")
        old = dict(self._cfg)
        self._cfg.update(changes)
        try:
            return self.configure()
        except Exception:
            self._cfg = old
            raise

    def activate(self, sink=None) -> PursuitController:
        """Bind the output ``sink(left, right)`` [rad/s] (optional) and start from "no input". INACTIVE -> ACTIVE."""
        if self.state != INACTIVE:
            raise LifecycleError(f"activate: needs state inactive, is {STATE_NAMES[self.state]}")
        if sink is not None and not callable(sink):
            raise ParameterError(f"sink={sink!r}: must be callable sink(left [rad/s], right [rad/s])")
        self._sink = sink
        # Pre-bind the step of every configured mode: no bound-method objects per tick.
        # (a policy that splits its step runs its measurements after the send: ``command`` + ``housekeep``)
        self._steps = tuple(None if p is None else (p.command if hasattr(p, "housekeep") else p.step)
                            for p in self.policies)
        self._posts = tuple(getattr(p, "housekeep", None) for p in self.policies)
        self._post = None
        self._post_fault = False
        # the policies that take the observations' stamps [ns] (the robust capture law's pose_t_ns, ev_t_ns)
        self._stamped = tuple(p is not None and hasattr(p, "ev_t_ns") for p in self.policies)
        self.pose_box.clear()
        self.evader_box.clear()
        self.relative_box.clear()
        self._reset_inputs()
        self._reset_counters()
        for p in self.policies:
            if p is not None:
                p.reset()
        self.mode = self._pending
        self.reason = REASON_NO_INPUT
        self.state = ACTIVE
        return self

    def deactivate(self) -> None:
        """Command zero once (through the sink), reset buffers. ACTIVE -> INACTIVE."""
        if self.state != ACTIVE:
            raise LifecycleError(f"deactivate: needs state active, is {STATE_NAMES[self.state]}")
        w = self.wheel_cmd
        w[0] = 0.0
        w[1] = 0.0
        self.state = INACTIVE
        self.reason = REASON_INACTIVE
        sink = self._sink
        self._sink = None
        self._steps = ()
        self._posts = ()
        self._post = None
        self._reset_inputs()
        if sink is not None:
            sink(0.0, 0.0)

    # -- modes --------------------------------------------------------------------------
    def request_mode(self, mode) -> None:
        """Switch to ``mode`` (name or MODE_* int) at the top of the next cycle.

        The switching cycle commands zero (stop on the edge) and resets the new
        mode's policy. Raises ParameterError for a mode that was not configured.
        """
        if self.state == UNCONFIGURED:
            raise LifecycleError("request_mode: configure first")
        m = _mode_index(mode)
        if self.policies[m] is None:
            raise ParameterError(f"mode={mode!r}: not configured (no {MODE_NAMES[m]} parameters)")
        self._pending = m
        if self.state == INACTIVE:
            self.mode = m

    def tell_robot(self, *, accel_max: float | None = None, delay: float | None = None) -> tuple[str, ...]:
        """Hand measured robot values to every configured policy that takes them (its ``tell``): the wheel
        acceleration bound ``accel_max`` [rad/s^2], the observation's age ``delay`` [s]; None: unchanged.
        Configure time (at connect, before the first tick), not the hot path. Returns the names of the
        modes told (empty when no policy takes them, e.g. the exact law or tracking)."""
        if self.state == UNCONFIGURED:
            raise LifecycleError("tell_robot: configure first")
        told = []
        for m, p in enumerate(self.policies):
            tell = getattr(p, "tell", None)
            if p is not None and tell is not None:
                tell(accel_max=accel_max, delay=delay)
                told.append(MODE_NAMES[m])
        return tuple(told)

    @property
    def mode_name(self) -> str:
        return MODE_NAMES[self.mode] if self.mode >= 0 else "none"

    @property
    def reason_name(self) -> str:
        return REASON_NAMES[self.reason]

    @property
    def captured(self) -> bool:
        return self.code == CODE_CAPTURED

    # -- the cycle ----------------------------------------------------------------------
    def read_inputs(self) -> None:
        """Take the latest samples from the boxes (non-blocking); count non-finite ones."""
        if self.state != ACTIVE:
            raise LifecycleError("read_inputs: not active")
        buf = self._in
        bt = self._in_t
        r = self.pose_box.take(buf, bt)
        if r > 0:
            x = buf[0]
            y = buf[1]
            th = buf[2]
            if _finite(x) and _finite(y) and _finite(th):
                self.xp = x
                self.yp = y
                self.th = th
                self.pose_t_ns = bt[0]
                self.have_pose = True
            else:
                self.nan_inputs += 1
        elif r < 0:
            self.busy_reads += 1
        r = (self.relative_box if self.relative else self.evader_box).take(buf, bt)
        if r > 0:
            a = buf[0]
            b = buf[1]
            if _finite(a) and _finite(b) and (not self.relative or a >= 0.0):
                self._ev_a = a
                self._ev_b = b
                self.ev_t_ns = bt[0]
                self.have_ev = True
                self._ev_new = True
            else:
                self.nan_inputs += 1
        elif r < 0:
            self.busy_reads += 1

    def update(self, now_ns: int) -> None:
        """Compute the wheel command for time ``now_ns`` [ns] into ``wheel_cmd`` [rad/s].

        Never raises while active: a fault commands zero and is counted.
        """
        if self.state != ACTIVE:
            raise LifecycleError("update: not active")
        self.ticks += 1
        try:
            self._tick(now_ns)
        except Exception as e:  # the contract: a zero command, a count and a reason, never a crash
            self.faults += 1
            self.fault_type = type(e).__name__
            self._zero(REASON_EXCEPTION)

    compute = update  # the RateRunner's stage name

    def after_update(self) -> None:
        """The policy's work that only shapes the next tick (its measurements: reversals, the observation's
        age, the wheel response, the noise), run once this tick's command is out: the session calls it right
        after the send, so it adds nothing between an observation and its command. Optional: a policy whose
        work is still due runs it at its next step. Never raises while active: a fault is counted, and the
        next tick commands zero with the reason, as a fault in :meth:`update` does."""
        post = self._post
        if post is None:
            return
        self._post = None
        try:
            post()
        except Exception as e:
            self.faults += 1
            self.fault_type = type(e).__name__
            self._post_fault = True

    def write_outputs(self) -> None:
        """Hand ``wheel_cmd`` to the bound sink (if any), then :meth:`after_update`."""
        if self.state != ACTIVE:
            raise LifecycleError("write_outputs: not active")
        sink = self._sink
        if sink is not None:
            w = self.wheel_cmd
            sink(w[0], w[1])
        self.after_update()

    # -- internals ----------------------------------------------------------------------
    def _tick(self, now_ns: int) -> None:
        """The gates and the policy of one cycle at ``now_ns`` [ns] (see the class doc for their order).

        One function on purpose (about 100 lines): it is the hot path, and every split adds a
        Python call and attribute traffic to each of the 1 000 cycles a second.
        """
        if self._post_fault:
            self._post_fault = False
            self._zero(REASON_EXCEPTION)
            return
        mode = self._pending
        if mode != self.mode:
            # A mode change takes effect here, at the top of the cycle: stop once, fresh policy.
            self.mode = mode
            self.mode_changes += 1
            self.policies[mode].reset()
            self._zero(REASON_MODE_CHANGE)
            return
        if not now_ns >= self.last_now_ns:  # backwards, or NaN (which must not become last_now_ns)
            self.clock_faults += 1
            self._zero(REASON_CLOCK)
            return
        self.last_now_ns = now_ns
        relative = self.relative
        capture = mode == MODE_CAPTURE
        need_pose = not (relative and capture)
        timeout = self.timeout_ns
        if need_pose:
            if not self.have_pose:
                self._zero(REASON_NO_INPUT)
                return
            if timeout and not -timeout <= now_ns - self.pose_t_ns <= timeout:
                # too old, or stamped further in the future than the timeout (another clock):
                # its age is unknown, so it cannot count as fresh
                self.stale_ticks += 1
                self._zero(REASON_STALE)
                return
        if not self.have_ev:
            self._zero(REASON_NO_INPUT)
            return
        if timeout and not -timeout <= now_ns - self.ev_t_ns <= timeout:
            self.stale_ticks += 1
            self._zero(REASON_STALE)
            return
        if need_pose:
            xp = self.xp
            yp = self.yp
            th = self.th
            if relative:
                # range/bearing -> world frame with the latest pose
                a = th + self._ev_b
                xe = xp + self._ev_a * cos(a)
                ye = yp + self._ev_a * sin(a)
            else:
                xe = self._ev_a
                ye = self._ev_b
        else:
            # capture from range/bearing alone: the pursuer's own frame, heading +x
            xp = 0.0
            yp = 0.0
            th = 0.0
            xe = self._ev_a * cos(self._ev_b)
            ye = self._ev_a * sin(self._ev_b)
        self.xe = xe
        self.ye = ye
        est = self.estimator
        if self._ev_new:
            self._ev_new = False
            if need_pose:
                est.update(xe, ye, self.ev_t_ns)
        if not capture and est.n < 2:
            self._zero(REASON_ESTIMATING)
            return
        p = self.policies[mode]
        if self._stamped[mode]:
            # the observations' stamps: a loop faster than its poses repeats them, and a repeat is no new
            # observation (the policy predicts it forward over its age instead)
            p.ev_t_ns = self.ev_t_ns
            p.pose_t_ns = self.pose_t_ns if need_pose else self.ev_t_ns
        self._steps[mode](xp, yp, th, xe, ye, est.vx, est.vy, now_ns)
        self._post = self._posts[mode]
        left = p.left
        right = p.right
        if not (_finite(left) and _finite(right)):
            self.bad_outputs += 1
            self._zero(REASON_BAD_OUTPUT)
            return
        m = self.wheel_rate_max
        if left > m or left < -m or right > m or right < -m:
            # The adaptors saturate already; this gate is the last line, it clips and counts.
            self.saturations += 1
            left = m if left > m else (-m if left < -m else left)
            right = m if right > m else (-m if right < -m else right)
        w = self.wheel_cmd
        w[0] = left
        w[1] = right
        self.code = p.code
        self.ttc = p.ttc
        self.reason = REASON_OK

    def _zero(self, reason: int) -> None:
        w = self.wheel_cmd
        w[0] = 0.0
        w[1] = 0.0
        self.reason = reason
        self.code = CODE_NONE
        self.ttc = math.nan

    def _reset_inputs(self) -> None:
        nan = math.nan
        self.xp = self.yp = self.th = nan
        self._ev_a = self._ev_b = nan   # evader input as given: (x, y) [m] or (range [m], bearing [rad])
        self.xe = self.ye = nan         # evader in the world (or, relative capture, the pursuer's) frame [m]
        self.pose_t_ns = 0
        self.ev_t_ns = 0
        self.last_now_ns = -(1 << 62)
        self.have_pose = False
        self.have_ev = False
        self._ev_new = False
        self.code = CODE_NONE
        self.ttc = math.nan
        if self.state != UNCONFIGURED:
            self.estimator.reset()

    def _reset_counters(self) -> None:
        self.ticks = 0
        self.faults = 0
        self.nan_inputs = 0
        self.stale_ticks = 0
        self.busy_reads = 0
        self.bad_outputs = 0
        self.saturations = 0
        self.clock_faults = 0
        self.mode_changes = 0

    def counters(self) -> dict:
        """All counters as a dict (allocates: for reports, not for the hot path)."""
        return {k: getattr(self, k) for k in COUNTER_NAMES}
