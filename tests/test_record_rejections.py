"""Every input surface's refusals by reason in the run record (``/ddr/inputs``): the counts the summary reports,
read back by ``replay``, for a UDP target under hostile datagrams, a CAN bus given frames nobody should send,
and a MAVLink link given garbage; periodic counts kept by a record a crash cut short; the status line."""
from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time
from array import array

import can
import pytest

from ddr_pursuit.bridge.can import odrive_protocol as odrive
from ddr_pursuit.bridge.target.udp import send_target
from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.options import TargetOptions
from ddr_pursuit.runtime.record_inputs import CAN_REFUSED, LINK_REFUSED, Surface, surfaces
from ddr_pursuit.runtime.record_mcap import RunTap
from ddr_pursuit.runtime.record_read import read_record


def _status(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.status"]


def _replay_json(path, capsys) -> dict:
    capsys.readouterr()
    assert cli(["replay", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _replay_text(path, capsys) -> str:
    capsys.readouterr()
    assert cli(["replay", str(path)]) == 0
    return capsys.readouterr().out


def _monotonic(msgs: list) -> None:
    """Periodic counts of one surface only grow, in game-time order, and the last is the final one."""
    assert [m["final"] for m in msgs] == [False] * (len(msgs) - 1) + [True]
    for a, b in zip(msgs, msgs[1:]):
        assert a["t"] <= b["t"] and a["refused"] <= b["refused"]
        assert all(b["rejected"].get(k, 0) >= v for k, v in a["rejected"].items())
    for m in msgs:
        assert m["refused"] == sum(m["rejected"].values())


def _conforms(rec) -> None:
    """Every /ddr/inputs message fits its channel's schema, every reason declared there by name."""
    import jsonschema

    from ddr_pursuit.runtime.record_format import SCHEMAS
    check = jsonschema.Draft202012Validator(SCHEMAS["inputs"])
    for m in rec.inputs:
        check.validate(m)  # every member with its type (what a viewer's plot panel offers)
        assert set(m["rejected"]) <= set(SCHEMAS["inputs"]["properties"]["rejected"]["properties"]), m


# -- a UDP target under hostile datagrams ------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _raw(**fields) -> bytes:
    return json.dumps({"v": 1, "frame": "odom", **fields}).encode()


def _hostile_sender(port: int, stop: threading.Event) -> None:
    """A genuine target walking away, and between its datagrams the ones that used to end a run."""
    bad = [_raw(t=1e300, x=0.0, y=0.0), _raw(t=-1e300, x=0.0, y=0.0), _raw(t=time.time(), x=10**400, y=0.0),
           b"garbage", _raw(t=time.time(), x=0.0, y=0.0, rnage=1)]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        t0, i = time.time(), 0
        while not stop.is_set():
            send_target(s, ("127.0.0.1", port), x=3.0 + 0.2 * (time.time() - t0), y=2.0, frame="odom")
            s.sendto(bad[i % len(bad)], ("127.0.0.1", port))
            i += 1
            time.sleep(0.02)


@pytest.mark.timeout(90)
def test_a_udp_run_records_every_refusal_by_reason_as_the_summary_counts_them(tmp_path, capsys, caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    path = tmp_path / "udp.mcap"
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_hostile_sender, args=(port, stop), daemon=True)
    th.start()
    try:
        out = run(RunOptions(transport="plant", scenario="capture-default", seconds=10.0, record=str(path),
                             target=TargetOptions(source="udp", port=port)))
    finally:
        stop.set()
        th.join()
    s = out.summary
    assert s["exit_status"] == 0 and s["outcome"] == "captured", s
    want = s["target"]["rejected"]
    assert {"future_stamp", "stale", "out_of_range", "not_json", "unknown_field"} <= set(want), want
    rec = read_record(path)
    final = rec.refusals()["target udp"]
    assert final["final"] and final["rejected"] == want and final["accepted"] == s["target"]["accepted"] > 20
    assert final["refused"] == sum(want.values())
    _monotonic([m for m in rec.inputs if m["surface"] == "target udp"])
    _conforms(rec)
    assert set(rec.refusals()) == {"target udp"}  # the plant has no bus and no link
    # replay prints them: the JSON equal to the summary's, the text one line with every reason
    r = _replay_json(path, capsys)["inputs"]["target udp"]
    assert r["rejected"] == want and r["accepted"] == s["target"]["accepted"] and r["final"] is True
    line = next(ln for ln in _replay_text(path, capsys).splitlines() if ln.startswith("  target udp:"))
    assert line.startswith(f"  target udp: {s['target']['accepted']} accepted, {sum(want.values())} refused: ")
    assert all(f"{v} {k}" in line for k, v in want.items()), line
    # the status line said them while the run went on
    assert any("future_stamp=" in ln for ln in _status(caplog))


# -- a CAN bus given frames nobody should send ---------------------------------------------------------------
def _inject_can(channel: str, when: list | None = None):
    """At a tick, frames nobody should send; ``when`` gets the game time [s] of that tick (ticks of the
    session before the drives armed are not game ticks)."""
    def inject(tr, session):
        if when is not None:
            when.append(session._game_ticks * session.period_ns * 1e-9)
        with can.Bus(interface="virtual", channel=channel) as b:
            for _ in range(3):  # an id of our node that no decoder knows
                b.send(can.Message(arbitration_id=odrive.arb_id(0, 0x1F), data=bytes(8), is_extended_id=False))
            for _ in range(2):  # a heartbeat with the wrong length
                b.send(can.Message(arbitration_id=odrive.arb_id(1, odrive.HEARTBEAT), data=bytes(5),
                                   is_extended_id=False))
            b.send(can.Message(arbitration_id=0x4, is_error_frame=True))  # one error frame: counted, no halt
    return inject


def _can_record(run_rig, path, channel: str, when: list | None = None):
    s, _ = run_rig("can", bus=f"virtual:{channel}", scenario="fig3.8", seconds=2.0, record=str(path),
                   at_tick=(100, _inject_can(channel, when)))
    assert s["exit_status"] == 0 and s["end"] == "time limit", s
    return s


@pytest.mark.timeout(120)
def test_a_can_run_records_the_bus_refusals_by_counter_as_the_summary_has_them(run_rig, tmp_path, capsys,
                                                                               caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    path = tmp_path / "can.mcap"
    when: list = []
    s = _can_record(run_rig, path, "rej-can", when)
    bus = s["bus"]
    assert (bus["ignored_unknown"], bus["ignored_malformed"], bus["error_frames"]) == (3, 2, 1), bus
    rec = read_record(path)
    final = rec.refusals()["can bus"]
    assert final["rejected"] == {k: bus[k] for k in CAN_REFUSED if bus[k]} and final["refused"] == 6
    assert final["detail"] == {"bus_off": bus["bus_off"]} and "accepted" not in final
    msgs = [m for m in rec.inputs if m["surface"] == "can bus"]
    _monotonic(msgs)
    _conforms(rec)
    # stamped with the tick the counts were read at: none before the frames came, all after (within a tick)
    (t_in,) = when
    assert 0.0 < t_in < 1.5
    assert all(m["refused"] == 0 for m in msgs if m["t"] < t_in - 0.02)
    assert all(m["refused"] == 6 for m in msgs if m["t"] > t_in + 0.02)
    assert _replay_json(path, capsys)["inputs"]["can bus"]["rejected"] == final["rejected"]
    text = _replay_text(path, capsys)
    assert "  can bus: 6 refused: 3 ignored_unknown, 2 ignored_malformed, 1 error_frames" in text, text
    lines = _status(caplog)
    assert lines[-1].endswith(" can refused=6 (ignored_unknown=3 ignored_malformed=2 error_frames=1)"), lines
    from ddr_pursuit.runtime.report import text
    assert "\n  can bus refused: 3 ignored_unknown, 2 ignored_malformed, 1 error_frames" in text(s)


# -- a MAVLink link given garbage ------------------------------------------------------------------------------
def _inject_mavlink(tr, session):
    port = tr.link.conn.port.getsockname()[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for k in range(7):
            s.sendto(b"\xfd\x09garbage" + bytes([k]) * 20, ("127.0.0.1", port))


@pytest.mark.timeout(120)
def test_a_mavlink_run_records_the_link_refusals_as_the_summary_has_them(run_rig, tmp_path, capsys, caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    path = tmp_path / "mavlink.mcap"
    s, _ = run_rig("mavlink", scenario="fig3.8", seconds=2.0, record=str(path), at_tick=(50, _inject_mavlink))
    assert s["exit_status"] == 0, s
    link = s["link"]
    rec = read_record(path)
    final = rec.refusals()["mavlink link"]
    # the link's own counters, whichever of them took the garbage (unparsable, or from a sender not the peer)
    assert final["rejected"] == {k: link.get(k, 0) for k in LINK_REFUSED if link.get(k, 0)}
    assert final["refused"] >= 7 and final["detail"]["crc_errors"] == link["crc_errors"]
    _monotonic([m for m in rec.inputs if m["surface"] == "mavlink link"])
    _conforms(rec)
    assert _replay_json(path, capsys)["inputs"]["mavlink link"]["refused"] == final["refused"]
    from ddr_pursuit.runtime.report import text
    line = next(ln for ln in text(s).splitlines() if ln.startswith("  mavlink link refused: "))
    assert all(f"{v} {k}" in line for k, v in final["rejected"].items()), line
    assert f" link refused={final['refused']} (" in _status(caplog)[-1]


# -- the writer on its own: periodic counts, the final one, a record a crash cut short ------------------------
class _Controller:
    xp = yp = th = 0.0
    xe, ye = 3.0, 4.0
    ev_t_ns, have_ev = 0, True
    mode, code, reason, ttc = 0, -1, 0, math.nan

    def __init__(self):
        self.wheel_cmd = array("d", (0.0, 0.0))


def _counting_surface():
    counts = {"stale": 0, "not_json": 0}
    taken = [0]
    return counts, taken, Surface("target udp", "target", lambda: (taken[0], dict(counts), {}))


def test_counts_go_to_the_record_once_per_period_of_game_time_and_at_the_end(tmp_path):
    counts, taken, surf = _counting_surface()
    tap = RunTap(_Controller(), path=str(tmp_path / "r.mcap"), status_period_s=0.0)
    tap.surfaces = [surf]
    tap.start(thread=False)
    for k in range(350):  # 3.5 s at 100 Hz: one refusal every 10 ticks, a take every tick
        counts["stale" if k % 20 else "not_json"] += k % 10 == 0
        taken[0] += 1
        tap.put(k * 0.01, k * 10_000_000, 0.0, 0.0, None)
        if k % 7 == 0:
            tap.drain()
    tap.close(end="time limit", status=0)
    msgs = read_record(tmp_path / "r.mcap").inputs
    # the writer drains every 7th tick: each count at the first drain past a whole second, read then
    assert [m["t"] for m in msgs] == pytest.approx([0.0, 1.05, 2.03, 3.01, 3.49])
    assert [m["refused"] for m in msgs] == [1, 11, 21, 31, 35] and [m["accepted"] for m in msgs][:2] == [1, 106]
    assert msgs[-1] == {"t": pytest.approx(3.49), "surface": "target udp", "final": True, "accepted": 350, "refused": 35,
                        "rejected": {"stale": 17, "not_json": 18}, "detail": {}}
    assert msgs[-1]["rejected"] == dict(counts) and list(msgs[-1]["rejected"]) == ["not_json", "stale"]
    _monotonic(msgs)


def test_a_record_cut_short_keeps_the_last_periodic_count_and_replay_says_so(tmp_path, capsys):
    counts, taken, surf = _counting_surface()
    part = tmp_path / "r.mcap.part"
    tap = RunTap(_Controller(), path=str(tmp_path / "r.mcap"), status_period_s=0.0)
    tap.surfaces = [surf]
    tap.start(thread=False)
    for k in range(250):
        counts["stale"] += 1
        tap.put(k * 0.01, k * 10_000_000, 0.0, 0.0, None)
        tap.drain()
    tap._maybe_flush(force=True)  # what the writer does every FLUSH_S; then the process dies (never closed)
    rec = read_record(part, recover=True)
    last = rec.refusals()["target udp"]
    assert rec.recovered is not None and last["final"] is False and last["t"] == 2.0
    assert last["rejected"] == {"stale": 201}
    r = _replay_json(part, capsys)["inputs"]["target udp"]
    assert r["final"] is False and r["rejected"] == {"stale": 201}
    line = next(ln for ln in _replay_text(part, capsys).splitlines() if ln.startswith("  target udp:"))
    assert line == ("  target udp: 0 accepted, 201 refused: 201 stale (the last count kept, at t=2.000 s: "
                    "the record ended early)")
    tap._file.stream.close()


def test_a_run_without_an_input_surface_records_no_counts_and_replay_prints_none(tmp_path, capsys):
    path = tmp_path / "plant.mcap"
    out = run(RunOptions(transport="plant", lockstep=True, scenario="fig3.8", seconds=1.0, record=str(path)))
    assert out.summary["exit_status"] == 0
    assert read_record(path).inputs == [] and _replay_json(path, capsys)["inputs"] == {}
    assert " refused" not in _replay_text(path, capsys)


def test_the_surfaces_of_a_transport_are_found_by_what_it_has():
    class Stats:
        error_frames, bus_off, ignored_unknown, ignored_malformed, library_errors = 2, 1, 0, 5, 0

    class Bus:
        stats = Stats

    class Plant:  # a simulated evader refuses nothing
        evader = object()

    class CanRun:
        bus = Bus
        evader = object()

    assert surfaces(Plant) == [] and surfaces(object()) == []
    (bus,) = surfaces(CanRun)
    assert bus.name == "can bus" and bus.counts() == {"accepted": None, "refused": 7, "detail": {"bus_off": 1},
                                                      "rejected": {"ignored_malformed": 5, "error_frames": 2}}
