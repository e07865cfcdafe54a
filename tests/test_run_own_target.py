"""``run --target sim`` on a transport that brings its own target (MAVLink: the system mavlink.evader_sysid,
ROS 2: the target topic) is refused at configure time with exit 2 and why, instead of being ignored; the
documented CAN flows with ``--target sim`` still configure."""
from __future__ import annotations

import argparse

import pytest

from ddr_pursuit.runtime.cli import UsageError, main
from ddr_pursuit.runtime.commands import run

ROVER = "examples/ardupilot-rover.toml"


def _options(argv):
    parser = argparse.ArgumentParser()
    run.add_arguments(parser)
    return run.options(parser.parse_args(argv))


def test_target_sim_on_the_mavlink_transport_exits_2_naming_the_evader_sysid(capsys):
    assert main(["run", "--config", ROVER, "--sil", "--target", "sim", "--seconds", "1", "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "--target sim" in err and "mavlink.evader_sysid" in err


@pytest.mark.parametrize("argv", [["--mavlink", "udpin:127.0.0.1:0", "--sil", "--target", "sim"],
                                  ["--transport", "ros2", "--target", "sim"]])
def test_target_sim_is_refused_on_every_transport_with_its_own_target(argv):
    with pytest.raises(UsageError, match="only with the can or plant transport"):
        _options(argv)


@pytest.mark.parametrize("argv", [["--config", "examples/odrive-can.toml", "--sil", "--can", "virtual:bench",
                                   "--target", "sim"],
                                  ["--mavlink", "udpin:127.0.0.1:0", "--sil"],
                                  ["--config", ROVER, "--mavlink", "udpin:127.0.0.1:0", "--sil"]])
def test_the_documented_flows_still_configure(argv):
    assert _options(argv).target.source == "sim"
