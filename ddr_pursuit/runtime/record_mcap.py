"""The run record (MCAP, JSON-schema channels) and the ~1 Hz status line, both written off the real-time path.

The loop's ``observe`` calls :meth:`RunTap.put` once per game tick: it copies a
fixed set of floats (:data:`TICK_FIELDS`) into a preallocated ring
(:class:`FloatRing`) and returns; nothing is allocated that outlives the call.
A writer thread drains the ring every :data:`DRAIN_S`, turns rows into JSON
messages on ``/ddr/tick``, and logs the status line once per
``status_period_s`` of wall time. A full ring drops the row and counts it
(``dropped`` in the ``end`` event) and never blocks a wall-clock loop; in
lockstep (simulated time, no deadline) the loop waits for the writer instead, so
a simulated run's record is complete.

Channels (message encoding ``json``, schema encoding ``jsonschema``; the layout
with units is in docs/records.md): ``/ddr/config`` once at the start (the run's
options and robot file), ``/ddr/tick`` every game tick, ``/ddr/event`` (start,
arm, capture, resume, halt, signal, end), ``/ddr/inputs`` (every input surface's refusals by reason,
:mod:`ddr_pursuit.runtime.record_inputs`: every :data:`INPUTS_PERIOD_S` of game time while the run goes on,
and ``final`` at the end, the same counts as the summary's), ``/ddr/game`` once when the drives arm (the game
actually played: the controller's parameters after every configure-time change, the vehicle fit's,
:mod:`ddr_pursuit.runtime.record_game`). Log times are the wall clock at the
start plus the game time, so Foxglove's timeline reads in game seconds. The 3D
view's ``/ddr/scene``, ``/ddr/tf``, ``/ddr/pose`` (Foxglove's well-known schemas,
:mod:`ddr_pursuit.runtime.record_foxglove`) every 0.1 s of game time.

Crash-safe and exclusive: every :data:`FLUSH_S` of wall time the writer ends the
chunk in progress and fsyncs, so a SIGKILL or a power cut leaves a ``PATH.part``
readable up to the last flush (``replay`` recovers it and says so); ``PATH.part``
is created with O_EXCL and flock-ed, so a second run with the same path is refused.
The format is :mod:`ddr_pursuit.runtime.record_format`; :func:`ddr_pursuit.runtime.record_read.read_record`
reads it back.
"""
from __future__ import annotations

import errno
import json
import logging
import math
import os
import threading
import time
from array import array

from . import record_foxglove as view
from .record_format import (
    EVENTS,
    PROFILE,
    SCHEMAS,
    TICK_FIELDS,
    TOPICS,
    finite,
    jsonable,
    package_version,
    prune,
    tick_json,
    tick_message,
)
from .record_game import game_message
from .record_inputs import status_words
from .record_read import being_written

try:
    import fcntl
except ImportError:  # not POSIX: O_EXCL alone keeps a second writer out
    fcntl = None  # type: ignore[assignment]  # the module or nothing: every use checks for None

__all__ = ["FloatRing", "RunTap", "DRAIN_S", "BATCH", "PAUSE_S", "JOIN_S", "FLUSH_S", "INPUTS_PERIOD_S"]

log = logging.getLogger("ddr_pursuit.status")

_W = len(TICK_FIELDS)
_EV_ARM, _EV_CAPTURE, _EV_RESUME = 1, 2, 3
#: the writer thread's wake-up period [s]
DRAIN_S = 0.05
#: rows the writer turns into messages while holding the GIL (~20-100 us each), and its pause between [s]
BATCH, PAUSE_S = 16, 0.0002
#: longest wait for the writer thread when the run ends [s] (it writes what the ring holds first)
JOIN_S = 30.0
#: wall time between two chunk flushes [s]: a crash (SIGKILL, power cut) loses at most about this much
FLUSH_S = 1.0
#: game time between two periodic ``/ddr/inputs`` counts [s] (what a crash's record keeps of the refusals)
INPUTS_PERIOD_S = 1.0
#: every channel: (name, topic, JSON schema); the run's own three, then the 3D view's (Foxglove's schemas)
_CHANNELS = tuple((n, TOPICS[n], SCHEMAS[n]) for n in TOPICS) + \
    tuple((n, view.TOPICS[n], view.SCHEMAS[n]) for n in view.TOPICS)


class FloatRing:
    """A single-producer, single-consumer ring of ``capacity`` rows of ``width`` floats, preallocated.

    The producer calls :meth:`slot`, writes ``buf[base + i]`` and :meth:`commit`; the consumer
    :meth:`rows` then :meth:`release`. Counters only grow (the GIL makes each store atomic); a full
    ring refuses the row (``slot`` returns -1) and counts it in ``dropped``.
    """

    def __init__(self, capacity: int, width: int) -> None:
        self.capacity, self.width = int(capacity), int(width)
        self.buf = array("d", bytes(8 * self.capacity * self.width))
        self.head = 0   # rows committed (producer)
        self.tail = 0   # rows released (consumer)
        self.dropped = 0

    def full(self) -> bool:
        return self.head - self.tail >= self.capacity

    def slot(self) -> int:
        """The base index of the next row, or -1 (counted as dropped) when the ring is full."""
        h = self.head
        if h - self.tail >= self.capacity:
            self.dropped += 1
            return -1
        return (h % self.capacity) * self.width

    def commit(self) -> None:
        self.head += 1

    def rows(self, limit: int = 1 << 30):
        """The committed, unreleased rows as lists of floats (consumer side; allocates)."""
        h, w, buf = self.head, self.width, self.buf
        out = []
        for k in range(self.tail, min(h, self.tail + limit)):
            b = (k % self.capacity) * w
            out.append(buf[b:b + w].tolist())
        return out

    def release(self, n: int) -> None:
        self.tail += n


def _taken(path: str, tmp: str) -> OSError:
    """The error for a second writer of ``path`` (its ``tmp`` exists): who has it, and what to do."""
    if fcntl is None or being_written(tmp):
        why = f"another run is writing it now ({tmp} is locked by that process)"
    else:
        why = (f"{tmp} is left from a run that did not end cleanly (`ddr-pursuit replay {tmp}` recovers it): "
               "move it away or delete it to record here")
    return FileExistsError(errno.EEXIST, why)


class _Mcap:
    """The MCAP file: header, the JSON-schema channels, chunked (zstd) messages, summary on finish.

    Exclusive: ``PATH.part`` is created with O_EXCL and locked (flock) for the whole run, so a second run
    with the same path is refused at start (FileExistsError naming the reason) and never writes into this
    one's file; a ``.part`` a crash left is never overwritten. :meth:`flush` ends the chunk in progress
    and fsyncs: a reader can use every message up to the last flush (:func:`read_record` ``recover``)."""

    def __init__(self, path: str) -> None:
        from mcap.writer import CompressionType, Writer
        self.path = path
        self.tmp = f"{path}.part"
        try:
            fd = os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
        except FileExistsError:
            raise _taken(path, self.tmp) from None
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # ours alone: O_EXCL just created it
                except OSError:  # a filesystem without flock: O_EXCL alone keeps a second writer out
                    pass
            self.stream = os.fdopen(fd, "wb")
            self._open(CompressionType, Writer)
        except BaseException:
            # nothing of a record yet: leave no .part that would look like a crashed run's
            if hasattr(self, "stream"):
                self.stream.close()
            else:
                os.close(fd)
            os.unlink(self.tmp)
            raise

    def _open(self, CompressionType, Writer) -> None:
        comp = CompressionType.ZSTD
        try:
            import zstandard  # noqa: F401  (mcap's optional dependency)
        except ImportError:
            comp = CompressionType.NONE
        self.w = Writer(self.stream, chunk_size=256 * 1024, compression=comp)
        self.w.start(profile=PROFILE, library=f"ddr-pursuit {package_version()}")
        self.ch = {}
        for name, topic, schema in _CHANNELS:
            sid = self.w.register_schema(name=schema["title"], encoding="jsonschema",
                                         data=json.dumps(schema).encode())
            self.ch[name] = self.w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self.seq = {name: 0 for name in self.ch}

    def add(self, name: str, log_ns: int, obj) -> None:
        """One message: ``obj`` a JSON-able dict, or bytes already encoded."""
        data = obj if isinstance(obj, bytes) else json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()
        self.w.add_message(self.ch[name], log_time=log_ns, data=data, publish_time=log_ns, sequence=self.seq[name])
        self.seq[name] += 1

    def flush(self) -> None:
        """End the chunk in progress (with its message index), write it and fsync: what a crash keeps."""
        self.w.flush()
        os.fsync(self.stream.fileno())

    def finish(self) -> None:
        """Summary and footer, fsync, then the file takes its name (a reader never sees half a record
        under it); the lock goes with the close, after the rename."""
        try:
            self.w.finish()
            self.stream.flush()
            os.fsync(self.stream.fileno())
            os.replace(self.tmp, self.path)
            _fsync_dir(self.path)
        finally:
            self.stream.close()


def _fsync_dir(path: str) -> None:
    """Make a rename in ``path``'s folder durable (best effort: not every filesystem allows it)."""
    try:
        fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class RunTap:
    """The loop's tap: ring in (hot), record + status line out (writer thread).

    Parameters
    ----------
    controller : controller.loop.PursuitController
        Read on the hot path by its public fields (pose, evader, command, mode, code, reason, ttc).
    path : str
        The ``.mcap`` to write ("" : no record, the status line only). Written as ``PATH.part`` and
        renamed when closed.
    config : dict
        The ``/ddr/config`` message (options, robot file).
    capacity : int
        Ring rows [-] (at 100 Hz the default holds 80 s of ticks).
    lockstep : bool
        A full ring makes the (simulated-time) loop wait instead of dropping.
    status_period_s : float
        Wall time between status lines [s] (0: none).
    bus : object, optional
        Something with ``stats.bits`` [bit] and ``stats.bitrate`` [bit/s] (the CAN bus) for the load figure.
    capture_m : float
        Capture distance [m] (for the config message).
    clock : callable
        Monotonic wall clock [s] that paces the status line.

    ``surfaces`` (set once the transport exists: :func:`ddr_pursuit.runtime.record_inputs.surfaces`) are the
    run's input surfaces, whose refusals by reason go to ``/ddr/inputs`` and (but the target's, which come
    from ``inputs``) to the status line. ``game_fit`` (set once the transport exists: a callable returning its
    vehicle fit dict or None) goes into ``/ddr/game`` with the controller's parameters when the drives arm.
    """

    def __init__(self, controller, *, path: str = "", config: dict | None = None, capacity: int = 8192,
                 lockstep: bool = False, status_period_s: float = 1.0, bus=None, capture_m: float = math.nan,
                 clock=time.monotonic) -> None:
        self.c = controller
        self.path = path
        self.config = dict(config or {})
        self.ticks = FloatRing(capacity, _W)
        self.events = FloatRing(256, 3)
        self.lockstep = bool(lockstep)
        self.status_period_s = float(status_period_s)
        self.bus = bus
        self.capture_m = float(capture_m)
        self.clock = clock
        self.armed = False
        self.active = False  # set by start()
        self.closed = False
        self.written = 0
        self.error: str | None = None
        self._file: _Mcap | None = None
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()
        self._stop = False
        self._epoch_ns = time.time_ns()
        self._last: list | None = None
        self._logged: list | None = None
        self._status_wall = -math.inf
        self._status_t = math.nan
        self._status_bits = 0
        self._view_t = -math.inf  # game time of the next 3D-view message [s]
        self._viewed: list | None = None
        self._flushed_wall = clock()
        self.flushes = 0
        self.surfaces: list = []
        self.game_fit = None  # callable -> the transport's vehicle fit (dict) or None, read when the drives arm
        self._game_words: str | None = None  # the status line's game word, once known
        self._inputs_t = -math.inf  # game time of the next periodic /ddr/inputs count [s]

    # -- producer (the loop's thread) -------------------------------------------------------
    def put(self, t: float, now_ns: int, sent_l: float, sent_r: float, truth) -> None:
        """Copy one game tick at ``t`` [s] / ``now_ns`` [ns] (wheel command as sent [rad/s], ground truth
        ``(xp, yp, thp, xe, ye)`` or None) into the ring. Allocation-free once warm; never raises."""
        if not self.active:
            return
        if not self.armed:
            self.armed = True
            self.event(_EV_ARM, t)
        ring = self.ticks
        b = ring.slot()
        if b < 0:
            if not self.lockstep or self.closed or self._thread is None:
                return
            while ring.full() and not self._stop:  # simulated time: no deadline to miss
                self._wake.set()
                time.sleep(0.001)
            b = ring.slot()
            ring.dropped -= 1  # the first refusal was waited out, not dropped
            if b < 0:
                return
        c, buf = self.c, ring.buf
        buf[b] = t
        buf[b + 1] = c.xp
        buf[b + 2] = c.yp
        buf[b + 3] = c.th
        buf[b + 4] = c.xe
        buf[b + 5] = c.ye
        buf[b + 6] = (now_ns - c.ev_t_ns) * 1e-9 if c.have_ev else math.nan
        w = c.wheel_cmd
        buf[b + 7] = w[0]
        buf[b + 8] = w[1]
        buf[b + 9] = sent_l
        buf[b + 10] = sent_r
        buf[b + 11] = c.mode
        buf[b + 12] = c.code
        buf[b + 13] = c.reason
        buf[b + 14] = c.ttc
        if truth is None:
            buf[b + 15] = buf[b + 16] = buf[b + 17] = buf[b + 18] = buf[b + 19] = math.nan
        else:
            buf[b + 15], buf[b + 16], buf[b + 17], buf[b + 18], buf[b + 19] = truth
        ring.commit()

    def event(self, kind: int, t: float, value: float = math.nan) -> None:
        """An event of kind ``EVENTS[kind]`` at ``t`` [s] with a number (e.g. the distance [m]); hot-path safe."""
        ring = self.events
        b = ring.slot()
        if b < 0:
            return
        buf = ring.buf
        buf[b] = t
        buf[b + 1] = kind
        buf[b + 2] = value
        ring.commit()

    def capture(self, t: float, distance: float) -> None:
        """A capture at ``t`` [s], at ``distance`` [m]."""
        self.event(_EV_CAPTURE, t, distance)

    def resume(self, t: float, distance: float) -> None:
        """Continuous runs: the chase resumed at ``t`` [s] with the target ``distance`` [m] away."""
        self.event(_EV_RESUME, t, distance)

    # -- the writer thread ------------------------------------------------------------------
    def start(self, thread: bool = True) -> None:
        """Open the record (config + start event) and start the writer thread (``thread`` False: tests
        call :meth:`drain` themselves). OSError if the file cannot be created. Without a record and
        with INFO off the tap stays idle: no thread, ``put`` returns at once."""
        self.active = bool(self.path) or (self.status_period_s > 0.0 and log.isEnabledFor(logging.INFO))
        if not self.active:
            return
        if self.path:
            self._file = _Mcap(self.path)
            cfg = dict(self.config, capture_distance_m=finite(self.capture_m))
            self._file.add("config", self._epoch_ns, {k: v for k, v in jsonable(cfg).items() if v is not None})
            self._write_event(0.0, "start", "", math.nan)
        if thread:
            self._thread = threading.Thread(target=self._run, name="ddr-record", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            self._wake.wait(DRAIN_S)
            self._wake.clear()
            self.drain()

    def drain(self, batch: int = BATCH, status: bool = True, pause_s: float = PAUSE_S) -> None:
        """Write what the rings hold and, once a period, the status line. Rows go in batches of ``batch``
        with a ``pause_s`` [s] sleep between them: the loop thread, woken meanwhile, takes the GIL then
        (a bare ``sleep(0)`` would take it straight back), so a tick waits at most one batch. Never raises
        (a failing disk is logged once and the rows dropped)."""
        while True:
            evs = self.events.rows()
            for t, kind, value in evs:
                self._write_event(t, EVENTS[int(kind)], "", value)
                if int(kind) == _EV_ARM:
                    self._write_game(t)
            self.events.release(len(evs))
            ring = self.ticks
            if self._file is None or self.error:  # the status line needs the newest row only
                n = ring.head - ring.tail
                if n:
                    ring.release(n - 1)
                    self._last = ring.rows(1)[0]
                    ring.release(1)
                break
            rows = ring.rows(batch)
            if not rows:
                break
            for row in rows:
                self._write_tick(row)
            self._last = rows[-1]
            ring.release(len(rows))
            if len(rows) < batch:
                break
            if pause_s > 0:
                time.sleep(pause_s)
        self._maybe_inputs()
        self._maybe_flush()
        if status:
            self._maybe_status()

    def _maybe_flush(self, force: bool = False) -> None:
        """End the chunk and fsync once per :data:`FLUSH_S` of wall time (``force``: now), so a crash keeps
        everything up to the last flush."""
        if self._file is None or self.error:
            return
        wall = self.clock()
        if not force and wall - self._flushed_wall < FLUSH_S:
            return
        self._flushed_wall = wall
        try:
            self._file.flush()
            self.flushes += 1
        except (OSError, ValueError) as e:
            self._fail(e)

    def _write_tick(self, row: list) -> None:
        if self._file is None or self.error:
            return
        try:
            log_ns = self._epoch_ns + int(row[0] * 1e9)
            self._file.add("tick", log_ns, tick_json(row))
            self.written += 1
            if row[0] >= self._view_t:
                self._write_view(row, log_ns)
        except (OSError, ValueError) as e:
            self._fail(e)

    def _write_view(self, row: list, log_ns: int) -> None:
        """The 3D view's messages (scene, transform, pose) of one row, every VIEW_PERIOD_S of game time."""
        cap, file = finite(self.capture_m), self._file
        if file is None:  # closed under us (a failed write): the view goes with the rest
            return
        for name, data in view.view_messages(tick_message(row), log_ns, cap):
            file.add(name, log_ns, data)
        self._view_t, self._viewed = row[0] + view.VIEW_PERIOD_S, row

    def _maybe_inputs(self) -> None:
        """The periodic ``/ddr/inputs`` counts, once per :data:`INPUTS_PERIOD_S` of game time. They are read
        now, so they are stamped with the game time of the newest tick the loop has handed over, read right
        after them (a lockstep loop may be far ahead of the rows written): the counts include every refusal up
        to that tick and perhaps some of the next one's."""
        if self._file is None or self.error or not self.surfaces:
            return
        ring = self.ticks
        if ring.head == 0 or self._newest_t() < self._inputs_t:
            return
        counts = [(s.name, s.counts()) for s in self.surfaces]
        t = self._newest_t()
        self._inputs_t = (math.floor(t / INPUTS_PERIOD_S) + 1) * INPUTS_PERIOD_S  # on the grid: no drift
        try:
            self._write_counts(t, counts, False)
        except (OSError, ValueError) as e:
            self._fail(e)

    def _newest_t(self) -> float:
        """Game time of the newest tick in the ring [s] (the row before ``head``: never the one being written)."""
        ring = self.ticks
        return ring.buf[((ring.head - 1) % ring.capacity) * ring.width]

    def _write_counts(self, t: float, counts: list, final: bool) -> None:
        """One ``/ddr/inputs`` message per input surface (``counts``: name, counts) at game time ``t`` [s]."""
        f = self._file
        if f is None:
            return
        log_ns = self._epoch_ns + int(t * 1e9)
        for name, c in counts:
            f.add("inputs", log_ns, prune({"t": finite(t), "surface": name, "final": final, **c}))

    def _write_game(self, t: float) -> None:
        """``/ddr/game`` at arm time ``t`` [s]: the controller is configured for good by then (it cannot be
        reconfigured while active). A fit that cannot be read is left out (logged), never the record's end."""
        if self._file is None or self.error:
            return
        try:
            fit = self.game_fit() if self.game_fit is not None else None
        except Exception as e:  # the transport's business: the game's parameters are still worth writing
            logging.getLogger("ddr_pursuit.record").warning("record: the vehicle fit not read: %s", e)
            fit = None
        try:
            self._file.add("game", self._epoch_ns + int((finite(t) or 0.0) * 1e9),
                           game_message(self.c, fit, t))
        except (OSError, ValueError) as e:
            self._fail(e)

    def _write_event(self, t: float, name: str, detail: str, value: float) -> None:
        if self._file is None or self.error:
            return
        t = finite(t)
        try:
            self._file.add("event", self._epoch_ns + int((t or 0.0) * 1e9),
                           prune({"t": t, "event": name, "detail": detail, "value": finite(value)}))
        except (OSError, ValueError) as e:
            self._fail(e)

    def _fail(self, e: Exception) -> None:
        if self.error is not None:  # one line per record, however often the disk says no
            return
        self.error = f"{type(e).__name__}: {e}"
        logging.getLogger("ddr_pursuit.record").error("record %s: writing stopped: %s", self.path, self.error)

    def _maybe_status(self, force: bool = False) -> None:
        """The status line, at most once per ``status_period_s`` of wall time (``force``: now)."""
        if self._last is None or self.status_period_s <= 0.0:
            return
        wall = self.clock()
        if not force and wall - self._status_wall < self.status_period_s:
            return
        if self._last is self._logged:  # nothing new since the last line (a lockstep run that ended fast)
            return
        self._status_wall, self._logged = wall, self._last
        if log.isEnabledFor(logging.INFO):
            log.info("%s", self.status_line(self._last))

    def status_line(self, row: list) -> str:
        """``status t=12.0s mode=capture region=II d=1.42m reason=ok load=4.5%`` of one ring row (one
        line, no ANSI; the load over the game time since the previous line, where there is a bus)."""
        m = tick_message(row)
        d = m.get("distance")  # absent: no evader yet
        line = (f"status t={row[0]:.1f}s mode={m['mode']} region={m['region']} "
                f"d={'-' if d is None else f'{d:.2f}'}m reason={m['reason']}")
        stats = getattr(self.bus, "stats", None)
        if stats is not None:
            bits, t = stats.bits, row[0]
            dt = t - self._status_t
            if dt > 0 and stats.bitrate > 0:
                line += f" load={100.0 * (bits - self._status_bits) / (dt * stats.bitrate):.1f}%"
            else:
                line += " load=-"
            self._status_t, self._status_bits = t, bits
        inputs = getattr(self, "inputs", None)  # runtime.targets.input_status: refusals by reason
        if inputs is not None:
            line += inputs()
        return line + status_words(self.surfaces) + self._game_word()  # + the refusals (when any), the fit

    def _game_word(self) -> str:
        """`` game=vehicle:Vp=3,b=1.45`` when the vehicle fit replaced the robot file's game at connect (read once
        the drives armed: the fit is done by then), else ""."""
        if self._game_words is None and self.armed:
            try:
                fit = self.game_fit() if self.game_fit is not None else None
            except Exception:  # the transport's business: the status line goes on without it
                fit = None
            self._game_words = (f" game=vehicle:Vp={fit['vp']:.3g},b={fit['b']:.3g}"
                                if isinstance(fit, dict) and fit.get("rebuilt") else "")
        return self._game_words or ""

    # -- the end ----------------------------------------------------------------------------
    def close(self, result=None, *, end: str | None = None, status: int | None = None) -> None:
        """Stop the thread, write what is left, the ``halt`` / ``signal`` and ``end`` events and the footer.

        ``result`` a :class:`controller.session.SessionResult` (or ``end`` / ``status`` given alone). Idempotent;
        never raises (the loop's stop has gone out already: a record problem is logged, not raised)."""
        if self.closed:
            return
        self.closed = True
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(JOIN_S)
            if self._thread.is_alive():  # a hung disk: leave the .part file rather than race the thread
                self._fail(TimeoutError(f"the writer did not finish within {JOIN_S:g} s"))
                return
        self.drain(batch=1 << 30, status=False, pause_s=0.0)
        if self._file is not None and not self.error and self._last is not None and self._last is not self._viewed:
            try:  # the scene as the run left it
                self._write_view(self._last, self._epoch_ns + int(self._last[0] * 1e9))
            except (OSError, ValueError) as e:
                self._fail(e)
        self._maybe_status(force=True)
        end = end if result is None else result.end
        status = status if result is None else result.status
        t = self._last[0] if self._last else 0.0
        if self._file is not None and not self.error and self.surfaces:
            try:  # the loop has stopped: these are the counts the summary reports
                self._write_counts(t, [(s.name, s.counts()) for s in self.surfaces], True)
            except (OSError, ValueError) as e:
                self._fail(e)
        if result is not None and result.signal is not None:
            import signal as _signal
            self._write_event(t, "signal", _signal.Signals(result.signal).name, result.signal)
        elif end and (end.startswith("halted") or end.startswith("not ready") or end.startswith("exception")):
            self._write_event(t, "halt", end, math.nan)
        self._write_event(t, "end", json.dumps({"end": end, "exit_status": status, "ticks_recorded": self.written,
                                                "dropped": self.ticks.dropped}), math.nan)
        if self._file is not None:
            try:
                self._file.finish()
            except OSError as e:
                self._fail(e)
            self._file = None

    def report(self) -> dict:
        """The record's figures for the run summary."""
        return {"path": self.path, "ticks": self.written, "dropped": self.ticks.dropped,
                "error": self.error} if self.path else {}
