"""Named scenarios: the thesis's simulations (sections 3.3, 4.2, 6.8) and ``capture-default``.

A :class:`Scenario` is plain data (parameters, initial poses, strategies, duration);
``sim.runner.run(get(name))`` plays it. The CAN / MAVLink SIL bridges reuse the same
objects (``get(name)``) and the same summary (``sim.runner.summarize``).

Where the thesis does not give a number (e.g. Vp, Ve, b, L of Figs. 3.5-3.7, or the
start on the x-axis of Figs. 6.13-6.17) the value chosen here is stated in ``note``.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.params import BandParams
from ddr_pursuit.runtime.games import custom
from ddr_pursuit.runtime.scenario import Scenario, _capture, _track, from_arg, handoff, track_start

__all__ = ["Scenario", "SCENARIOS", "get", "names", "custom", "track_start", "handoff", "from_arg", "lookup"]

DEG = math.pi / 180.0


_CH3 = "Vp=1, Ve=0.5, b=1, L=1 chosen (the thesis gives only theta, phi and the evader's motion)"

#: start of Figs. 6.13, 6.14 and 6.17 on the x-axis (DS): chosen so that the game's
#: time-to-capture is the thesis's 3.71 s (see docs/notes/sim.md)
X_FIG613 = 1.08
#: start of Figs. 6.15-6.16 further out on the x-axis, in region III (reaches the US)
X_FIG615 = 3.0

_LIST = [
    _track("fig3.5", "evader at constant heading, pursuer keeps its heading (u4 = 0): evader wins", "Fig. 3.5",
           1.0, 0.5, 1.0, 1.0, 0.0, math.pi, "straight", "lost", evader_options={"heading": math.pi / 4},
           pursuer="track-straight", note=_CH3),
    _track("fig3.6", "evader at constant heading, pursuer turns parallel to the rod: pursuer wins", "Fig. 3.6",
           1.0, 0.5, 1.0, 1.0, 0.0, math.pi, "straight", "tracked", evader_options={"heading": math.pi / 4}, note=_CH3),
    _track("fig3.7", "sinusoidal evader, pursuer wins by making theta = phi", "Fig. 3.7",
           1.0, 0.5, 1.0, 1.0, 0.0, math.pi, "sinusoidal", "tracked",
           evader_options={"heading": math.pi / 4, "amplitude": math.pi / 3, "period": 4.0}, note=_CH3),
    _track("fig3.8", "both optimal, Ve = 0.41 < 0.4226: pursuer wins", "Fig. 3.8",
           1.0, 0.41, 1.0, 1.0, 40 * DEG, 180 * DEG, "track-optimal", "tracked", note="gamma = b/L = 1 with b = L = 1"),
    _track("fig3.9", "both optimal, Ve = 0.43 > 0.4226: evader wins", "Fig. 3.9",
           1.0, 0.43, 1.0, 1.0, 40 * DEG, 180 * DEG, "track-optimal", "lost", note="gamma = b/L = 1 with b = L = 1"),
    _track("fig3.10", "both optimal, rho = 0.49 <= 0.5054: pursuer wins", "Fig. 3.10",
           1.0, 0.49, 0.25, 0.5, 80 * DEG, 125 * DEG, "track-optimal", "tracked", note="Ve = 0.49 chosen below the critical 0.5054"),
    _track("fig3.11", "both optimal, rho = 0.52 > 0.5054: evader wins", "Fig. 3.11",
           1.0, 0.52, 0.25, 0.5, 80 * DEG, 125 * DEG, "track-optimal", "lost", note="Ve = 0.52 chosen above the critical 0.5054"),
    _track("fig3.12", "random evader, pursuer wins aligning its wheels with the rod", "Figs. 3.12-3.13",
           1.0, 0.41, 1.0, 1.0, 40 * DEG, 180 * DEG, "random", "tracked",
           note="parameters of Fig. 3.8 (not given for 3.12); seeded random headings held 0.5 s"),
    Scenario(name="fig4.2", title="band game: reduce the distance from L = 2, delta = 40 deg to L_G = 1.25",
             game="band", params=BandParams(1.0, 0.5, 1.0, 1.0, 2.0), pursuer_pose=(1.0 + 2.0, 0.0, 40 * DEG),
             evader_xy=(1.0, 0.0), evader="flee", duration=20.0, expected="tracked", goal_L=1.25, eps=0.20,
             ref="Figs. 4.2-4.4",
             note="xe=1, ye=0, L=2, theta=40 deg, phi=0; L_min = L_o = 1, L_max = 2; evader flees directly away"),
    _capture("fig6.10", "Ve = 0.787: the barriers split the space, the evader escapes in a cycle (T1-T3)",
             "Figs. 6.10-6.12", 1.0, 0.787, 1.0, 1.0, (0.0, 3.0), "escape", "escaped", duration=30.0,
             note="evader 3 m straight ahead (the thesis: 'in front of the pursuer')"),
    _capture("fig6.12", "Ve = 0.787, the thesis's pursuer of Fig. 6.12 (straight, then rotate in place): T1-T2-T3 cycles",
             "Figs. 6.11-6.12", 1.0, 0.787, 1.0, 1.0, (0.0, 3.0), "escape", "escaped", duration=30.0,
             pursuer="rotate-then-go", pursuer_options={"align_tol_deg": 1.0, "go_tol_deg": 45.0},
             note="rotate-then-go re-rotating only past 45 deg > S = 38.1 deg: drives straight through T1 and T2"),
    _capture("fig6.13", "start on the dispersal surface (x-axis): rotate in place, then forward", "Figs. 6.13-6.14",
             1.0, 0.5, 1.0, 1.0, (X_FIG613, 0.0), "capture-optimal", "captured", duration=20.0,
             note="start on the +x axis at the distance whose time-to-capture is the thesis's 3.71 s"),
    _capture("fig6.15", "start in region III on the x-axis: tributary path, universal surface, region I",
             "Figs. 6.15-6.16", 1.0, 0.5, 1.0, 1.0, (X_FIG615, 0.0), "capture-optimal", "captured", duration=40.0,
             note="start farther out on the +x axis (the thesis gives no number)"),
    _capture("fig6.17", "evader deviates perpendicular to the pursuer when it drives straight: caught sooner",
             "Fig. 6.17", 1.0, 0.5, 1.0, 1.0, (X_FIG613, 0.0), "deviate", "captured", duration=20.0,
             note="same start as fig6.13; thesis: 2.91 s vs 3.71 s under optimal play"),
    _capture("capture-default", "time-optimal capture of an optimal evader behind-left of the robot",
             "chapter 6", 1.0, 0.5, 0.25, 0.5, (-2.0, -3.0), "capture-optimal", "captured", duration=40.0,
             note="Vp=1 m/s, Ve=0.5 m/s, b=0.25 m, l=0.5 m: a small indoor robot"),
]

SCENARIOS: dict[str, Scenario] = {s.name: s for s in _LIST}


def names() -> list[str]:
    return list(SCENARIOS)


def get(name: str) -> Scenario:
    """The scenario called ``name``; unknown names raise ParameterError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(f"scenario={name!r}: unknown (one of: {', '.join(SCENARIOS)})") from None




def lookup(name: str) -> tuple[Scenario | None, list[str]]:
    """The ``thesis`` scenario source (:data:`ddr_pursuit.runtime.scenario.SCENARIO_SOURCES`):
    (the scenario called ``name`` or None, the names this source knows)."""
    return SCENARIOS.get(name), list(SCENARIOS)
