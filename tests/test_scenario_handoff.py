"""A SIL child (simulated autopilot, simulated ROS 2 robot) is told any scenario, not only a registered one."""
import os
import subprocess
import sys

from ddr_pursuit.sim import scenarios


def test_a_registered_scenario_goes_by_name():
    sc = scenarios.get("fig6.13")
    assert scenarios.handoff(sc) == ("fig6.13", None)


def test_any_other_scenario_goes_as_a_file_the_child_reads_back():
    # a robot file's scenario is no registered one (the ROS 2 and MAVLink SIL children exited 1 on it)
    sc = scenarios.custom("capture", vp=1.2, ve=0.5, b=0.145, l=0.5, x=0.3, y=2.0).with_(name="robot-file:x.toml")
    arg, path = scenarios.handoff(sc)
    try:
        assert arg == "file:" + path and repr(scenarios.from_arg(arg)) == repr(sc)  # NaN fields: repr, not ==
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        out = subprocess.run([sys.executable, "-c", "import sys; from ddr_pursuit.sim.scenarios import from_arg; "
                              "print(from_arg(sys.argv[1]).params)", arg], cwd=root, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0 and "1.2" in out.stdout and "0.145" in out.stdout
    finally:
        os.unlink(path)


def test_a_modified_registered_scenario_is_not_taken_by_its_name():
    sc = scenarios.get("fig6.13").with_(duration=1.0)
    arg, path = scenarios.handoff(sc)
    os.unlink(path)
    assert arg.startswith("file:")
