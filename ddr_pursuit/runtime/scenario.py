"""The run's game setup: :class:`Scenario` (plain data: parameters, start, strategies, duration).

A robot file, the CLI's free-form start and the thesis's named simulations
(:mod:`ddr_pursuit.sim.scenarios`) all produce one; ``run`` plays it over any transport and the
SIL children receive it by :func:`handoff`. Named scenarios are found through
:func:`named` (the ``ddr_pursuit.scenarios`` registry), so a robot run needs no simulator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import CaptureParams, TrackParams
from ddr_pursuit.registry import Registry

__all__ = ["Scenario", "SCENARIO_SOURCES", "named", "track_start", "handoff", "from_arg"]

#: where named scenarios come from: name of a source -> "module:function(name) -> Scenario | None"
#: evader strategies a scenario or a robot file's ``target.evader`` names -> ``EvaderStrategy`` class;
#: another package adds one through the ``ddr_pursuit.evaders`` entry-point group
EVADERS = Registry("ddr_pursuit.evaders", {
    "still": "ddr_pursuit.sim.evaders:Still",
    "straight": "ddr_pursuit.sim.evaders:Straight",
    "sinusoidal": "ddr_pursuit.sim.evaders:Sinusoidal",
    "random": "ddr_pursuit.sim.evaders:RandomWalk",
    "flee": "ddr_pursuit.sim.evaders:Flee",
    "greedy": "ddr_pursuit.sim.evaders:Greedy",
    "track-optimal": "ddr_pursuit.sim.evaders:TrackOptimal",
    "capture-optimal": "ddr_pursuit.sim.evaders:CaptureOptimal",
    "escape": "ddr_pursuit.sim.evaders:Escape",
    "deviate": "ddr_pursuit.sim.evaders:Deviate",
    "best-response": "ddr_pursuit.sim.best_response:BestResponse",
    "lookahead": "ddr_pursuit.sim.evaders:LookAhead",
    "minimax": "ddr_pursuit.sim.evaders:Minimax",
    "juke": "ddr_pursuit.sim.evaders:Juke",
    "jitter": "ddr_pursuit.sim.evaders:Jitter",
}, what="evader")

SCENARIO_SOURCES = Registry("ddr_pursuit.scenarios", {"thesis": "ddr_pursuit.sim.scenarios:lookup"},
                            what="scenario source")


@dataclass(frozen=True)
class Scenario:
    """One playable setup.

    Attributes
    ----------
    name, title : str
    game : str
        ``"capture"`` (ch. 6), ``"track"`` (ch. 3) or ``"band"`` (ch. 4).
    params : CaptureParams | TrackParams | BandParams
    pursuer_pose : (x [m], y [m], theta [rad])
    evader_xy : (x [m], y [m])
    evader : str
        Strategy name in ``sim.evaders.EVADERS``; ``evader_options`` its keyword options.
    pursuer : str
        ``"optimal"`` (the game's policy) or a name in ``sim.pursuers.PURSUERS``.
    duration : float
        Simulated time limit [s].
    dt : float
        Default lockstep period [s].
    expected : str
        The thesis's outcome (``captured``/``escaped``/``tracked``/``lost``).
    goal_L, eps : float
        Band game only: goal distance L_G [m] and tolerance epsilon [m].
    track_tol : float
        Track game: the evader is ``lost`` when ``|d - L| > track_tol * L`` [-].
    ref, note : str
        Thesis figure(s) and the choices made where the thesis gives no number.
    """

    name: str
    title: str
    game: str
    params: Any
    pursuer_pose: tuple[float, float, float]
    evader_xy: tuple[float, float]
    evader: str
    duration: float
    expected: str
    evader_options: dict = field(default_factory=dict)
    pursuer: str = "optimal"
    pursuer_options: dict = field(default_factory=dict)
    dt: float = 0.01
    goal_L: float = math.nan
    eps: float = math.nan
    track_tol: float = 0.05
    ref: str = ""
    note: str = ""

    def with_(self, **changes) -> Scenario:
        """A copy with some fields replaced (e.g. another evader or pursuer)."""
        from dataclasses import replace
        return replace(self, **changes)


def track_start(L: float, theta: float, phi: float, evader_xy=(0.0, 0.0)) -> tuple[tuple, tuple]:
    """Chapter 3 start from (theta, phi) [rad]: pursuer = evader + L (cos phi, sin phi) (eq. 3.9)."""
    xe, ye = evader_xy
    return (xe + L * math.cos(phi), ye + L * math.sin(phi), theta), (xe, ye)


def _track(name, title, ref, vp, ve, b, L, theta, phi, evader, expected, duration=20.0, note="", **kw) -> Scenario:
    pose, exy = track_start(L, theta, phi)
    return Scenario(name=name, title=title, game="track", params=TrackParams(vp, ve, b, L), pursuer_pose=pose,
                    evader_xy=exy, evader=evader, duration=duration, expected=expected, ref=ref, note=note, **kw)


def _capture(name, title, ref, vp, ve, b, l, reduced_xy, evader, expected, duration=30.0, note="", **kw) -> Scenario:
    # pursuer at the origin heading +x: the evader at reduced (x, y) is at world (y, -x) (eq. 6.2),
    # exactly (no cos(pi/2) round-off), so a start on an axis (the DS, the US) is exactly on it
    x, y = (float(v) for v in reduced_xy)
    return Scenario(name=name, title=title, game="capture", params=CaptureParams(vp, ve, b, l),
                    pursuer_pose=(0.0, 0.0, 0.0), evader_xy=(y + 0.0, -x + 0.0), evader=evader,
                    duration=duration, expected=expected, ref=ref, note=note, **kw)


def named(name: str) -> Scenario:
    """The scenario called ``name`` from the registered sources (the thesis's simulations first);
    ParameterError listing the known names when none has it."""
    known: list[str] = []
    for source in SCENARIO_SOURCES.names():
        found, names = SCENARIO_SOURCES.load(source)(name)
        if found is not None:
            return found
        known.extend(names)
    raise ParameterError(f"scenario={name!r}: unknown (one of: {', '.join(known)})")


def handoff(scenario: Scenario) -> tuple[str, str | None]:
    """How a child process (the SIL autopilot or ROS 2 robot) is told ``scenario``: its registered name,
    or for any other scenario (a robot file's, a free-form start) ``file:PATH`` of a pickled copy.

    Returns (the ``--scenario`` argument, the temporary file the parent removes once the child ended,
    or None). The file is ours, written here and read by our own child: pickle is safe for it.
    """
    if _is_named(scenario):
        return scenario.name, None
    import os
    import pickle
    import tempfile
    fd, path = tempfile.mkstemp(prefix="ddr-scenario-", suffix=".pickle")
    with os.fdopen(fd, "wb") as f:
        pickle.dump(scenario, f)
    return "file:" + path, path


def from_arg(text: str) -> Scenario:
    """The scenario a child was handed by :func:`handoff` (a name, or ``file:PATH``)."""
    if text.startswith("file:"):
        import pickle
        with open(text[5:], "rb") as f:
            return pickle.load(f)
    return named(text)


def _is_named(scenario: Scenario) -> bool:
    try:
        return named(scenario.name) == scenario
    except ParameterError:
        return False
