"""A run in a background thread of the user's own process, fed by the user's code (the ``python`` target source).

::

    from ddr_pursuit.runtime import RunOptions
    from ddr_pursuit.runtime.background import TargetFeed, run_in_background

    feed = TargetFeed()
    with run_in_background(RunOptions(transport="plant", seconds=20.0), feed) as run:
        while run.running:
            x, y = my_detector()              # the target in the robot's odometry frame [m]
            feed.put(x, y)                     # or feed.put(x, y, frame="robot"), feed.put_range_bearing(r, b)
    print(run.outcome.summary)

Leaving the ``with`` block (normally, by an exception or Ctrl-C) stops the run:
the loop ends at its next tick and puts the stop on the wire before the thread
ends, as every run does. The loop thread installs no signal handlers (only the
main thread may); inside a ``with`` block entered on the main thread, SIGTERM
and SIGHUP raise :class:`controller.session.Terminated` there (as they do in
``ddr-pursuit run``) and Ctrl-C raises KeyboardInterrupt, so ``systemctl stop``
also leaves the block and stops the run first. The thread is not a daemon: a
run never ends by the interpreter exiting under it.
"""
from __future__ import annotations

import threading
from dataclasses import replace

from ddr_pursuit.bridge.target.feed import TargetFeed
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import signals_raise

__all__ = ["TargetFeed", "BackgroundRun", "run_in_background"]

#: the summary's ``end`` of a run ended by :meth:`BackgroundRun.stop`
STOPPED = "stopped by the caller"


class BackgroundRun:
    """The handle of one run in a background thread: ``running``, :meth:`stop`, :meth:`wait`, ``outcome``."""

    def __init__(self, opts, feed: TargetFeed, on_open=None) -> None:
        self.opts, self.feed, self._on_open = opts, feed, on_open
        self._stop = threading.Event()
        self._opened = threading.Event()
        self.outcome = None           # ddr_pursuit.runtime.session_run.RunOutcome once ended
        self.error: BaseException | None = None
        self.controller_status = None  # the controller's status (pose, mode) once open; read-only
        self._thread = threading.Thread(target=self._main, name="ddr-pursuit-run")

    def start(self) -> BackgroundRun:
        self._thread.start()
        return self

    def _hook(self, transport, session) -> None:
        """Once open: the session ends at the first game tick after :meth:`stop` (status 0)."""
        inner = session.observe
        stop = self._stop

        def observe(t: float, now_ns: int) -> bool:
            go_on = inner(t, now_ns) if inner is not None else True
            return go_on and not stop.is_set()
        session.observe = observe
        self.controller_status = session.controller.status
        self._opened.set()
        if self._on_open is not None:
            self._on_open(transport, session)

    def _main(self) -> None:
        from ddr_pursuit.runtime import run
        try:
            out = run(self.opts, on_open=self._hook)
            if self._stop.is_set() and out.summary.get("end") == "decided":
                out.summary["end"] = STOPPED
            self.outcome = out
        except BaseException as e:  # handed to the caller's wait(): a thread must not swallow it
            self.error = e
        finally:
            self._opened.set()

    @property
    def running(self) -> bool:
        """True until the run has ended (and before it started)."""
        return self._thread.is_alive()

    def wait_open(self, timeout: float | None = None) -> bool:
        """Block until the run is open (or ended) [s]; True if it is."""
        return self._opened.wait(timeout)

    def pose(self) -> tuple[float, float, float]:
        """The controller's latest pose of the robot (x [m], y [m], theta [rad]); NaN before it has one."""
        st = self.controller_status
        return st.pursuer if st is not None else (float("nan"),) * 3

    def stop(self) -> None:
        """Ask the run to end at its next game tick (idempotent; returns at once)."""
        self._stop.set()

    def wait(self, timeout: float | None = None):
        """The run's :class:`~ddr_pursuit.runtime.session_run.RunOutcome` once it ended (re-raises the run's exception);
        None if ``timeout`` [s] passed first."""
        self._thread.join(timeout)
        if self._thread.is_alive():
            return None
        if self.error is not None:
            raise self.error
        return self.outcome

    def __enter__(self) -> BackgroundRun:
        self._signals = signals_raise().__enter__()  # main thread only (elsewhere it does nothing)
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        try:
            self._thread.join()
        finally:
            self._signals.__exit__(None, None, None)
        if exc[0] is None and self.error is not None:
            raise self.error


def run_in_background(opts, feed: TargetFeed, *, on_open=None) -> BackgroundRun:
    """Start run ``opts`` (:class:`ddr_pursuit.runtime.RunOptions`, any transport with a registry target: can or
    plant) with the ``python`` target source fed by ``feed``; the started :class:`BackgroundRun`.

    ParameterError for a lockstep run (a feed is stamped on the wall clock) or another transport.
    """
    if not isinstance(feed, TargetFeed):
        raise ParameterError(f"feed={feed!r}: must be a TargetFeed")
    if opts.lockstep:
        raise ParameterError("lockstep=True: a python target is stamped on the wall clock (time.monotonic_ns)")
    if opts.transport not in ("can", "plant"):
        raise ParameterError(f"transport={opts.transport!r}: a python target drives the can or plant transport "
                             f"(the others bring their own target)")
    opts = replace(opts, target=replace(opts.target, source="python", feed=feed))
    return BackgroundRun(opts, feed, on_open).start()
