"""Loop-timing profiler: the one session loop at a fixed rate against the in-process plant (or CAN).

:func:`profile` runs :class:`controller.session.Session` on the wall clock with a
:class:`ddr_pursuit.runtime.plant.PlantTransport` (the plant stepped by the clock's time
in ``receive``, the wheel command set in ``send``), or, with ``can=``, a
:class:`ddr_pursuit.runtime.can.CanTransport` to emulated drives (``sim.drives``)
through the real drive profile and :class:`bridge.can.supervisor.DriveSupervisor`:
the supervisor's ``poll`` (feedback in) is the read stage and its ``command``
(frames out) the write stage, so the per-stage counters include the bus cost,
and the report gains the bus load of the timed run.

The evader (:class:`CirclingEvader`) circles at 80 % of ``ve_max``; in capture
mode it is put back at a new bearing 3 m away whenever it is captured, so a
long run keeps exercising the whole partition.
"""
from __future__ import annotations

import gc
import math
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import BandParams, CaptureParams, TrackParams
from ddr_pursuit.controller.perf import StagePerf, percentile
from ddr_pursuit.controller.rt import RtSettings
from ddr_pursuit.controller.session import Session, Transport
from ddr_pursuit.runtime.progress import bar, timed
from ddr_pursuit.sim.evader import Evader

__all__ = ["CirclingEvader", "StepClock", "default_params", "profile", "measure_step", "measure_update", "plot",
           "register_extra_stats", "collect_extra_stats", "CanOptions"]

from ddr_pursuit.runtime.options import CanOptions  # noqa: E402 - re-exported: ``profile(can=CanOptions(...))``

#: Providers of extra report fields (e.g. the CAN bridge's ``bus_load``): ``fn() -> dict``.
_EXTRA_STATS: list[Callable[[], dict]] = []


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
#: the pursuer's start (x [m], y [m], theta [rad])
START_POSE = (0.0, 0.0, 0.3)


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


class CirclingEvader:
    """An evader input source that circles at ``0.8 ve_max`` [m/s] (heading rate 0.4 rad/s).

    Within ``l_capture`` [m] of the pursuer it is put back ``respawn_r`` [m] away at a new
    bearing (``captures`` counts it). ``publish`` / ``decide`` allocate nothing that survives.
    """

    def __init__(self, ve_max: float, start_xy, l_capture: float = -math.inf, respawn_r: float = 3.0) -> None:
        self.body = Evader(ve_max, start_xy)
        self.speed = 0.8 * ve_max
        self.turn = 0.4
        self.heading = 1.0
        self.l_capture = l_capture
        self.respawn_r = respawn_r
        self.bearing = 0.0
        self.captures = 0
        self.last_ns = 0

    @property
    def xy(self) -> tuple[float, float]:
        return self.body.x, self.body.y

    def publish(self, box, now_ns: int) -> None:
        """Move to ``now_ns`` [ns] (at most 0.1 s at once) and put the position into ``box``."""
        prev = self.last_ns
        self.last_ns = now_ns
        if prev:
            dt = (now_ns - prev) * 1e-9
            dt = 0.1 if dt > 0.1 else (0.0 if dt < 0.0 else dt)
            h = self.heading + self.turn * dt
            self.heading = h
            self.body.set_velocity(self.speed * math.cos(h), self.speed * math.sin(h))
            self.body.step(dt)
        box.put(self.body.x, self.body.y, 0.0, now_ns)

    def decide(self, t: float, xp: float, yp: float, thp: float, v: float = 0.0, omega: float = 0.0) -> None:
        """Respawn when captured (the pursuer at xp, yp [m])."""
        if self.l_capture < 0.0:
            return  # track, band: nothing to respawn
        ev = self.body
        if math.hypot(ev.x - xp, ev.y - yp) <= self.l_capture:
            self.captures += 1
            a = self.bearing + _GOLDEN
            self.bearing = a
            ev.x = xp + self.respawn_r * math.cos(a)
            ev.y = yp + self.respawn_r * math.sin(a)


class _AllocProbe:
    """The session's ``observe``: counts cycles, samples ``sys.getallocatedblocks()`` after cycle ``mark``
    and after the last one (inside the loop, so the growth is the loop's own)."""

    def __init__(self, mark: int) -> None:
        self.start(mark)
        self._blocks = sys.getallocatedblocks

    def start(self, mark: int) -> None:
        self.cycles, self.mark, self.blocks_mark, self.blocks_last = 0, mark, 0, 0

    def __call__(self, t: float, now_ns: int) -> bool:
        n = self.cycles + 1
        self.cycles = n
        b = self._blocks()
        if n == self.mark:
            self.blocks_mark = b
        self.blocks_last = b
        return True

    @property
    def per_tick(self) -> float:
        """Growth per cycle after cycle ``mark`` [blocks/cycle] (NaN with too few cycles)."""
        n = self.cycles - self.mark
        return (self.blocks_last - self.blocks_mark) / n if n > 0 else math.nan


def _world(mode: str, params: dict | None, period_ns: int, can: CanOptions | None, timeout_s: float,
           table_progress=None):
    """Controller (all three modes configured) + transport + evader for one profile run
    (``table_progress(done, total)`` follows the policy table's build)."""
    from ddr_pursuit.sim.plant_run import PlantTransport
    params = default_params() if params is None else params
    robot = params["capture"]
    start = params["track"].L if mode == "track" else (params["band"].L_max if mode == "band" else 3.0)
    evader = CirclingEvader(robot.ve_max, (start, 0.0), robot.l if mode == "capture" else -math.inf)
    tk: dict[str, Any] = {} if table_progress is None else {"table_kwargs": {"progress": table_progress}}
    controller = PursuitController(mode=mode, input_timeout_s=timeout_s, **params, **tk).configure()
    transport: Transport
    if can is None:
        transport = PlantTransport(robot, START_POSE, evader, period_ns=period_ns)
    else:
        from ddr_pursuit.runtime.can import CanTransport
        transport = CanTransport(can, robot, START_POSE, evader, sil=True, lockstep=False,
                                 bench_period_s=min(max(period_ns * 1e-9 / 2, 0.001), 0.005))
    transport.open(controller)
    return controller, transport, evader


def _check(hz: float, seconds: float, spin_us: float) -> None:
    if not (math.isfinite(hz) and 1.0 <= hz <= 100_000.0):
        raise ValueError(f"hz={hz!r}: must be in [1, 100000]")
    if not (math.isfinite(seconds) and 0.0 < seconds <= 3600.0):
        raise ValueError(f"seconds={seconds!r}: must be in (0, 3600]")
    if not (math.isfinite(spin_us) and spin_us >= 0.0):
        raise ValueError(f"spin_us={spin_us!r}: must be >= 0")


def profile(hz: float = 1000.0, seconds: float = 2.0, mode: str = "capture", spin_us: float = 200.0,
            rt: RtSettings | None = None, extra_stats: dict | None = None, params: dict | None = None,
            can: CanOptions | None = None, progress: bool = False) -> tuple[dict, StagePerf]:
    """Run the session loop at ``hz`` [Hz] for ``seconds`` [s] of wall time; return (report, perf).

    The report has ``hz``, ``ticks``, ``deadline_misses`` (cycles that overran their period),
    ``skipped_periods``, lateness and period-jitter percentiles [us], per-stage compute times
    [ns], ``alloc_blocks_per_tick`` (growth of ``sys.getallocatedblocks()`` per cycle, sampled
    inside the loop after cycle 300 and after the last one), ``gc_collections`` during the run,
    the controller's counters and the real-time report; with ``can`` also the bus figures of the
    timed run (:func:`_bus_report`). ``extra_stats`` is merged in last. ``progress``: bars on a
    terminal's stderr (:mod:`ddr_pursuit.runtime.progress`) for the table build and, by wall time from a thread of
    their own, for the run. Raises
    :class:`bridge.can.drive.DriveSetupError` when the drives do not arm, KeyboardInterrupt on Ctrl-C.
    """
    _check(hz, seconds, spin_us)
    period_ns = int(round(1e9 / hz))
    perf = StagePerf(size=max(1024, int(seconds * hz) + 2))
    with bar(1, "policy table", quiet=not progress) as tb:
        controller, transport, evader = _world(mode, params, period_ns, can, 0.25, tb if tb.enabled else None)
    probe = _AllocProbe(300)
    marks: dict = {}

    def on_measure() -> None:
        # after the warm-up (which refilled the free lists and specialised the bytecode); mark after
        # cycle 300: counters crossing the small-int cache (<= 256) each hold one int, a bounded step
        marks["gc0"] = [s["collections"] for s in gc.get_stats()]
        probe.start(300)
        if can is not None:
            transport.bus.stats.reset()
            marks["t0"], marks["sup0"] = time.monotonic_ns(), _sup_counts(transport)
    ready_s = (can.arm_timeout_s + 1.0) if can is not None else 0.0
    session = Session(controller, transport, period_ns=period_ns, max_ticks=2**62, ready_ticks=int(ready_s * hz) + 2,
                      observe=probe, duration_ns=int(seconds * 1e9), warmup_ticks=min(500, int(seconds * hz) + 2),
                      on_measure=on_measure, runner_kw=dict(spin_ns=int(spin_us * 1e3), perf=perf, freeze_gc=True))
    session.on_end = lambda: marks.update(gc1=[s["collections"] for s in gc.get_stats()],
                                          bus=_bus_report(transport, can, marks) if can is not None else None)
    rt_report = rt.apply() if rt is not None else None
    gc.collect()
    warm_s = (min(500, int(seconds * hz) + 2) + 2) / hz  # the warm-up ticks before the timed run
    try:
        with timed(seconds + warm_s, "profile", quiet=not progress):
            res = session.run()
    finally:
        if rt is not None:  # applied (rt_report is its report) iff given
            rt.restore()
    _raise_for(res, transport, can)
    report = _report(hz, seconds, mode, period_ns, perf, session, probe, marks, controller, evader, rt_report)
    if marks.get("bus") is not None:
        report.update(marks["bus"])
    if extra_stats:
        report.update(extra_stats)
    return report, perf


def _raise_for(res, transport, can) -> None:
    """A profile that did not run to its end raises what the caller expects."""
    if res.signal == signal.SIGINT:
        raise KeyboardInterrupt
    if res.signal is not None:
        raise SystemExit(res.status)
    if res.end.startswith("not ready"):
        from ddr_pursuit.bridge.can.drive import DriveSetupError
        raise DriveSetupError(f"{can.drive} drives on {transport.spec} did not arm: "
                              f"{transport.supervisor.reason or 'timed out'}")
    if res.status != 0:
        raise RuntimeError(f"profile ended early: {res.end}")


def _report(hz, seconds, mode, period_ns, perf, session, probe, marks, controller, evader, rt_report) -> dict:
    s = perf.summary()

    def us(ring, key):
        return s[ring][key] / 1e3

    runner, ticks = session.runner, session.result.ticks
    jit = sorted(abs(v - period_ns) for v in perf.interval.samples())
    return {
        "hz": hz, "seconds": seconds, "mode": mode, "ticks": ticks,
        "deadline_misses": runner.overruns, "skipped_periods": runner.skipped,
        "miss_ratio": runner.overruns / ticks if ticks else 0.0,
        "lateness_p50_us": us("lateness", "p50"), "lateness_p99_us": us("lateness", "p99"),
        "lateness_p99_9_us": us("lateness", "p99_9"), "lateness_max_us": us("lateness", "max"),
        "jitter_p50_us": percentile(jit, 50.0) / 1e3, "jitter_p99_us": percentile(jit, 99.0) / 1e3,
        "jitter_p99_9_us": percentile(jit, 99.9) / 1e3, "jitter_max_us": (jit[-1] / 1e3) if jit else math.nan,
        "step_p50_ns": s["compute"]["p50"], "step_p99_ns": s["compute"]["p99"],
        "read_p50_ns": s["read"]["p50"], "write_p50_ns": s["write"]["p50"],
        "cycle_p99_ns": s["cycle"]["p99"], "cycle_max_ns": s["cycle"]["max"],
        "alloc_blocks_per_tick": probe.per_tick, "alloc_blocks_growth": probe.blocks_last - probe.blocks_mark,
        "gc_collections": sum(b - a for a, b in zip(marks.get("gc0", []), marks.get("gc1", []))),
        "captures": evader.captures,
        "controller": controller.counters(),
        "rt": rt_report.as_dict() if rt_report is not None else None,
    }


def _sup_counts(transport) -> tuple[int, int]:
    sup = transport.supervisor
    return sup.commands_sent, sup.zero_commands


def _bus_report(transport, can: CanOptions, marks: dict) -> dict:
    """Bus figures of the timed run: load [-], bits/s [bit/s], bitrate [bit/s], frame counts [-]."""
    duration_s = max((time.monotonic_ns() - marks.get("t0", time.monotonic_ns())) * 1e-9, 1e-9)
    d = transport.bus.stats.as_dict(duration_s)
    sup = transport.supervisor
    sent0, zero0 = marks.get("sup0", (0, 0))
    return {
        "bus_spec": str(transport.spec), "bus_drive": can.drive, "bus_nodes": list(transport.nodes),
        "bus_load": d["bus_load"], "bus_bits_per_s": d["bits_per_s"], "bus_bitrate": d["bitrate"],
        "bus_bits": d["bits"], "bus_duration_s": duration_s,
        "frames_sent": d["tx"], "frames_received": d["rx"],
        "frames_ignored": d["ignored_unknown"] + d["ignored_malformed"], "frames_filtered": d["filtered"],
        "error_frames": d["error_frames"], "bus_tx_failed": d["tx_failed"],
        "bus_commands_sent": sup.commands_sent - sent0, "bus_zero_commands": sup.zero_commands - zero0,
        "bus_halt_reason": sup.reason,
    }


def _lockstep_world(mode: str, params: dict | None):
    """An active controller on the plant, stepped by hand on a :class:`StepClock` (benchmarks)."""
    clock = StepClock(step=500_000)
    controller, transport, evader = _world(mode, params, 1_000_000, None, 0.0)
    controller.activate()

    def cycle(now_ns=None) -> int:
        now = clock() if now_ns is None else now_ns
        transport.receive(now)
        controller.read_inputs()
        controller.update(now)
        w = controller.wheel_cmd
        transport.send(now, w[0], w[1])
        controller.after_update()
        return now
    return controller, transport, evader, clock, cycle


def measure_step(mode: str = "capture", n: int = 20000, params: dict | None = None) -> dict:
    """Median / p99 time [ns] of one policy step alone (no loop, no I/O), for the benchmark."""
    c, tr, ev, clock, cycle = _lockstep_world(mode, params)
    for _ in range(200):
        cycle()
    step = c.policies[c.mode].step
    est = c.estimator
    xp, yp, th = tr.plant.pose
    xe, ye = ev.xy
    timer = time.perf_counter_ns
    samples = [0] * n
    for i in range(n):
        t0 = timer()
        step(xp, yp, th, xe, ye, est.vx, est.vy, i)
        samples[i] = timer() - t0
        xe += 1e-4  # keep the evader moving
    samples.sort()
    c.deactivate()
    return {"mode": mode, "n": n, "p50_ns": samples[n // 2], "p99_ns": samples[int(n * 0.99)],
            "clock_overhead_ns": _clock_overhead(timer)}


def measure_update(mode: str = "capture", n: int = 20000, params: dict | None = None) -> dict:
    """Median / p99 time [ns] of ``PursuitController.update`` (gates + estimator + policy) in a tight loop."""
    c, tr, ev, clock, cycle = _lockstep_world(mode, params)
    update, read = c.update, c.read_inputs
    timer = time.perf_counter_ns
    samples = [0] * n
    for i in range(200 + n):
        now = clock()
        tr.receive(now)
        read()
        t = clock()  # two reads per cycle: 1 ms of simulated time per cycle
        t0 = timer()
        update(t)
        dt = timer() - t0
        w = c.wheel_cmd
        tr.send(t, w[0], w[1])
        if i >= 200:
            samples[i - 200] = dt
    samples.sort()
    c.deactivate()
    return {"mode": mode, "n": n, "p50_ns": samples[n // 2], "p99_ns": samples[int(n * 0.99)]}


def _clock_overhead(clock, n: int = 2000) -> int:
    s = []
    for _ in range(n):
        t0 = clock()
        s.append(clock() - t0)
    s.sort()
    return s[n // 2]


def plot(perf: StagePerf, period_ns: int, path: str, title: str = "") -> None:
    """Histograms of wake-up lateness [us] and compute time [us] into ``path`` (PNG, Agg, atomically)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddr_pursuit.runtime.files import save_png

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
    save_png(fig, path, dpi=100)
