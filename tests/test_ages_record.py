"""The measured ages in the run record (/ddr/inputs ``ages``, schema-conformant) and in the status line."""
from __future__ import annotations

import logging
import socket
import threading
import time

import pytest
from test_record_rejections import _can_record, _conforms, _free_port, _status

from ddr_pursuit.runtime import RunOptions, run
from ddr_pursuit.runtime.options import TargetOptions
from ddr_pursuit.runtime.record_read import read_record


def _late_sender(port: int, stop: threading.Event, late_s: float) -> None:
    """A target walking away whose stamps are ``late_s`` [s] behind the time it is sent (a slow tracker)."""
    from ddr_pursuit.bridge.target.udp import send_target
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        t0 = time.time()
        while not stop.is_set():
            now = time.time()
            send_target(s, ("127.0.0.1", port), t=now - late_s, x=3.0 + 0.2 * (now - t0), y=2.0, frame="odom")
            time.sleep(0.02)


@pytest.mark.timeout(90)
def test_a_udp_run_records_the_targets_age_and_the_status_line_says_it(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    path = tmp_path / "udp.mcap"
    port, stop = _free_port(), threading.Event()
    th = threading.Thread(target=_late_sender, args=(port, stop, 0.05), daemon=True)
    th.start()
    try:
        out = run(RunOptions(transport="plant", scenario="capture-default", seconds=3.0, record=str(path),
                             target=TargetOptions(source="udp", port=port)))
    finally:
        stop.set()
        th.join()
    s = out.summary
    ages = s["target"]["ages"]
    # stamped 50 ms before sending: at least that old (the rest is loopback and the wait for the next tick),
    # never older than the timeout (those are refused)
    assert ages["mode"] == "shared" and ages["n"] > 20
    assert 0.05 <= ages["median_s"] <= ages["p95_s"] <= 0.5
    rec = read_record(path)
    final = rec.refusals()["target udp"]["ages"]
    assert final["n"] == ages["n"] and final["median_s"] == pytest.approx(ages["median_s"])
    _conforms(rec)
    assert any(" target age " in ln for ln in _status(caplog))


@pytest.mark.timeout(120)
def test_a_can_run_records_the_feedback_interval(run_rig, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="ddr_pursuit.status")
    path = tmp_path / "can.mcap"
    _can_record(run_rig, path, "ages-can")
    rec = read_record(path)
    ages = rec.refusals()["can bus"]["ages"]
    assert ages["n"] > 50 and 0.0 < ages["median_s"] <= ages["p95_s"] <= ages["max_s"]
    assert "mode" not in ages  # no stamp: an interval, not an age
    _conforms(rec)
    assert " can interval " in _status(caplog)[-1]
