"""In-process plant transport: the controller drives :class:`sim.plant.DDRPlant` directly (no bus).

:meth:`PlantTransport.receive` advances plant and evader to ``now`` (the time
since the previous receive, the nominal period on the first, capped at
``max_step_s``) and publishes the pose and the evader position stamped
``now``; :meth:`send` sets the plant's wheel command and lets the evader
decide. The target is a source of :mod:`ddr_pursuit.runtime.targets` (the scenario's
simulated evader, or datagrams over UDP). The profiler runs it on the wall
clock, ``run --transport plant`` on either clock.
"""
from __future__ import annotations

from ddr_pursuit.runtime.targets import close_target, make_target, open_target, target_report
from ddr_pursuit.sim.plant_transport import PlantTransport

__all__ = ["PlantTransport", "make", "open", "default_rate", "ready_seconds"]


class _PlantRun(PlantTransport):
    """The plant with a registry target source: bound at open, closed and reported with the transport."""

    def open(self, controller) -> None:
        super().open(controller)
        open_target(self.evader, controller)

    def close(self) -> None:
        try:
            close_target(self.evader)
        finally:
            super().close()

    def report(self, run_s: float = 0.0) -> dict:
        return {**super().report(run_s), **target_report(self.evader)}


# -- the composition hooks (ddr_pursuit.runtime.TRANSPORTS) ---------------------------------------
def make(opts, scenario, games, seconds: float, rate_hz: float) -> PlantTransport:
    """The in-process plant of run options ``opts`` with its target source."""
    return _PlantRun(scenario.params, scenario.pursuer_pose, make_target(opts, scenario, games),
                     period_ns=int(round(1e9 / rate_hz)), seed=opts.seed)



def default_rate(opts) -> float:
    return 100.0


def ready_seconds(opts) -> float:
    return 0.0
