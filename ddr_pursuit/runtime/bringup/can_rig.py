"""The bench: a robot file's CAN drives opened as ``run`` opens them, one tick at a time.

:class:`CanRig` builds the run's own :class:`ddr_pursuit.runtime.can.CanTransport` (same bus spec,
profile, node ids, command bound, drive-side stop options) and steps its drive and
supervisor directly: the bring-up commands single wheels, which the game never does.
With ``sil`` the drives are the project's emulators on a private python-can virtual
channel, turning a plant with the robot file's wheel dynamics, on simulated time
(lockstep: the result does not depend on how loaded the machine is); ``fault`` makes
the emulated robot differ from its file (:data:`FAULTS`). Without ``sil`` the ticks are
paced on the wall clock from absolute deadlines.
"""
from __future__ import annotations

import math
import time
import uuid

from ddr_pursuit.bridge.can.odometry import ArrivalJitter
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime.can import CanTransport, lockstep_wait
from ddr_pursuit.runtime.options import CanOptions, WheelMap

__all__ = ["CanRig", "FAULTS", "physical_wheels"]

#: ``--sil-fault`` choices: how the emulated robot differs from its file
FAULTS = ("none", "wrong-sign-left", "wrong-sign-right", "watchdog-off", "gear-x2")


def physical_wheels(wheels: WheelMap, fault: str) -> WheelMap:
    """The emulated robot's real wheel <-> motor map: the file's ``wheels``, changed as ``fault`` says."""
    if fault not in FAULTS:
        raise ParameterError(f"sil fault={fault!r}: one of {', '.join(FAULTS)}")
    g, left, right = wheels.gear, wheels.left, wheels.right
    if fault == "wrong-sign-left":
        left = -left
    elif fault == "wrong-sign-right":
        right = -right
    elif fault == "gear-x2":
        g = 2.0 * g
    return WheelMap(g, left, right)


class _NoTarget:
    """The bring-up chases nothing: the transport's target hooks do nothing."""

    last_ns = None
    xy = (math.nan, math.nan)

    def publish(self, box, now_ns: int) -> None:
        return None

    def decide(self, *args) -> None:
        return None


class _BenchTransport(CanTransport):
    """The run's CAN transport whose SIL drive side has the robot's wheel dynamics and an injected fault."""

    def __init__(self, opts, params, *, sil: bool, fault: str, wheels: WheelMap, lag_s: float, accel: float,
                 seed: int) -> None:
        self._fault, self._lag_s, self._accel = fault, float(lag_s), float(accel)
        super().__init__(opts, params, (0.0, 0.0, 0.0), _NoTarget(), sil=sil, lockstep=sil, seed=seed,
                         wheels=wheels)

    sil_rig = "can-bench"  # the simulator's drives with this bench's wheel dynamics and fault


class CanRig:
    """The drives of robot file ``rf`` (:class:`ddr_pursuit.runtime.robotfile.RobotFile`), ticked every ``dt_s`` [s].

    ``sil``: emulated drives (``fault`` one of :data:`FAULTS`) on simulated time; else the file's
    bus on the wall clock (``clock`` [ns], ``sleep`` [s] injectable). ``plant``: with ``sil``, the emulated
    wheels' true (lag [s], accel bound [rad/s^2]) where they differ from the file's (tests).
    ``on_tick(rig)`` is called after every tick (tests raise signals there). Raises ParameterError / BusSpecError for a bad bus or profile.
    """

    def __init__(self, rf, *, sil: bool, fault: str = "none", dt_s: float = 0.01, seed: int = 0,
                 clock=time.monotonic_ns, sleep=time.sleep, on_tick=None, plant=None) -> None:
        if fault != "none" and not sil:
            raise ParameterError(f"sil fault={fault!r}: needs --sil (a real robot has its own faults)")
        physical_wheels(rf.wheel_map, fault)  # checks the name
        v = rf.values
        bus = f"virtual:bringup-{uuid.uuid4().hex[:8]}" if sil else v["can.bus"]
        opts = CanOptions(bus=bus, drive=v["can.drive"], nodes=rf.nodes, bitrate=v["can.bitrate"],
                          arm_timeout_s=v["can.arm_timeout"])
        self.sil, self.fault, self.rf = sil, fault, rf
        self.wheels = rf.wheel_map
        self.dt_ns = int(round(dt_s * 1e9))
        self._clock, self._sleep, self.on_tick = clock, sleep, on_tick
        self.transport = _BenchTransport(opts, rf.params(), sil=sil, fault=fault, wheels=self.wheels,
                                         lag_s=v["robot.motor_lag"] if plant is None else plant[0],
                                         accel=v["robot.max_wheel_accel"] if plant is None else plant[1], seed=seed)
        self.drive, self.supervisor = self.transport.drive, self.transport.supervisor
        self.bus_spec = str(self.transport.spec)
        self.t0_ns = self.now = 0 if sil else clock()
        self._due = self.now
        self.stopped = False
        self.arrivals = ArrivalJitter("can feedback")  # CAN frames carry no stamp: the feedback's intervals
        self._fb_count = -1

    @property
    def t(self) -> float:
        """Bench time since the rig opened [s]."""
        return (self.now - self.t0_ns) * 1e-9

    @property
    def wheel_rate_max(self) -> float:
        """The robot file's top wheel speed [rad/s] (Vp / r)."""
        return self.rf.vp / self.rf["robot.wheel_radius"]

    def prepare(self) -> None:
        """The profile's configure-time setup (CiA 402: SDO); DriveSetupError if a drive refuses."""
        self.drive.prepare()

    def _advance(self) -> None:
        if self.sil:
            self.now += self.dt_ns
            return
        self._due += self.dt_ns
        delay = (self._due - self._clock()) * 1e-9
        if delay > 0:
            self._sleep(delay)
        self.now = self._clock()
        if self.now - self._due > self.dt_ns:
            self._due = self.now  # overrun: restart the grid rather than burst

    def tick(self, left: float = 0.0, right: float = 0.0, send: bool = True) -> None:
        """One period: frames in, then (``send``) the wheel rates ``left, right`` [rad/s] out through the
        file's wheel map (zero unless armed: the supervisor's gate), then the emulators step (sil)."""
        self._advance()
        now, sup = self.now, self.supervisor
        if sup.started:
            sup.poll(now)
        else:
            self.drive.poll(now)
        fb = self.drive.feedback
        if fb.count != self._fb_count:
            self._fb_count = fb.count
            self.arrivals.note(now)
        if send:
            sup.command(now, *self.wheels.to_motor(left, right))
        if self.sil:
            self._sync(now)
        if self.on_tick is not None:
            self.on_tick(self)

    def _sync(self, now: int) -> None:
        bench, bus = self.transport.bench, self.transport.bus
        if bench is None:  # sil opens the bench with the transport: without it there is nothing to wait for
            raise RuntimeError("CanRig: sil without the simulated bench")
        dstats, cstats = bench.emulators.bus.stats, bus.stats
        lockstep_wait(lambda: dstats.rx + dstats.filtered >= cstats.tx, lambda: bench.emulators.poll(now), 5.0)
        bench.step(now)
        lockstep_wait(lambda: cstats.rx + cstats.filtered >= dstats.tx, lambda: self.drive.poll(now), 5.0)

    def wheel_speeds(self) -> tuple[float, float]:
        """The encoders' wheel speeds [rad/s] through the file's wheel map (NaN before the first reading)."""
        return self.wheels.to_wheel(*self.drive.feedback.vel)

    def wheel_angles(self) -> tuple[float, float]:
        """The encoders' wheel angles [rad] through the file's wheel map."""
        return self.wheels.to_wheel(*self.drive.feedback.pos)

    def true_wheel_angles(self) -> tuple[float, float] | None:
        """sil: the emulated wheels' real angles [rad] (what an operator would see); else None."""
        bench = self.transport.bench
        if bench is None:
            return None
        with bench.lock:
            return bench.plant.plant.wheel_angles

    def stop(self) -> None:
        """The stop on the wire: zero then disarm (idle / shutdown); idempotent, never raises."""
        if self.stopped:
            return
        self.stopped = True
        try:
            if self.supervisor.started:
                self.transport.stop(self.now)
            else:
                self.drive.send_wheel_rates(0.0, 0.0)
        except Exception:  # the bus may be gone: the drives' own stop is all that is left
            pass

    def close(self) -> None:
        """Stop, then release the bus, the drives and the emulators (idempotent)."""
        self.stop()
        self.transport.close()
