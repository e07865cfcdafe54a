"""The in-process plant as a transport of the session loop, and the simulated evader as an input source.

:class:`PlantTransport`: :meth:`~PlantTransport.receive` advances plant and evader
to ``now`` (the time since the previous receive, the nominal period on the first,
capped at ``max_step_s``) and publishes the pose the pursuer sees (true, or dead
reckoned from the quantised encoders, or delayed by ``latency`` periods) and the
evader position, stamped ``now``; :meth:`~PlantTransport.send` sets the wheel
command and lets the evader decide. Used by ``sim.runner`` (lockstep), the
profiler (wall clock) and ``ddr-pursuit run --transport plant``.

:class:`SimulatedEvader`: a scenario's evader strategy moving a point in the
world; transports with no evader of their own (CAN drives, the plant) publish it.
"""
from __future__ import annotations

from collections import deque

from ddr_pursuit.bridge.can.odometry import WheelOdometry
from ddr_pursuit.controller.session import Transport

from .evader import Evader, Observation
from .evaders import evader_context, make_evader
from .plant import DDRPlant, PlantConfig

__all__ = ["PlantTransport", "SimulatedEvader", "Odometry"]


def simulated_target(opts, scenario, games: dict) -> SimulatedEvader:
    """The ``target.source = "sim"`` factory (:data:`ddr_pursuit.runtime.targets.TARGETS`): the scenario's evader."""
    return SimulatedEvader(scenario, games, opts.seed)


class SimulatedEvader:
    """``scenario``'s evader strategy (seeded by ``seed``) on a point with speed limit ``ve_max`` [m/s]
    (``ve_true`` [m/s] when the evader is faster or slower than the pursuer assumes)."""

    def __init__(self, scenario, games: dict, seed: int, ve_true: float | None = None) -> None:
        self.strategy = make_evader(scenario.evader, evader_context(scenario, games, seed, ve_true),
                                    **scenario.evader_options)
        self.strategy.reset()
        self.body = Evader(scenario.params.ve_max if ve_true is None else float(ve_true), scenario.evader_xy)
        self.obs = Observation()
        self.last_ns: int | None = None
        self.step_s: float | None = None  # lockstep: each publish moves exactly this long [s]

    @property
    def xy(self) -> tuple[float, float]:
        """Position (x [m], y [m])."""
        return self.body.x, self.body.y

    def publish(self, box, now_ns: int) -> None:
        """Move to ``now_ns`` [ns] at the current velocity (``step_s`` [s] per call when set) and put
        the position into ``box``."""
        if self.last_ns is not None and now_ns > self.last_ns:
            self.body.step(self.step_s if self.step_s is not None else (now_ns - self.last_ns) * 1e-9)
        self.last_ns = now_ns
        box.put(self.body.x, self.body.y, 0.0, now_ns)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """The strategy picks the velocity for the next period, seeing the pursuer at (xp, yp, thp)
        [m, m, rad] moving at ``v`` [m/s], ``omega`` [rad/s] at ``t`` [s]."""
        obs, body = self.obs, self.body
        obs.t, obs.xp, obs.yp, obs.thp = t, xp, yp, thp
        obs.xe, obs.ye = body.x, body.y
        obs.v, obs.omega = v, omega
        obs.evx, obs.evy = body.set_velocity(*self.strategy.velocity(obs))


class _Slot:
    """A box-shaped holder of the evader's true position, for :class:`PlantTransport`'s sensing."""

    __slots__ = ("x", "y")

    def __init__(self) -> None:
        self.x = self.y = 0.0

    def put(self, x: float, y: float, _z: float, _stamp_ns: int) -> None:
        self.x, self.y = x, y


def Odometry(b: float, r: float, pose, angles):
    """Dead reckoning from the plant's encoder angles [rad]: :class:`bridge.can.odometry.WheelOdometry`
    (the exact arc per interval) referenced to ``angles`` at ``pose``."""
    odo = WheelOdometry(b, r, pose)
    odo.update(*angles)
    return odo


class PlantTransport(Transport):
    """An ideal plant for ``robot`` (``vp_max`` [m/s], ``b`` [m], ``r`` [m]) starting at ``pose``.

    ``evader`` has ``publish(box, now_ns)``, ``decide(t, xp, yp, thp)`` and ``xy``
    (:class:`SimulatedEvader` or the profiler's circling target). ``plant_config`` (default:
    ideal), ``odometry`` (the pursuer sees its dead-reckoned pose) and ``latency`` [periods]
    (it sees a pose that old) as in :func:`sim.runner.run`.
    ``period_ns`` [ns] is the first step.
    """

    def __init__(self, robot, pose, evader, *, period_ns: int, seed: int = 0, max_step_s: float = 0.1,
                 plant_config: PlantConfig | None = None, odometry: bool = False, latency: int = 0,
                 step_s: float | None = None, sensing=None) -> None:
        cfg = plant_config or PlantConfig.ideal(robot.vp_max, robot.b, robot.r, seed=seed)
        self.plant = DDRPlant(cfg, pose)
        self.r, self.b = cfg.r, cfg.b
        self.evader = evader
        self.odo = Odometry(cfg.b, cfg.r, pose, self.plant.encoder_angles) if odometry else None
        # poses seen, newest last
        self.hist: deque[tuple] | None = deque(maxlen=int(latency) + 1) if (odometry or latency > 0) else None
        self._v = self._omega = 0.0
        self._pose_now = tuple(pose)
        self.step_s = step_s  # lockstep: every step exactly this long [s] (no ns rounding)
        self.dt0 = period_ns * 1e-9
        self.max_step_s = float(max_step_s)
        self._prev: int | None = None
        self._t0: int | None = None
        self.commands = 0
        self.sensing = sensing  # sim.sensing.Sensing: the whole observation late, the evader noisy
        self._seen_obs = Observation()
        self._ev_seen = _Slot()

    def open(self, controller) -> None:
        super().open(controller)
        self._pose_put = controller.pose_box.put
        self._ev_box = controller.evader_box
        self._plant_step = self.plant.step
        self._set = self.plant.set_wheel_command

    def receive(self, now_ns: int) -> None:
        prev = self._prev
        self._prev = now_ns
        if prev is None:
            self._t0 = now_ns
        else:
            dt = self.step_s if self.step_s is not None else (now_ns - prev) * 1e-9
            if dt > self.max_step_s:
                dt = self.max_step_s
            elif dt < 0.0:
                dt = 0.0
            self._plant_step(dt)
        sensing = self.sensing
        self.evader.publish(self._ev_box if sensing is None else self._ev_seen, now_ns)
        wl, wr = self.plant.wheel_speeds
        self._v = 0.5 * self.r * (wl + wr)
        self._omega = self.r * (wr - wl) / (2.0 * self.b)
        true = self.plant.pose
        self._pose_now = true  # the evader sees it in send (the plant does not move in between)
        hist = self.hist
        x, y, th = true if hist is None else self._seen(hist)
        if sensing is not None:  # what the sensors deliver now: taken `delay` ago, evader noisy
            o = self._seen_obs
            o.t, o.xp, o.yp, o.thp, o.xe, o.ye = now_ns * 1e-9, x, y, th, self._ev_seen.x, self._ev_seen.y
            o = sensing.observe(o)
            x, y, th = o.xp, o.yp, o.thp
            stamp = int(round(o.t * 1e9)) if sensing.stamped else now_ns  # honest stamps: the capture time
            self._ev_box.put(o.xe, o.ye, 0.0, stamp)
            self._pose_put(x, y, th, stamp)
            return
        self._pose_put(x, y, th, now_ns)

    def _seen(self, hist: deque[tuple]) -> tuple:
        """The pose the pursuer sees: dead-reckoned from the encoders and/or ``latency`` periods old
        (``hist``: the poses seen, newest last)."""
        if self.odo is not None:
            self.odo.update(*self.plant.encoder_angles)
            hist.append(self.odo.pose)
        else:
            hist.append(self.plant.pose)
        return hist[0]

    def send(self, now_ns: int, left: float, right: float) -> None:
        self._set(left, right)
        self.commands += 1
        x, y, th = self._pose_now
        self.evader.decide((now_ns - self._t0) * 1e-9 if self._t0 is not None else 0.0, x, y, th, self._v, self._omega)

    def truth(self) -> tuple:
        return self.plant.pose + self.evader.xy

    def stop(self, now_ns: int) -> None:
        self._set(0.0, 0.0)

    def report(self, run_s: float = 0.0) -> dict:
        return {"transport": "plant", "commands": self.commands}
