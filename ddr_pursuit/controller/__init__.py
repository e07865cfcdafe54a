"""Pure, deterministic game math and the fixed-rate control loop (no I/O).

Conventions used everywhere in the project (see ``docs/architecture.md``):

* Realistic space: pursuer pose ``(xp, yp, theta_p)`` [m, m, rad], ``theta_p``
  counter-clockwise from the global x-axis; evader position ``(xe, ye)`` [m].
* Reduced space (thesis 6.2.2): evader position in the pursuer's body frame,
  ``x`` [m] to the pursuer's right, ``y`` [m] along its heading.
* Wheel rim speeds ``u1`` (left) and ``u2`` (right) [m/s] are the game's
  controls; a real wheel turns at ``u / r`` [rad/s] (``controller.wheels``).
"""

# One module, one name: the top-level ``controller`` link of a checkout points here, and importing it
# as ``controller`` would load every module a second time (two RobotParams classes that are not ``is``).
if __name__ != "ddr_pursuit.controller":
    raise ImportError(f"import ddr_pursuit.controller, not {__name__} (the top-level folder is a link to it)")
