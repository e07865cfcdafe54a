"""Independent numerical solution of the chapter-6 capture game (HJI, semi-Lagrangian DP).

Never imports :mod:`controller.capture`: it is the check of that code.
"""
from .motions import ddr_far_bounds, ddr_motions, distance_lower_bound, holonomic_motions
from .solver import Grid, Solution, solve_min_time

__all__ = ["Grid", "Solution", "solve_min_time", "ddr_motions", "holonomic_motions",
           "ddr_far_bounds", "distance_lower_bound"]
