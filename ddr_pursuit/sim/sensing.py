"""What a real robot's sensors do to the observation: it arrives late and the evader is noisy.

:class:`Sensing` sits between the lockstep runner's true :class:`~sim.evader.Observation`
and the pursuer. Each call stores the true observation and returns the one taken
``delay`` [s] earlier (rounded to whole periods: the whole observation is late, the
pursuer's pose included, as with an external tracker), with Gaussian noise of standard
deviation ``noise`` [m] on each evader coordinate, drawn from a generator seeded with
``seed`` (a run is repeatable). Before ``delay`` has elapsed the first observation is
repeated (the sensor reports the start). ``stamped``: the observation keeps the time it
was taken (``t``, as from a sensor whose stamps are honest), so its age is visible to
whoever reads the stamp; otherwise it is stamped when it arrives (a perception stack
that stamps on receipt).
"""
from __future__ import annotations

import math
import random

from ddr_pursuit.controller.errors import ParameterError

from .evader import Observation

__all__ = ["Sensing"]


class Sensing:
    """Delay by ``delay`` [s] (at lockstep period ``dt`` [s]) and evader noise ``noise`` [m]; ``stamped``: the
    observation keeps its capture time ``t`` [s] (else it is stamped on arrival)."""

    __slots__ = ("delay", "noise", "steps", "_ring", "_n", "_rng", "_out", "_seed", "stamped")

    def __init__(self, delay: float = 0.0, noise: float = 0.0, dt: float = 0.01, seed: int = 0,
                 stamped: bool = False) -> None:
        for name, v in (("delay", delay), ("noise", noise)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"{name}={v!r}: must be finite and >= 0")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"dt={dt!r}: must be finite and > 0 [s]")
        self.delay = float(delay)
        self.noise = float(noise)
        self.steps = int(round(self.delay / dt))
        self._ring = [Observation() for _ in range(self.steps + 1)]
        self._seed = seed
        self.stamped = bool(stamped)
        self._out = Observation()
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._rng = random.Random(self._seed)

    def observe(self, obs: Observation) -> Observation:
        """The observation the pursuer gets now, given the true one ``obs``."""
        ring = self._ring
        m = len(ring)
        slot = ring[self._n % m]
        for a in Observation.__slots__:
            setattr(slot, a, getattr(obs, a))
        if self._n == 0:
            for o in ring:
                for a in Observation.__slots__:
                    setattr(o, a, getattr(obs, a))
        self._n += 1
        old = ring[self._n % m]  # taken `steps` periods ago (the start, prefilled, until then)
        out = self._out
        for a in Observation.__slots__:
            setattr(out, a, getattr(old, a))
        if not self.stamped:
            out.t = obs.t  # it reaches the pursuer now, stamped on arrival
        if self.noise > 0.0:
            g = self._rng.gauss
            out.xe += g(0.0, self.noise)
            out.ye += g(0.0, self.noise)
        return out
