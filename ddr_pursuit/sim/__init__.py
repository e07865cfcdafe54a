"""Simulated plant, evader, baselines, scenarios and emulators (software in the loop)."""

# One module, one name: the top-level ``sim`` link of a checkout points here, and importing it
# as ``sim`` would load every module a second time (two RobotParams classes that are not ``is``).
if __name__ != "ddr_pursuit.sim":
    raise ImportError(f"import ddr_pursuit.sim, not {__name__} (the top-level folder is a link to it)")
