"""Fixtures of tests/ that several test modules use: pytest finds them here, no test module imports them."""
from __future__ import annotations

# the ROS 2 tests' unicast loopback DDS on a domain of their own (defined with its rig in ros2_rig.py);
# the redundant alias marks the re-export, so the fixture is not an unused import
from ros2_rig import ros2_env as ros2_env
