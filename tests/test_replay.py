"""``ddr-pursuit replay``: the summary and the picture of a run record; a record that breaks off after whole
chunks is recovered and says so; a bad file, or one with nothing recoverable, is one line and exit 2; the
record decoder never fails any other way on damaged input, and never recovers more than was written
(hypothesis)."""
from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.record_read import Record, RecordError, read_record


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A captured plant run and a wall-less track run with its stale start, each with its record."""
    from ddr_pursuit.runtime import RunOptions, run
    d = tmp_path_factory.mktemp("rec")
    runs = {}
    for name, kw in {"capture": dict(scenario="capture-default"), "track": dict(scenario="fig3.8", seconds=2.0)}.items():
        path = str(d / f"{name}.mcap")
        runs[name] = (run(RunOptions(transport="plant", lockstep=True, record=path, **kw)).summary, path)
    return runs


def test_replay_summarises_a_captured_run(recorded, capsys):
    s, path = recorded["capture"]
    assert cli(["replay", path]) == 0
    out = capsys.readouterr().out
    assert out.startswith("capture-default over plant, 100 Hz: captured [decided]")
    assert f"{s['ticks']} ticks (0 dropped)" in out and "regions: " in out and "max wheel speed sent" in out


def test_replay_json_agrees_with_the_run_summary(recorded, capsys):
    s, path = recorded["capture"]
    assert cli(["replay", path, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["outcome"] == s["outcome"] == "captured" and r["ticks"] == s["ticks"]
    assert r["captures"] == [pytest.approx(s["capture_time"], abs=1e-6)]
    assert r["duration_s"] == pytest.approx((s["ticks"] - 1) * 0.01, abs=1e-9)  # first tick at t = 0
    assert r["distance_m"]["min"] == pytest.approx(s["min_distance"], abs=1e-6)
    assert sum(r["region_shares"].values()) == pytest.approx(1.0, abs=1e-3)
    vp_over_r = 1.0  # capture-default: Vp = 1 m/s, r = 1 m: the wheels top out at 1 rad/s
    assert max(r["max_wheel_rad_s"].values()) == pytest.approx(vp_over_r, abs=1e-9)
    assert r["exit_status"] == 0 and r["dropped"] == 0


def test_stops_are_counted_with_their_reasons():
    from ddr_pursuit.runtime.commands.replay import summarize
    tick = {"pursuer": {"x": 0.0, "y": 0.0, "theta": 0.0}, "evader": {"x": 1.0, "y": 0.0, "age": 0.0},
            "command": {"left": 0.0, "right": 0.0}, "mode": "track", "region": "none", "ttc": None,
            "distance": 1.0, "truth": None}

    def at(t, sent, reason):
        return dict(tick, t=t, sent={"left": sent, "right": sent}, reason=reason)
    ticks = [at(0.00, 0.0, "no_input"), at(0.01, 0.0, "no_input"), at(0.02, 1.0, "ok"), at(0.03, 0.0, "stale"),
             at(0.04, 0.0, "stale"), at(0.05, 0.0, "ok"), at(0.06, 0.0, "stale")]
    rec = Record(config={"scenario": "x", "transport": "plant", "rate_hz": 100.0}, ticks=ticks,
                 events=[{"t": 0.07, "event": "end", "detail": '{"end": "signal SIGTERM", "exit_status": 143}'}])
    s = summarize(rec)
    assert s["stops"]["by_reason"] == {"no_input": 2, "stale": 3, "zero command": 1}
    assert s["stops"]["spans"] == [[0.0, 0.01, "no_input"], [0.03, 0.04, "stale"], [0.05, 0.05, "zero command"],
                                   [0.06, 0.06, "stale"]]
    assert s["outcome"] == "interrupted" and s["reason_shares"]["stale"] == pytest.approx(3 / 7, abs=1e-4)


def test_replay_draws_the_four_panels(recorded, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    _, path = recorded["track"]
    png = tmp_path / "r.png"
    assert cli(["replay", path, "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"plot: {png}" in capsys.readouterr().out
    import matplotlib.image as mpimg
    h, w = mpimg.imread(png).shape[:2]
    assert (w, h) == (1300, 800)


def test_replay_plot_without_matplotlib_is_one_warning_and_exit_0(recorded, tmp_path, capsys, monkeypatch):
    """The summary is the command's job; the optional plot skipped for want of matplotlib is one warning line
    on stderr, said once, and the summary never claims a plot that was not written."""
    import ddr_pursuit.runtime.report as report
    monkeypatch.setattr(report, "plotting_available", lambda: False)
    _, path = recorded["track"]
    png = tmp_path / "r.png"
    assert cli(["replay", path, "--plot", str(png)]) == 0
    cap = capsys.readouterr()
    assert cap.out.startswith("fig3.8 over plant") and "plot" not in cap.out and not png.exists()
    assert cap.err == ("ddr-pursuit replay: plot skipped: matplotlib is not installed "
                       "(pip install 'ddr-pursuit[plot]')\n")
    assert cli(["replay", path, "--plot", str(png), "--json"]) == 0
    cap = capsys.readouterr()
    s = json.loads(cap.out)
    assert s["plot"] is None and "matplotlib is not installed" in s["plot_skipped"] and cap.err.count("\n") == 1


def test_a_plot_that_cannot_be_written_is_exit_1_and_not_announced(recorded, tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    import ddr_pursuit.runtime.commands.replay as replay

    def fail(rec, path):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(replay, "plot_record", fail)
    _, path = recorded["track"]
    assert cli(["replay", path, "--plot", str(tmp_path / "r.png")]) == 1
    cap = capsys.readouterr()
    assert "plot:" not in cap.out and cap.err.count("\n") == 1 and "not written: Permission denied" in cap.err


@pytest.mark.parametrize("damage, needle", [
    (lambda b: b[: len(b) // 2], "truncated"),  # inside the record's only chunk: nothing to recover
    (lambda b: b"", "truncated"),
    (lambda b: b[:8], "truncated"),
    (lambda b: b"PK\x03\x04" + b[4:], "invalid magic"),
])
def test_a_bad_or_truncated_file_is_one_line_and_exit_2(recorded, tmp_path, capsys, damage, needle):
    _, path = recorded["track"]
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(damage(Path(path).read_bytes()))
    assert cli(["replay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddr-pursuit replay: error: ") and err.count("\n") == 1 and needle in err
    assert "Traceback" not in err


def test_a_record_cut_after_its_chunks_is_recovered_and_says_so(recorded, tmp_path, capsys):
    s, path = recorded["track"]
    data = Path(path).read_bytes()
    cut = tmp_path / "cut.mcap.part"
    cut.write_bytes(data[:-1])  # the footer's last byte gone: every chunk is whole
    assert cli(["replay", str(cut)]) == 0
    cap = capsys.readouterr()
    assert f"recovered, incomplete: {sum(read_record(path).channels.values())} messages ({s['ticks']} ticks)" \
        in cap.out
    assert cap.err.count("\n") == 1 and "did not end cleanly" in cap.err
    assert cli(["replay", str(cut), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    # its end event is in: the run's own word
    assert r["record_state"] == "recovered, incomplete" and r["outcome"] == s["outcome"] == "tracked"
    assert cli(["replay", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["record_state"] == "complete"


def test_a_record_still_being_written_is_read_as_far_as_flushed_and_says_so(tmp_path, capsys):
    from test_record_recovery import _Still

    from ddr_pursuit.runtime.record_mcap import RunTap
    path = tmp_path / "live.mcap"
    tap = RunTap(_Still(), path=str(path), config={"scenario": "live", "transport": "plant", "rate_hz": 100.0},
                 status_period_s=0.0)
    tap.start(thread=False)
    try:
        for k in range(30):
            tap.put(k * 0.01, k * 10_000_000, 0.5, -0.5, None)
        tap.drain()
        tap._maybe_flush(force=True)
        assert cli(["replay", f"{path}.part"]) == 0
        cap = capsys.readouterr()
        assert cap.out.startswith("live over plant, 100 Hz: incomplete [-]") and "(30 ticks)" in cap.out
        assert "still being written by a running process" in cap.err
    finally:
        tap.close(end="time limit", status=0)


def test_a_missing_file_and_a_foreign_mcap_are_exit_2(tmp_path, capsys):
    assert cli(["replay", str(tmp_path / "none.mcap")]) == 2
    assert "No such file" in capsys.readouterr().err
    from mcap.writer import Writer
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    assert cli(["replay", str(foreign)]) == 2
    assert "not a ddr-pursuit run record" in capsys.readouterr().err


_SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def small_record(recorded):
    return Path(recorded["track"][1]).read_bytes()


@_SETTINGS
@given(data=st.data())
def test_the_decoder_reads_a_damaged_record_or_says_why(small_record, data):
    """Truncations, flipped bytes and spliced garbage: a Record or a RecordError, nothing else."""
    b = bytearray(small_record)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(b) - 1))
        op = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip":
            b[i] ^= data.draw(st.integers(1, 255))
        elif op == "cut":
            del b[i:i + data.draw(st.integers(1, 64))]
        else:
            b[i:i] = data.draw(st.binary(min_size=1, max_size=16))
        if not b:
            break
    try:
        rec = read_record(io.BytesIO(bytes(b)))
    except RecordError as e:
        assert "\n" not in str(e)
        return
    assert isinstance(rec.config, dict) and all(isinstance(m, dict) for m in rec.ticks)


@_SETTINGS
@given(blob=st.binary(max_size=512))
def test_the_decoder_refuses_arbitrary_bytes(blob):
    with pytest.raises(RecordError):
        read_record(io.BytesIO(blob))


@_SETTINGS
@given(cut=st.integers(0, 10_000))
def test_every_truncation_is_refused_as_truncated(small_record, cut):
    cut = cut % len(small_record)
    with pytest.raises(RecordError):
        read_record(io.BytesIO(small_record[:cut]))


@pytest.fixture(scope="module")
def chunky_record(tmp_path_factory):
    """A record of many small chunks (one flush every 25 ticks), as a wall-clock run writes them."""
    from test_record_recovery import _Still

    from ddr_pursuit.runtime.record_mcap import RunTap
    path = tmp_path_factory.mktemp("chunky") / "c.mcap"
    tap = RunTap(_Still(), path=str(path), config={"scenario": "c"}, status_period_s=0.0)
    tap.start(thread=False)
    for k in range(200):
        tap.put(k * 0.01, k * 10_000_000, 0.5, -0.5, None)
        if k % 25 == 24:
            tap.drain()
            tap._maybe_flush(force=True)
    tap.close(end="time limit", status=0)
    return path.read_bytes(), read_record(path)


@_SETTINGS
@given(cut=st.integers(0, 1 << 20), garbage=st.one_of(st.just(b""), st.binary(min_size=1, max_size=64)))
def test_a_recovering_read_keeps_a_prefix_of_what_was_written_and_nothing_else(chunky_record, cut, garbage):
    """Cut anywhere (and whatever a power cut leaves after the cut): a RecordError, or a Record whose ticks
    and events are a prefix of the full record's (nothing invented, nothing out of order)."""
    data, full = chunky_record
    cut = cut % (len(data) + 1)
    try:
        rec = read_record(io.BytesIO(data[:cut] + garbage), recover=True)
    except RecordError as e:
        assert "\n" not in str(e)
        return
    assert rec.ticks == full.ticks[:len(rec.ticks)] and rec.events == full.events[:len(rec.events)]
    assert rec.config == full.config
    if rec.recovered is not None:
        assert rec.recovered["bytes_used"] <= rec.recovered["bytes_total"] == cut + len(garbage)


def test_a_record_of_the_format_before_with_nulls_still_replays(tmp_path, capsys):
    """Records written before the schemas changed carry ``null`` for a number with no valid value (and
    ``"truth": null``); the reader and replay take both forms."""
    from mcap.writer import Writer
    path = tmp_path / "old.mcap"
    tick = {"t": 0.0, "pursuer": {"x": 0.0, "y": 0.0, "theta": 0.0}, "evader": {"x": None, "y": None, "age": None},
            "command": {"left": 0.0, "right": 0.0}, "sent": {"left": 0.0, "right": 0.0}, "mode": "capture",
            "region": "none", "reason": "no_input", "ttc": None, "distance": None, "truth": None}
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        ids = {}
        for topic in ("/ddr/config", "/ddr/tick", "/ddr/event"):
            sid = w.register_schema(name=topic, encoding="jsonschema", data=b"{}")
            ids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        msgs = [("/ddr/config", {"scenario": "old", "transport": "can", "rate_hz": 100.0, "robot_file": None}),
                ("/ddr/tick", tick), ("/ddr/tick", dict(tick, t=0.01)),
                ("/ddr/event", {"t": 0.01, "event": "end", "detail": '{"end": "time limit", "exit_status": 0}',
                                "value": None})]
        for k, (topic, m) in enumerate(msgs):
            w.add_message(ids[topic], log_time=k, publish_time=k, data=json.dumps(m).encode())
        w.finish()
    assert cli(["replay", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["ticks"] == 2 and s["outcome"] == "timeout" and s["distance_m"] == {"min": None, "final": None}
    assert s["stops"]["by_reason"] == {"no_input": 2} and s["record_state"] == "complete"


def _one_chunk_record(path, config: bytes) -> bytes:
    """A record of one uncompressed chunk: ``config`` as the /ddr/config message, then a tick."""
    from mcap.writer import CompressionType, Writer
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start()
        sid = w.register_schema(name="c", encoding="jsonschema", data=b"{}")
        cfg = w.register_channel(topic="/ddr/config", message_encoding="json", schema_id=sid)
        tick = w.register_channel(topic="/ddr/tick", message_encoding="json", schema_id=sid)
        w.add_message(cfg, log_time=0, publish_time=0, data=config)
        w.add_message(tick, log_time=1, publish_time=1, data=b'{"t": 0.0, "mode": "track", "region": "none", '
                      b'"reason": "ok"}')
        w.finish()
    return Path(path).read_bytes()


def test_a_broken_chunk_crc_and_a_message_that_is_not_json_are_one_line_and_exit_2(tmp_path, capsys):
    good = tmp_path / "good.mcap"
    data = _one_chunk_record(good, b'{"scenario": "crc-check"}')
    assert cli(["replay", str(good)]) == 0 and "crc-check" in capsys.readouterr().out
    flipped = tmp_path / "flipped.mcap"
    i = data.index(b"crc-check")
    flipped.write_bytes(data[:i] + b"CRC" + data[i + 3:])  # the same length, other bytes: the chunk's CRC fails
    assert cli(["replay", str(flipped)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "crc" in err.lower() and "Traceback" not in err, err
    _one_chunk_record(tmp_path / "notjson.mcap", b"{not json")
    assert cli(["replay", str(tmp_path / "notjson.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/ddr/config: a message that is not JSON" in err, err
