"""run --foxglove-live: the record's channels live over Foxglove's WebSocket protocol, read by a client we wrote
from the protocol's spec (serverInfo, advertise -> subscribe -> binary Message Data frames ``0x01 | uint32
subscription | uint64 log time | payload``) on the `websockets` package, not by the SDK that serves them.
The client offers both subprotocol names, as the Foxglove app does: the SDK (0.30) accepts only
``foxglove.sdk.v1`` (the same messages as the spec's ``foxglove.websocket.v1``), which the test pins.
Lockstep SIL runs on loopback, port 0; every wait is bounded and none is timed."""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import struct
import threading

import jsonschema
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from ddr_pursuit.runtime import CanOptions, RunOptions, run
from ddr_pursuit.runtime.commands.run import _live_address
from ddr_pursuit.runtime.live_view import CHANNELS, LiveView
from ddr_pursuit.runtime.options import LiveOptions

#: what the Foxglove app offers: the SDK's name first, the spec's legacy one second
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
WAIT_S = 60.0  # generous: a loaded machine is slow, never wrong
WELL_KNOWN = {"/ddr/scene": "foxglove.SceneUpdate", "/ddr/tf": "foxglove.FrameTransform",
              "/ddr/pose": "foxglove.PoseInFrame"}


class Client(threading.Thread):
    """A ws-protocol client: takes every advertised channel, subscribes to all, decodes each message."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.channels: dict = {}   # channel id -> the advertise entry
        self.subs: dict = {}       # subscription id -> topic
        self.messages: dict = {}   # topic -> [(log time [ns], decoded JSON)]
        self.error: BaseException | None = None
        self.ended = threading.Event()
        self.subprotocol = None

    def run(self) -> None:
        try:
            with connect(self.url, subprotocols=SUBPROTOCOLS, open_timeout=WAIT_S,
                         max_size=None) as ws:
                self.subprotocol = ws.subprotocol
                self._advertised(ws)
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": k, "channelId": cid} for k, cid in enumerate(self.channels)]}))
                self.subs = {k: self.channels[cid]["topic"] for k, cid in enumerate(self.channels)}
                while True:
                    frame = ws.recv(timeout=WAIT_S)
                    if isinstance(frame, bytes):
                        self._data(frame)
        except ConnectionClosed:
            pass
        except BaseException as e:  # noqa: BLE001  (reported by the test)
            self.error = e

    def _advertised(self, ws) -> None:
        """Read text frames until every channel of the run is advertised (serverInfo comes first)."""
        while len(self.channels) < len(CHANNELS):
            m = json.loads(ws.recv(timeout=WAIT_S))
            if m["op"] == "advertise":
                self.channels.update({c["id"]: c for c in m["channels"]})

    def _data(self, frame: bytes) -> None:
        assert frame[0] == 0x01, frame[:1]  # Message Data
        sub, log_ns = struct.unpack_from("<IQ", frame, 1)
        topic = self.subs[sub]
        msg = json.loads(frame[13:])
        self.messages.setdefault(topic, []).append((log_ns, msg))
        if topic == "/ddr/event" and msg.get("event") == "end":
            self.ended.set()


def _opts(bus: str, **kw) -> RunOptions:
    return RunOptions(transport="can", lockstep=True, sil=True, can=CanOptions(bus=bus), **kw)


def _live_run(opts: RunOptions, at_tick=None):
    """One lockstep run with the live view on an ephemeral loopback port and a client subscribed to every
    channel before the first tick; ``at_tick=(n, action)`` calls ``action(live)`` before tick n.
    Returns (summary, client, live)."""
    live = LiveView(LiveOptions(port=0))
    with live:
        client = Client(live.url)
        client.start()

        def on_open(tr, session):
            live.attach(tr, session)
            assert live.wait_subscribed(len(CHANNELS), WAIT_S), "the client never subscribed"
            if at_tick is None:
                return
            n, action = at_tick
            tick, count = session.tick, [0]

            def wrapped(now_ns):
                count[0] += 1
                if count[0] == n:
                    action(live)
                tick(now_ns)
            session.tick = wrapped
        out = run(opts, on_open=on_open)
        assert client.ended.wait(WAIT_S), "the end event never arrived"
    client.join(WAIT_S)
    assert not client.is_alive() and client.error is None, client.error
    return out.summary, client, live


def _published_mid_run(live) -> None:
    """Hold the loop until the publisher has sent a scene of the running chase (bounded; no clock read)."""
    pause = threading.Event()
    for _ in range(int(WAIT_S / 0.01)):
        if live.published["scene"] >= 1:
            return
        pause.wait(0.01)
    raise AssertionError("no scene published while the loop waited")


def test_every_channel_is_advertised_and_its_messages_decode_during_a_lockstep_run():
    s, client, live = _live_run(_opts("virtual:live-1"), at_tick=(200, _published_mid_run))
    assert s["exit_status"] == 0 and s["outcome"] == "captured"
    assert client.subprotocol == "foxglove.sdk.v1"
    ads = {c["topic"]: c for c in client.channels.values()}
    assert set(ads) == {topic for _, topic, _ in CHANNELS}
    for _, topic, schema in CHANNELS:
        ad = ads[topic]
        assert ad["encoding"] == "json" and ad["schemaEncoding"] == "jsonschema"
        assert ad["schemaName"] == schema["title"] == WELL_KNOWN.get(topic, schema["title"])
        assert json.loads(ad["schema"]) == schema  # the record's own schema, as the record declares it
    counts = {topic: len(client.messages.get(topic, [])) for topic in ads}
    print("messages received per channel:", counts)
    assert all(counts.values()), counts
    for topic, msgs in client.messages.items():
        validator = jsonschema.Draft202012Validator(json.loads(ads[topic]["schema"]))
        for _, m in msgs:
            validator.validate(m)
    scenes = [m for _, m in client.messages["/ddr/scene"]]
    assert {e["id"] for e in scenes[-1]["entities"]} == {"robot", "evader", "capture_circle"}
    ticks = [m["t"] for _, m in client.messages["/ddr/tick"]]
    assert ticks == sorted(ticks) and ticks[0] < ticks[-1]  # one mid-run, one as the run left it
    events = [m["event"] for _, m in client.messages["/ddr/event"]]
    assert "arm" in events and "capture" in events and events[-1] == "end"
    end = json.loads(client.messages["/ddr/event"][-1][1]["detail"])
    assert end["exit_status"] == 0
    assert client.messages["/ddr/config"][0][1]["scenario"] == "capture-default"
    assert any(m.get("final") for _, m in client.messages["/ddr/inputs"])  # the CAN bus's refusals
    assert live.errors == 0 and live.published["scene"] == counts["/ddr/scene"]


def _hostile(live) -> None:
    """A TCP connect-and-close, an HTTP request that is no upgrade, and a client speaking garbage."""
    with socket.create_connection(("127.0.0.1", live.port), timeout=WAIT_S):
        pass
    with socket.create_connection(("127.0.0.1", live.port), timeout=WAIT_S) as raw:
        raw.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n\x00\xff garbage")
        raw.settimeout(WAIT_S)
        raw.recv(1024)
    try:
        with connect(live.url, subprotocols=SUBPROTOCOLS, open_timeout=WAIT_S) as ws:
            ws.send("not json")
            ws.send(b"\xff\x00\x01")
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 99999}]}))
            ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": ["x"]}))
            ws.recv(timeout=WAIT_S)
    except ConnectionClosed:  # the server may drop such a client: its choice, not the run's end
        pass


def test_clients_that_leave_or_send_garbage_never_end_the_run():
    s, client, live = _live_run(_opts("virtual:live-2"), at_tick=(100, _hostile))
    assert s["exit_status"] == 0 and s["outcome"] == "captured" and s["end"] != "exception"
    assert live.errors == 0
    assert client.messages["/ddr/event"][-1][1]["event"] == "end"  # the well-behaved client was served on


def _refused(port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(WAIT_S)
        return sock.connect_ex(("127.0.0.1", port)) != 0


def test_sigterm_mid_run_ends_it_143_and_the_server_stops():
    s, client, live = _live_run(_opts("virtual:live-3"), at_tick=(150, lambda v: os.kill(os.getpid(),
                                                                                      signal.SIGTERM)))
    assert s["exit_status"] == 143
    end = json.loads(client.messages["/ddr/event"][-1][1]["detail"])
    assert end["exit_status"] == 143 and "SIGTERM" in end["end"]
    assert _refused(live.port)


def test_an_exception_stops_the_server_and_close_is_idempotent():
    live = LiveView(LiveOptions(port=0))
    with pytest.raises(RuntimeError, match="boom"):
        with live:
            port = live.port
            assert not _refused(port)
            raise RuntimeError("boom")
    assert _refused(port)
    live.close()  # again: nothing


def test_a_port_in_use_is_exit_2_naming_it(capsys):
    from ddr_pursuit.runtime.cli import main as cli
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        status = cli(["run", "--sil", "--lockstep", "--no-plot", "--bitrate", "1000000",
                      "--foxglove-live", str(port)])
    err = capsys.readouterr().err
    assert status == 2 and f"127.0.0.1:{port}" in err and "Traceback" not in err


def test_run_foxglove_live_from_the_command_line(capsys):
    """The flag's plumbing end to end: the address said on stderr, the server gone after, the view's figures
    in the summary (the final scene goes out whoever listens)."""
    from ddr_pursuit.runtime.cli import main as cli
    status = cli(["run", "--sil", "--lockstep", "--no-plot", "--json", "--foxglove-live", "0"])
    out, err = capsys.readouterr()
    live = json.loads(out.strip().splitlines()[-1])["live"]
    assert status == 0 and f"live view on {live['url']}" in err and live["url"].startswith("ws://127.0.0.1:")
    assert live["errors"] == 0 and live["published"]["scene"] >= 1 and live["published"]["event"] >= 1
    assert _refused(int(live["url"].rsplit(":", 1)[1]))


@pytest.mark.parametrize("text, host, port", [("8765", "127.0.0.1", 8765), ("0", "127.0.0.1", 0),
                                              ("0.0.0.0:9000", "0.0.0.0", 9000), ("[::1]:8765", "::1", 8765),
                                              ("robot.local:1", "robot.local", 1)])
def test_the_address_is_loopback_unless_a_host_is_named(text, host, port):
    assert _live_address(text) == LiveOptions(host=host, port=port)


@pytest.mark.parametrize("text", ["", "x", "65536", "-1", "host:", ":", "1.5"])
def test_a_bad_address_is_refused(text):
    with pytest.raises(argparse.ArgumentTypeError):
        _live_address(text)
