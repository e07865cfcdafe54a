"""CAN transport: a :class:`bridge.can.drive.WheelDrive` profile on a bus, optionally with emulated drives.

Per tick: :meth:`CanTransport.receive` polls the drives through the
:class:`bridge.can.supervisor.DriveSupervisor` (frames in, faults checked),
turns new wheel angles into a pose (:class:`bridge.can.odometry.WheelOdometry`)
for the pose box and moves the simulated evader into the evader box;
:meth:`send` hands the wheel command to the supervisor (zero while arming or
halted: one Set_Input_Vel / RPDO per wheel per tick feeds the drive watchdogs).

With ``sil`` the drive side is emulated on the same bus (:mod:`sim.drives`)
and moves an in-process plant. On the wall clock the emulators' bench runs in
its own thread; in lockstep :meth:`sync` steps it once per tick and waits
(``sync_timeout_s``) until each side has seen the other's frames, so the result
does not depend on how fast the machine is.
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any, Protocol

from ddr_pursuit.bridge.can.bus import open_bus, parse_bus_spec
from ddr_pursuit.bridge.can.drive import drive_class
from ddr_pursuit.bridge.can.odometry import WheelOdometry
from ddr_pursuit.bridge.can.supervisor import DriveSupervisor
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import Transport
from ddr_pursuit.controller.wheel_id import WheelResponseId
from ddr_pursuit.registry import Registry

from .options import CanOptions, WheelMap
from .targets import close_target, make_target, open_target, target_report

__all__ = ["CanTransport", "lockstep_wait"]

#: ``--sil`` drive sides, named by string: the simulator (emulated drives + plant) is loaded only when asked
SIL_RIGS = Registry("ddr_pursuit.sil_rigs", {
    "can": "ddr_pursuit.sim.can_sil:open_run_drives",
    "can-bench": "ddr_pursuit.sim.can_sil:open_bench_drives",
}, what="SIL drive side")

class SilBench(Protocol):
    """The simulated drive side ``--sil`` puts on the bus (``ddr_pursuit.sim.drives.bench.DriveBench``,
    reached through :data:`SIL_RIGS` only: the runtime does not import the simulator)."""

    emulators: Any          # the emulated drives: ``bus`` (with its ``stats``) and ``poll(now_ns)``
    plant: Any              # the plant they move
    lock: threading.Lock    # held while the plant steps

    def start(self, period_s: float = ...) -> None:
        """Step on its own thread every ``period_s`` [s] (the wall clock)."""
        ...

    def step(self, now_ns: int) -> None:
        """Step once to ``now_ns`` [ns] (lockstep)."""
        ...

    def pose(self) -> tuple[float, float, float]:
        """The plant's true pose (x [m], y [m], theta [rad])."""
        ...

    def stop(self) -> None:
        """Stop its thread."""
        ...


#: wheels driven directly (gear 1, no motor mirrored): the default, one frozen instance shared
_DIRECT = WheelMap()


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


class CanTransport(Transport):
    """The drives of ``opts.drive`` on ``opts.bus`` for ``robot`` (``vp_max`` [m/s], ``b`` [m], ``r`` [m])
    starting at ``pose`` (x [m], y [m], theta [rad]); ``evader`` the simulated target (``publish``,
    ``decide``, ``xy``: a source of :mod:`ddr_pursuit.runtime.targets`); ``wheels`` maps wheel rates and
    angles to the motors' (gear ratio, mirrored motors): the drives are commanded and read at the motor.

    Raises :class:`bridge.can.bus.BusSpecError` / ``ParameterError`` for a bad bus,
    profile or option (everything opened so far is closed again).
    """

    def __init__(self, opts: CanOptions, robot, pose, evader, *, sil: bool, lockstep: bool, seed: int = 0,
                 bench_period_s: float = 0.005, wheels: WheelMap = _DIRECT, period_s: float = 0.01) -> None:
        if lockstep and not sil:
            raise ParameterError("lockstep needs sil: real drives run on the wall clock")
        if not 0.0 <= opts.drop_rate < 1.0 or (opts.drop_rate and not sil):
            raise ParameterError(f"drop_rate={opts.drop_rate!r}: must be in [0, 1), and needs sil")
        self.opts, self.sil, self.lockstep = opts, sil, lockstep
        self.spec = parse_bus_spec(opts.bus, opts.bitrate)
        self.evader, self.wheels = evader, wheels
        self.bench_period_s = float(bench_period_s)
        prm = robot
        cls = drive_class(opts.drive)
        self.nodes = cls.check_nodes(opts.nodes or cls.default_nodes)
        self._closers: list = []
        self._stopped = self._closed = False
        self.bench: SilBench | None = None   # set by the SIL rig with --sil
        self.bus = open_bus(self.spec, cls.filters(self.nodes))
        self._closers.append(self.bus.shutdown)
        try:
            # SIL on the wall clock shares 2 loaded cores with the emulators: wider timeouts, so that a
            # scheduling hiccup of the bench thread is not reported as a dead drive
            relaxed = sil and not lockstep
            tmo = dict(heartbeat_timeout_s=1.0, feedback_timeout_s=0.5) if relaxed else {}
            timeout_opt = getattr(cls, "drive_side_timeout_option", None)
            if relaxed and timeout_opt:
                tmo[timeout_opt] = 0.5
            if getattr(cls, "checks_drive_side_stop", False):
                tmo["allow_no_watchdog"] = opts.allow_no_drive_stop
            # every profile takes (bus, nodes, *, wheel_rate_max, arm_timeout_s, ...); WheelDrive's own __init__ none
            self.drive = cls(self.bus, self.nodes,  # type: ignore[call-arg]
                             wheel_rate_max=prm.vp_max / prm.r * wheels.gear, arm_timeout_s=opts.arm_timeout_s, **tmo)
            self._closers.insert(0, self.drive.close)
            if sil:
                self._open_emulators(cls.name, robot, pose, seed, relaxed)
            self.odometry = WheelOdometry(prm.b, prm.r, pose)
            self.supervisor = DriveSupervisor(self.drive, self.bus.stats)
        except BaseException:
            self.close()
            raise
        self._fb_count = 0
        self._last_ns = 0
        self._sent = (0.0, 0.0)
        # the wheel response identified on line from what was sent vs what the encoders report (``period_s``
        # [s]: the loop's period); reported, not handed to the law (docs/bringup.md says why)
        self.wheel_id = WheelResponseId(prm.vp_max / prm.r, dt_s=period_s)

    #: the SIL drive side this transport opens (a :data:`SIL_RIGS` name); the bring-up's bench has its own
    sil_rig = "can"

    def _open_emulators(self, name: str, robot, pose, seed: int, relaxed: bool) -> None:
        """``--sil``: the simulator's emulated drives and plant on the same bus (``self.bench``)."""
        SIL_RIGS.load(self.sil_rig)(self, name, robot, pose, seed, relaxed)

    # -- Transport ------------------------------------------------------------------------
    def open(self, controller) -> None:
        """Configure the drives (may block on SDO: the emulators answer in their own thread), start the bench."""
        super().open(controller)
        self._pose_put = controller.pose_box.put
        self._ev_box = controller.evader_box
        open_target(self.evader, controller)
        self.drive.prepare()
        if self.bench is not None and not self.lockstep:
            self.bench.start(period_s=self.bench_period_s)

    def ready(self, now_ns: int) -> bool:
        return self.drive.armed and not self.supervisor.halted

    def receive(self, now_ns: int) -> None:
        sup = self.supervisor
        if not sup.started:
            sup.start(now_ns)
        sup.poll(now_ns)
        fb = self.drive.feedback
        if fb.count != self._fb_count:
            self._fb_count = fb.count
            if self.odometry.update(*self.wheels.to_wheel(fb.pos[0], fb.pos[1]), now_ns):
                x, y, th = self.odometry.pose
                self._pose_put(x, y, th, now_ns)
            vl, vr = self.wheels.to_wheel(fb.vel[0], fb.vel[1])
            sl, sr = self._sent  # in force since the last send
            self.wheel_id.update(now_ns * 1e-9, sl, sr, vl, vr)
        if self.ready(now_ns):
            self.evader.publish(self._ev_box, now_ns)

    def send(self, now_ns: int, left: float, right: float) -> None:
        self._last_ns = now_ns
        ml, mr = self.wheels.to_motor(left, right)
        self._sent = (left, right) if self.supervisor.command(now_ns, ml, mr) else (0.0, 0.0)
        if self.ready(now_ns):
            xp, yp, thp = self._pose()
            t = self.evader.last_ns * 1e-9 if self.evader.last_ns is not None else 0.0
            self.evader.decide(t, xp, yp, thp)

    def sync(self, now_ns: int) -> None:
        bench = self.bench
        if bench is None:
            return
        bus, dstats, last = self.bus, bench.emulators.bus.stats, self._last_ns
        tmo = self.opts.sync_timeout_s
        lockstep_wait(lambda: _seen(dstats) >= bus.stats.tx, lambda: bench.emulators.poll(last), tmo)
        bench.step(last)
        lockstep_wait(lambda: _seen(bus.stats) >= dstats.tx, lambda: self.drive.poll(last), tmo)

    def sent(self) -> tuple[float, float]:
        return self._sent

    def fault(self, now_ns: int) -> str | None:
        sup = self.supervisor
        return sup.reason if sup.halted else None

    def _pose(self) -> tuple[float, float, float]:
        return self.bench.pose() if self.bench is not None else self.odometry.pose

    def truth(self) -> tuple:
        xp, yp, thp = self._pose()  # no ground truth on real drives: the odometry
        return (xp, yp, thp) + self.evader.xy

    def stop(self, now_ns: int) -> None:
        """Zero and idle to both drives (once); a failed disarm is reported by the counters."""
        if self._stopped:
            return
        self._stopped = True
        if getattr(self, "supervisor", None) is not None and self.supervisor.started:
            try:
                self.drive.disarm(now_ns)
            except Exception:  # the bus may be gone; the drive watchdogs stop the wheels then
                pass

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.bench is not None:
            try:
                self.bench.stop()
            except Exception:
                pass
        try:
            close_target(self.evader)
        except Exception:
            pass
        for close in self._closers:
            try:
                close()
            except Exception:  # closing: nothing left to report it to
                pass

    def report(self, run_s: float = 0.0) -> dict:
        sup = self.supervisor
        ox, oy, _ = self.odometry.pose
        tx, ty, _ = self._pose()
        emu = self.bench.emulators.bus.stats.dropped if self.bench is not None else 0
        return {
            **target_report(self.evader),
            "transport": "can",
            "bus_spec": str(self.spec),
            "drive": self.opts.drive,
            "nodes": list(self.nodes),
            "halt_reason": sup.reason,
            # no game time (nothing armed): the load is over no interval, reported as 0
            "bus": self.bus.stats.as_dict(run_s if run_s > 0 else None),
            "drive_side_dropped": emu,
            "drive_side_stop": getattr(self.drive, "drive_side_stop", None),
            "odometry_error": round(math.hypot(ox - tx, oy - ty), 6),
            "wheel_response": wheel_response_summary(self.wheel_id.estimate()),
        }

    @property
    def wheel_surface(self):
        """The identifier as an input surface of the record (``/ddr/inputs``): samples taken, the samples it
        refused (non-finite, stamp not after the last), and its estimate in integer units (us, mrad/s^2)."""
        from .record_inputs import Surface
        ident = self.wheel_id

        def read():
            est = ident.estimate()
            rej = est["rejected"]
            return est["samples"], {"nan": rej["nan"], "time": rej["time"]}, _integer_estimate(est)
        return Surface("wheel response", "wheels", read)


def wheel_response_summary(est: dict) -> dict:
    """The identifier's estimate for the run summary: finite numbers or None (the JSON has no NaN / inf)."""
    out = {}
    for k, v in est.items():
        if isinstance(v, float):
            out[k] = round(v, 6) if math.isfinite(v) else None
        else:
            out[k] = v
    return out


def _integer_estimate(est: dict) -> dict:
    """Dead time and lag [us], accel bound [mrad/s^2] (-1: not identified), their states 0..3, episodes."""
    from ddr_pursuit.controller.wheel_id import STATE_NAMES

    def i(v, scale):
        return int(round(v * scale)) if math.isfinite(v) else -1
    return {"dead_time_us": i(est["dead_time"], 1e6), "motor_lag_us": i(est["motor_lag"], 1e6),
            "max_wheel_accel_mrad_s2": i(est["max_wheel_accel"], 1e3), "episodes": est["episodes"],
            **{f"{k}_state": STATE_NAMES.index(est[f"{k}_state"]) for k in ("dead_time", "motor_lag",
                                                                             "max_wheel_accel")}}


# -- the composition hooks (ddr_pursuit.runtime.TRANSPORTS) ---------------------------------------
def make(opts, scenario, games, seconds: float, rate_hz: float) -> CanTransport:
    """The CAN transport of run options ``opts`` (:class:`ddr_pursuit.runtime.options.RunOptions`)."""
    return CanTransport(opts.can, scenario.params, scenario.pursuer_pose, make_target(opts, scenario, games),
                        sil=opts.sil, lockstep=opts.lockstep, seed=opts.seed, wheels=opts.wheels, period_s=1.0 / rate_hz)



def default_rate(opts) -> float:
    return 100.0


def ready_seconds(opts) -> float:
    """Arming may take ``arm_timeout_s`` [s]; the drive's own timeout halts first."""
    return opts.can.arm_timeout_s
