"""The one recorder of a run: columns, the rule that ends it, the capture instant, the result.

Every runner (the in-process lockstep ``sim.runner``, the CAN, MAVLink and
plant sessions of ``ddr-pursuit run``, the simulated autopilot) records with
:class:`Recorder`, so they agree on the columns, on when a game is decided
(:meth:`ddr_pursuit.runtime.games.GameSpec.decided`), on the verdict at the time limit
(:meth:`ddr_pursuit.runtime.games.GameSpec.verdict`) and on the capture time, interpolated
linearly inside the step that crossed the capture circle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .games import spec

__all__ = ["COLUMNS", "SimResult", "Recorder"]

#: columns of a record: time [s], pursuer pose [m, m, rad], evader [m, m], wheels [rad/s], distance [m]
COLUMNS = ("t", "xp", "yp", "thp", "xe", "ye", "wl", "wr", "d")

#: most mode-change events one record keeps
MAX_EVENTS = 200


@dataclass
class SimResult:
    """Everything one run produced.

    ``data`` is an (n, len(COLUMNS)) float array (``t`` [s], pursuer pose [m, m, rad],
    evader [m, m], wheel commands [rad/s], distance [m]); ``events`` lists
    ``(t [s], who, label)`` mode changes; ``switches`` counts pursuer mode changes;
    ``ttc`` [s] the pursuer's published time to capture per row (through the loop only,
    NaN where unknown; None for pursuers that publish none).
    """

    scenario: object
    pursuer: str
    evader: str
    dt: float
    seed: int
    outcome: str
    time: float
    capture_time: float | None
    predicted_time: float | None
    predicted_outcome: str | None
    data: np.ndarray
    events: list = field(default_factory=list)
    switches: int = 0
    ttc: np.ndarray | None = None

    def col(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]


class Recorder:
    """Preallocated rows of one run of ``scenario``; decides the game as rows come in.

    Parameters
    ----------
    scenario : runtime.scenario.Scenario
    max_rows : int
        Rows preallocated [-]; :meth:`add` returns False once they are full.
    ttc : bool
        Also keep a time-to-capture column [s].
    """

    def __init__(self, scenario, max_rows: int, ttc: bool = False) -> None:
        self.scenario = scenario
        self.game = spec(scenario.game)
        self.rows = np.empty((max(int(max_rows), 1), len(COLUMNS)))
        self.ttc = np.full(len(self.rows), math.nan) if ttc else None
        self.n = 0
        self.outcome: str | None = None
        self.capture_time: float | None = None
        self.events: list = []
        self.switches = 0
        self._label: str | None = None
        self._t_prev = math.nan
        self._d_prev = math.nan

    @property
    def full(self) -> bool:
        return self.n >= len(self.rows)

    def add(self, t: float, xp: float, yp: float, thp: float, xe: float, ye: float, wl: float, wr: float,
            ttc: float = math.nan, fresh: bool = True) -> bool:
        """Record one row at ``t`` [s]; False when the run should end (decided, or the rows are full).

        ``fresh`` False: the controller's target (or pose) is stale or missing this tick, so the row is kept
        but decides nothing (a capture of a target last seen outside the circle is not one)."""
        if self.full or self.outcome is not None:
            return False
        d = math.hypot(xe - xp, ye - yp)
        self.rows[self.n] = (t, xp, yp, thp, xe, ye, wl, wr, d)
        if self.ttc is not None:
            self.ttc[self.n] = ttc
        self.n += 1
        outcome = self.game.decided(self.scenario, d) if fresh else None
        if outcome is not None:
            self.outcome = outcome
            if outcome == "captured":
                self.capture_time = self._crossing(t, d)
        self._t_prev, self._d_prev = t, d
        return outcome is None and not self.full

    def _crossing(self, t: float, d: float) -> float:
        """The instant [s] the distance crossed the capture circle, linear inside the last step."""
        l, dp = self.game.capture_distance(self.scenario), self._d_prev
        if self.n == 1 or not dp > d:
            return t
        return t - (t - self._t_prev) * (l - d) / (dp - d)

    def end(self, outcome: str) -> None:
        """End the run with ``outcome`` (e.g. ``halted``) unless the game was decided already."""
        if self.outcome is None:
            self.outcome = outcome

    def label(self, t: float, who: str, label: str) -> None:
        """Note a mode change of ``who`` at ``t`` [s] (pursuer changes also count as switches).

        The one place switches are counted, for every runner (``sim`` and ``run`` agree): nothing is
        noted once the game is decided, since the pursuer's reply to the deciding instant (its
        ``captured`` mode) is not part of the game."""
        if self.outcome is not None:
            return
        if who == "pursuer":
            if label == self._label:
                return
            if self._label is not None:
                self.switches += 1
            self._label = label
        if len(self.events) < MAX_EVENTS:
            self.events.append((t, who, label))

    def result(self, *, pursuer: str = "optimal", evader: str | None = None, dt: float, seed: int = 0,
               predicted=(None, None)) -> SimResult:
        """The run as a :class:`SimResult`; an undecided run gets the game's verdict."""
        sc = self.scenario
        n = max(self.n, 1)
        if self.n == 0:
            self.rows[0] = math.nan
        data = self.rows[:n].copy()
        outcome = self.outcome or self.game.verdict(sc, float(data[-1, 8]), predicted[1])
        t_end = float(data[-1, 0]) if self.n else 0.0
        return SimResult(scenario=sc, pursuer=pursuer, evader=sc.evader if evader is None else evader, dt=dt,
                         seed=seed, outcome=outcome,
                         time=float(t_end if self.capture_time is None else self.capture_time),
                         capture_time=self.capture_time, predicted_time=predicted[0],
                         predicted_outcome=predicted[1], data=data, events=self.events, switches=self.switches,
                         ttc=None if self.ttc is None else self.ttc[:n].copy())
