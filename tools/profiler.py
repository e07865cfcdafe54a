"""Loop-timing profiler: the fixed-rate loop against the in-process SIL plant.

:class:`SilHarness` wires a :class:`controller.loop.PursuitController` to a
:class:`sim.plant.DDRPlant` and a moving :class:`sim.evader.Evader` as the
three stages of :class:`controller.rate.RateRunner`:

* ``read_inputs``: advance plant and evader to the clock's time (the simulated
  sensors), publish pose and evader position into the controller's
  latest-value boxes stamped with the clock [ns], then ``controller.read_inputs()``;
* ``compute(now_ns)``: ``controller.update(now_ns)``;
* ``write_outputs``: ``controller.write_outputs()`` -> ``plant.set_wheel_command``.

With a :class:`CanLink` (``profile(..., can=CanOptions(...))``) the same wheel
command also goes over a CAN bus to emulated drives (``sim.drives``) through
the real drive profile and :class:`bridge.can.supervisor.DriveSupervisor`:
the supervisor's ``poll`` (feedback in) joins ``read_inputs`` and its
``command`` (frames out) joins ``write_outputs``, so the per-stage counters
include the bus cost, and the report gains the bus load of the timed run.

The evader circles at 80 % of ``ve_max``; in capture mode it is put back at a
new bearing 3 m away whenever it is captured, so a long run keeps exercising
the whole partition. Everything allocated here is allocated in ``__init__``.
"""
from __future__ import annotations

import gc
import math
import sys
import time
from dataclasses import dataclass

from controller.loop import PursuitController
from controller.params import BandParams, CaptureParams, TrackParams
from controller.perf import StagePerf, percentile
from controller.policies import CODE_CAPTURED
from controller.rate import RateRunner
from controller.rt import RtSettings
from sim.evader import Evader
from sim.plant import DDRPlant, PlantConfig

__all__ = ["CanOptions", "CanLink", "SilHarness", "StepClock", "default_params", "profile", "measure_step", "measure_update", "plot",
           "register_extra_stats", "collect_extra_stats"]

#: Providers of extra report fields (e.g. the CAN bridge's ``bus_load``): ``fn() -> dict``.
_EXTRA_STATS = []


def register_extra_stats(fn) -> None:
    """Add ``fn() -> dict``; its keys are merged into every ``profile`` report (the CAN bridge hook)."""
    if not callable(fn):
        raise ValueError(f"{fn!r}: an extra-stats provider must be callable")
    if fn not in _EXTRA_STATS:
        _EXTRA_STATS.append(fn)


def collect_extra_stats() -> dict:
    """Merge the dicts of every registered provider (later ones win on a clash)."""
    out = {}
    for fn in _EXTRA_STATS:
        out.update(fn())
    return out

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))  # respawn bearing increment [rad]: never repeats


def default_params(vp_max: float = 1.0, ve_max: float = 0.5, b: float = 0.3, l: float = 0.5,
                   L: float = 2.0, L_min: float = 1.5, L_max: float = 2.5, r: float = 1.0) -> dict:
    """Parameters of all three modes for one robot: ``capture=``, ``track=``, ``band=`` [m, m/s]."""
    return {
        "capture": CaptureParams(vp_max, ve_max, b, l, r),
        "track": TrackParams(vp_max, ve_max, b, L, r),
        "band": BandParams(vp_max, ve_max, b, L_min, L_max, r),
    }


class StepClock:
    """Deterministic clock [ns] for lockstep runs: each call advances by ``step`` [ns]."""

    __slots__ = ("t", "step")

    def __init__(self, t0: int = 10**12, step: int = 500_000) -> None:
        self.t = t0
        self.step = step

    def __call__(self) -> int:
        self.t += self.step
        return self.t


class SilHarness:
    """Controller + SIL plant + moving evader, exposing the runner's three stages.

    Parameters
    ----------
    mode : str
        ``"capture"``, ``"track"`` or ``"band"``.
    period_ns : int
        Nominal period [ns]; the plant advances by it each cycle.
    params : dict, optional
        ``capture=``, ``track=``, ``band=`` parameters (:func:`default_params`).
    clock : callable
        Clock [ns] that stamps the simulated sensor samples and paces the simulated
        world; ``compute(now_ns)`` must get its ``now_ns`` from the same clock.
    controller_kw : dict, optional
        Extra :class:`PursuitController` arguments (e.g. ``input_timeout_s``).
    capture_table : optional
        A prebuilt capture table (saves building one per harness in tests).
    """

    def __init__(self, mode: str = "capture", period_ns: int = 1_000_000, params: dict | None = None,
                 clock=time.monotonic_ns, controller_kw: dict | None = None, capture_table=None) -> None:
        params = default_params() if params is None else params
        robot = params["capture"]
        self.dt = period_ns * 1e-9
        self.clock = clock
        kw = dict(input_timeout_s=0.25)
        kw.update(controller_kw or {})
        self.controller = PursuitController(mode=mode, capture_table=capture_table, **params, **kw).configure()
        self.plant = DDRPlant(PlantConfig.ideal(robot.vp_max, robot.b, robot.r), (0.0, 0.0, 0.3))
        start = params["track"].L if mode == "track" else (params["band"].L_max if mode == "band" else 3.0)
        self.evader = Evader(robot.ve_max, (start, 0.0))
        self.speed = 0.8 * robot.ve_max
        self.turn = 0.4  # evader heading rate [rad/s]
        self.heading = 1.0
        self.respawn_r = 3.0
        self.bearing = 0.0
        self.captures = 0
        self._t_prev = 0
        c = self.controller
        c.activate(sink=self.plant.set_wheel_command)
        # Pre-bound stage parts: nothing looked up and bound per cycle.
        self._plant_step = self.plant.step
        self._ev_step = self.evader.step
        self._ev_set = self.evader.set_velocity
        self._pose_put = c.pose_box.put
        self._ev_put = c.evader_box.put
        self._c_read = c.read_inputs
        self._c_write = c.write_outputs
        self.compute = c.update
        self._blocks = sys.getallocatedblocks
        self.start_alloc_count(100)

    def start_alloc_count(self, mark: int) -> None:
        """Count cycles from now; remember the allocated blocks after cycle ``mark`` and after the last one.

        Measured inside the loop, so the growth is the loop's own, not the harness's.
        """
        self.cycles = 0
        self.mark = mark
        self.blocks_mark = 0
        self.blocks_last = 0

    @property
    def alloc_blocks_per_tick(self) -> float:
        """Growth of ``sys.getallocatedblocks()`` per cycle after cycle ``mark`` [blocks/cycle]."""
        n = self.cycles - self.mark
        return (self.blocks_last - self.blocks_mark) / n if n > 0 else math.nan

    def write_outputs(self) -> None:
        """Send the wheel command to the plant; sample the allocated-block count."""
        self._c_write()
        n = self.cycles + 1
        self.cycles = n
        b = self._blocks()
        if n == self.mark:
            self.blocks_mark = b
        self.blocks_last = b

    def read_inputs(self) -> None:
        """Simulated sensors: advance the world to ``clock()`` [ns], publish samples stamped with it.

        The world advances by the clock time since the previous read (the nominal
        period on the first read, capped at 0.1 s), so a skipped period is
        simulated too, and the controller's estimator sees consistent time.
        """
        t = self.clock()
        prev = self._t_prev
        self._t_prev = t
        dt = self.dt if prev == 0 else (t - prev) * 1e-9
        if dt > 0.1:
            dt = 0.1
        elif dt < 0.0:
            dt = 0.0
        self._plant_step(dt)
        h = self.heading + self.turn * dt
        self.heading = h
        ev = self.evader
        self._ev_set(self.speed * math.cos(h), self.speed * math.sin(h))
        self._ev_step(dt)
        x, y, th = self.plant.pose
        if self.controller.code == CODE_CAPTURED:
            self.captures += 1
            a = self.bearing + _GOLDEN
            self.bearing = a
            ev.x = x + self.respawn_r * math.cos(a)
            ev.y = y + self.respawn_r * math.sin(a)
        self._pose_put(x, y, th, t)
        self._ev_put(ev.x, ev.y, 0.0, t)
        self._c_read()

    def close(self) -> None:
        """Deactivate the controller (one zero command to the plant)."""
        if self.controller.state == 2:
            self.controller.deactivate()


def measure_step(mode: str = "capture", n: int = 20000, params: dict | None = None) -> dict:
    """Median / p99 time [ns] of one policy step alone (no loop, no I/O), for the benchmark."""
    h = SilHarness(mode, params=params, clock=StepClock(step=500_000), controller_kw={"input_timeout_s": 0.0})
    c = h.controller
    for _ in range(200):
        h.read_inputs()
        c.update(h.clock())
        h.write_outputs()
    pol = c.policies[c.mode]
    step = pol.step
    est = c.estimator
    xp, yp, th = h.plant.pose
    xe, ye = h.evader.x, h.evader.y
    clock = time.perf_counter_ns
    samples = [0] * n
    for i in range(n):
        t0 = clock()
        step(xp, yp, th, xe, ye, est.vx, est.vy, i)
        samples[i] = clock() - t0
        xe += 1e-4  # keep the evader moving
    samples.sort()
    return {"mode": mode, "n": n, "p50_ns": samples[n // 2], "p99_ns": samples[int(n * 0.99)],
            "clock_overhead_ns": _clock_overhead(clock)}


def measure_update(mode: str = "capture", n: int = 20000, params: dict | None = None) -> dict:
    """Median / p99 time [ns] of ``PursuitController.update`` (gates + estimator + policy) in a tight loop."""
    sim_clock = StepClock(step=500_000)  # two reads per cycle: 1 ms of simulated time per cycle
    h = SilHarness(mode, params=params, clock=sim_clock, controller_kw={"input_timeout_s": 0.0})
    c = h.controller
    update = c.update
    clock = time.perf_counter_ns
    samples = [0] * n
    for i in range(200 + n):
        h.read_inputs()
        t = sim_clock()
        t0 = clock()
        update(t)
        dt = clock() - t0
        h.write_outputs()
        if i >= 200:
            samples[i - 200] = dt
    samples.sort()
    return {"mode": mode, "n": n, "p50_ns": samples[n // 2], "p99_ns": samples[int(n * 0.99)]}


def _clock_overhead(clock, n: int = 2000) -> int:
    s = []
    for _ in range(n):
        t0 = clock()
        s.append(clock() - t0)
    s.sort()
    return s[n // 2]


@dataclass(frozen=True)
class CanOptions:
    """What ``profile --can`` needs: ``bus`` "iface:channel", ``drive`` profile name,
    ``nodes`` (left, right) or None for the profile's default, ``bitrate`` [bit/s]
    for the load figure, ``arm_timeout_s`` [s] for both drives to arm."""

    bus: str
    drive: str = "odrive"
    nodes: tuple | None = None
    bitrate: int = 1_000_000
    arm_timeout_s: float = 3.0


class CanLink:
    """The controller side of a bus plus emulated drives on it, driving their own plant.

    Opens the bus (controller side and drive side), the drive profile, the
    emulators and a :class:`sim.drives.bench.DriveBench` stepping in its own
    thread on the wall clock. Raises :class:`bridge.can.bus.BusSpecError` /
    ``ParameterError`` for a bad spec, drive or nodes (everything opened so far
    is closed again). :meth:`close` is idempotent.

    Parameters
    ----------
    opts : CanOptions
    robot : CaptureParams
        The robot (``vp_max`` [m/s], ``b`` [m], ``r`` [m]): wheel-rate limit and the bench plant.
    period_ns : int
        Loop period [ns]; the bench steps at half of it (1..5 ms).
    clock : callable
        Clock [ns] for ``now_ns`` of the supervisor and the bench.
    """

    def __init__(self, opts: CanOptions, robot, period_ns: int, clock=time.monotonic_ns) -> None:
        from bridge.can.bus import open_bus, parse_bus_spec
        from bridge.can.drive import drive_class
        from bridge.can.supervisor import DriveSupervisor
        from sim.drives import emulator_class
        from sim.drives.bench import DriveBench

        self.opts = opts
        self.clock = clock
        self._closers = []
        self._closed = False
        self.spec = parse_bus_spec(opts.bus, opts.bitrate)
        cls = drive_class(opts.drive)
        ecls = emulator_class(opts.drive)
        self.nodes = tuple(int(n) for n in (opts.nodes or cls.default_nodes))
        self.bench_period_s = min(max(period_ns * 1e-9 / 2, 0.001), 0.005)
        try:
            self.bus = open_bus(self.spec, cls.filters(self.nodes))
            self._closers.append(self.bus.shutdown)
            # Loaded 2-core machine: wider timeouts (as run_can's wall-clock SIL), so a
            # scheduling hiccup of the bench thread is not reported as a dead drive.
            self.drive = cls(self.bus, self.nodes, wheel_rate_max=robot.vp_max / robot.r,
                             arm_timeout_s=opts.arm_timeout_s, heartbeat_timeout_s=1.0, feedback_timeout_s=0.5)
            self._closers.insert(0, self.drive.close)
            dbus = open_bus(self.spec, ecls.filters(self.nodes))
            self._closers.append(dbus.shutdown)
            emulators = ecls(dbus, self.nodes, watchdog_timeout_s=0.5)
            self._closers.insert(0, emulators.close)
            plant = DDRPlant(PlantConfig.ideal(robot.vp_max, robot.b, robot.r), (0.0, 0.0, 0.3))
            self.bench = DriveBench(emulators, plant)
            self._closers.insert(0, self.bench.close)
            self.supervisor = DriveSupervisor(self.drive, self.bus.stats)
        except BaseException:
            self.close()
            raise
        self.stats = self.bus.stats
        self.t0_ns = 0
        self._sent0 = self._zero0 = 0
        self._poll = self.supervisor.poll
        self._command = self.supervisor.command

    def start(self) -> None:
        """Configure (may block on SDO), start the bench thread and arm both drives.

        Raises :class:`bridge.can.drive.DriveSetupError` if they do not arm within
        ``arm_timeout_s`` [s] or the supervisor halts while arming.
        """
        from bridge.can.drive import DriveSetupError

        self.drive.prepare()
        self.bench.start(period_s=self.bench_period_s, clock=self.clock)
        sup, clock = self.supervisor, self.clock
        sup.start(clock())
        end = time.monotonic() + self.opts.arm_timeout_s + 1.0  # the drive's own arm timeout fires first
        while not self.drive.armed:
            now = clock()
            sup.poll(now)
            sup.command(now, 0.0, 0.0)  # zeros feed the watchdogs while arming
            if self.drive.armed:
                break
            if sup.halted or time.monotonic() > end:
                raise DriveSetupError(f"{self.opts.drive} drives on {self.spec} did not arm: {sup.reason}")
            time.sleep(0.001)

    def read_inputs(self) -> None:
        """Take in the drives' frames (heartbeats, encoder estimates) and check faults."""
        self._poll(self.clock())

    def send(self, left: float, right: float) -> None:
        """Send the wheel command ``left, right`` [rad/s] (zeros while halted)."""
        self._command(self.clock(), left, right)

    def mark(self) -> None:
        """Start counting frames and bits from now (the timed run)."""
        self.stats.reset()
        self.t0_ns = self.clock()
        self._sent0 = self.supervisor.commands_sent
        self._zero0 = self.supervisor.zero_commands

    def report(self) -> dict:
        """Bus figures since :meth:`mark`: load [-], bits/s [bit/s], bitrate [bit/s], frame counts [-]."""
        duration_s = max((self.clock() - self.t0_ns) * 1e-9, 1e-9)
        d = self.stats.as_dict(duration_s)
        sup = self.supervisor
        return {
            "bus_spec": str(self.spec),
            "bus_drive": self.opts.drive,
            "bus_nodes": list(self.nodes),
            "bus_load": d["bus_load"],
            "bus_bits_per_s": d["bits_per_s"],
            "bus_bitrate": d["bitrate"],
            "bus_bits": d["bits"],
            "bus_duration_s": duration_s,
            "frames_sent": d["tx"],
            "frames_received": d["rx"],
            "frames_ignored": d["ignored_unknown"] + d["ignored_malformed"],
            "frames_filtered": d["filtered"],
            "error_frames": d["error_frames"],
            "bus_tx_failed": d["tx_failed"],
            "bus_commands_sent": sup.commands_sent - self._sent0,
            "bus_zero_commands": sup.zero_commands - self._zero0,
            "bus_halt_reason": sup.reason,
        }

    def close(self) -> None:
        """Disarm, stop the bench, close emulators, drive and both buses (idempotent, never raises)."""
        if self._closed:
            return
        self._closed = True
        sup = getattr(self, "supervisor", None)
        if sup is not None and sup.started:
            try:
                self.drive.disarm(self.clock())
            except Exception:  # closing: a failed disarm changes nothing we could report
                pass
        for close in self._closers:
            try:
                close()
            except Exception:
                pass

    def __enter__(self) -> "CanLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def profile(hz: float = 1000.0, seconds: float = 2.0, mode: str = "capture", spin_us: float = 200.0,
            rt: RtSettings | None = None, extra_stats: dict | None = None, params: dict | None = None,
            can: CanOptions | None = None) -> tuple[dict, StagePerf]:
    """Run the loop at ``hz`` [Hz] for ``seconds`` [s] of wall time; return (report, perf).

    The report has ``hz``, ``ticks``, ``deadline_misses`` (cycles that overran
    their period), ``skipped_periods``, lateness and period-jitter percentiles
    [us], per-stage compute times [ns], ``alloc_blocks_per_tick`` (growth of
    ``sys.getallocatedblocks()`` per cycle, sampled inside the loop after
    cycle 300 and after the last cycle), ``gc_collections``
    during the run, the controller's counters and the real-time report.
    ``extra_stats`` (e.g. the CAN bridge's ``bus_load``) is merged in last.
    With ``can`` the wheel command also goes over CAN (:class:`CanLink`) and the
    report gains :meth:`CanLink.report`'s keys (``bus_load``, ``frames_sent`` ...).
    """
    if not (math.isfinite(hz) and 0.0 < hz <= 100_000.0):
        raise ValueError(f"hz={hz!r}: must be in (0, 100000]")
    if not (math.isfinite(seconds) and 0.0 < seconds <= 3600.0):
        raise ValueError(f"seconds={seconds!r}: must be in (0, 3600]")
    if not (math.isfinite(spin_us) and spin_us >= 0.0):
        raise ValueError(f"spin_us={spin_us!r}: must be >= 0")
    period_ns = int(round(1e9 / hz))
    n_expected = int(seconds * hz) + 2
    perf = StagePerf(size=max(1024, n_expected))
    h = SilHarness(mode, period_ns, params=params)
    link = None
    rt_report = None
    try:
        stages = {}
        if can is not None:
            link = CanLink(can, (params or default_params())["capture"], period_ns, clock=h.clock)
            stages = _can_stages(h, link)
        runner = RateRunner(period_ns, h, spin_ns=int(spin_us * 1e3), perf=perf, **stages)
        warm = RateRunner(period_ns, h, spin_ns=int(spin_us * 1e3), perf=StagePerf(1024), freeze_gc=False, **stages)
        if link is not None:
            link.start()
        rt_report = rt.apply() if rt is not None else None
        gc.collect()
        # Warm-up after the collection: refills the free lists and specialises the bytecode.
        warm.run(max_ticks=min(500, n_expected))
        stats0 = [s["collections"] for s in gc.get_stats()]
        # Mark after cycle 300: counters starting at 0 cross the small-int cache (<= 256)
        # there and each then holds one int object, a bounded step, not per-tick growth.
        # (Fewer than 300 cycles: alloc_blocks_per_tick is NaN -> null in JSON.)
        h.start_alloc_count(300)
        if link is not None:
            link.mark()
        ticks = runner.run(duration_ns=int(seconds * 1e9))
        stats1 = [s["collections"] for s in gc.get_stats()]
        bus_report = link.report() if link is not None else None
    finally:
        if rt is not None and rt_report is not None:
            rt.restore()
        try:
            h.close()
        finally:
            if link is not None:
                link.close()
    c = h.controller
    s = perf.summary()

    def us(ring, key):
        return s[ring][key] / 1e3

    jit = [abs(v - period_ns) for v in perf.interval.samples()]
    jit.sort()
    report = {
        "hz": hz,
        "seconds": seconds,
        "mode": mode,
        "ticks": ticks,
        "deadline_misses": runner.overruns,
        "skipped_periods": runner.skipped,
        "miss_ratio": runner.overruns / ticks if ticks else 0.0,
        "lateness_p50_us": us("lateness", "p50"),
        "lateness_p99_us": us("lateness", "p99"),
        "lateness_p99_9_us": us("lateness", "p99_9"),
        "lateness_max_us": us("lateness", "max"),
        "jitter_p50_us": percentile(jit, 50.0) / 1e3,
        "jitter_p99_us": percentile(jit, 99.0) / 1e3,
        "jitter_p99_9_us": percentile(jit, 99.9) / 1e3,
        "jitter_max_us": (jit[-1] / 1e3) if jit else math.nan,
        "step_p50_ns": s["compute"]["p50"],
        "step_p99_ns": s["compute"]["p99"],
        "read_p50_ns": s["read"]["p50"],
        "write_p50_ns": s["write"]["p50"],
        "cycle_p99_ns": s["cycle"]["p99"],
        "cycle_max_ns": s["cycle"]["max"],
        "alloc_blocks_per_tick": h.alloc_blocks_per_tick,
        "alloc_blocks_growth": h.blocks_last - h.blocks_mark,
        "gc_collections": sum(b - a for a, b in zip(stats0, stats1)),
        "captures": h.captures,
        "controller": c.counters(),
        "rt": rt_report.as_dict() if rt_report is not None else None,
    }
    if bus_report is not None:
        report.update(bus_report)
    if extra_stats:
        report.update(extra_stats)
    return report, perf


def _can_stages(h: SilHarness, link: CanLink) -> dict:
    """RateRunner stage overrides: CAN feedback after the SIL reads, the command after the SIL write."""
    h_read, h_write, can_read, send = h.read_inputs, h.write_outputs, link.read_inputs, link.send
    w = h.controller.wheel_cmd  # preallocated; updated in place by every compute

    def read_inputs() -> None:
        h_read()
        can_read()

    def write_outputs() -> None:
        h_write()
        send(w[0], w[1])

    return {"read_inputs": read_inputs, "write_outputs": write_outputs}


def plot(perf: StagePerf, period_ns: int, path: str, title: str = "") -> None:
    """Histograms of wake-up lateness [us] and compute time [us] into ``path`` (PNG, Agg)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    series = (
        ("wake-up lateness [us]", [v / 1e3 for v in perf.lateness.samples()]),
        ("period jitter |interval - period| [us]", [abs(v - period_ns) / 1e3 for v in perf.interval.samples()]),
        ("compute (update) time [us]", [v / 1e3 for v in perf.compute.samples()]),
    )
    for ax, (label, data) in zip(axes, series):
        if data:
            ax.hist(data, bins=100, log=True)
        ax.set_xlabel(label)
        ax.set_ylabel("cycles (log)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
