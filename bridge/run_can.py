"""The CAN run: PursuitController -> WheelDrive over a bus, optionally against emulated drives (SIL).

Per control tick (``CanLoop.tick(now_ns)``):

1. the supervisor polls the drive (frames in, faults checked);
2. new wheel feedback -> odometry -> the controller's pose box; the scenario's
   evader (simulated even on real drives: a virtual target) moves to ``now``
   and goes into the evader box;
3. ``controller.read_inputs(); controller.update(now_ns)``;
4. the supervisor sends the wheel command (zero while arming or halted): one
   Set_Input_Vel / RPDO per wheel per tick is what feeds the drive watchdogs.

Clocks: ``clock="wall"`` runs the tick with :class:`controller.rate.RateRunner`
on the monotonic clock and the drive bench in its own thread; ``clock="sim"``
alternates tick and bench step on simulated time and waits (generous timeout)
until each side has seen the other's frames, so the result does not depend
on how fast the machine is (the vcan VM runs ~18x slower).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from controller.errors import ParameterError
from controller.policies import code_name

from .can.bus import CanBus, open_bus, parse_bus_spec
from .can.drive import drive_class
from .can.odometry import WheelOdometry
from .can.supervisor import DriveSupervisor

__all__ = ["CanRunOptions", "CanLoop", "run_can", "lockstep_wait"]

#: recorded columns, the same as ``sim.runner.COLUMNS`` (so ``summarize`` and the plots read them)
COLUMNS = ("t", "xp", "yp", "thp", "xe", "ye", "wl", "wr", "d")


@dataclass
class CanRunOptions:
    """What ``ddr-pursuit run --can`` needs.

    ``bus`` "iface:channel"; ``drive`` profile name; ``nodes`` (left, right),
    None for the profile's default;
    ``sil`` start emulated drives + plant on the same bus; ``scenario`` name;
    ``seconds`` run length [s] (None: the scenario's duration); ``rate_hz``
    control rate [Hz]; ``clock`` "wall" or "sim"; ``drop_rate`` seeded fraction
    of frames the SIL drive side loses [-]; ``seed``; ``bitrate`` [bit/s] for the
    load figure; ``arm_timeout_s`` [s]; ``evader`` strategy override.
    """

    bus: str = "virtual:ddr-sil"
    drive: str = "odrive"
    nodes: tuple | None = None
    sil: bool = True
    scenario: str = "capture-default"
    seconds: float | None = None
    rate_hz: float = 100.0
    clock: str = "wall"
    drop_rate: float = 0.0
    seed: int = 0
    bitrate: int = 1_000_000
    arm_timeout_s: float = 3.0
    evader: str | None = None
    sync_timeout_s: float = 5.0


def lockstep_wait(done, poll, timeout_s: float) -> bool:
    """Call ``poll()`` until ``done()`` or ``timeout_s`` [s] of wall time; True if done."""
    if done():
        return True
    end = time.monotonic() + timeout_s
    while True:
        poll()
        if done():
            return True
        if time.monotonic() > end:
            return False
        time.sleep(0.0002)


def _seen(stats) -> int:
    return stats.rx + stats.filtered


def _build_controller(scenario, games):
    from controller.loop import PursuitController
    prm = scenario.params
    kw = {"mode": scenario.game, scenario.game: prm}
    if scenario.game == "capture":
        from controller.capture import CapturePolicyTable
        kw["capture_table"] = CapturePolicyTable.build(games["capture"])
    elif scenario.game == "track":
        kw["track_game"] = games["track"]
    else:
        kw["band_kwargs"] = {"goal_L": scenario.goal_L, "eps": scenario.eps}
    return PursuitController(**kw).configure()


class CanLoop:
    """Controller side of a CAN run, one :meth:`tick` per control period.

    Everything is built by :func:`run_can`; tests build one to drive ticks on
    simulated time.
    """

    def __init__(self, scenario, controller, supervisor: DriveSupervisor, odometry: WheelOdometry,
                 evader_strategy, evader_body, true_pose, n_rows: int, l_capture: float, track_L: float | None) -> None:
        from sim.evader import Observation
        self.scenario = scenario
        self.controller = controller
        self.supervisor = supervisor
        self.drive = supervisor.drive
        self.odometry = odometry
        self.strategy = evader_strategy
        self.body = evader_body
        self.true_pose = true_pose      # callable -> (x, y, th); odometry on real drives
        self.obs = Observation()
        self.data = np.full((n_rows, len(COLUMNS)), math.nan)
        self.k = 0
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self.fb_count = 0
        self.outcome: str | None = None
        self.capture_time: float | None = None
        self.events: list = []
        self.switches = 0
        self._code = None
        self._d_prev = math.nan
        self.l_capture = l_capture
        self.track_L = track_L
        self.track_tol = scenario.track_tol * track_L if track_L else math.inf
        self.done = False
        self.halt_t: float | None = None

    def tick(self, now_ns: int) -> None:
        """One control period at ``now_ns`` [ns]; never raises (faults halt and are reported)."""
        sup, ctrl, drive = self.supervisor, self.controller, self.drive
        if not sup.started:
            sup.start(now_ns)
        sup.poll(now_ns)
        fb = drive.feedback
        if fb.count != self.fb_count:
            self.fb_count = fb.count
            if self.odometry.update(fb.pos[0], fb.pos[1]):
                x, y, th = self.odometry.pose
                ctrl.pose_box.put(x, y, th, now_ns)
        if self.t0_ns is None:
            # The game starts once both drives are armed; until then only zeros go out.
            sup.command(now_ns, 0.0, 0.0)
            if drive.armed and not sup.halted:
                self.t0_ns = now_ns
                self.last_ns = now_ns
            elif sup.halted:
                self.outcome, self.done = "halted", True
            return
        t = (now_ns - self.t0_ns) * 1e-9
        dt = (now_ns - self.last_ns) * 1e-9
        self.last_ns = now_ns
        body, obs = self.body, self.obs
        if dt > 0.0:
            body.step(dt)
        xp, yp, thp = self.true_pose()
        d = math.hypot(body.x - xp, body.y - yp)
        ctrl.evader_box.put(body.x, body.y, 0.0, now_ns)
        ctrl.read_inputs()
        ctrl.update(now_ns)
        w = ctrl.wheel_cmd
        sent = sup.command(now_ns, w[0], w[1])
        wl, wr = (w[0], w[1]) if sent else (0.0, 0.0)
        if ctrl.code != self._code:
            if self._code is not None:
                self.switches += 1
            self._code = ctrl.code
            self.events.append((round(t, 6), "pursuer", code_name(ctrl.mode_name, ctrl.code)))
        # evader decides for the next period (it sees the pursuer, as in sim.runner)
        obs.t, obs.xp, obs.yp, obs.thp = t, xp, yp, thp
        obs.xe, obs.ye = body.x, body.y
        obs.v = obs.omega = 0.0
        evx, evy = body.set_velocity(*self.strategy.velocity(obs))
        obs.evx, obs.evy = evx, evy
        if self.k < len(self.data):
            self.data[self.k] = (t, xp, yp, thp, body.x, body.y, wl, wr, d)
            self.k += 1
        if d <= self.l_capture:
            self.outcome = "captured"
            self.capture_time = t - dt * (self.l_capture - d) / (self._d_prev - d) if self._d_prev > d else t
            self.done = True
        elif self.track_L is not None and abs(d - self.track_L) > self.track_tol:
            self.outcome, self.done = "lost", True
        elif sup.halted:
            self.outcome, self.done = "halted", True
            self.halt_t = t
        elif self.k >= len(self.data):
            self.done = True
        self._d_prev = d

    # RateRunner stage name
    compute = tick


def _predict(scenario, games):
    # The game's prediction is informative only: a run must not fail for it.
    from sim.runner import predict
    try:
        return predict(scenario, games)
    except ValueError:
        return None, None


def run_can(opts: CanRunOptions, *, on_ready=None) -> tuple[dict, object]:
    """Run one scenario over CAN. Returns ``(summary dict, SimResult)``.

    The summary is :func:`sim.runner.summarize`'s plus ``bus`` (controller-side
    counters and load), ``drive``, ``halt_reason``, ``controller`` counters and
    ``odometry_error`` [m]. ``on_ready(loop, bench)`` is called before the
    first tick (tests use it to inject faults).
    """
    from sim import scenarios
    from sim.evader import Evader
    from sim.evaders import EvaderContext, make_evader
    from sim.runner import SimResult, games_for, summarize

    if opts.clock not in ("wall", "sim"):
        raise ParameterError(f"clock={opts.clock!r}: 'wall' or 'sim'")
    if opts.clock == "sim" and not opts.sil:
        raise ParameterError("clock='sim' needs sil=True: real drives run on the wall clock")
    if not 0.0 <= opts.drop_rate < 1.0 or (opts.drop_rate and not opts.sil):
        raise ParameterError(f"drop_rate={opts.drop_rate!r}: must be in [0, 1), and needs sil=True")
    if not (math.isfinite(opts.rate_hz) and 1.0 <= opts.rate_hz <= 2000.0):
        raise ParameterError(f"rate_hz={opts.rate_hz!r}: must be in [1, 2000] [Hz]")
    spec = parse_bus_spec(opts.bus, opts.bitrate)
    scenario = scenarios.get(opts.scenario)
    if opts.evader is not None:
        scenario = scenario.with_(evader=opts.evader, evader_options={})
    seconds = float(scenario.duration if opts.seconds is None else opts.seconds)
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise ParameterError(f"seconds={opts.seconds!r}: must be finite and > 0 [s]")
    prm = scenario.params
    cls = drive_class(opts.drive)
    nodes = tuple(int(n) for n in (opts.nodes or cls.default_nodes))
    games = games_for(scenario)
    controller = _build_controller(scenario, games)
    wheel_max = prm.vp_max / prm.r
    period_ns = int(round(1e9 / opts.rate_hz))

    bus: CanBus = open_bus(spec, cls.filters(nodes))
    closers = [bus.shutdown]
    bench = None
    loop = None
    disarm = None  # set once the drives may be commanded: every exit (Ctrl-C, a crash) then sends zero + idle
    try:
        # SIL on the wall clock shares 2 loaded cores with the emulators: wider timeouts, so that a
        # scheduling hiccup of the bench thread is not reported as a dead drive
        relaxed = opts.sil and opts.clock == "wall"
        tmo = dict(heartbeat_timeout_s=1.0, feedback_timeout_s=0.5) if relaxed else {}
        drive = cls(bus, nodes, wheel_rate_max=wheel_max, arm_timeout_s=opts.arm_timeout_s, **tmo)
        closers.insert(0, drive.close)
        if opts.sil:
            from sim.drives import emulator_class
            from sim.drives.bench import DriveBench, SeededDrop
            from sim.plant import DDRPlant, PlantConfig
            ecls = emulator_class(opts.drive)
            dbus = open_bus(spec, ecls.filters(nodes))
            closers.append(dbus.shutdown)
            drop = SeededDrop(opts.drop_rate, opts.seed) if opts.drop_rate > 0 else None
            emulators = ecls(dbus, nodes, drop=drop, **({"watchdog_timeout_s": 0.5} if relaxed else {}))
            closers.insert(0, emulators.close)
            plant = DDRPlant(PlantConfig.ideal(prm.vp_max, prm.b, prm.r, seed=opts.seed), scenario.pursuer_pose)
            bench = DriveBench(emulators, plant)
            closers.insert(0, bench.close)
            true_pose = bench.pose
        odometry = WheelOdometry(prm.b, prm.r, scenario.pursuer_pose)
        if not opts.sil:
            true_pose = lambda: odometry.pose  # noqa: E731 - no ground truth on real drives
        ell = getattr(prm, "l", None) or getattr(prm, "L", None) or 1.0
        ctx = EvaderContext(prm.ve_max, prm.vp_max, prm.b, ell, seed=opts.seed,
                            capture_game=games.get("capture"), track_game=games.get("track"))
        strategy = make_evader(scenario.evader, ctx, **scenario.evader_options)
        strategy.reset()
        body = Evader(prm.ve_max, scenario.evader_xy)
        supervisor = DriveSupervisor(drive, bus.stats)
        n_rows = int(seconds * opts.rate_hz) + 2
        l_cap = getattr(prm, "l", -math.inf) if scenario.game == "capture" else -math.inf
        track_L = getattr(prm, "L", None) if scenario.game == "track" else None
        loop = CanLoop(scenario, controller, supervisor, odometry, strategy, body, true_pose, n_rows, l_cap, track_L)
        drive.prepare()  # configure time: may block on SDO (the emulators answer in their own thread)
        if on_ready is not None:
            on_ready(loop, bench)
        disarm = drive.disarm
        controller.activate()
        arm_ticks = int(opts.arm_timeout_s * opts.rate_hz) + 2
        max_ticks = n_rows + arm_ticks
        t_wall = time.monotonic()
        if opts.clock == "sim":
            ticks, overruns = _run_lockstep(loop, bench, bus, period_ns, max_ticks, opts.sync_timeout_s), 0
        else:
            ticks, overruns = _run_wall(loop, bench, period_ns, max_ticks)
        run_ns = (loop.last_ns or 0) - (loop.t0_ns or 0)
        wall_s = time.monotonic() - t_wall
        disarm, stop = None, disarm
        try:
            stop(loop.last_ns or 0)
        except Exception:  # the run is over; a failing disarm is reported by the counters
            pass
        controller.deactivate()
    finally:
        if disarm is not None:  # left early (KeyboardInterrupt, an exception): the stop edge still goes out
            try:
                disarm(loop.last_ns or 0 if loop is not None else 0)
            except Exception:
                pass
        for close in closers:
            try:
                close()
            except Exception:
                pass
    data = loop.data[: loop.k] if loop.k else np.zeros((1, len(COLUMNS)))
    outcome = loop.outcome
    if outcome is None:
        if scenario.game == "capture":
            outcome = "timeout"
        elif scenario.game == "track":
            outcome = "tracked"
        else:
            d = data[-1, -1]
            outcome = "tracked" if abs(d - scenario.goal_L) <= scenario.eps else "lost"
    pt, po = _predict(scenario, games)
    t_end = float(data[-1, 0]) if loop.k else 0.0
    result = SimResult(scenario=scenario, pursuer="optimal", evader=scenario.evader, dt=period_ns * 1e-9,
                       seed=opts.seed, outcome=outcome,
                       time=float(t_end if loop.capture_time is None else loop.capture_time),
                       capture_time=loop.capture_time, predicted_time=pt, predicted_outcome=po,
                       data=data, events=loop.events, switches=loop.switches)
    # no games: the per-switch region history re-solves the game at each switch (slow), the CAN run skips it
    summary = summarize(result)
    duration_s = max(run_ns * 1e-9, 1e-9)
    ox, oy, _ = odometry.pose
    tx, ty, _ = (data[-1, 1], data[-1, 2], data[-1, 3]) if loop.k else (ox, oy, 0.0)
    summary.update({
        "transport": "can",
        "bus_spec": str(spec),
        "drive": opts.drive,
        "nodes": list(nodes),
        "clock": opts.clock,
        "rate_hz": opts.rate_hz,
        "halt_reason": supervisor.reason,
        "bus": bus.stats.as_dict(duration_s),
        "drive_side_dropped": bench.emulators.bus.stats.dropped if bench is not None else 0,
        "controller": controller.counters(),
        "odometry_error": round(math.hypot(ox - tx, oy - ty), 6),
        "wall_time_s": round(wall_s, 3),
        "ticks": ticks,
        "overruns": overruns,
    })
    return summary, result


def _run_lockstep(loop: CanLoop, bench, bus: CanBus, period_ns: int, max_ticks: int, timeout_s: float) -> None:
    dstats = bench.emulators.bus.stats if bench is not None else None
    em_poll = bench.emulators.poll if bench is not None else None
    drive_poll = loop.drive.poll
    k = 0
    for k in range(1, max_ticks + 1):
        now = k * period_ns
        loop.tick(now)
        if bench is not None:
            lockstep_wait(lambda: _seen(dstats) >= bus.stats.tx, lambda: em_poll(now), timeout_s)
            bench.step(now)
            lockstep_wait(lambda: _seen(bus.stats) >= dstats.tx, lambda: drive_poll(now), timeout_s)
        if loop.done:
            break
    return k


def _run_wall(loop: CanLoop, bench, period_ns: int, max_ticks: int) -> None:
    from controller.rate import RateRunner
    runner = RateRunner(period_ns, compute=_stop_when_done(loop, lambda: runner.stop()), spin_ns=0, freeze_gc=False)
    if bench is not None:
        bench.start(period_s=min(period_ns * 1e-9 / 2, 0.005))
    try:
        runner.run(max_ticks=max_ticks)
    finally:
        if bench is not None:
            bench.stop()
    return runner.ticks, runner.overruns


def _stop_when_done(loop: CanLoop, stop):
    tick = loop.tick

    def compute(now_ns: int) -> None:
        tick(now_ns)
        if loop.done:
            stop()
    return compute
