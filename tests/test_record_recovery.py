"""A record survives its writer's death and belongs to one writer (issue 23, item 6).

A real process on the wall clock is SIGKILLed mid-run: its ``PATH.mcap.part`` reads back up to the last
chunk flush (once a second), ``replay`` recovers it and says so, and a new run refuses to overwrite it.
Two other runs started on a path being written are refused with one line, and the first run's record is
whole and its own."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ddr_pursuit.runtime.cli import main as cli
from ddr_pursuit.runtime.record_mcap import FLUSH_S, RunTap
from ddr_pursuit.runtime.record_read import RecordError, being_written, read_record

ROOT = Path(__file__).resolve().parents[1]


def _run(path: Path, bus: str, seconds: float = 120.0) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--sil", "--can", bus,
                             "--scenario", "fig3.8", "--seconds", str(seconds), "--json", "--no-plot", "--record",
                             str(path), "--log-level", "info"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _until_status(proc: subprocess.Popen, t_min: float) -> float:
    """Read the run's status lines until one reports game time >= ``t_min`` [s]; that time."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        if "status t=" in line:
            t = float(line.split("status t=")[1].split("s", 1)[0])
            if t >= t_min:
                return t
    proc.kill()
    pytest.fail(f"the run never reported t >= {t_min} s: {proc.stderr.read()[-500:]}")


def _stop(proc: subprocess.Popen, sig) -> tuple[str, str]:
    try:
        proc.send_signal(sig)
        return proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.timeout(180)
def test_a_sigkilled_run_leaves_a_record_that_replay_recovers(tmp_path, capsys):
    path = tmp_path / "kill.mcap"
    part = Path(f"{path}.part")
    proc = _run(path, "virtual:rec-kill")
    try:
        t_kill = _until_status(proc, 3.0)
        assert being_written(part)  # the live writer holds its lock
    finally:
        _stop(proc, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    assert part.exists() and not path.exists() and not being_written(part)
    with pytest.raises(RecordError, match="truncated"):
        read_record(part)  # the strict reading still says what it is
    rec = read_record(part, recover=True)
    r = rec.recovered
    assert r is not None and 0 < r["bytes_used"] <= r["bytes_total"] == part.stat().st_size
    # a flush every FLUSH_S of wall time: the kill lost at most about that (a 256 KiB chunk would hold ~8 s)
    assert rec.ticks and rec.ticks[-1]["t"] >= t_kill - 2 * FLUSH_S - 0.5
    assert [m["t"] for m in rec.ticks] == sorted(m["t"] for m in rec.ticks)
    assert rec.config["transport"] == "can" and [e["event"] for e in rec.events][:2] == ["start", "arm"]
    assert rec.end() == {}  # the run never wrote its end
    print(f"SIGKILL at t={t_kill:.1f} s: recovered {len(rec.ticks)} ticks, {r['messages']} messages, "
          f"{r['bytes_used']} of {r['bytes_total']} bytes")

    capsys.readouterr()
    assert cli(["replay", str(part)]) == 0
    cap = capsys.readouterr()
    assert cap.out.startswith("fig3.8 over can, 100 Hz: incomplete [-]")
    assert f"recovered, incomplete: {r['messages']} messages ({len(rec.ticks)} ticks)" in cap.out
    assert cap.err.count("\n") == 1 and "recovered, incomplete" in cap.err and "did not end cleanly" in cap.err
    assert cli(["replay", str(part), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["record_state"] == "recovered, incomplete" and s["ticks"] == len(rec.ticks)
    assert s["recovered"]["being_written"] is False and s["outcome"] == "incomplete"

    # the crash's data is never overwritten by the next run on the same path
    before = part.read_bytes()
    assert cli(["run", "--transport", "plant", "--sim-time", "--scenario", "fig3.8", "--seconds", "0.5",
                "--no-plot", "--record", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "left from a run that did not end cleanly" in err and "replay" in err
    assert part.read_bytes() == before and not path.exists()


@pytest.mark.timeout(180)
def test_runs_on_a_path_being_written_are_refused_and_the_record_stays_the_first_runs(tmp_path):
    path = tmp_path / "same.mcap"
    first = _run(path, "virtual:rec-same-1")
    try:
        _until_status(first, 1.0)
        others = [_run(path, f"virtual:rec-same-{k}", seconds=5.0) for k in (2, 3)]
        results = [p.communicate(timeout=120) for p in others]
        assert [p.returncode for p in others] == [2, 2]
        for _out, err in results:
            errors = [line for line in err.splitlines() if not line.startswith("INFO ")]
            assert len(errors) == 1 and "another run is writing it now" in errors[0], err
            assert "Traceback" not in err and "FileNotFoundError" not in err
    finally:
        out, err = _stop(first, signal.SIGTERM)
    assert first.returncode == 143, err
    s = json.loads(out.strip().splitlines()[-1])
    rec = read_record(path)
    assert rec.end()["end"] == "signal SIGTERM" and len(rec.ticks) == s["record"]["ticks"] >= 100
    assert rec.recovered is None and not Path(f"{path}.part").exists()


class _Still:
    xp = yp = th = 0.0
    xe, ye = 1.0, 2.0
    ev_t_ns, have_ev = 0, True
    mode, code, reason, ttc = 2, 0, 0, 3.0

    def __init__(self):
        from array import array
        self.wheel_cmd = array("d", (0.5, -0.5))


def test_the_writer_flushes_a_readable_chunk_every_flush_period(tmp_path):
    """In the tap itself, on a fake clock: nothing reaches the disk as a chunk before FLUSH_S, then every
    row drained so far does; the record stays exclusive to its tap until closed."""
    wall = [0.0]
    path = tmp_path / "r.mcap"
    tap = RunTap(_Still(), path=str(path), clock=lambda: wall[0], status_period_s=0.0)
    tap.start(thread=False)
    with pytest.raises(FileExistsError, match="another run is writing it now"):
        RunTap(_Still(), path=str(path)).start(thread=False)
    for k in range(50):
        tap.put(k * 0.01, k * 10_000_000, 0.5, -0.5, None)
    tap.drain()
    with pytest.raises(RecordError):
        read_record(f"{path}.part", recover=True)  # not a chunk yet: nothing to recover
    wall[0] = FLUSH_S
    tap.drain()
    rec = read_record(f"{path}.part", recover=True)
    assert tap.flushes == 1 and len(rec.ticks) == 50 and rec.recovered is not None
    tap.close(end="time limit", status=0)
    assert len(read_record(path).ticks) == 50 and not Path(f"{path}.part").exists()
    tap2 = RunTap(_Still(), path=str(path))  # closed: the path is free again
    tap2.start(thread=False)
    tap2.close(end="time limit", status=0)
