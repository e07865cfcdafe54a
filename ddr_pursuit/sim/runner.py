"""Deterministic lockstep runner: evader, pursuer and plant at one fixed period ``dt``.

One step at ``t_k = k dt`` [s]:

1. observe: plant pose and wheel speeds, evader position (full state feedback);
2. stop if the game is decided (capture: distance <= l, the capture instant is
   interpolated linearly inside the last step; track: ``|d - L| > track_tol L``);
3. record the row into preallocated numpy arrays;
4. the evader picks its velocity (the pursuer sees it: chapter 3 assumes so);
5. the pursuer picks wheel commands [rad/s]; plant and evader advance by ``dt``.

Time is simulated (``t_k``), never read from a clock, and randomness is seeded:
two runs with the same arguments give identical arrays. :func:`summarize` turns a
result into the JSON summary shared with ``ddr-pursuit run --sil``.
"""
from __future__ import annotations

import math
from collections import deque

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime.games import build_controller, games_for, predict, spec
from ddr_pursuit.runtime.outcome import summarize
from ddr_pursuit.runtime.record import COLUMNS, Recorder, SimResult
from ddr_pursuit.runtime.scenario import Scenario

from .evader import Evader, Observation
from .evaders import evader_context, make_evader
from .plant import DDRPlant, PlantConfig
from .plant_transport import Odometry as _Odometry
from .plant_transport import PlantTransport, SimulatedEvader
from .pursuers import BASELINES, LoopPursuer, Pursuer, direct_pursuer, make_pursuer

__all__ = ["SimResult", "run", "summarize", "run_with_baselines", "games_for", "predict", "COLUMNS", "evader_context"]

#: most lockstep steps one run may record (``data`` is preallocated: 9 floats a step)
MAX_STEPS = 2_000_000


def _seeded_games(games: dict, params, seed: int) -> dict:
    """Replace a shared ``CaptureGame`` by a fresh one seeded by ``seed``: its DS coin flips
    would otherwise carry state from one run to the next."""
    from ddr_pursuit.controller.capture import CaptureGame
    g = games.get("capture")
    if isinstance(g, CaptureGame):
        games = dict(games)
        games["capture"] = CaptureGame(g.params, seed=seed)
    return games


def _loop_pursuer(scenario: Scenario, games: dict, seed: int, options: dict) -> Pursuer:
    """The game's pursuer through ``controller.loop.PursuitController`` (configured here, once)."""
    from ddr_pursuit.controller.policies import CODE_LABELS
    prm = scenario.params
    ctl = build_controller(scenario, games, seed=seed, options=options, input_timeout_s=0.0)
    return LoopPursuer(prm.vp_max, prm.b, prm.r, controller=ctl, labels=CODE_LABELS[scenario.game])


def _build_pursuer(scenario: Scenario, name: str, games: dict, options: dict, dt: float, sil: bool,
                   seed: int) -> Pursuer:
    prm = scenario.params
    if name != "optimal":
        return make_pursuer(name, prm.vp_max, prm.b, prm.r, **options)
    if sil:
        return _loop_pursuer(scenario, games, seed, options)
    return direct_pursuer(scenario, games, options, dt, seed)


def run(scenario: Scenario, *, dt: float | None = None, seed: int = 0, pursuer: str | None = None,
        evader: str | None = None, evader_options: dict | None = None, pursuer_options: dict | None = None,
        plant_config: PlantConfig | None = None, duration: float | None = None, games: dict | None = None,
        sil: bool | None = None, odometry: bool = False, latency: int = 0, sensing=None,
        ve_true: float | None = None) -> SimResult:
    """Play ``scenario`` in lockstep and return the recorded result.

    ``dt`` [s] (default: the scenario's), ``seed`` seeds the random evader and the
    plant's encoder noise; ``pursuer`` / ``evader`` override the scenario's players.
    ``sil=True`` runs the game-theoretic pursuer through ``controller.loop.PursuitController``
    (policy table, evader-velocity estimator, safety gates); ``sil=False`` calls the game's
    policy directly with the true evader velocity (the reference for exactness checks).
    ``None`` (default): through the loop in every game (the loop's ``TrackPolicy`` holds
    the measured distance to ``L``, like the direct ``TrackPursuer``).
    ``odometry=True``: the pursuer sees its pose dead-reckoned from the plant's quantised
    (and, with ``encoder_noise_ticks``, noisy) encoder angles, as a real robot does; the
    evader, the capture test and the record keep the true pose. ``latency`` [steps]
    delays the pose the pursuer sees by that many periods (feedback over a bus arrives
    one or more periods old); with ``odometry=False`` the delayed pose is the true one.
    Through the loop, ``pursuer_options={"capture_options": {...}}`` passes
    :class:`controller.capture.robust.build_capture_policy` options (``policy``, ``delay`` [s],
    ``accel_max`` [rad/s^2], ...). ``sensing``: a :class:`sim.sensing.Sensing` between the true
    observation and the pursuer (the whole observation ``delay`` [s] late, evader-position noise
    [m]). ``ve_true`` [m/s]: the evader's real speed when it differs from the ``ve_max`` the
    pursuer assumes.
    """
    if sil is None:
        sil = True
    dt = float(scenario.dt if dt is None else dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt={dt!r}: must be finite and > 0 [s]")
    T = float(scenario.duration if duration is None else duration)
    if not (math.isfinite(T) and T >= 0.0):
        raise ParameterError(f"duration={T!r}: must be finite and >= 0 [s]")
    n_max = int(math.floor(T / dt + 1e-9)) + 1
    if n_max > MAX_STEPS:
        raise ParameterError(f"duration={T:g} s at dt={dt:g} s is {n_max} steps: at most {MAX_STEPS} "
                             f"(the record is preallocated)")
    latency = int(latency)
    if latency < 0:
        raise ParameterError(f"latency={latency!r}: must be >= 0 [steps]")
    prm = scenario.params
    games = _seeded_games(games_for(scenario) if games is None else games, prm, seed)
    pname = scenario.pursuer if pursuer is None else pursuer
    ename = scenario.evader if evader is None else evader
    eopts = scenario.evader_options if evader is None and evader_options is None else (evader_options or {})
    popts = scenario.pursuer_options if pursuer is None and pursuer_options is None else (pursuer_options or {})
    cfg = plant_config or PlantConfig.ideal(prm.vp_max, prm.b, prm.r, seed=seed)
    if ve_true is not None and not (math.isfinite(ve_true) and ve_true > 0.0):
        raise ParameterError(f"ve_true={ve_true!r}: must be finite and > 0 [m/s]")
    if sensing is not None:
        sensing.reset()
    if sil and pname == "optimal":  # the controller: through the one session loop, on the in-process plant
        played = scenario.with_(evader=ename, evader_options=eopts)
        return _through_session(played, games, dt, n_max, seed, popts, cfg, odometry, latency, sensing, ve_true)
    strat = make_evader(ename, evader_context(scenario, games, seed, ve_true), **eopts)
    strat.reset()
    pur = _build_pursuer(scenario, pname, games, popts, dt, sil, seed)
    pur.reset()
    world = _World(scenario, cfg, strat, pur, odometry, latency, sensing, ve_true)
    rec = Recorder(scenario, n_max, ttc=hasattr(pur, "ttc"))
    k = 0
    while world.step(rec, k * dt, dt, last=k >= n_max - 1):
        k += 1
    return rec.result(pursuer=pname, evader=ename, dt=dt, seed=seed, predicted=predict(scenario, games))


def _through_session(scenario: Scenario, games: dict, dt: float, n_max: int, seed: int, popts: dict,
                     cfg: PlantConfig, odometry: bool, latency: int, sensing=None,
                     ve_true: float | None = None) -> SimResult:
    """Play the game pursuer as ``controller.session.Session`` over a :class:`PlantTransport` in lockstep."""
    from ddr_pursuit.controller.policies import CODE_LABELS
    from ddr_pursuit.controller.session import Session
    ctl = build_controller(scenario, games, seed=seed, options=popts, input_timeout_s=0.0)
    ev = SimulatedEvader(scenario, games, seed, ve_true)
    ev.step_s = dt
    period_ns = max(1, int(round(dt * 1e9)))
    tr = PlantTransport(scenario.params, scenario.pursuer_pose, ev, period_ns=period_ns, plant_config=cfg,
                        odometry=odometry, latency=latency, step_s=dt, max_step_s=math.inf, sensing=sensing)
    tr.open(ctl)
    rec = Recorder(scenario, n_max, ttc=True)
    observe = _LoopObserver(rec, ctl, tr, ev, CODE_LABELS[scenario.game], period_ns, dt)
    res = Session(ctl, tr, period_ns=period_ns, max_ticks=n_max, lockstep=True, observe=observe,
                  t0_ns=period_ns).run()
    if res.status != 0:
        raise RuntimeError(f"lockstep session ended early: {res.end}")
    return rec.result(pursuer="optimal", evader=scenario.evader, dt=dt, seed=seed, predicted=predict(scenario, games))


class _LoopObserver:
    """One record row per lockstep tick at ``t = k dt`` [s]: true pose, evader, command, ttc; mode events."""

    def __init__(self, rec: Recorder, ctl, tr, ev, labels: tuple, period_ns: int, dt: float) -> None:
        self.rec, self.ctl, self.tr, self.ev, self.labels = rec, ctl, tr, ev, labels
        self.period_ns, self.dt = period_ns, dt
        self.t0: int | None = None
        self.emode = None

    def __call__(self, t: float, now_ns: int) -> bool:
        if self.t0 is None:
            self.t0 = now_ns
        t = ((now_ns - self.t0) // self.period_ns) * self.dt
        c = self.ctl
        w = c.wheel_cmd
        truth = self.tr.truth()
        if truth is None:  # the lockstep plant always knows the true state; anything else cannot be scored
            raise RuntimeError("the SIL runner needs a transport with ground truth")
        xp, yp, thp, xe, ye = truth
        go_on = self.rec.add(t, xp, yp, thp, xe, ye, w[0], w[1], c.ttc)
        if self.rec.outcome is not None:
            return False  # decided at this instant: the pursuer's reply to it is not part of the game
        code = c.code
        self.rec.label(t, "pursuer", self.labels[code] if 0 <= code < len(self.labels) else c.reason_name)
        mode = self.ev.strategy.mode
        if mode != self.emode:
            self.emode = mode
            if mode:
                self.rec.label(t, "evader", mode)
        return go_on


class _World:
    """Plant, evader and the two players of one lockstep run; :meth:`step` is one period."""

    def __init__(self, scenario: Scenario, cfg: PlantConfig, strat, pur: Pursuer, odometry: bool,
                 latency: int, sensing=None, ve_true: float | None = None) -> None:
        self.plant = DDRPlant(cfg, scenario.pursuer_pose)
        self.body = Evader(scenario.params.ve_max if ve_true is None else float(ve_true), scenario.evader_xy)
        self.sensing = sensing
        self.strat, self.pur = strat, pur
        self.r, self.b = cfg.r, cfg.b
        self.obs = Observation()
        self.own_pose = odometry or latency > 0
        self.pobs = Observation() if self.own_pose else self.obs
        self.odo = _Odometry(cfg.b, cfg.r, scenario.pursuer_pose, self.plant.encoder_angles) if odometry else None
        self.hist: deque[tuple[float, float, float]] = deque(maxlen=latency + 1)  # the poses the pursuer saw, newest last
        self.emode = None

    def step(self, rec: Recorder, t: float, dt: float, last: bool) -> bool:
        """Observe at ``t`` [s], record, let both players act, advance by ``dt`` [s]; False once over."""
        plant, body, obs, r, b = self.plant, self.body, self.obs, self.r, self.b
        xp, yp, thp = plant.pose
        wl, wr = plant.wheel_speeds
        obs.t, obs.xp, obs.yp, obs.thp = t, xp, yp, thp
        obs.v = 0.5 * r * (wl + wr)
        obs.omega = r * (wr - wl) / (2.0 * b)
        obs.xe, obs.ye = body.x, body.y
        if last or rec.game.decided(rec.scenario, math.hypot(body.x - xp, body.y - yp)) is not None:
            rec.add(t, xp, yp, thp, body.x, body.y, wl, wr)  # the final row: the wheels as they turn
            return False
        obs.evx, obs.evy = body.set_velocity(*self.strat.velocity(obs))
        pur = self.pur
        seen = self._pursuer_view(xp, yp, thp)
        cl, cr = pur.command(seen if self.sensing is None else self.sensing.observe(seen))
        rec.add(t, xp, yp, thp, body.x, body.y, cl, cr, getattr(pur, "ttc", math.nan))
        rec.label(t, "pursuer", pur.mode)
        if self.strat.mode != self.emode:
            self.emode = self.strat.mode
            if self.emode:
                rec.label(t, "evader", self.emode)
        plant.set_wheel_command(cl, cr)
        plant.step(dt)
        body.step(dt)
        return True

    def _pursuer_view(self, xp: float, yp: float, thp: float) -> Observation:
        """What the pursuer sees: the true pose, or a dead-reckoned and/or delayed one."""
        if not self.own_pose:
            return self.obs
        if self.odo is not None:
            self.odo.update(*self.plant.encoder_angles)
            self.hist.append(self.odo.pose)
        else:
            self.hist.append((xp, yp, thp))
        pobs, obs = self.pobs, self.obs
        for a in Observation.__slots__:
            setattr(pobs, a, getattr(obs, a))
        pobs.xp, pobs.yp, pobs.thp = self.hist[0]
        return pobs


def run_with_baselines(scenario: Scenario, **kw) -> tuple[SimResult, dict]:
    """Run the scenario's pursuer and, where the game has them (capture), every baseline against the same evader."""
    main = run(scenario, **kw)
    base = {}
    if spec(scenario.game).baselines:
        kw = {k: v for k, v in kw.items() if k not in ("pursuer", "pursuer_options")}
        for name in BASELINES:
            base[name] = run(scenario, pursuer=name, **kw)
    return main, base
