"""``ddr-pursuit profile --can``: bus load in the report, both drive profiles, bad specs, clean shutdown.

Short runs on python-can ``virtual`` buses with emulated drives. No assertion on any
duration: the bus figures are checked against each other (bits per frame, frames per
tick), never against the clock.
"""
from __future__ import annotations

import json
import os
import threading
import uuid

import pytest

from ddr_pursuit.bridge.can.stats import frame_bits
from ddr_pursuit.runtime.cli import main
from ddr_pursuit.sim import profiler

BUS_KEYS = {"bus_load", "bus_bits_per_s", "bus_bitrate", "frames_sent", "frames_received", "frames_ignored",
            "error_frames"}


def _bus() -> str:
    return f"virtual:prof-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _run_json(capsys, *extra) -> dict:
    assert main(["profile", "--hz", "200", *extra, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return json.loads(out)


def _check_bus_figures(r: dict, bitrate: int) -> None:
    assert BUS_KEYS <= set(r)
    frames = r["frames_sent"] + r["frames_received"]
    assert r["frames_sent"] > 0 and r["frames_received"] > 0  # commands out, heartbeats/feedback in
    assert 0.0 < r["bus_load"] < 1.0
    assert r["bus_bitrate"] == bitrate
    # one Set_Input_Vel / RPDO1 per wheel per tick, nothing else from the controller in the timed run
    assert r["frames_sent"] == 2 * r["ticks"]
    # stats.py's stuffing-free frame bits: every frame is a standard frame of 0..8 bytes
    per_frame = r["bus_bits"] / frames
    assert frame_bits(0) <= per_frame <= frame_bits(8)
    # the rate and the load are the same bits over the same duration
    assert r["bus_bits_per_s"] * r["bus_duration_s"] == pytest.approx(r["bus_bits"], rel=1e-9)
    assert r["bus_load"] == pytest.approx(r["bus_bits_per_s"] / bitrate, rel=1e-12)
    assert r["error_frames"] == 0 and r["frames_ignored"] == 0 and r["bus_tx_failed"] == 0


def test_odrive_json_reports_bus_load_consistent_with_the_frame_bits(capsys):
    r = _run_json(capsys, "--seconds", "1", "--can", _bus())
    _check_bus_figures(r, 1_000_000)
    # every ODrive CAN Simple frame used here carries 8 data bytes: exactly 111 bits each
    assert r["bus_bits"] == frame_bits(8) * (r["frames_sent"] + r["frames_received"])
    assert r["bus_drive"] == "odrive" and r["bus_nodes"] == [0, 1]
    assert r["ticks"] > 0 and r["controller"]["faults"] == 0


def test_cia402_json_with_nodes_and_bitrate(capsys):
    r = _run_json(capsys, "--seconds", "0.5", "--can", _bus(), "--drive", "cia402", "--nodes", "3,4",
                  "--bitrate", "500000")
    _check_bus_figures(r, 500_000)
    assert r["bus_drive"] == "cia402" and r["bus_nodes"] == [3, 4]


def test_text_report_prints_the_bus_line(capsys):
    assert main(["profile", "--hz", "200", "--seconds", "0.5", "--can", _bus()]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("CAN "))
    assert "load" in line and "kbit/s" in line and "frames sent" in line and "received" in line
    assert "extra" not in out  # the bus keys are on their own line, not dumped as extras


@pytest.mark.parametrize("spec", ["vcan0", "nosuch:x", "virtual:", ":chan"])
def test_bad_can_spec_exits_2_with_one_line(spec, capsys):
    assert main(["profile", "--hz", "200", "--seconds", "0.2", "--can", spec, "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.count("\n") == 1 and "error" in cap.err


@pytest.mark.parametrize("argv", [["--can", "virtual:x", "--nodes", "1,1"], ["--can", "virtual:x", "--bitrate", "5"],
                                  ["--nodes", "0,1"], ["--drive", "cia402"]])
def test_bad_can_options_exit_2(argv, capsys):
    assert main(["profile", "--hz", "200", "--seconds", "0.2", *argv]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_without_can_the_report_has_no_bus_keys(capsys):
    r = _run_json(capsys, "--seconds", "0.3")
    assert not (BUS_KEYS | {"bus_spec", "bus_bits", "bus_duration_s"}) & set(r)


def test_interrupt_mid_run_closes_bus_bench_and_emulators(monkeypatch):
    from ddr_pursuit.runtime.can import CanTransport
    links = []
    real_send = CanTransport.send
    calls = [0]

    def send(self, now_ns, left, right):
        if not links:
            links.append(self)
        calls[0] += 1
        if calls[0] == 40:
            raise KeyboardInterrupt  # what Ctrl-C does inside the loop
        real_send(self, now_ns, left, right)

    monkeypatch.setattr(CanTransport, "send", send)
    with pytest.raises(KeyboardInterrupt):
        profiler.profile(200.0, 1.0, can=profiler.CanOptions(bus=_bus()))
    (link,) = links
    assert link._closed and link.bus._is_shutdown and link.bench.emulators.bus._is_shutdown
    assert link.bench._thread is None
    assert not [t for t in threading.enumerate() if t.name == "drive-bench"]
    link.close()  # idempotent


def test_drives_that_never_answer_fail_setup_and_close(monkeypatch):
    from ddr_pursuit.bridge.can.drive import DriveSetupError
    from ddr_pursuit.runtime.can import CanTransport

    links = []
    real_open = CanTransport.open

    def open_(self, controller):
        links.append(self)
        self.bench.step = lambda now_ns: None  # the drive side goes silent: nothing ever arms
        real_open(self, controller)

    monkeypatch.setattr(CanTransport, "open", open_)
    with pytest.raises(DriveSetupError, match="did not arm"):
        profiler.profile(200.0, 0.5, can=profiler.CanOptions(bus=_bus(), arm_timeout_s=0.2))
    assert links[0]._closed and links[0].bus._is_shutdown
