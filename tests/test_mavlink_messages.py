"""The MAVLink transport's words to a new user: a silent link names the URL, its port and the ids to check; a
vehicle that reports no acceleration bound is "unknown" in the log, never "none rad/s^2"."""
from __future__ import annotations

import socket

from ddr_pursuit.runtime.cli import main
from ddr_pursuit.runtime.mavlink import accel_words


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_heartbeat_names_the_url_the_port_and_the_system_id(capsys):
    url = f"udpin:127.0.0.1:{_free_port()}"
    rc = main(["run", "--mavlink", url, "--connect-timeout", "0.3", "--seconds", "1", "--no-plot"])
    cap = capsys.readouterr()
    err = cap.out + cap.err  # the summary's error line
    assert rc == 1, err
    assert "no autopilot heartbeat within 0.3 s" in err and url in err
    assert "mavlink.url" in err and "mavlink.target_sysid" in err


def test_an_unreported_vehicle_bound_is_unknown():
    assert accel_words(None) == "unknown" and accel_words(20.0) == "20 rad/s^2"


def test_bringup_help_says_it_checks_an_autopilot_too(capsys):
    try:
        main(["bringup", "--help"])
    except SystemExit:
        pass
    out = capsys.readouterr().out
    assert "MAVLink autopilot" in out and "--mavlink-arm" in out
