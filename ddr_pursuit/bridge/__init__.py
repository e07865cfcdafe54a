"""Glue between the control loop and real hardware: CAN motor drivers and MAVLink autopilots."""

# One module, one name: the top-level ``bridge`` link of a checkout points here, and importing it
# as ``bridge`` would load every module a second time (two RobotParams classes that are not ``is``).
if __name__ != "ddr_pursuit.bridge":
    raise ImportError(f"import ddr_pursuit.bridge, not {__name__} (the top-level folder is a link to it)")
