"""The ROS 2 path of the age hand-over: a SIL run over loopback DDS tells the capture law the odometry's
measured age (header stamps on the shared system clock), never the target's (its box holds the header's
capture time already)."""
import json
import os
import subprocess
import sys

import pytest
from needs import need

need("cyclonedds")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.timeout(120)
def test_a_ros2_sil_run_tells_the_law_the_odometrys_age(ros2_env):
    r = subprocess.run([sys.executable, "-m", "ddr_pursuit.runtime.cli", "run", "--transport", "ros2", "--sil",
                        "--ros2-domain", str(ros2_env.domain), "--scenario", "capture-default", "--seconds", "3",
                        "--json"], env=ros2_env.env, cwd=ROOT, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    told, odo = s["age_told"], s["inputs"]["odometry_ages"]
    assert told["source"] == "ros2 odometry" and told["why"] == "measured", told
    assert odo["mode"] == "shared" and odo["n"] >= told["samples"] and not odo["clock_mismatch"]
    # the odometry's ages over the whole run: the first 20 told are among them (a loaded machine's wall clock)
    assert 0.0 <= told["delay_s"] <= min(0.15, odo["p95_s"] + 0.005)
