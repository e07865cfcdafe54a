"""The one session loop: a controller over a :class:`Transport`, and every way a session ends.

One tick at ``now_ns`` [ns] (the three :class:`controller.rate.RateRunner` stages)::

    transport.receive(now); controller.read_inputs()   inputs in: pose, evader -> boxes -> controller
    controller.update(now)                             the policy -> controller.wheel_cmd [rad/s]
    transport.send(now, left, right)                   outputs out: frames, setpoints, plant command
    controller.after_update()                          the policy's measurements (they shape the next command)

Until ``transport.ready(now)`` (drives armed) only zeros go out and the game
clock has not started. ``observe(t, now)`` (the recorder) may end the run;
``transport.fault(now)`` (a latched drive halt, a dead child) ends it too.

Clocks: ``lockstep=False`` runs on the monotonic clock with absolute deadlines
(:class:`controller.rate.RateRunner`); ``lockstep=True`` runs on simulated time
``k * period`` and calls ``transport.sync(now)`` before each tick so that the
simulated side has answered the last output (results independent of CPU load).

Termination is owned here, in :meth:`Session.run`'s ``finally``, for every path:
normal end, a fault, an exception, Ctrl-C (SIGINT), SIGTERM and SIGHUP (turned
into :class:`Terminated` while the session runs, :mod:`.signals`; a second signal
while the stop goes out is not raised again). Each puts the stop on the wire
and disarms (``transport.stop``), deactivates the controller, then closes the
transport (``transport.close`` reaps child processes). Exit statuses
(:attr:`SessionResult.status`): 0 normal end, 1 fault / not ready / exception,
128 + signal number for a signal (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
"""
from __future__ import annotations

import signal
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import DDRPursuitError
from .rate import RateRunner
from .signals import Terminated, deferred, exit_status, session_handlers, signals_raise
from .status import ACTIVE


def _nothing() -> None:
    """A controller without work after the send."""


__all__ = ["Transport", "TransportError", "Terminated", "Session", "SessionResult", "EXIT_OK", "EXIT_FAILED",
           "exit_status", "signals_raise"]

EXIT_OK, EXIT_FAILED = 0, 1


class TransportError(DDRPursuitError, RuntimeError):
    """A transport could not be opened or lost its peer before the loop started.

    Examples: no autopilot heartbeat within the connect timeout, drives that do
    not answer their configuration.
    """


class Transport(ABC):
    """The robot's I/O for one session: inputs in, wheel command out, stop.

    Subclasses implement :meth:`receive`, :meth:`send` and :meth:`stop`; the rest
    has defaults. A transport is a context manager whose exit stops and closes;
    :meth:`stop` and :meth:`close` are idempotent and never raise.
    """

    def open(self, controller) -> None:
        """Configure-time: bind ``controller``'s input boxes, set up peers (may block, may raise)."""
        self.controller = controller

    def ready(self, now_ns: int) -> bool:
        """True once a non-zero command may move the robot (drives armed); default True."""
        return True

    @abstractmethod
    def receive(self, now_ns: int) -> None:
        """Take in what arrived and put new samples into the controller's boxes, stamped ``now_ns`` [ns]."""

    @abstractmethod
    def send(self, now_ns: int, left: float, right: float) -> None:
        """Put the wheel command ``left, right`` [rad/s] on the wire (the transport's own gates apply)."""

    def sync(self, now_ns: int) -> None:  # noqa: B027  (an optional hook: wall-clock transports keep this no-op)
        """Lockstep only: wait until the simulated side answered the last output (default: nothing)."""

    def fault(self, now_ns: int) -> str | None:
        """A latched reason the session must end (a halted drive, a dead peer), else None."""
        return None

    def sent(self) -> tuple[float, float] | None:
        """The wheel command [rad/s] that really went out last (zeros while a gate held), or None if unknown."""
        return None

    def truth(self) -> tuple | None:
        """Ground truth ``(xp, yp, thp, xe, ye)`` [m, m, rad, m, m] where the transport has it, else None."""
        return None

    @abstractmethod
    def stop(self, now_ns: int) -> None:
        """Put the stop on the wire and disarm. Idempotent; never raises."""

    def close(self) -> None:  # noqa: B027  (an optional hook: a transport holding nothing keeps this no-op)
        """Release everything (buses, sockets, child processes). Idempotent; never raises."""

    def report(self, run_s: float = 0.0) -> dict:
        """Transport figures for the run summary (counters, load over the ``run_s`` [s] the run took, halt
        reason)."""
        return {}

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc) -> None:
        self.stop(0)
        self.close()


@dataclass
class SessionResult:
    """How a session went: ``ticks`` [-], ``overruns`` [-], ``end`` (why it ended, for humans),
    ``status`` (exit status, see the module doc), ``t0_ns``/``last_ns`` the game's first and the
    last tick [ns] (None if the game never started), ``wall_s`` [s]."""

    ticks: int = 0
    overruns: int = 0
    end: str = "time limit"
    status: int = EXIT_OK
    t0_ns: int | None = None
    last_ns: int | None = None
    wall_s: float = 0.0
    signal: int | None = None

    @property
    def run_s(self) -> float:
        """Game time from the first to the last tick [s] (0 if the game never started)."""
        if self.t0_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.t0_ns) * 1e-9


class Session:
    """A controller over a transport at a fixed period, with one owner for shutdown.

    Parameters
    ----------
    controller : controller.loop.PursuitController
        Configured (``run`` activates it and deactivates it on every exit).
    transport : Transport
        Already opened (:meth:`Transport.open`).
    period_ns : int
        Control period [ns].
    max_ticks : int
        Ticks after the game started before the session ends ("time limit") [-].
    ready_ticks : int
        Ticks to wait for ``transport.ready`` before giving up ("not ready") [-].
    lockstep : bool
        Simulated time ``t0_ns + k period_ns`` instead of the wall clock.
    observe : callable ``(t [s], now_ns) -> bool``, optional
        Called after each game tick; False ends the session ("decided").
    clock : callable
        Monotonic clock [ns] of the wall-clock session.
    runner_kw : dict, optional
        Extra :class:`controller.rate.RateRunner` keywords (``perf``, ``spin_ns``, ``freeze_gc`` ...).
    duration_ns : int
        Wall clock only: end after this long [ns] of the measured run (0: ``max_ticks`` alone).
    warmup_ticks : int
        Wall clock only: game ticks run first on their own runner and counters (not in
        :attr:`result`), then ``on_measure()`` is called and the measured run starts.
    """

    def __init__(self, controller, transport: Transport, *, period_ns: int, max_ticks: int, ready_ticks: int = 0,
                 lockstep: bool = False, observe=None, clock=time.monotonic_ns, t0_ns: int = 0,
                 runner_kw: dict | None = None, duration_ns: int = 0, warmup_ticks: int = 0,
                 on_measure=None) -> None:
        self.controller = controller
        self.transport = transport
        self.period_ns = int(period_ns)
        self.max_ticks = int(max_ticks)
        self.ready_ticks = int(ready_ticks)
        self.lockstep = bool(lockstep)
        self.observe = observe
        self.clock = clock
        self.t0_lockstep = int(t0_ns)
        self.runner_kw = dict(runner_kw or {})
        self.duration_ns = int(duration_ns)
        self.warmup_ticks = int(warmup_ticks)
        self.on_measure = on_measure
        #: called once after the last tick, before the stop goes out (final figures)
        self.on_end: Callable[[], object] | None = None
        #: ``on_shutdown(result)``: called last on every way the session ends, after the stop went out and
        #: the transport closed, with signals still held off (the run record is closed here)
        self.on_shutdown = None
        #: what the composition records the run with (set above this layer; followers such as a live view
        #: read it), or None
        self.run_tap: object | None = None
        self.result = SessionResult()
        self.runner: RateRunner | None = None
        self._read = controller.read_inputs   # pre-bound: no bound-method objects per tick
        self._update = controller.update
        self._after = getattr(controller, "after_update", _nothing)  # the policy's measurements, after the send
        self._now = 0
        self._waited = 0
        self._game_ticks = 0
        self._shut = False
        self._done = False

    # -- the tick ---------------------------------------------------------------------------
    def receive(self) -> None:
        """Stage 1 on the wall clock: inputs in at the clock's now, into the controller's buffers."""
        now = self.clock()
        self._now = now
        self.transport.receive(now)
        self._read()

    def compute(self, now_ns: int) -> None:
        """Stage 2: the controller's update (once the transport is ready)."""
        self._now = now_ns
        r = self.result
        if r.t0_ns is None:
            if not self.transport.ready(now_ns):
                return
            r.t0_ns = now_ns
        self._update(now_ns)

    def send(self) -> None:
        """Stage 3: outputs out; then the recorder and the transport's faults may end the session."""
        now, r, tr = self._now, self.result, self.transport
        if r.t0_ns is None:
            tr.send(now, 0.0, 0.0)  # zeros feed the drive watchdogs while arming
            self._waited += 1
            why = tr.fault(now)
            if why is not None or self._waited > self.ready_ticks:
                self._end(f"not ready: {why or 'timed out'}", EXIT_FAILED)
            return
        w = self.controller.wheel_cmd
        tr.send(now, w[0], w[1])
        self._after()
        r.last_ns = now
        self._game_ticks += 1
        obs = self.observe
        if obs is not None and not obs((now - r.t0_ns) * 1e-9, now):
            self._end("decided", EXIT_OK)
            return
        why = tr.fault(now)
        if why is not None:
            self._end(f"halted: {why}", EXIT_FAILED)
        elif self._game_ticks >= self.max_ticks:
            self._end("time limit", EXIT_OK)

    def tick(self, now_ns: int) -> None:
        """All three stages at ``now_ns`` [ns] (lockstep and tests)."""
        self._now = now_ns
        self.transport.receive(now_ns)
        self._read()
        self.compute(now_ns)
        self.send()

    # -- running ----------------------------------------------------------------------------
    def run(self) -> SessionResult:
        """Activate, tick until the session ends, and always stop, deactivate and close (see the module doc)."""
        r = self.result
        t_wall = time.monotonic()
        restore = session_handlers()
        try:
            self.controller.activate()
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_wall()
            if self.on_end is not None:
                self.on_end()
        except KeyboardInterrupt:
            self._end("signal SIGINT", exit_status(signal.SIGINT), signal.SIGINT)
        except Terminated as e:
            self._end(f"signal {signal.Signals(e.signum).name}", exit_status(e.signum), e.signum)
        except Exception as e:  # the loop itself failed: the robot still gets its stop below
            self._end(f"exception {type(e).__name__}: {e}", EXIT_FAILED)
        finally:
            try:
                self.shutdown()
            finally:
                restore()
                r.wall_s = time.monotonic() - t_wall
        return r

    def _run_lockstep(self) -> None:
        k = 0
        limit = self.max_ticks + self.ready_ticks + 1
        while not self._done and k < limit:
            now = self.t0_lockstep + k * self.period_ns
            if k:
                self.transport.sync(now)
            self.tick(now)
            k += 1
            self.result.ticks = k

    def _run_wall(self) -> None:
        kw = dict(spin_ns=0, freeze_gc=False, clock=self.clock)
        kw.update(self.runner_kw)
        if self.warmup_ticks > 0:
            self._warm_up(kw)
            if self._done:
                return
        self.runner = RateRunner(self.period_ns, read_inputs=self.receive, compute=self.compute,
                                 write_outputs=self.send, **kw)
        try:
            ready = 0 if self.result.t0_ns is not None else self.ready_ticks
            self.runner.run(max_ticks=self.max_ticks + ready + 1, duration_ns=self.duration_ns)
        finally:
            self.result.ticks = self.runner.ticks
            self.result.overruns = self.runner.overruns

    def _warm_up(self, kw: dict) -> None:
        """Run until ``warmup_ticks`` game ticks are done (arming included), on a throw-away runner."""
        from .perf import StagePerf
        warm_kw: dict[str, Any] = dict(kw, perf=StagePerf(1024), freeze_gc=False)
        send, target = self.send, self.warmup_ticks

        def warm_send() -> None:
            send()
            if self._game_ticks >= target:
                runner.stop()
        runner = RateRunner(self.period_ns, read_inputs=self.receive, compute=self.compute,
                            write_outputs=warm_send, **warm_kw)
        self.runner = runner
        runner.run(max_ticks=target + self.ready_ticks + 1)
        if self._done:
            return
        if self._game_ticks < target:
            self._end("not ready: timed out", EXIT_FAILED)
            return
        self._game_ticks = 0
        if self.on_measure is not None:
            self.on_measure()

    def _end(self, why: str, status: int, signum: int | None = None) -> None:
        if self._done and signum is None:
            return
        self._done = True
        r = self.result
        r.end, r.status = why, status
        if signum is not None:
            r.signal = int(signum)
        if self.runner is not None:
            self.runner.stop()

    def shutdown(self) -> None:
        """Stop on the wire + disarm, deactivate, close. Idempotent; a signal meanwhile is held off."""
        if self._shut:
            return
        self._shut = True
        with deferred():
            now = self.result.last_ns if self.result.last_ns is not None else self._now
            try:
                self.transport.stop(now)
            finally:
                try:
                    if self.controller.state == ACTIVE:
                        self.controller.deactivate()
                finally:
                    try:
                        self.transport.close()
                    finally:
                        if self.on_shutdown is not None:
                            self.on_shutdown(self.result)
