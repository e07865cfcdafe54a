"""An evader strategy from outside the tree (``sim --evader zigzag``, robot file ``target.evader``)."""
from __future__ import annotations

import math

from ddr_pursuit.sim.evaders import EvaderStrategy

__all__ = ["ZigZag"]


class ZigZag(EvaderStrategy):
    """Away from the pursuer at full speed, the heading turned +-45 deg every ``leg`` [s]."""

    name = "zigzag"

    def __init__(self, ctx, leg: float = 1.0) -> None:
        super().__init__(ctx)
        self.leg = float(leg)

    def velocity(self, obs):
        away = math.atan2(obs.ye - obs.yp, obs.xe - obs.xp)
        turn = math.pi / 4 if int(obs.t / self.leg) % 2 == 0 else -math.pi / 4
        return self._at(away + turn)
