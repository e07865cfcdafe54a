"""The run record (``run --record PATH.mcap``): written on every transport, read back by the ``mcap`` reader and
by a raw reader of the MCAP records written here from the spec, checked against its own JSON schemas
(``jsonschema``), closed on a signal and an exception, bounded (a full ring drops and counts)."""
from __future__ import annotations

import io
import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.runtime import record_foxglove
from ddr_pursuit.runtime.record_format import EVENTS, SCHEMAS, TOPICS
from ddr_pursuit.runtime.record_mcap import RunTap
from ddr_pursuit.runtime.record_read import RecordError, read_record

ROOT = Path(__file__).resolve().parents[1]
#: every channel a record has: the run's own three and the 3D view's (Foxglove's well-known schemas)
ALL_TOPICS = set(TOPICS.values()) | set(record_foxglove.TOPICS.values())
MAGIC = b"\x89MCAP0\r\n"


# -- an independent reader: the MCAP records straight from the spec (opcodes, framing, chunk CRCs) --------
def _str(b: bytes, o: int):
    n = struct.unpack_from("<I", b, o)[0]
    return b[o + 4:o + 4 + n].decode(), o + 4 + n


def _records(b: bytes):
    o = 0
    while o < len(b):
        op, n = struct.unpack_from("<BQ", b, o)
        yield op, b[o + 9:o + 9 + n]
        o += 9 + n


def raw_read(data: bytes) -> dict:
    """{"profile", "schemas": {id: (name, encoding, data)}, "channels": {id: (topic, encoding, schema id)},
    "messages": [(topic, log_time, data)], "footer": bool} of an MCAP file, chunks decompressed and CRC-checked."""
    import zstandard
    assert data[:8] == MAGIC and data[-8:] == MAGIC
    out = {"schemas": {}, "channels": {}, "messages": [], "footer": False}

    def walk(body: bytes, top: bool) -> None:
        for op, c in _records(body):
            if op == 0x01:
                out["profile"], _ = _str(c, 0)
            elif op == 0x03:
                sid = struct.unpack_from("<H", c)[0]
                name, o = _str(c, 2)
                enc, o = _str(c, o)
                n = struct.unpack_from("<I", c, o)[0]
                out["schemas"][sid] = (name, enc, c[o + 4:o + 4 + n])
            elif op == 0x04:
                cid, sid = struct.unpack_from("<HH", c)
                topic, o = _str(c, 4)
                enc, o = _str(c, o)
                out["channels"][cid] = (topic, enc, sid)
            elif op == 0x05:
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", c)
                out["messages"].append((out["channels"][cid][0], log_time, c[22:]))
            elif op == 0x06 and top:
                _t0, _t1, size, crc = struct.unpack_from("<QQQI", c)
                comp, o = _str(c, 28)
                n = struct.unpack_from("<Q", c, o)[0]
                blob = c[o + 8:o + 8 + n]
                inner = zstandard.ZstdDecompressor().decompress(blob, max_output_size=size) if comp == "zstd" \
                    else blob
                assert comp in ("zstd", "") and len(inner) == size
                assert crc == 0 or zlib.crc32(inner) == crc
                walk(inner, False)
            elif op == 0x02:
                out["footer"] = True
    walk(data[8:-8], True)
    return out


def _plant_record(tmp_path, **kw):
    from ddr_pursuit.runtime import RunOptions, run
    path = str(tmp_path / "run.mcap")
    kw.setdefault("scenario", "capture-default")
    out = run(RunOptions(transport="plant", lockstep=True, record=path, **kw))
    return out, path


def test_a_plant_run_is_recorded_tick_by_tick_and_both_readers_agree(tmp_path):
    out, path = _plant_record(tmp_path)
    s = out.summary
    rec = read_record(path)
    assert s["outcome"] == "captured" and s["record"]["dropped"] == 0
    assert len(rec.ticks) == s["ticks"] == s["record"]["ticks"]
    assert [e["event"] for e in rec.events] == ["start", "arm", "capture", "end"]
    cap = next(e for e in rec.events if e["event"] == "capture")
    assert cap["t"] == pytest.approx(s["capture_time"], abs=1e-6) and cap["value"] <= 0.5
    assert rec.end() == {"end": "decided", "exit_status": 0, "ticks_recorded": s["ticks"], "dropped": 0}
    # every tick's row equals the in-memory recorder's (the same floats, the JSON's round trip exact)
    data = out.result.data
    for k in (0, len(data) // 2, len(data) - 1):
        m = rec.ticks[k]
        assert m["t"] == data[k, 0] and m["truth"]["pursuer"]["x"] == data[k, 1]
        assert (m["sent"]["left"], m["sent"]["right"]) == (data[k, 6], data[k, 7])
    assert rec.config["scenario"] == "capture-default" and rec.config["options"]["record"] == path
    raw = raw_read(Path(path).read_bytes())
    assert raw["footer"] and raw["profile"] == ""
    # the plant with the simulated evader has no input surface: /ddr/inputs is declared and has no message
    # (the counts of a run that has one: tests/test_record_rejections.py)
    assert {t for t, _, _ in raw["messages"]} == ALL_TOPICS - {TOPICS["inputs"]}
    assert {topic for topic, _, _ in raw["channels"].values()} == ALL_TOPICS
    ticks = [json.loads(d) for t, _, d in raw["messages"] if t == TOPICS["tick"]]
    assert ticks == rec.ticks
    assert all(enc == "json" for _, enc, _ in raw["channels"].values())
    assert {enc for _, enc, _ in raw["schemas"].values()} == {"jsonschema"}
    # the indexed path a viewer takes (summary section, chunk indexes) agrees too
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        stats = reader.get_summary().statistics
        by_topic = {}
        for _schema, channel, _msg in reader.iter_messages():
            by_topic[channel.topic] = by_topic.get(channel.topic, 0) + 1
    assert stats.message_count == len(raw["messages"]) and by_topic == rec.channels


def test_every_message_conforms_to_the_json_schema_its_channel_declares(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    _, path = _plant_record(tmp_path, scenario="fig3.8", seconds=2.0)
    raw = raw_read(Path(path).read_bytes())
    by_topic = {}
    for topic, _enc, sid in raw["channels"].values():
        schema = json.loads(raw["schemas"][sid][2])
        jsonschema.Draft202012Validator.check_schema(schema)
        by_topic[topic] = jsonschema.Draft202012Validator(schema)
    assert set(by_topic) == ALL_TOPICS
    for topic, _, data in raw["messages"]:
        by_topic[topic].validate(json.loads(data))
    ev = [json.loads(d)["event"] for t, _, d in raw["messages"] if t == TOPICS["event"]]
    assert set(ev) <= set(EVENTS) and SCHEMAS["event"]["properties"]["event"]["enum"] == list(EVENTS)


def test_log_times_are_the_start_wall_clock_plus_game_time_in_order(tmp_path):
    before = time.time_ns()
    _, path = _plant_record(tmp_path, scenario="fig3.8", seconds=1.0)
    after = time.time_ns()
    raw = raw_read(Path(path).read_bytes())
    ticks = [(lt, json.loads(d)["t"]) for t, lt, d in raw["messages"] if t == TOPICS["tick"]]
    t0 = ticks[0][0] - int(ticks[0][1] * 1e9)
    assert before <= t0 <= after  # the epoch clock read during the run (the monotonic clock would be far below)
    assert all(lt == t0 + int(t * 1e9) for lt, t in ticks)
    assert [lt for lt, _ in ticks] == sorted(lt for lt, _ in ticks)


class _FakeController:
    xp = yp = th = 0.0
    xe, ye = 1.0, 2.0
    ev_t_ns, have_ev = 0, True
    mode, code, reason, ttc = 2, 0, 0, 3.0

    def __init__(self):
        from array import array
        self.wheel_cmd = array("d", (0.5, -0.5))


@pytest.mark.timeout(60)  # a put that blocked on the full ring would hang here (nobody drains it)
def test_a_full_ring_drops_and_counts_and_never_blocks_a_wall_clock_loop(tmp_path):
    tap = RunTap(_FakeController(), path=str(tmp_path / "r.mcap"), capacity=8)
    tap.start(thread=False)  # nobody drains: the ring fills
    for k in range(20):
        tap.put(k * 0.01, k * 10_000_000, 0.5, -0.5, None)
    assert tap.ticks.dropped == 12 and tap.ticks.head == 8
    tap.close(end="time limit", status=0)
    rec = read_record(tmp_path / "r.mcap")
    assert len(rec.ticks) == 8 and rec.end()["dropped"] == 12
    assert [m["t"] for m in rec.ticks] == [k * 0.01 for k in range(8)]


def test_in_lockstep_a_full_ring_waits_for_the_writer_instead(tmp_path):
    tap = RunTap(_FakeController(), path=str(tmp_path / "r.mcap"), capacity=4, lockstep=True)
    tap.start()
    for k in range(300):
        tap.put(k * 0.01, k, 0.5, -0.5, None)
    tap.close(end="time limit", status=0)
    rec = read_record(tmp_path / "r.mcap")
    assert len(rec.ticks) == 300 and rec.end()["dropped"] == 0


def test_the_record_is_named_only_when_closed(tmp_path):
    tap = RunTap(_FakeController(), path=str(tmp_path / "r.mcap"))
    tap.start(thread=False)
    tap.put(0.0, 0, 0.0, 0.0, None)
    assert not (tmp_path / "r.mcap").exists() and (tmp_path / "r.mcap.part").exists()
    tap.close(end="time limit", status=0)
    tap.close(end="again", status=1)  # idempotent
    assert (tmp_path / "r.mcap").exists() and not (tmp_path / "r.mcap.part").exists()
    assert read_record(tmp_path / "r.mcap").end()["end"] == "time limit"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("transport", ["can", "mavlink", "plant"])
def test_every_transport_records_through_the_one_runtime(run_rig, tmp_path, transport):
    path = str(tmp_path / f"{transport}.mcap")
    kw = {"bus": f"virtual:rec-{transport}"} if transport == "can" else {}
    s, _ = run_rig(transport, scenario="fig3.8", seconds=1.0, record=path, **kw)
    rec = read_record(path)
    assert s["exit_status"] == 0 and rec.config["transport"] == transport
    assert len(rec.ticks) == s["record"]["ticks"] and len(rec.ticks) >= 95
    assert rec.end()["end"] == "time limit" and rec.ticks[-1]["mode"] == "track"
    assert all(m["reason"] in ("ok", "estimating", "no_input", "mode_change") for m in rec.ticks)


@pytest.mark.timeout(120)
def test_a_ros2_run_records_too(ros2_env, tmp_path):
    path = tmp_path / "ros2.mcap"
    r = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--transport", "ros2", "--sil", "--ros2-domain",
                        str(ros2_env.domain), "--scenario", "fig3.8", "--seconds", "2", "--json", "--record",
                        str(path)], cwd=ROOT, env=ros2_env.env, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    rec = read_record(path)
    assert rec.config["transport"] == "ros2" and len(rec.ticks) == s["record"]["ticks"] > 100
    assert rec.end()["exit_status"] == 0
    # both ROS 2 input surfaces' refusals by reason, as the summary counts them
    got = rec.refusals()
    assert got["ros2 target"]["final"] and got["ros2 target"]["rejected"] == s["inputs"]["rejected"]
    assert got["ros2 target"]["accepted"] == s["inputs"]["target_accepted"]
    assert got["ros2 odometry"]["rejected"] == s["inputs"]["odometry_rejected"]


def test_an_exception_in_the_loop_still_closes_the_record(run_rig, tmp_path):
    path = str(tmp_path / "x.mcap")

    def boom(tr, session):
        def fail(*a):
            raise RuntimeError("injected")
        session.compute = fail
    s, _ = run_rig("plant", scenario="fig3.8", seconds=3.0, record=path, at_tick=(50, boom))
    rec = read_record(path)
    assert s["exit_status"] == 1 and s["end"].startswith("exception RuntimeError")
    assert [e["event"] for e in rec.events][-2:] == ["halt", "end"]
    assert rec.end()["end"] == "exception RuntimeError: injected" and 40 <= len(rec.ticks) < 60


@pytest.mark.timeout(120)
def test_sigterm_during_a_can_run_closes_and_flushes_the_record(tmp_path):
    """A real process on the wall clock: SIGTERM after it started ticking; the record reads back whole."""
    path = tmp_path / "term.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--sil", "--can", "virtual:rec-term",
                             "--scenario", "fig3.8", "--seconds", "60", "--json", "--no-plot", "--record", str(path),
                             "--log-level", "info"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the first status line: the loop is ticking
            line = proc.stderr.readline()
            if "status t=" in line or not line:
                break
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    s = json.loads(out.strip().splitlines()[-1])
    rec = read_record(path)
    assert s["end"] == "signal SIGTERM" and rec.end()["end"] == "signal SIGTERM" and rec.end()["exit_status"] == 143
    assert [e["event"] for e in rec.events][-2:] == ["signal", "end"]
    assert rec.events[-2]["detail"] == "SIGTERM"
    assert len(rec.ticks) == s["record"]["ticks"] >= 50 and rec.end()["dropped"] == 0
    assert not (tmp_path / "term.mcap.part").exists()


def test_a_continuous_run_records_every_chase(tmp_path):
    out, path = _plant_record(tmp_path, seconds=12.0, on_capture="hold", rearm_distance_m=1.0)
    s, r = out.summary, out.result
    c = s["continuous"]
    rec = read_record(path)
    caps = [e["t"] for e in rec.events if e["event"] == "capture"]
    assert c["captures"] >= 2 and len(caps) == c["captures"]
    assert caps[0] == pytest.approx(s["capture_time"]) and caps[1:] == pytest.approx(c["capture_times"][1:])
    assert sum(e["event"] == "resume" for e in rec.events) == c["resumed"] >= 1
    assert len(rec.ticks) == s["ticks"]
    # the in-memory record (summary, plot) also goes on past the first capture
    assert r.data[-1, 0] == pytest.approx(12.0, abs=0.02) and len(r.data) == s["ticks"]
    assert s["outcome"] == "captured"


def test_a_udp_target_run_prints_no_scenario_forecast(tmp_path):
    from ddr_pursuit.runtime import RunOptions, run
    from ddr_pursuit.runtime.options import TargetOptions
    from ddr_pursuit.runtime.report import text
    out = run(RunOptions(transport="plant", lockstep=True, scenario="capture-default", seconds=0.5,
                         target=TargetOptions(source="udp", port=0)))
    s = out.summary
    assert s["predicted_time_to_capture"] is None
    assert "predicted" not in text(s)
    sim = run(RunOptions(transport="plant", lockstep=True, scenario="capture-default", seconds=0.5)).summary
    assert "predicted 6.55" in text(sim)  # the scenario's own evader: its forecast is printed


def test_cli_record_flag_and_robot_file_key(tmp_path, monkeypatch, capsys):
    from ddr_pursuit.runtime.cli import main as cli
    monkeypatch.chdir(tmp_path)
    assert cli(["run", "--transport", "plant", "--scenario", "fig3.8", "--seconds", "0.5", "--record",
                "r.txt"]) == 2
    assert "must name a .mcap file" in capsys.readouterr().err
    assert cli(["run", "--transport", "plant", "--sim-time", "--scenario", "fig3.8", "--seconds", "0.5",
                "--record", "out/a.mcap", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["record"]["ticks"] == 51
    (tmp_path / "robot.toml").write_text('[output]\ntransport = "plant"\n[game]\nseconds = 0.5\n'
                                         '[log]\nrecord = "out/b.mcap"\njson = true\n')
    assert cli(["run", "--config", "robot.toml", "--sim-time"]) == 0
    capsys.readouterr()
    rec = read_record(tmp_path / "out" / "b.mcap")
    assert rec.config["robot_file"] == "robot.toml" and 'record = "out/b.mcap"' in rec.config["robot_file_text"]


def test_an_unwritable_record_is_refused_before_anything_moves(tmp_path):
    from ddr_pursuit.controller.errors import ParameterError
    from ddr_pursuit.runtime import RunOptions, run
    with pytest.raises(ParameterError, match="cannot be written"):
        run(RunOptions(transport="plant", lockstep=True, scenario="fig3.8", seconds=0.5,
                       record=str(tmp_path / "no-such-dir" / "r.mcap")))


def test_read_record_names_what_is_wrong(tmp_path):
    _, path = _plant_record(tmp_path, scenario="fig3.8", seconds=0.3)
    data = Path(path).read_bytes()
    with pytest.raises(RecordError, match="truncated"):
        read_record(io.BytesIO(data[:len(data) - 40]))
    with pytest.raises(RecordError, match="invalid magic"):
        read_record(io.BytesIO(b"not an mcap file at all"))
    with pytest.raises(RecordError, match="cannot read"):
        read_record(tmp_path / "missing.mcap")
    assert math.isfinite(read_record(io.BytesIO(data)).ticks[0]["t"])


_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300]))


@settings(max_examples=300, deadline=None)
@given(row=st.lists(_FLOATS, min_size=20, max_size=20), mode=st.integers(-1, 3), code=st.integers(-3, 12),
       reason=st.integers(0, 9))
def test_the_writers_direct_json_is_the_json_of_the_tick_message(row, mode, code, reason):
    """The writer formats a tick straight to bytes; that must be exactly what ``json`` makes of the message
    (NaN and infinities as null, floats round-tripping), for any floats and any label indices."""
    from ddr_pursuit.runtime.record_format import tick_json as _tick_json
    from ddr_pursuit.runtime.record_format import tick_message as _tick_message
    row[11], row[12], row[13] = float(mode), float(code), float(reason)
    from ddr_pursuit.runtime.record_format import _tick_json_gaps
    data = _tick_json(row)
    assert json.loads(data) == _tick_message(row)
    assert data == json.dumps(_tick_message(row), allow_nan=False, separators=(",", ":")).encode()
    # the usual row's one f-string and the careful path agree wherever both apply
    assert _tick_json_gaps(row, math.hypot(row[4] - row[1], row[5] - row[2])) == data


def test_a_full_disk_stops_the_record_with_one_line_and_the_run_goes_on(tmp_path, monkeypatch, caplog):
    import errno
    import logging

    from ddr_pursuit.runtime import record_mcap
    real = record_mcap._Mcap.add
    count = [0]

    def add(self, name, log_ns, obj):
        count[0] += 1
        if count[0] > 100:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(self, name, log_ns, obj)
    monkeypatch.setattr(record_mcap._Mcap, "add", add)
    caplog.set_level(logging.ERROR, logger="ddr_pursuit.record")
    out, path = _plant_record(tmp_path, scenario="fig3.8", seconds=3.0)
    s = out.summary
    assert s["exit_status"] == 0 and s["end"] == "time limit" and s["ticks"] == 301
    assert "No space left on device" in s["record"]["error"] and s["record"]["ticks"] < 100
    lines = [r.getMessage() for r in caplog.records if r.name == "ddr_pursuit.record"]
    assert len(lines) == 1 and "writing stopped" in lines[0]
    from ddr_pursuit.runtime.report import text
    assert "ERROR OSError" in text(s)


@settings(max_examples=200, deadline=None)
@given(capacity=st.integers(1, 16), ops=st.lists(st.one_of(st.just("put"), st.integers(0, 20)), max_size=200))
def test_the_ring_hands_over_every_row_it_took_in_order_and_counts_the_rest(capacity, ops):
    """Any interleaving of puts and partial drains: the consumer sees exactly the rows the producer was
    given room for, in order; every other row is counted as dropped; nothing is overwritten unread."""
    from ddr_pursuit.runtime.record_mcap import FloatRing
    ring = FloatRing(capacity, 2)
    taken, seen, k = [], [], 0
    for op in ops:
        if op == "put":
            b = ring.slot()
            if b >= 0:
                ring.buf[b], ring.buf[b + 1] = float(k), float(-k)
                ring.commit()
                taken.append(k)
            k += 1
        else:
            rows = ring.rows(op)
            seen += [int(r[0]) for r in rows]
            assert all(r[1] == -r[0] for r in rows)
            ring.release(len(rows))
    seen += [int(r[0]) for r in ring.rows()]
    assert seen == taken and ring.dropped == k - len(taken)
    assert 0 <= ring.head - ring.tail <= capacity


def test_a_run_refused_after_the_record_opened_still_closes_it(tmp_path):
    """Continuous settings the runtime refuses (re-arm inside the capture circle) come after the record and
    the transport exist: both are closed, the record ends with the reason."""
    from ddr_pursuit.runtime import RunOptions, run
    path = tmp_path / "bad.mcap"
    with pytest.raises(ValueError, match="rearm_distance"):
        run(RunOptions(transport="plant", lockstep=True, scenario="capture-default", seconds=1.0,
                       on_capture="hold", rearm_distance_m=0.1, record=str(path)))
    rec = read_record(path)
    assert rec.ticks == [] and rec.end()["end"].startswith("exception ValueError: rearm_distance")
    assert not (tmp_path / "bad.mcap.part").exists()


def test_the_status_line_and_the_view_say_nothing_of_an_evader_not_seen_yet():
    """A tick before the first target input has no distance in the record (left out): the status line says
    ``d=-m`` and the 3D view deletes the evader and its circle instead of drawing them at NaN."""
    from ddr_pursuit.runtime.record_format import tick_message
    from ddr_pursuit.runtime.record_foxglove import view_messages
    c = _FakeController()
    c.xe = c.ye = math.nan
    tap = RunTap(c)
    row = [0.5, 0.0, 0.0, 0.0, math.nan, math.nan, math.nan, 0.0, 0.0, 0.0, 0.0, 2, 0, 1, math.nan] + [math.nan] * 5
    assert "d=-m" in tap.status_line(row) and "distance" not in tick_message(row)
    msgs = dict(view_messages(tick_message(row), 500_000_000, 0.5))
    scene = json.loads(msgs["scene"])
    assert [e["id"] for e in scene["entities"]] == ["robot"]
    assert [d["id"] for d in scene["deletions"]] == ["evader", "capture_circle"]
    assert set(msgs) == {"scene", "tf", "pose"}


def test_a_record_that_cannot_start_leaves_no_part_behind(tmp_path, monkeypatch):
    """A failure between creating PATH.part and the first message removes it: a later run is not told a
    crashed run left it."""
    from ddr_pursuit.runtime import record_mcap

    def broken(self, *a):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(record_mcap._Mcap, "_open", broken)
    tap = RunTap(_FakeController(), path=str(tmp_path / "r.mcap"))
    with pytest.raises(OSError, match="No space"):
        tap.start(thread=False)
    assert list(tmp_path.iterdir()) == []
