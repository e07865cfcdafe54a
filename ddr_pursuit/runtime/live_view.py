"""The live view: a running robot's record channels served over Foxglove's WebSocket protocol (optional).

``ddr-pursuit run ... --foxglove-live [HOST:]PORT`` starts, before the run, a WebSocket server of the
official ``foxglove-sdk`` (the ``[live]`` extra) on HOST (default 127.0.0.1: never more than this machine
unless the user names a host). It advertises the record's channels with the record's own JSON schemas
(:mod:`ddr_pursuit.runtime.record_format`, :mod:`ddr_pursuit.runtime.record_foxglove`): ``/ddr/config``,
``/ddr/tick``, ``/ddr/event``, ``/ddr/inputs`` and the 3D view's ``/ddr/scene`` (``foxglove.SceneUpdate``),
``/ddr/tf`` and ``/ddr/pose``, so Foxglove's 3D panel draws the chase while it happens.

Off the real-time path: the loop's thread does nothing for the view. A publisher thread wakes every
:data:`LIVE_PERIOD_S` of wall time, reads the newest tick the loop has already copied into the run tap's
ring (:class:`ddr_pursuit.runtime.record_mcap.RunTap`; a read of a committed row, never a consumer's
release, so the record's writer is undisturbed) and hands the SDK at most one message per channel (its
``log`` copies the bytes into each client's bounded queue and returns; a slow client loses the oldest
messages, never the run). ``/ddr/inputs`` goes every :data:`INPUTS_PERIOD_S`, ``/ddr/config`` whenever a
client subscribes to it. When the tap has no writer of its own (no record, no status line) the publisher
drains it instead.

Every way the run ends stops the server: the session's shutdown hook publishes the last scene and the end,
then :meth:`LiveView.close` (a context manager's exit, idempotent) stops the thread and the server.
"""
from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time
from typing import Any

from . import record_foxglove as view
from .options import LiveOptions
from .record_format import EVENTS, SCHEMAS, TOPICS, finite, jsonable, prune, tick_json, tick_message
from .record_game import game_message

__all__ = ["LiveView", "LiveViewError", "LIVE_PERIOD_S", "INPUTS_PERIOD_S", "CHANNELS"]

log = logging.getLogger("ddr_pursuit.live")

#: wall time between two publishes [s] (20 Hz: a viewer's frame rate, not the loop's)
LIVE_PERIOD_S = 0.05
#: wall time between two ``/ddr/inputs`` counts [s]
INPUTS_PERIOD_S = 1.0
#: longest wait for the publisher thread when the view closes [s]
JOIN_S = 5.0
#: every channel: (name, topic, JSON schema), the record's (record_mcap's order)
CHANNELS = tuple((n, TOPICS[n], SCHEMAS[n]) for n in TOPICS) + \
    tuple((n, view.TOPICS[n], view.SCHEMAS[n]) for n in view.TOPICS)


class LiveViewError(ValueError):
    """The live view cannot start (no ``foxglove-sdk``, the port taken): bad input, exit status 2."""


def _released(host: str, port: int, timeout_s: float) -> bool:
    """Wait until nothing listens on ``host``:``port`` any more, at most ``timeout_s`` [s]: the SDK's stop
    returns before its listener closes, and the next run on the same port must be able to bind it. Probed
    by binding (SO_REUSEADDR, as the SDK binds), not by connecting: no client the server would log."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    deadline = time.monotonic() + timeout_s
    while True:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((host, port))
                return True
            except OSError:
                if time.monotonic() >= deadline:
                    return False
        time.sleep(0.01)


def _listener(live: LiveView):
    """The SDK's server listener, passing subscriptions on to ``live`` (the SDK's thread; never raises)."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_subscribe(self, client, channel) -> None:
            live.on_subscribe(client, channel)

        def on_unsubscribe(self, client, channel) -> None:
            live.on_unsubscribe(client, channel)
    return Listener()


class LiveView:
    """A Foxglove WebSocket server of one run's channels; a context manager (the exit stops it).

    Parameters
    ----------
    opts : runtime.options.LiveOptions
        Where to listen (``port`` 0: the system picks one, read it from :attr:`port`).
    """

    def __init__(self, opts: LiveOptions) -> None:
        self.opts = opts
        self.server: Any = None
        self.channels: dict = {}
        self.tap: Any = None  # runtime.record_mcap.RunTap, once attached
        self.published = {name: 0 for name, _, _ in CHANNELS}
        self.errors = 0
        self.subscriptions = 0
        self._ctx: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._subscribed = threading.Condition()
        self._config_due = False
        self._game: bytes | None = None  # /ddr/game as sent at arm time (a viewer that joins later gets it too)
        self._drains = False
        self._head = 0          # ticks the tap's ring had at the last publish
        self._events = 0        # events of the tap's ring published
        self._inputs_wall = -math.inf
        self._epoch_ns = time.time_ns()
        self._closed = False
        self._port = opts.port

    # -- configure time -----------------------------------------------------------------------
    def open(self) -> LiveView:
        """Start the server (LiveViewError, naming the address, when it cannot listen); returns self."""
        try:
            import foxglove
        except ImportError:
            raise LiveViewError("--foxglove-live needs the foxglove-sdk package: pip install 'ddr-pursuit[live]'") \
                from None
        self._ctx = foxglove.Context()  # ours alone: no other sink of the process sees these channels
        for name, topic, schema in CHANNELS:
            self.channels[name] = foxglove.Channel(
                topic, message_encoding="json", context=self._ctx,
                schema=foxglove.Schema(name=str(schema["title"]), encoding="jsonschema", data=json.dumps(schema).encode()))
        try:
            self.server = foxglove.start_server(name="ddr-pursuit", host=self.opts.host, port=self.opts.port,
                                                context=self._ctx, server_listener=_listener(self))
        except RuntimeError as e:  # the SDK's FoxgloveError: "Failed to bind port: Address already in use"
            self._close_channels()
            raise LiveViewError(f"--foxglove-live {self.opts.host}:{self.opts.port}: cannot listen: {e}") from None
        self._port = int(self.server.port)  # kept: the SDK says 0 once stopped
        return self

    @property
    def port(self) -> int:
        """The port the server listens on [-] (the system's pick for port 0)."""
        return self._port

    @property
    def url(self) -> str:
        host = self.opts.host
        return f"ws://{'[' + host + ']' if ':' in host else host}:{self.port}"

    def __enter__(self) -> LiveView:
        return self if self.server is not None else self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the SDK's listener (its thread; must not raise) ------------------------------------------
    def on_subscribe(self, client, channel) -> None:
        if channel.topic == TOPICS["config"]:
            self._config_due = True  # a new viewer gets the run's options on its next publish
        with self._subscribed:
            self.subscriptions += 1
            self._subscribed.notify_all()

    def on_unsubscribe(self, client, channel) -> None:
        with self._subscribed:
            self.subscriptions -= 1

    def wait_subscribed(self, n: int, timeout_s: float) -> bool:
        """Wait until ``n`` channel subscriptions are open, at most ``timeout_s`` [s] (tests, tools)."""
        with self._subscribed:
            return self._subscribed.wait_for(lambda: self.subscriptions >= n, timeout_s)

    # -- the run ------------------------------------------------------------------------------
    def attach(self, transport, session) -> None:
        """``run(opts, on_open=...)``'s hook: follow ``session``'s run tap and start the publisher thread.

        The tap is ``session.run_tap`` (set by :func:`run_session`); the session's shutdown hook (which
        closes the record) is wrapped so that the last scene and the end go out once the record is closed."""
        close = session.on_shutdown
        tap = getattr(session, "run_tap", None)
        if tap is None or not hasattr(tap, "ticks"):
            log.warning("live view: the session has no run tap: nothing to serve")
            return
        self.tap = tap
        if not tap.active:  # no record, no status line: nobody drains the ring but us
            tap.active, self._drains = True, True
        self._config_due = True

        def on_shutdown(result) -> None:
            self._stop_thread()
            try:
                close(result)
            finally:
                self._final(result)
        session.on_shutdown = on_shutdown
        self._thread = threading.Thread(target=self._run, name="ddr-live", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(LIVE_PERIOD_S):
            self._guarded(self._publish)

    def _guarded(self, fn, *args) -> None:
        """``fn(*args)``; an error is counted and logged once, never raised (a viewer never ends a run)."""
        try:
            fn(*args)
        except Exception as e:  # noqa: BLE001  (the run goes on whatever the view does)
            self.errors += 1
            if self.errors == 1:
                log.error("live view: publishing failed (the run goes on): %s: %s", type(e).__name__, e)

    def _publish(self) -> None:
        """One publish: the newest tick (tick, scene, transform, pose), new events, the counts when due."""
        tap = self.tap
        if self._drains:
            tap.drain(status=False)
        if self._config_due:
            self._config_due = False
            self._log("config", self._epoch_ns, json.dumps(
                {k: v for k, v in jsonable(dict(tap.config, capture_distance_m=finite(tap.capture_m))).items()
                 if v is not None}, separators=(",", ":")).encode())
            if self._game is not None:
                self._log("game", self._epoch_ns, self._game)
        self._events_out()
        row = self._newest()
        if row is not None:
            self._tick_out(row)
        wall = time.monotonic()
        if wall - self._inputs_wall >= INPUTS_PERIOD_S and row is not None:
            self._inputs_wall = wall
            self._inputs_out(row[0], False)

    def _newest(self):
        """The newest row the loop committed to the tap's ring (a copy), or None when none is new. A slice
        of the buffer is one C call under the GIL: the row cannot change while it is copied, and the producer
        writes the row after it, never this one (the ring holds >= 256 rows)."""
        ring = self.tap.ticks
        head = ring.head
        if head == self._head:
            return None
        self._head = head
        b = ((head - 1) % ring.capacity) * ring.width
        return ring.buf[b:b + ring.width].tolist()

    def _tick_out(self, row: list) -> None:
        log_ns = self._epoch_ns + int(row[0] * 1e9)
        self._log("tick", log_ns, tick_json(row))
        for name, data in view.view_messages(tick_message(row), log_ns, finite(self.tap.capture_m)):
            self._log(name, log_ns, data)

    def _events_out(self) -> None:
        """The arm / capture / resume events the loop put in the tap's ring since the last publish."""
        ring = self.tap.events
        head = ring.head
        for k in range(max(self._events, head - ring.capacity + 1), head):
            b = (k % ring.capacity) * ring.width
            t, kind, value = ring.buf[b:b + 3].tolist()
            self._event(t, EVENTS[int(kind)], "", value)
            if EVENTS[int(kind)] == "arm" and self._game is None:
                self._game_out(t)
        self._events = head

    def _game_out(self, t: float) -> None:
        """``/ddr/game`` at arm time ``t`` [s], as the record writes it (:func:`.record_game.game_message`):
        the game the run plays, after any fit at connect."""
        tap = self.tap
        try:
            fit = tap.game_fit() if tap.game_fit is not None else None
        except Exception:  # noqa: BLE001  (the transport's business: the game's parameters still go out)
            fit = None
        self._game = json.dumps(game_message(tap.c, fit, t), allow_nan=False, separators=(",", ":")).encode()
        self._log("game", self._epoch_ns + int((finite(t) or 0.0) * 1e9), self._game)

    def _event(self, t: float, name: str, detail: str, value: float) -> None:
        t = finite(t)
        self._log("event", self._epoch_ns + int((t or 0.0) * 1e9), json.dumps(
            prune({"t": t, "event": name, "detail": detail, "value": finite(value)}),
            separators=(",", ":")).encode())

    def _inputs_out(self, t: float, final: bool) -> None:
        for s in self.tap.surfaces:
            self._log("inputs", self._epoch_ns + int(t * 1e9), json.dumps(
                prune({"t": finite(t), "surface": s.name, "final": final, **s.counts()}),
                allow_nan=False, separators=(",", ":")).encode())

    def _log(self, name: str, log_ns: int, data: bytes) -> None:
        self.channels[name].log(data, log_time=max(0, log_ns))
        self.published[name] += 1

    def report(self) -> dict:
        """The view's figures for the run summary: address, messages handed to the SDK by channel, errors."""
        return {"url": self.url, "published": dict(self.published), "errors": self.errors}

    # -- the end ------------------------------------------------------------------------------
    def _final(self, result) -> None:
        """After the record closed: the scene as the run left it, the last events and counts, the end."""
        tap = self.tap
        if tap is None or self.server is None:
            return
        self._head = -1  # the newest row again, new or not
        row = self._newest() if tap.ticks.head else None
        t = row[0] if row is not None else 0.0
        self._guarded(self._events_out)
        if row is not None:
            self._guarded(self._tick_out, row)
        self._guarded(self._inputs_out, t, True)
        end = {"end": getattr(result, "end", None), "exit_status": getattr(result, "status", None)}
        self._guarded(self._event, t, "end", json.dumps(end), math.nan)

    def _stop_thread(self) -> None:
        self._stop.set()
        th = self._thread
        if th is not None and th is not threading.current_thread():
            th.join(JOIN_S)

    def _close_channels(self) -> None:
        for ch in self.channels.values():
            ch.close()

    def close(self) -> None:
        """Stop the publisher and the server; idempotent, never raises."""
        if self._closed:
            return
        self._closed = True
        self._stop_thread()
        try:
            if self.server is not None:
                self.server.stop()
                _released(self.opts.host, self._port, JOIN_S)
            self._close_channels()
        except Exception as e:  # noqa: BLE001  (the run's own end must not fail for its viewer)
            log.error("live view: stopping the server: %s: %s", type(e).__name__, e)
