"""A plant seen from the motor side: gearbox and mirrored motors between the emulated drives and the wheels.

The emulated drives of the SIL command and read motors; :class:`MotorSidePlant`
maps their commands to wheel rates and the wheels' angles and speeds back to the
motors' through a :class:`ddr_pursuit.runtime.options.WheelMap`-like ``wheels`` (``to_motor``,
``to_wheel``), so a robot file's gear ratio and wheel directions are exercised end to end.
"""
from __future__ import annotations

__all__ = ["MotorSidePlant"]


class MotorSidePlant:
    """``plant`` (:class:`sim.plant.DDRPlant`) behind the gearbox ``wheels``: the DriveBench's view of it."""

    def __init__(self, plant, wheels) -> None:
        self.plant, self.wheels = plant, wheels

    def set_wheel_command(self, left: float, right: float) -> None:
        """Motor rates [rad/s] -> the wheels' command."""
        self.plant.set_wheel_command(*self.wheels.to_wheel(left, right))

    def step(self, dt_s: float) -> None:
        self.plant.step(dt_s)

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.plant.pose

    @property
    def wheel_angles(self) -> tuple[float, float]:
        """Motor angles [rad]."""
        return self.wheels.to_motor(*self.plant.wheel_angles)

    @property
    def encoder_angles(self) -> tuple[float, float]:
        """Motor angles [rad] from the wheels' quantised encoders."""
        return self.wheels.to_motor(*self.plant.encoder_angles)

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Motor speeds [rad/s]."""
        return self.wheels.to_motor(*self.plant.wheel_speeds)
