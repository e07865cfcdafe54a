"""A user's program with a background run, ended by SIGTERM (tests/test_python_target.py starts it)."""
import sys
import time

from ddr_pursuit.controller.session import Terminated
from ddr_pursuit.runtime import RunOptions
from ddr_pursuit.runtime.background import TargetFeed, run_in_background

feed = TargetFeed()
try:
    with run_in_background(RunOptions(transport="plant", seconds=60.0), feed) as run:
        run.wait_open(30.0)
        print("open", flush=True)
        while run.running:
            feed.put(30.0, 2.0)
            time.sleep(0.01)
except Terminated as e:
    s = run.outcome.summary
    print(f"terminated end={s['end']} commands={s['commands']}", flush=True)
    sys.exit(128 + e.signum)
