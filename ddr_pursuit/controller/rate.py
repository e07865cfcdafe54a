"""Fixed-rate runner with absolute deadlines on the monotonic clock.

Each cycle has a release time ``deadline_k = t0 + k * period`` [ns]. The
runner sleeps until ``spin`` [ns] before the deadline (OS sleeps overshoot by
tens of microseconds), then busy-waits to the deadline, then runs three
stages: ``read_inputs()``, ``compute(now_ns)``, ``write_outputs()``. Deadlines
are computed by adding the period to the previous *deadline*, never to the
wake-up time, so lateness does not accumulate into drift.

Overrun policy (documented in docs/notes/loop.md): if a cycle ends after the
next release (``end > deadline_{k+1}``), the cycle is an *overrun*. The
runner does not try to catch up with a burst of back-to-back cycles (that
would feed the controller stale, bunched-up time); it skips every release
that has already passed, keeps the original phase of the grid, and counts
both the overrun (``overruns``) and the skipped releases (``skipped``).

Clock and sleep are injectable so tests can drive the runner with a fake
clock; :class:`RateRunner` itself reads no time except through them.
"""
from __future__ import annotations

import gc
import time
from collections.abc import Callable

from .errors import LifecycleError, ParameterError
from .perf import StagePerf

__all__ = ["RateRunner"]


def _noop() -> None:
    return None


class RateRunner:
    """Run ``read_inputs``, ``compute(now_ns)``, ``write_outputs`` at a fixed rate.

    Parameters
    ----------
    period_ns : int
        Cycle period [ns], > 0.
    target : object, optional
        An object with ``read_inputs()``, ``compute(now_ns)`` and
        ``write_outputs()`` methods (e.g. :class:`controller.loop.PursuitController`).
    read_inputs, compute, write_outputs : callable, optional
        The three stages, used instead of (or to override) ``target``'s.
        ``compute`` is required one way or the other.
    spin_ns : int
        Busy-wait margin before each deadline [ns], >= 0; 0 sleeps all the way.
    clock : callable
        Monotonic clock returning [ns] (default :func:`time.monotonic_ns`).
    sleep : callable
        Sleep for a duration [s] (default :func:`time.sleep`).
    perf : StagePerf, optional
        Counters to fill (allocated here if not given).
    freeze_gc : bool
        ``gc.freeze()`` + ``gc.disable()`` while running, restored after.
    rt : object with ``apply() -> report`` and ``restore()``, optional
        Real-time settings (:class:`controller.rt.RtSettings`) applied for the
        duration of each :meth:`run`; what was applied or refused is kept in
        ``rt_report``.
    """

    __slots__ = ("period_ns", "spin_ns", "clock", "sleep", "perf", "freeze_gc",
                 "_read", "_compute", "_write", "_stop", "_running",
                 "ticks", "overruns", "skipped", "deadline_ns", "t0_ns", "rt", "rt_report")

    def __init__(self, period_ns: int, target: object = None, *,
                 read_inputs: Callable[[], object] | None = None,
                 compute: Callable[[int], object] | None = None,
                 write_outputs: Callable[[], object] | None = None,
                 spin_ns: int = 200_000,
                 clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], object] = time.sleep,
                 perf: StagePerf | None = None,
                 freeze_gc: bool = True,
                 rt=None) -> None:
        if isinstance(period_ns, bool) or not isinstance(period_ns, int) or period_ns <= 0:
            raise ParameterError(f"period_ns={period_ns!r}: must be an int > 0 [ns]")
        if isinstance(spin_ns, bool) or not isinstance(spin_ns, int) or spin_ns < 0:
            raise ParameterError(f"spin_ns={spin_ns!r}: must be an int >= 0 [ns]")
        if target is not None:
            read_inputs = read_inputs or getattr(target, "read_inputs", None)
            compute = compute or getattr(target, "compute", None)
            write_outputs = write_outputs or getattr(target, "write_outputs", None)
        if compute is None or not callable(compute):
            raise ParameterError("compute: a callable compute(now_ns) is required (or a target with one)")
        for name, f in (("read_inputs", read_inputs), ("write_outputs", write_outputs)):
            if f is not None and not callable(f):
                raise ParameterError(f"{name}={f!r}: must be callable")
        self.period_ns = period_ns
        self.spin_ns = spin_ns
        self.clock = clock
        self.sleep = sleep
        self.perf = perf if perf is not None else StagePerf()
        self.freeze_gc = bool(freeze_gc)
        if rt is not None and not (callable(getattr(rt, "apply", None)) and callable(getattr(rt, "restore", None))):
            raise ParameterError(f"rt={rt!r}: needs apply() and restore() (controller.rt.RtSettings)")
        self.rt = rt
        self.rt_report = None
        # Bound once here: the loop then calls plain locals.
        self._read = read_inputs or _noop
        self._compute = compute
        self._write = write_outputs or _noop
        self._stop = False
        self._running = False
        self.ticks = 0
        self.overruns = 0
        self.skipped = 0
        self.deadline_ns = 0
        self.t0_ns = 0

    def stop(self) -> None:
        """Ask the loop to return after the current cycle (safe from a stage or another thread)."""
        self._stop = True

    @property
    def running(self) -> bool:
        return self._running

    def run(self, max_ticks: int = 0, duration_ns: int = 0) -> int:
        """Run until ``stop()``, ``max_ticks`` cycles, or ``duration_ns`` [ns] elapsed (0 = no limit).

        Returns the number of cycles run. Re-entrant calls raise
        :class:`~controller.errors.LifecycleError`.
        """
        if self._running:
            raise LifecycleError("RateRunner.run: already running")
        if max_ticks < 0 or duration_ns < 0:
            raise ParameterError(f"max_ticks={max_ticks!r}, duration_ns={duration_ns!r}: must be >= 0")
        self._running = True
        self._stop = False
        if self.rt is not None:
            self.rt_report = self.rt.apply()  # applied where permitted, reported where not
        gc_was_enabled = gc.isenabled()
        froze = False
        if self.freeze_gc:
            # Move everything alive now out of the collector's sight, then stop it:
            # no collection pause can land inside a cycle. (No gc.collect() here: it
            # would empty the free lists the warmed-up loop relies on; callers collect
            # before warming up.)
            if gc.get_freeze_count() == 0:
                gc.freeze()
                froze = True
            gc.disable()
        try:
            return self._loop(max_ticks, duration_ns)
        finally:
            if froze:
                gc.unfreeze()
            if gc_was_enabled:
                gc.enable()
            if self.rt is not None:
                self.rt.restore()
            self._running = False

    def _loop(self, max_ticks: int, duration_ns: int) -> int:
        clock = self.clock
        sleep = self.sleep
        read = self._read
        compute = self._compute
        write = self._write
        perf = self.perf
        lateness_add = perf.lateness.add
        interval_add = perf.interval.add
        read_add = perf.read.add
        compute_add = perf.compute.add
        write_add = perf.write.add
        cycle_add = perf.cycle.add
        period = self.period_ns
        spin = self.spin_ns
        t0 = clock()
        self.t0_ns = t0
        end_ns = t0 + duration_ns if duration_ns else 0
        deadline = t0 + period
        prev_wake = 0
        n = 0
        while not self._stop:
            now = clock()
            remaining = deadline - now
            if remaining > spin:
                sleep((remaining - spin) * 1e-9)
                now = clock()
            while now < deadline:  # spin the last stretch: sleep granularity is too coarse
                now = clock()
            wake = now
            lateness_add(wake - deadline)
            if prev_wake:
                interval_add(wake - prev_wake)
            prev_wake = wake
            read()
            t1 = clock()
            compute(t1)
            t2 = clock()
            write()
            t3 = clock()
            read_add(t1 - wake)
            compute_add(t2 - t1)
            write_add(t3 - t2)
            cycle_add(t3 - wake)
            n += 1
            deadline += period
            if t3 > deadline:
                # Overrun: skip releases already past, keep the grid's phase.
                missed = (t3 - deadline) // period + 1
                deadline += missed * period
                self.overruns += 1
                self.skipped += missed
            self.ticks += 1
            self.deadline_ns = deadline
            if max_ticks and n >= max_ticks:
                break
            if end_ns and t3 >= end_ns:
                break
        return n
