"""Test-only rigs: the hand-stepped SIL harness of the loop tests and the in-memory CAN bus.

Not part of the product: ``ddr_pursuit.sim.profiler`` and ``ddr-pursuit run`` use the one session
loop (``controller.session``); these rigs let the loop and bus tests step every stage
by hand and count allocations inside the cycle.
"""
from __future__ import annotations

import collections
import math
import time

import can

from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.policies import CODE_CAPTURED
from ddr_pursuit.sim.evader import Evader
from ddr_pursuit.sim.plant import DDRPlant, PlantConfig
from ddr_pursuit.sim.profiler import StepClock, default_params  # noqa: F401 - re-exported for the tests

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))  # respawn bearing increment [rad]: never repeats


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

    def write_outputs(self) -> None:
        """Send the wheel command to the plant."""
        self._c_write()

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


class QueueBus(can.BusABC):
    """``feed(msg)`` queues a frame for ``recv``; ``sent`` keeps copies of what was sent."""

    def __init__(self, fail_send: bool = False):
        self.rx = collections.deque()
        self.sent = []
        self.fail_send = fail_send
        self.channel_info = "queue"
        super().__init__(channel="queue")

    def feed(self, msg: can.Message) -> None:
        self.rx.append(msg)

    def send(self, msg, timeout=None):
        if self.fail_send:
            raise can.CanOperationError("send failed (test)")
        self.sent.append(can.Message(arbitration_id=msg.arbitration_id, data=bytes(msg.data),
                                     is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame))

    def _recv_internal(self, timeout):
        # never blocks: an empty queue is "nothing yet" whatever the timeout (do not hand it to a Notifier)
        return (self.rx.popleft() if self.rx else None), False


def frame(arb: int, data: bytes = b"", **kw) -> can.Message:
    """A standard-id frame (keyword overrides go to can.Message)."""
    return can.Message(arbitration_id=arb, data=data, is_extended_id=kw.pop("is_extended_id", False), **kw)


def odrive_heartbeat(node: int, state: int | None = None, error: int = 0) -> can.Message:
    """An ODrive Heartbeat frame of ``node`` (axis ``error``, axis ``state``; default closed loop)."""
    from ddr_pursuit.bridge.can import odrive_protocol as p
    state = p.AXIS_CLOSED_LOOP if state is None else state
    return frame(p.arb_id(node, p.HEARTBEAT), p.HEARTBEAT_FMT.pack(error, state, 0, 0) + b"\0")


def odrive_encoder(node: int, pos: float = 0.0, vel: float = 0.0) -> can.Message:
    """An ODrive Get_Encoder_Estimates frame of ``node``: ``pos`` [rev], ``vel`` [rev/s]."""
    from ddr_pursuit.bridge.can import odrive_protocol as p
    return frame(p.arb_id(node, p.GET_ENCODER_ESTIMATES), p.FLOAT2_FMT.pack(pos, vel))


def odrive_version(node: int, fw=(0, 6, 11)) -> can.Message:
    """An ODrive 0.6 Get_Version reply of ``node`` (protocol 2, hardware 3.6.0, firmware ``fw``)."""
    from ddr_pursuit.bridge.can import odrive_protocol as p
    return frame(p.arb_id(node, p.GET_VERSION), bytes((2, 3, 6, 0) + tuple(fw) + (0,)))


def arm_odrive_by_hand(feed, step, alive, nodes=(0, 1)) -> None:
    """Take an ODrive profile through its checked arming with hand-fed frames.

    ``feed(msg)`` queues a frame, ``step()`` polls and commands one tick, ``alive()``
    feeds healthy closed-loop heartbeats: version replies, then the watchdog probe's
    trip (IDLE + WATCHDOG_TIMER_EXPIRED), then closed loop.
    """
    from ddr_pursuit.bridge.can import odrive_protocol as p
    for n in nodes:
        feed(odrive_version(n))
    step()
    for n in nodes:
        feed(odrive_heartbeat(n, state=p.AXIS_IDLE, error=p.WATCHDOG_TIMER_EXPIRED))
    step()
    alive()
    step()


class LockstepDrives:
    """A drive profile under a supervisor and its emulators turning a plant, on one private virtual channel.

    ``cls`` the profile (:class:`bridge.can.drive.WheelDrive`), ``ecls`` the emulator group; each
    :meth:`tick` is one control period ``dt_ns`` [ns] of simulated time: supervisor poll and
    command, then the drive side steps once it has seen every frame, then the host waits for the
    drive side's frames. ``poll_while_waiting``: poll both sides while waiting (ODrive; CiA 402's
    frames arrive in canopen's thread). ``ecls=None``: no drive side at all (nothing answers);
    ``publish = False``: the drive side takes frames in and runs its timers but sends nothing.
    """

    def __init__(self, cls, ecls, nodes=(0, 1), *, em_kw=None, dt_ns: int = 10_000_000,
                 poll_while_waiting: bool = True, **drive_kw):
        import uuid

        from ddr_pursuit.bridge.can.bus import open_bus
        from ddr_pursuit.bridge.can.supervisor import DriveSupervisor
        from ddr_pursuit.sim.drives.bench import DriveBench
        from ddr_pursuit.sim.plant import DDRPlant, PlantConfig
        ch = f"virtual:rig-{uuid.uuid4().hex[:8]}"
        self.bus = open_bus(ch, cls.filters(nodes))
        self.dbus = open_bus(ch, (ecls or cls).filters(nodes))
        self.em = ecls(self.dbus, nodes, **(em_kw or {})) if ecls is not None else None
        self.drive = cls(self.bus, nodes, wheel_rate_max=2.0, **drive_kw)
        self.sup = DriveSupervisor(self.drive, self.bus.stats)
        self.plant = DDRPlant(PlantConfig(b=0.25, r=0.1, wheel_rate_max=2.0))
        self.bench = DriveBench(self.em, self.plant) if self.em is not None else None
        self.dt_ns, self.poll = dt_ns, poll_while_waiting
        self.publish = True
        self.now = 0

    def tick(self, left: float = 0.0, right: float = 0.0, send: bool = True) -> None:
        from ddr_pursuit.runtime.can import lockstep_wait
        self.now += self.dt_ns
        now = self.now
        if not self.sup.started:
            self.sup.start(now)
        self.sup.poll(now)
        if send:
            self.sup.command(now, left, right)
        em = self.em
        if em is None:
            return
        ds, cs = self.dbus.stats, self.bus.stats
        em_poll = (lambda: em.poll(now)) if self.poll else (lambda: None)
        drive_poll = (lambda: self.drive.poll(now)) if self.poll else (lambda: None)
        assert lockstep_wait(lambda: ds.rx + ds.filtered >= cs.tx, em_poll, 5.0)
        if self.publish:
            self.bench.step(now)
        else:
            em.poll(now)
            em.update(now)
        assert lockstep_wait(lambda: cs.rx + cs.filtered >= ds.tx, drive_poll, 5.0)

    def run(self, seconds: float, **kw) -> None:
        """Tick for ``seconds`` [s] of simulated time, or until the supervisor halts."""
        for _ in range(int(round(seconds * 1e9 / self.dt_ns))):
            self.tick(**kw)
            if self.sup.halted:
                return

    def close(self) -> None:
        self.drive.close()
        if self.em is not None:
            self.em.close()
        self.bus.shutdown()
        self.dbus.shutdown()
