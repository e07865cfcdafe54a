"""Progress bars for long work (``check``, ``profile``, table builds, the benchmarks).

One rule, in :func:`wanted`: a bar is drawn on **stderr only**, and only when stderr is a
terminal and the command was not asked for ``--json``. Piped, redirected, under journald or
under ``--json`` nothing is written at all, so machine output and logs stay clean.

No dependency: one line redrawn with a carriage return, at most every ``interval_s`` [s],
erased when the work ends (the results printed afterwards start on a clean line)::

    with progress.bar(len(work), "runs", quiet=args.json) as bar:
        for w in work:
            do(w)
            bar.update()

``bar(done, total)`` also works as a plain callback (what
:meth:`controller.capture.table.CapturePolicyTable.build` takes: ``controller/`` does not
import ``tools``), and :func:`timed` moves a bar by wall time for work that cannot report
(the profiler's fixed-rate loop: the bar is drawn from its own thread, never from the loop).
"""
from __future__ import annotations

import math
import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["wanted", "Bar", "bar", "timed", "WIDTH"]

#: cells of the bar itself [characters]
WIDTH = 28


def wanted(stream=None, *, quiet: bool = False) -> bool:
    """True when a bar should be drawn on ``stream`` (default stderr): a terminal, not ``quiet`` (``--json``)."""
    if quiet:
        return False
    s = sys.stderr if stream is None else stream
    try:
        return bool(s.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Bar:
    """One progress line for ``total`` units of ``label``; draws nothing unless :func:`wanted`.

    ``update(n)`` advances by ``n`` units, ``set(done)`` or ``bar(done, total)`` moves to
    ``done``; ``echo(text)`` prints a line of results to stdout without tearing the bar;
    ``close()`` (or leaving the ``with`` block) erases it. ``interval_s`` [s] limits redraws;
    ``clock`` returns seconds (injected in tests).
    """

    def __init__(self, total: float, label: str = "", *, stream=None, quiet: bool = False,
                 interval_s: float = 0.1, clock=time.monotonic) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = wanted(self.stream, quiet=quiet)
        self.total = float(total) if total and math.isfinite(total) and total > 0 else 1.0
        self.label = label
        self.done = 0.0
        self.interval_s = float(interval_s)
        self._clock = clock
        self._t0 = clock()
        self._drawn_at = -math.inf
        self._width = 0  # characters on the line now (to erase them)
        self._lock = threading.Lock()

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __call__(self, done: float, total: float | None = None) -> None:
        """Callback form: ``done`` of ``total`` units (``total`` None: keep this bar's)."""
        if total is not None and total > 0 and math.isfinite(total):
            self.total = float(total)
        self.set(done)

    def update(self, n: float = 1.0) -> None:
        """Advance by ``n`` units."""
        self.set(self.done + n)

    def set(self, done: float) -> None:
        """Move to ``done`` units (clamped to ``[0, total]``); redraw when due or at the end."""
        self.done = min(max(float(done), 0.0), self.total)
        if not self.enabled:
            return
        now = self._clock()
        if now - self._drawn_at >= self.interval_s or self.done >= self.total:
            self._draw(now)

    def line(self, now: float | None = None) -> str:
        """The text of the bar at ``now`` [s of ``clock``]: label, cells, percent, count, elapsed, ETA."""
        now = self._clock() if now is None else now
        f = self.done / self.total
        k = int(round(f * WIDTH))
        el = max(now - self._t0, 0.0)
        eta = f"{el * (1.0 - f) / f:.0f} s" if f > 0.0 else "-"
        count = (f"{self.done:.0f}/{self.total:.0f}" if float(self.total).is_integer() and float(self.done).is_integer()
                 else f"{self.done:.3g}/{self.total:.3g}")
        return f"{self.label} [{'#' * k}{'.' * (WIDTH - k)}] {100.0 * f:3.0f}% {count}  {el:.0f} s, eta {eta}"

    def _draw(self, now: float) -> None:
        text = self.line(now)
        with self._lock:
            pad = " " * max(self._width - len(text), 0)  # cover a longer previous line
            self._write("\r" + text + pad)
            self._width = len(text)
            self._drawn_at = now

    def _write(self, s: str) -> None:
        try:
            self.stream.write(s)
            self.stream.flush()
        except (OSError, ValueError):  # the terminal went away: the work goes on without a bar
            self.enabled = False

    def clear(self) -> None:
        """Erase the bar's line (it is redrawn by the next update)."""
        if self.enabled and self._width:
            with self._lock:
                self._write("\r" + " " * self._width + "\r")
                self._width = 0
                self._drawn_at = -math.inf

    def echo(self, text: str) -> None:
        """Print ``text`` to stdout as a whole line, the bar erased first and redrawn after."""
        self.clear()
        print(text, flush=True)
        if self.enabled:
            self._draw(self._clock())

    def close(self) -> None:
        """Erase the bar (idempotent)."""
        self.clear()
        self.enabled = False


def bar(total: float, label: str = "", *, quiet: bool = False, stream=None, interval_s: float = 0.1) -> Bar:
    """A :class:`Bar` of ``total`` units (quiet under ``--json``; nothing without a terminal)."""
    return Bar(total, label, stream=stream, quiet=quiet, interval_s=interval_s)


@contextmanager
def timed(seconds: float, label: str = "", *, quiet: bool = False, stream=None, interval_s: float = 1.0):
    """A bar moved by wall time over ``seconds`` [s], redrawn every ``interval_s`` [s] from its own thread.

    For work that cannot report as it goes (a fixed-rate loop must not write to a terminal):
    the thread sleeps between redraws and never touches the work's state. Yields the bar.
    """
    b = Bar(seconds, label, stream=stream, quiet=quiet, interval_s=0.0)
    stop = threading.Event()
    th = None
    if b.enabled:
        t0 = time.monotonic()

        def run() -> None:
            while not stop.wait(interval_s):
                b.set(min(time.monotonic() - t0, seconds))

        th = threading.Thread(target=run, name="progress", daemon=True)
        th.start()
    try:
        yield b
    finally:
        stop.set()
        if th is not None:
            th.join()
        b.close()
