"""The game registry: what each game (track, band, capture) needs, declared once.

A :class:`GameSpec` holds everything that differs between the games outside the
controller: the game objects a scenario needs, the controller's keyword
arguments (:func:`build_controller`, the one controller builder), the game's
forecast from the start, its telemetry value M, the rule that decides a run
while it is played and the verdict when time runs out, and the plot overlay.
Code elsewhere looks a game up (:func:`spec`) instead of branching on its name.

A new game is one :class:`GameSpec` subclass and one line in :data:`GAMES`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.frames import to_reduced

from .scenario import Scenario, _capture, _track, track_start

__all__ = ["GameSpec", "GAMES", "spec", "names", "custom", "build_controller", "games_for", "predict", "CaptureSpec",
           "TrackSpec", "BandSpec", "CliOption", "cli_options"]


@dataclass(frozen=True)
class CliOption:
    """One free-form start option of ``ddr-pursuit sim --game``: ``flag``, ``dest``, ``kind``
    (``length`` [m] > 0, ``coord`` [m], ``angle`` [deg]), ``default`` and ``help``."""

    flag: str
    dest: str
    kind: str
    default: float | None
    help: str


@lru_cache(maxsize=16)
def _capture_game(params):
    from ddr_pursuit.controller.capture import CaptureGame  # configure-time only
    return CaptureGame(params)


@lru_cache(maxsize=16)
def _track_game(params):
    from ddr_pursuit.controller.track import TrackingGame
    return TrackingGame(params)


#: built policy tables, (params, resolution) -> table: configure-time products, reused per run
_TABLES: dict = {}
_TABLES_MAX = 8


def _capture_table_built(params, resolution=None, progress=None):
    from ddr_pursuit.controller.capture import CapturePolicyTable
    key = (params, resolution)
    table = _TABLES.get(key)
    if table is None:
        table = CapturePolicyTable.build(_capture_game(params), resolution=resolution, progress=progress)
        if len(_TABLES) >= _TABLES_MAX:
            _TABLES.pop(next(iter(_TABLES)))  # the oldest build
        _TABLES[key] = table
    return table


def capture_table(params, seed: int = 0, resolution: float | None = None, progress=None):
    """A policy table for ``params`` (cells of ``resolution`` [m], None: the table's default) with its own
    dispersal-surface coin seeded by ``seed`` (the build is cached; a fresh coin per run keeps runs
    independent and repeatable). ``progress(done, total)`` follows a build (not a cached table)."""
    return _capture_table_built(params, resolution, progress).reseed(seed)


def prepare(scenario, progress=None) -> None:
    """Build what the scenario's game needs at configure time now (cached for the run that follows),
    reporting ``progress(done, total)``; e.g. a ``ddr_pursuit.runtime.progress`` bar while a table is built."""
    spec(scenario.game).prepare(scenario, progress)


def _regions(result, games: dict, limit: int = 100, period: float = 0.25) -> list:
    """Region history of a capture run: the game's region (``/surface`` when on one) at the
    start, every ``period`` [s] and at the last step; consecutive repeats merged. Sampling
    (not every switch) keeps the sliding on the US from flooding the history."""
    game = games.get("capture")
    if game is None:
        return []
    d = result.data
    n = len(d)
    step = max(1, int(round(period / result.dt))) if result.dt > 0 else max(1, n // limit)
    idx = list(range(0, n, step))[:limit]
    if idx[-1] != n - 1:
        idx.append(n - 1)
    out, last = [], None
    for i in idx:
        row = d[i]
        x, y = to_reduced(row[1], row[2], row[3], row[4], row[5])
        try:
            c = game.classify(x, y)
        except ValueError:
            continue
        reg = str(getattr(c, "region", c))
        surf = getattr(c, "surface", None)
        if surf:
            reg = f"{reg}/{surf}"
        if reg != last:
            out.append({"t": round(float(row[0]), 6), "region": reg})
            last = reg
    return out


def _bearing(scenario) -> tuple[float, float]:
    """Start distance L0 [m] and rod angle phi [rad] (pursuer seen from the evader)."""
    p = scenario.pursuer_pose
    xe, ye = scenario.evader_xy
    return math.hypot(p[0] - xe, p[1] - ye), math.atan2(p[1] - ye, p[0] - xe)


class GameSpec:
    """One game's declarations. Subclasses set ``name`` and override what differs."""

    name = ""
    #: the controller's mode of this game
    mode = ""
    #: the free-form start's options (``sim --game NAME``), besides --vp, --ve, --b
    cli: tuple[CliOption, ...] = ()
    #: the baseline pursuers (``sim.pursuers.BASELINES``) also play this game
    baselines = False

    def custom(self, common: dict, fields: dict):
        """A free-form start: ``common`` (vp, ve, b [m/s, m/s, m], evader, pursuer, duration [s],
        evader_options) and this game's ``fields`` (:attr:`cli` dests, SI units, angles in [rad])."""
        raise NotImplementedError

    def summary_extra(self, result, games: dict | None) -> dict:
        """Game-specific keys of the run summary (capture: the region history)."""
        return {}

    def games(self, scenario) -> dict:
        """The configured game objects ``scenario`` needs (built once per parameter set)."""
        raise NotImplementedError

    def controller_kwargs(self, scenario, games: dict, seed: int, options: dict | None = None) -> dict:
        """Keyword arguments of :class:`controller.loop.PursuitController` for this game
        (``options``: the scenario's pursuer options this game understands)."""
        raise NotImplementedError

    def predict(self, scenario, games: dict) -> tuple[float | None, str | None]:
        """The game core's forecast from the start: (time to capture [s] or None, outcome or None)."""
        return None, None

    def m_value(self, scenario, games: dict):
        """The game's M as ``f(xp, yp, th, xe, ye) -> float`` for telemetry, or None."""
        return None

    def decided(self, scenario, d: float) -> str | None:
        """The outcome once the distance ``d`` [m] decides the game (None: play on)."""
        return None

    def verdict(self, scenario, d_final: float, predicted_outcome: str | None) -> str:
        """The outcome when time runs out undecided, from the final distance ``d_final`` [m]."""
        raise NotImplementedError

    def capture_distance(self, scenario) -> float:
        """Capture distance [m] (-inf when the game has none)."""
        return -math.inf

    def prepare(self, scenario, progress=None) -> None:
        """Build the game's configure-time products now (see :func:`prepare`); nothing by default."""

    def plot_overlay(self, ax, scenario, xp, yp, xe, ye, circle) -> None:
        """Draw the game's marks on the realistic-space axes (rods between the players by default)."""
        import numpy as np
        for i in np.linspace(0, len(xp) - 1, 8).astype(int):
            ax.plot([xp[i], xe[i]], [yp[i], ye[i]], ":", color="grey", lw=0.8)


class CaptureSpec(GameSpec):
    """Chapter 6: time-optimal capture."""

    name = mode = "capture"
    baselines = True
    cli = (CliOption("--l", "l", "length", None, "capture: capture distance [m]"),
           CliOption("--x", "x", "coord", 0.0, "capture: evader x in the pursuer frame (right) [m]"),
           CliOption("--y", "y", "coord", 0.0, "capture: evader y in the pursuer frame (ahead) [m]"))

    def games(self, scenario) -> dict:
        return {"capture": _capture_game(scenario.params)}

    def custom(self, common, fields):
        from ddr_pursuit.controller.errors import StateError
        l, x, y = fields.get("l"), fields.get("x") or 0.0, fields.get("y") or 0.0
        if l is None:
            raise ParameterError("capture needs l (capture distance [m])")
        if math.hypot(x, y) <= l:
            raise StateError(f"state ({x:g}, {y:g}) is on/inside the capture circle l={l:g} m: already captured")
        return _capture("custom", "free-form capture start", "", common["vp"], common["ve"], common["b"], l, (x, y),
                        common["evader"] or "capture-optimal", "", duration=common["duration"],
                        pursuer=common["pursuer"], evader_options=common["evader_options"])

    def summary_extra(self, result, games):
        return {"regions": _regions(result, games) if games else []}

    def controller_kwargs(self, scenario, games, seed, options=None):
        res = (options or {}).get("table_resolution")  # a robot file's game.table_resolution [m]
        kw = {"capture": scenario.params, "capture_table": capture_table(scenario.params, seed, res)}
        if options and options.get("capture_options"):
            # None = undeclared: left out, so the law measures it or assumes its conservative default
            # (controller.capture.robust.UNDECLARED), never the declared 0 of an ideal robot
            kw["capture_options"] = {k: v for k, v in options["capture_options"].items() if v is not None}
        return kw

    def predict(self, scenario, games):
        p = scenario.pursuer_pose
        x, y = to_reduced(p[0], p[1], p[2], *scenario.evader_xy)
        v = float(games["capture"].value(x, y))
        return (v, "captured") if math.isfinite(v) else (None, "escaped")

    def decided(self, scenario, d):
        return "captured" if d <= scenario.params.l else None

    def verdict(self, scenario, d_final, predicted_outcome):
        return "escaped" if predicted_outcome == "escaped" else "timeout"

    def capture_distance(self, scenario):
        return scenario.params.l

    def prepare(self, scenario, progress=None):
        res = (scenario.pursuer_options or {}).get("table_resolution")  # as controller_kwargs asks for it
        capture_table(scenario.params, 0, res, progress)

    def plot_overlay(self, ax, scenario, xp, yp, xe, ye, circle):
        ax.add_patch(circle((xp[-1], yp[-1]), scenario.params.l, None, ls="--"))
        ax.add_patch(circle((xp[-1], yp[-1]), scenario.params.b, "grey", ls="-", fill=True, alpha=0.08))


class TrackSpec(GameSpec):
    """Chapter 3: tracking at constant distance L."""

    name = mode = "track"
    cli = (CliOption("--L", "L", "length", None, "track: rod length; band: initial distance [m]"),
           CliOption("--theta", "theta", "angle", 0.0, "track/band: pursuer heading [deg]"),
           CliOption("--phi", "phi", "angle", 180.0, "track/band: rod angle from the evader [deg]"))

    def games(self, scenario) -> dict:
        return {"track": _track_game(scenario.params)}

    def custom(self, common, fields):
        L = fields.get("L")
        if L is None:
            raise ParameterError("track needs L (tracking distance [m])")
        return _track("custom", "free-form tracking start", "", common["vp"], common["ve"], common["b"], L,
                      fields.get("theta", 0.0), fields.get("phi", math.pi), common["evader"] or "track-optimal", "",
                      duration=common["duration"], pursuer=common["pursuer"], evader_options=common["evader_options"])

    def controller_kwargs(self, scenario, games, seed, options=None):
        # alpha = beta = 1: two-point differencing, the least lag for noiseless positions
        # (the loop's default 0.5 lags a turning evader enough to lose fig3.10)
        est = (options or {}).get("estimator") or {"estimator_alpha": 1.0}  # e.g. gains for a noisy target
        # a real robot's declared delay, accel_max, tau, noise (None: undeclared, not counted): refuse what it
        # cannot hold
        robot = {k: v for k, v in ((options or {}).get("robot") or {}).items() if v is not None}
        if robot:
            from ddr_pursuit.controller.track_check import real_wheel_refusal
            _, phi = _bearing(scenario)
            # the check plays the run's own estimator: the same gains
            gains = {k: v for k, v in est.items() if k in ("estimator_alpha", "estimator_beta")}
            why = real_wheel_refusal(games["track"], scenario.pursuer_pose[2], phi, r=scenario.params.r,
                                     **gains, **robot)
            if why:
                raise ParameterError(f"track: {why}")
        return {"track": scenario.params, "track_game": games["track"], **est}

    def predict(self, scenario, games):
        _, phi = _bearing(scenario)
        m = float(games["track"].M(scenario.pursuer_pose[2], phi))
        return None, ("tracked" if m <= 0.0 else "lost")

    def m_value(self, scenario, games):
        game = games["track"]
        return lambda xp, yp, th, xe, ye: game.M(th, math.atan2(yp - ye, xp - xe))

    def decided(self, scenario, d):
        L = scenario.params.L
        return "lost" if abs(d - L) > scenario.track_tol * L else None

    def verdict(self, scenario, d_final, predicted_outcome):
        return "tracked"


class BandSpec(GameSpec):
    """Chapter 4: keep the distance inside [L_min, L_max], settle at L_G within eps."""

    name = mode = "band"
    cli = TrackSpec.cli + (
        CliOption("--L-min", "L_min", "length", None, "band: L_min [m] (default b)"),
        CliOption("--L-max", "L_max", "length", None, "band: L_max [m] (default max(L, L_min))"),
        CliOption("--goal", "goal_L", "length", None, "band: goal distance L_G [m] (default L_min + 2 eps)"),
        CliOption("--eps", "eps", "length", 0.2, "band: tolerance epsilon [m]"))

    def custom(self, common, fields):
        from ddr_pursuit.controller.params import BandParams
        L, b, eps = fields.get("L"), common["b"], fields.get("eps", 0.2)
        if L is None:
            raise ParameterError("band needs L (initial distance [m])")
        lo = fields.get("L_min") if fields.get("L_min") is not None else b
        hi = fields.get("L_max") if fields.get("L_max") is not None else max(L, lo)
        pose, exy = track_start(L, fields.get("theta", 0.0), fields.get("phi", math.pi))
        g = fields.get("goal_L") if fields.get("goal_L") is not None else lo + 2 * eps
        return Scenario(name="custom", title="free-form band start", game="band",
                        params=BandParams(common["vp"], common["ve"], b, lo, hi), pursuer_pose=pose, evader_xy=exy,
                        evader=common["evader"] or "flee", duration=common["duration"], expected="", goal_L=g,
                        eps=eps, pursuer=common["pursuer"], evader_options=common["evader_options"])

    def games(self, scenario) -> dict:
        from ddr_pursuit.controller.params import TrackParams
        p = scenario.params
        L0, _ = _bearing(scenario)
        return {"track": _track_game(TrackParams(p.vp_max, p.ve_max, p.b, max(L0, p.b), p.r))}

    def controller_kwargs(self, scenario, games, seed, options=None):
        return {"band": scenario.params, "band_kwargs": {"L_goal": scenario.goal_L, "eps": scenario.eps}}

    def predict(self, scenario, games):
        from ddr_pursuit.controller.band import BandGame  # Theorem 4.3: the DDR controls L where M(L, delta) < 0
        L0, phi = _bearing(scenario)
        try:
            m = float(BandGame(scenario.params).M(L0, scenario.pursuer_pose[2] - phi))
        except ValueError:
            return None, None
        return None, ("tracked" if m < 0.0 else "lost")

    def m_value(self, scenario, games):
        from ddr_pursuit.controller.band import BandGame
        band = BandGame(scenario.params)

        def m(xp, yp, th, xe, ye):  # thesis (4.7): M(L, delta), delta = theta - phi
            return band.M(math.hypot(xp - xe, yp - ye), th - math.atan2(yp - ye, xp - xe))
        return m

    def verdict(self, scenario, d_final, predicted_outcome):
        return "tracked" if abs(d_final - scenario.goal_L) <= scenario.eps else "lost"

#: game name -> its spec (the single source of the game names)
GAMES: dict[str, GameSpec] = {s.name: s for s in (TrackSpec(), BandSpec(), CaptureSpec())}


def cli_options() -> tuple[CliOption, ...]:
    """Every game's free-form start options, each flag once (track and band share --L, --theta, --phi)."""
    seen: dict[str, CliOption] = {}
    for g in GAMES.values():
        for o in g.cli:
            seen.setdefault(o.flag, o)
    return tuple(seen.values())


def names() -> tuple[str, ...]:
    """The game names, for CLI choices."""
    return tuple(GAMES)


def spec(game: str) -> GameSpec:
    """The :class:`GameSpec` of ``game``; ParameterError for an unknown name."""
    try:
        return GAMES[game]
    except KeyError:
        raise ParameterError(f"game={game!r}: one of {', '.join(GAMES)}") from None


def games_for(scenario) -> dict:
    """The configured game objects a scenario needs (built once per parameter set)."""
    return spec(scenario.game).games(scenario)


def predict(scenario, games: dict) -> tuple[float | None, str | None]:
    """The game core's forecast from the scenario's start (see :meth:`GameSpec.predict`)."""
    return spec(scenario.game).predict(scenario, games)


def build_controller(scenario, games: dict | None = None, *, seed: int = 0, options: dict | None = None,
                     **overrides):
    """The one controller builder: a configured PursuitController playing ``scenario``'s game.

    ``games`` as :func:`games_for` returns them (built here when None); ``seed``
    seeds the capture table's dispersal-surface coin; ``options`` are the scenario's pursuer
    options (``capture_options``: :class:`controller.policies.CapturePolicy` options);
    ``overrides`` are further PursuitController keywords (``input_timeout_s`` [s] ...).
    """
    from ddr_pursuit.controller.loop import PursuitController
    s = spec(scenario.game)
    games = s.games(scenario) if games is None else games
    kw = {"mode": s.mode, **s.controller_kwargs(scenario, games, seed, options), **overrides}
    return PursuitController(**kw).configure()


def custom(game: str, *, vp: float, ve: float, b: float, evader: str = "", pursuer: str = "optimal",
           l: float | None = None, x: float = 0.0, y: float = 0.0, theta: float = 0.0, phi: float = math.pi,
           L: float | None = None, L_min: float | None = None, L_max: float | None = None,
           goal_L: float | None = None, eps: float = 0.2, duration: float = 30.0, evader_options=None) -> Scenario:
    """A free-form start (the CLI's ``--game ...`` form).

    capture: evader at reduced ``(x, y)`` [m], capture distance ``l`` [m]; a start on or
    inside the capture circle raises StateError (bad input, as in ``decide capture``).
    track: rod length ``L`` [m], ``theta``, ``phi`` [rad].
    band: ``L`` [m] initial distance, band ``[L_min, L_max]`` [m], goal ``goal_L`` [m] within ``eps`` [m].
    """
    common = dict(vp=vp, ve=ve, b=b, evader=evader, pursuer=pursuer, duration=duration,
                  evader_options=dict(evader_options or {}))
    fields = dict(l=l, x=x, y=y, theta=theta, phi=phi, L=L, L_min=L_min, L_max=L_max, goal_L=goal_L, eps=eps)
    return spec(game).custom(common, fields)
