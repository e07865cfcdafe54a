#!/usr/bin/env python3
"""Chase a target your own Python code produces, in the same process (the ``python`` target source).

Your perception code puts each detection into a ``TargetFeed``; the run (here the
in-process plant, the SIL; ``transport="can"`` drives real or emulated CAN drives)
runs in a background thread and reads the newest one every tick, through the same
timeout and plausibility gate as the udp and mavlink sources (docs/targets.md).

    python3 examples/python_target.py                 # a person walking past, in the odometry frame
    python3 examples/python_target.py --robot-frame   # the same seen by a camera on the robot
    python3 examples/python_target.py --json          # the whole run summary as JSON

Stamp each put with when the target was SEEN (``time.monotonic_ns()`` of the
camera frame) if you know it; stop putting when the target is lost: after
``timeout_s`` the robot stops.
"""
import argparse
import json
import math
import os
import sys
import time

try:
    import ddr_pursuit.runtime  # noqa: F401  (installed, or run from the repository's root)
except ImportError:  # run from a checkout as examples/python_target.py
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ddr_pursuit.runtime import RunOptions  # noqa: E402
from ddr_pursuit.runtime.background import TargetFeed, run_in_background  # noqa: E402
from ddr_pursuit.runtime.options import TargetOptions  # noqa: E402


def person(t):
    """A person walking along y = 2 m at 0.2 m/s in the robot's odometry frame (x [m], y [m]) at ``t`` [s]."""
    return 3.0 + 0.2 * t, 2.0


def chase(seconds=10.0, robot_frame=False, rate_hz=50.0, timeout_s=0.5):
    """Run the SIL for ``seconds`` [s] while this thread plays the perception code at ``rate_hz`` [Hz]."""
    feed = TargetFeed()
    opts = RunOptions(transport="plant", seconds=seconds, target=TargetOptions(timeout_s=timeout_s))
    t0 = time.monotonic()
    with run_in_background(opts, feed) as run:
        run.wait_open(10.0)
        while run.running:
            seen_ns = time.monotonic_ns()
            x, y = person(time.monotonic() - t0)
            if robot_frame:
                # what a camera on the robot reports: the target relative to the robot, x ahead, y left
                xp, yp, th = run.pose()
                if math.isfinite(th):
                    dx, dy = x - xp, y - yp
                    feed.put(dx * math.cos(th) + dy * math.sin(th), -dx * math.sin(th) + dy * math.cos(th),
                             frame="robot", stamp_ns=seen_ns)
            else:
                feed.put(x, y, stamp_ns=seen_ns)
            time.sleep(1.0 / rate_hz)
    return run.outcome


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the run [s] (default 10)")
    ap.add_argument("--robot-frame", action="store_true", help="put robot-frame targets (a camera on the robot)")
    ap.add_argument("--json", action="store_true", help="print the whole summary as JSON")
    a = ap.parse_args(argv)
    out = chase(a.seconds, a.robot_frame)
    s = out.summary
    if a.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        t = s.get("target", {})
        print(f"outcome={s.get('outcome')} end={s.get('end')} final_distance={s.get('final_distance')} m "
              f"puts={t.get('put')} accepted={t.get('accepted')} jumps={t.get('jumps')} stale={t.get('stale')}")
    return out.status


if __name__ == "__main__":
    sys.exit(main())
