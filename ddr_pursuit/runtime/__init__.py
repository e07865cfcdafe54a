"""The composition root of ``ddr-pursuit run``: the one place that wires controller + transport + plant.

Layers point one way (docs/architecture.md): :mod:`ddr_pursuit.controller` knows nothing of the
rest (its ``Session`` runs any ``Transport``); :mod:`ddr_pursuit.bridge` holds protocol adapters
only; this package holds the product around them (the games' registry :mod:`.games`, scenarios,
the recorder :mod:`.record`, the outcome rules :mod:`.outcome`, the CLI); :mod:`ddr_pursuit.sim`
(the simulated world) sits on top and is reached from here only through registry strings.
This package picks a transport from :data:`TRANSPORTS`, builds the controller
(:func:`.games.build_controller`), runs the session and writes the summary.

A new transport is one module, plus one line in :data:`TRANSPORTS` (or an entry point). The module has
``make(opts, scenario, games, seconds, rate_hz) -> Transport``, ``default_rate(opts) -> Hz`` and
``ready_seconds(opts) -> s`` (how long the session waits for ``Transport.ready``), and
``open(transport, controller, scenario, games)`` only where opening needs more than
``transport.open(controller)`` (MAVLink hands it the game's M function).
"""
from __future__ import annotations

from ddr_pursuit.registry import Registry

from .options import CanOptions, MavlinkOptions, Ros2Options, RunOptions

__all__ = ["TRANSPORTS", "transport_module", "run", "RunOptions", "CanOptions", "MavlinkOptions",
           "Ros2Options"]

#: transport name -> composing module, imported lazily (the CAN path never loads pymavlink, a robot run
#: never loads the simulator); another package adds one through the ``ddr_pursuit.transports`` group
TRANSPORTS = Registry("ddr_pursuit.transports", {
    "can": "ddr_pursuit.runtime.can",
    "mavlink": "ddr_pursuit.runtime.mavlink",
    "plant": "ddr_pursuit.sim.plant_run",
    "ros2": "ddr_pursuit.runtime.ros2",
}, what="transport")


def transport_module(name: str):
    """The composing module of transport ``name`` (ParameterError for an unknown one)."""
    return TRANSPORTS.load(name)


def run(opts: RunOptions, *, on_open=None):
    """Run one scenario over ``opts.transport``; returns :class:`ddr_pursuit.runtime.session_run.RunOutcome`."""
    from .session_run import run_session
    return run_session(opts, on_open=on_open)
