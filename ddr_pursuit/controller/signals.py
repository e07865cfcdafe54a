"""The signals that end a process: SIGTERM, SIGHUP and SIGINT become exceptions, once, and exit 128 + N.

While a session runs (:func:`session_handlers`, installed by
:meth:`ddr_pursuit.controller.session.Session.run`), the first of them raises
:class:`Terminated` (SIGTERM, SIGHUP) or KeyboardInterrupt (SIGINT) in the
loop, whose ``finally`` puts the stop on the wire; a second one while that
stop goes out is not raised again (it would cut the ending short), and the
stop itself runs with the three held off (:class:`deferred`).

A command-line process (:class:`process_handlers`, around every
``ddr-pursuit`` command) turns SIGTERM and SIGHUP into :class:`Terminated` too,
outside any session, so that the process exits 128 + N instead of being killed
by the default action (exit -N to a supervisor): before the session (a policy
table being built), and after it (the summary, the record, the plot being
written) -- where the signal that ended the session already decided the exit
status and a second one (``systemctl stop`` twice, an impatient operator) is
let go by: the session's stop is already on the wire.

Signal handlers can only be set from the main thread; elsewhere these do nothing.
"""
from __future__ import annotations

import signal
import threading

__all__ = ["Terminated", "exit_status", "HANDLED", "session_handlers", "process_handlers", "signals_raise",
           "deferred"]

#: SIGTERM and SIGHUP, where the platform has them
HANDLED = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived while a session ran (like KeyboardInterrupt for SIGINT)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)


def exit_status(signum: int) -> int:
    """The process exit status of a session ended by signal ``signum``: 128 + signum."""
    return 128 + int(signum)


class _Process:
    """The one ending signal of this process, once a session or the process handler raised it."""

    ending: int | None = None


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def session_handlers():
    """SIGTERM/SIGHUP -> :class:`Terminated` and SIGINT -> KeyboardInterrupt, the first one only, while a
    session runs (main thread only); returns the undo.

    SIGINT is set too because a shell starts a background job (``ddr-pursuit run &`` in a script) with SIGINT
    ignored, and Python keeps that: ``kill -INT`` would then be lost while the robot drives. Any signal
    meant to end the process must stop the robot.
    """
    if not _main_thread():
        return lambda: None
    fired: list[int] = []

    def handler(signum, frame) -> None:
        if fired:  # the session is already ending: raising again would cut its stop short
            return
        fired.append(signum)
        _Process.ending = signum
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)
    old = {s: signal.signal(s, handler) for s in (*HANDLED, signal.SIGINT)}

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h)
    return restore


class signals_raise:
    """Context manager: SIGTERM/SIGHUP raise :class:`Terminated` inside the block (main thread only).

    For configure-time work that must still clean up on a signal (reaping a child
    started while connecting, before the session runs).
    """

    def __enter__(self):
        self._restore = session_handlers()
        return self

    def __exit__(self, *exc) -> None:
        self._restore()


class process_handlers:
    """Context manager around a command-line process's work: SIGTERM/SIGHUP raise :class:`Terminated` outside
    a session (catch it and exit :func:`exit_status`; SIGINT raises KeyboardInterrupt, as Python's own
    handler), and all three are let go by once a session was ended by one.

    ``final``: the block is the process's own command line, so its exit status is decided when the block
    ends; the two are then ignored, not restored (the default action would turn that status into -N while
    the interpreter shuts down). In-process callers (tests) get the old handlers back."""

    def __init__(self, final: bool = False) -> None:
        self.final = final

    def __enter__(self):
        self._old = None
        _Process.ending = None
        if _main_thread():
            # SIGINT only where it would raise KeyboardInterrupt anyway (not where a shell set it ignored)
            ours = (*HANDLED, signal.SIGINT) if signal.getsignal(signal.SIGINT) is signal.default_int_handler \
                else HANDLED
            self._old = {s: signal.signal(s, self._handler) for s in ours}
        return self

    @staticmethod
    def _handler(signum, frame) -> None:
        if _Process.ending is not None:  # a session's ending (or ours) is under way: its status stands
            return
        _Process.ending = signum
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            for s, h in self._old.items():
                signal.signal(s, signal.SIG_IGN if self.final else h)
        _Process.ending = None


class deferred:
    """Hold SIGINT/SIGTERM/SIGHUP while the stop goes out; re-deliver nothing (the session is ending anyway)."""

    def __enter__(self):
        self._old = None
        if _main_thread():
            self._old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, *HANDLED)}
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            for s, h in self._old.items():
                signal.signal(s, h)
