"""ArduPilot Rover SITL (the real firmware) for tests: start, drive as a ground station, always stop.

``../shared/sitl/ardurover`` (next to the repository; ``DDR_SITL`` overrides the folder) is ArduPilot's
Rover built for SITL, started as its README says: skid-steer model, the stock autotest parameters,
SERIAL0 on TCP ``5760 + 10 N`` (instance ``N``), SERIAL1 sent to a UDP port where the controller under
test listens (``udpin``), the way a companion computer meets an autopilot through a router.

:class:`Sitl` owns one firmware process in a temporary folder with an instance number no other test
session holds (a lock file per instance, and its TCP port must be free), and a ground-station thread on
SERIAL0 that: keeps the latest HEARTBEAT, collects SIMSTATE (the simulator's own truth: position,
yaw, yaw rate) stamped with the vehicle's boot time, answers PARAM_VALUE, and publishes a target as
system 2 (GLOBAL_POSITION_INT), which ArduPilot routes to SERIAL1 like any other vehicle's position.
Everything sent to the vehicle goes through that one thread (pymavlink connections are not thread-safe).

Boot: the EKF needs about 40 s of simulated time before it may arm, so the firmware boots at
``--speedup`` ``BOOT_SPEEDUP`` and is set back to real time (SIM_SPEEDUP = 1) once armed: the controller
runs on the wall clock. On 2 loaded cores speedup 10 gave a sim/wall ratio of about 3.4, 12 s to arm.

Missing firmware: the tests skip, except under ``CI=true`` where that is a failure.
"""
from __future__ import annotations

import fcntl
import math
import os
import queue
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _sitl_dir() -> str:
    """Where the Rover SITL build is [path]: ``$DDR_SITL``, else ``shared/sitl`` beside the checkout or beside
    any folder above it (a clone inside a workspace), else the workspace's own ``/work/shared/sitl``."""
    if os.environ.get("DDR_SITL"):
        return os.environ["DDR_SITL"]
    here = os.path.dirname(ROOT)
    candidates = []
    while True:
        candidates.append(os.path.join(here, "shared", "sitl"))
        up = os.path.dirname(here)
        if up == here:
            break
        here = up
    candidates.append(os.path.join(os.sep, "work", "shared", "sitl"))
    for c in candidates:
        if os.access(os.path.join(c, "ardurover"), os.X_OK):
            return c
    return candidates[0]


SITL_DIR = _sitl_dir()
FIRMWARE = os.path.join(SITL_DIR, "ardurover")
HOME = (-35.363261, 149.165230, 584.0, 353.0)   # the README's (ArduPilot's CMAC field)
BOOT_SPEEDUP = 10.0
#: instance numbers tried (ports 5760 + 10 N); the low ones are left to people running SITL by hand
INSTANCES = range(40, 100)
_M_PER_E7 = 0.011131884502145034                 # ArduPilot's LOCATION_SCALING_FACTOR [m / 1e-7 deg]
GUIDED = mavlink.ROVER_MODE_GUIDED
LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED


def firmware_or_skip() -> str:
    """The firmware path; skip without it, fail without it under CI=true (never a silent skip there)."""
    if os.access(FIRMWARE, os.X_OK):
        return FIRMWARE
    why = f"ArduPilot Rover SITL not found at {FIRMWARE} (set DDR_SITL to its folder)"
    if os.environ.get("CI") == "true":
        pytest.fail(why)
    pytest.skip(why)


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _port_free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def _claim_instance():
    """(instance, lock file) held by this process: no other session uses the same ports meanwhile."""
    for n in INSTANCES:
        path = os.path.join(tempfile.gettempdir(), f"ddr-sitl-I{n}.lock")
        f = open(path, "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        if _port_free(5760 + 10 * n) and _port_free(5501 + 10 * n):
            return n, f
        f.close()
    raise RuntimeError("no free SITL instance number (all locked or their ports busy)")


@dataclass
class Truth:
    """One SIMSTATE: the simulator's own state. ``t`` vehicle boot time [s] (of the last ATTITUDE before it,
    40 Hz: within 25 ms); ``north, east`` [m] from HOME;
    ``yaw`` NED [rad]; ``yaw_rate`` NED, clockwise-positive [rad/s]."""

    t: float
    north: float
    east: float
    yaw: float
    yaw_rate: float


def ne_from(lat_e7: int, lon_e7: int, lat0_e7: int, lon0_e7: int) -> tuple[float, float]:
    """(north, east) [m] of a position [1e-7 deg] from an origin (ArduPilot's flat-earth projection)."""
    return ((lat_e7 - lat0_e7) * _M_PER_E7,
            (lon_e7 - lon0_e7) * _M_PER_E7 * math.cos(math.radians(lat0_e7 * 1e-7)))


def ll_from(north: float, east: float, lat0_e7: int, lon0_e7: int) -> tuple[int, int]:
    return (int(round(lat0_e7 + north / _M_PER_E7)),
            int(round(lon0_e7 + east / (_M_PER_E7 * math.cos(math.radians(lat0_e7 * 1e-7))))))


class Sitl:
    """One ArduPilot Rover SITL process and a ground station on its SERIAL0 (see the module doc).

    ``udp_port``: where SERIAL1 sends (the controller's ``udpin:127.0.0.1:PORT``).
    """

    def __init__(self, udp_port: int | None = None, speedup: float = BOOT_SPEEDUP) -> None:
        self.exe = firmware_or_skip()
        self.instance, self._lock = _claim_instance()
        self.udp_port = udp_port or free_udp_port()
        self.dir = tempfile.mkdtemp(prefix=f"ddr-sitl-I{self.instance}-")
        self.log = open(os.path.join(self.dir, "sitl.log"), "w")
        lat, lon, alt, hdg = HOME
        self.lat0, self.lon0 = int(round(lat * 1e7)), int(round(lon * 1e7))
        cmd = [self.exe, "-w", "--model", "rover-skid", "--speedup", repr(float(speedup)),
               "--defaults", f"{SITL_DIR}/rover.parm,{SITL_DIR}/rover-skid.parm", "--sim-address=127.0.0.1",
               f"-I{self.instance}", "--home", f"{lat},{lon},{alt:g},{hdg:g}",
               "--serial1", f"udpclient:127.0.0.1:{self.udp_port}"]
        self.proc = subprocess.Popen(cmd, cwd=self.dir, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self._out: queue.Queue = queue.Queue()
        self._cv = threading.Condition()
        self.heartbeat = None              # latest HEARTBEAT of system 1
        self.boot_s = 0.0                  # vehicle time of the latest message with one [s]
        self.truth: list[Truth] = []       # SIMSTATE, in order
        self.params: dict = {}
        self.texts: list[tuple[float, str]] = []
        self.controller_texts: list[tuple[float, str]] = []  # (vehicle time [s], text) of "ddr: ..." texts
        self.acks: list = []
        self.target = None                 # callable boot time [s] -> (north, east) [m] from HOME, or None
        self.target_hz = 40.0
        self.seen: dict = {}               # message type -> count (all systems, from SERIAL0)
        self.received_by_target: list = []  # COMMAND_LONG addressed to system 2 (the controller's requests)
        self._stop = threading.Event()
        self.conn = None
        try:
            self.conn = self._connect()
            self._thread = threading.Thread(target=self._loop, name=f"sitl-gcs-I{self.instance}", daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise

    # -- process ----------------------------------------------------------------------------
    def _connect(self):
        port = 5760 + 10 * self.instance
        end = time.monotonic() + 20.0
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"SITL exited with {self.proc.returncode}: {self.tail()}")
            try:
                return mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190,
                                                  retries=0)
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.1)

    def tail(self, n: int = 2000) -> str:
        try:
            with open(os.path.join(self.dir, "sitl.log")) as f:
                return f.read()[-n:]
        except OSError:
            return ""

    def close(self) -> None:
        """Stop the ground station and the firmware (SIGTERM, SIGKILL after 5 s); idempotent."""
        self._stop.set()
        t = getattr(self, "_thread", None)
        if t is not None:
            t.join(5.0)
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
            self.conn = None
        p = self.proc
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except OSError:
                pass
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5.0)
        self.log.close()
        self._lock.close()
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> Sitl:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the ground-station thread --------------------------------------------------------------
    def send(self, msg) -> None:
        """Queue one message for the vehicle (sent by the ground-station thread)."""
        self._out.put(msg)

    def _loop(self) -> None:
        conn, mav = self.conn, self.conn.mav
        evmav = mavlink.MAVLink(conn, srcSystem=2, srcComponent=1)  # the target: a second vehicle
        next_hb = next_target = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.target is not None and now >= next_target:
                next_target = now + 1.0 / self.target_hz
                self._publish_target(evmav)
            while True:
                try:
                    msg = self._out.get_nowait()
                except queue.Empty:
                    break
                mav.send(msg)
            try:
                m = conn.recv_match(blocking=True, timeout=0.005)
            except (OSError, ValueError):
                m = None
            while m is not None:
                self._handle(m)
                m = conn.recv_match(blocking=False)

    def _publish_target(self, evmav) -> None:
        """The target where it is at the vehicle's time, stamped with the target's own clock (strictly rising)."""
        n, e = self.target(self.boot_s)
        lat, lon = ll_from(n, e, self.lat0, self.lon0)
        own_ms = time.monotonic_ns() // 1_000_000
        evmav.global_position_int_send(own_ms & 0xFFFFFFFF, lat, lon, 584000, 0, 0, 0, 0, 65535)

    def _handle(self, m) -> None:
        kind = m.get_type()
        with self._cv:
            self.seen[kind] = self.seen.get(kind, 0) + 1
            autopilot = m.get_srcSystem() == 1 and m.get_srcComponent() == 1  # not the controller's (1, 191)
            if hasattr(m, "time_boot_ms") and autopilot:
                self.boot_s = m.time_boot_ms * 1e-3
            if kind == "HEARTBEAT" and autopilot:
                self.heartbeat = m
            elif kind == "SIMSTATE":
                n, e = ne_from(m.lat, m.lng, self.lat0, self.lon0)
                self.truth.append(Truth(self.boot_s, n, e, m.yaw, m.zgyro))
            elif kind == "PARAM_VALUE":
                self.params[m.param_id] = m.param_value
            elif kind == "STATUSTEXT" and autopilot:
                self.texts.append((self.boot_s, m.text))
            elif kind == "STATUSTEXT" and m.get_srcSystem() == 1:   # the controller's, routed by ArduPilot
                self.controller_texts.append((self.boot_s, m.text))
            elif kind == "COMMAND_ACK":
                self.acks.append(m)
            elif kind == "COMMAND_LONG" and m.target_system == 2:
                self.received_by_target.append(m)
            self._cv.notify_all()

    # -- ground-station commands -------------------------------------------------------------------
    def wait(self, predicate, timeout: float, what: str):
        """Wait (wall time) until ``predicate()`` is truthy; AssertionError naming ``what`` otherwise."""
        end = time.monotonic() + timeout
        with self._cv:
            while True:
                v = predicate()
                if v:
                    return v
                left = end - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise AssertionError(f"SITL: {what} not within {timeout:g} s (texts: {self.texts[-6:]}; "
                                         f"exit {self.proc.poll()})")
                self._cv.wait(min(left, 0.1))

    def command(self, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p))

    def stream(self, msg_id: int, hz: float) -> None:
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def set_param(self, name: str, value: float, timeout: float = 10.0) -> None:
        """PARAM_SET, confirmed by the vehicle's PARAM_VALUE (re-sent every 0.5 s)."""
        end = time.monotonic() + timeout
        with self._cv:
            self.params.pop(name, None)
        while True:
            self.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), float(value),
                                                        mavlink.MAV_PARAM_TYPE_REAL32))
            try:
                self.wait(lambda: name in self.params and abs(self.params[name] - value) < 1e-4, 0.5, name)
                return
            except AssertionError:
                if time.monotonic() > end:
                    raise

    def get_param(self, name: str, timeout: float = 5.0) -> float:
        with self._cv:
            self.params.pop(name, None)
        self.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
        self.wait(lambda: name in self.params, timeout, f"PARAM_VALUE {name}")
        return self.params[name]

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> int:
        hb = self.heartbeat
        return -1 if hb is None else hb.custom_mode

    def arm_guided(self, timeout: float = 90.0) -> None:
        """GUIDED and armed, re-asked every second of wall time (the EKF refuses until it uses the GPS)."""
        end = time.monotonic() + timeout
        while not (self.armed and self.mode == GUIDED):
            if time.monotonic() > end:
                raise AssertionError(f"SITL did not arm in GUIDED within {timeout:g} s: {self.texts[-6:]}")
            if self.mode != GUIDED:
                self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
            if not self.armed:
                self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            try:
                self.wait(lambda: self.armed and self.mode == GUIDED, 1.0, "armed")
            except AssertionError:
                pass

    def disarm(self) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)  # forced: also while moving
        self.wait(lambda: self.heartbeat is not None and not self.armed, 10.0, "disarmed")

    def speed(self, window: int = 8) -> float:
        """Ground speed from the last ``window`` SIMSTATE positions [m/s] (0 until there are enough)."""
        with self._cv:
            tr = self.truth[-window:]
        if len(tr) < 2 or tr[-1].t <= tr[0].t:
            return 0.0
        return math.hypot(tr[-1].north - tr[0].north, tr[-1].east - tr[0].east) / (tr[-1].t - tr[0].t)

    def truth_since(self, t0: float) -> list[Truth]:
        with self._cv:
            return [x for x in self.truth if x.t >= t0]

    def wait_still(self, timeout: float = 20.0) -> None:
        """Until the vehicle has (nearly) stopped: ground-truth speed under 0.05 m/s."""
        self.wait(lambda: len(self.truth) > 8 and self.speed() < 0.05, timeout, "vehicle at rest")

    def ready(self, timeout: float = 120.0) -> None:
        """Boot to armed + GUIDED at the boot speedup, then real time, SIMSTATE at 40 Hz, at rest."""
        self.wait(lambda: self.heartbeat is not None, 30.0, "first heartbeat")
        self.stream(mavlink.MAVLINK_MSG_ID_SIMSTATE, 40.0)
        self.stream(mavlink.MAVLINK_MSG_ID_ATTITUDE, 40.0)   # the vehicle's clock (time_boot_ms) at 40 Hz here
        self.arm_guided(timeout)
        self.set_param("SIM_SPEEDUP", 1.0)
        self.wait_still()


# -- driving a vehicle through the bridge's setpoint writer -----------------------------------------------
def drive_steps(link, steps, rate_hz: float = 40.0, on_step=lambda: None) -> list:
    """Send ``steps`` [(v [m/s], omega CCW [rad/s], seconds [s])] to the autopilot behind ``link`` through the
    bridge's setpoint writer (the vehicle's limits read first, so nothing goes out that it would clip), at
    ``rate_hz`` on the wall clock. ``on_step()`` is called as each step starts. Returns (the vehicle's own view
    of its pose as the bridge received it: [(the vehicle's time [s] of the position, x [m], y [m], theta [rad],
    index of the step it arrived in)] (controller frame; the vehicle's own clock, so a CPU-starved simulator
    is measured in its own time),
    [(vx [m/s], yaw rate NED [rad/s]) last commanded] per step)."""
    from ddr_pursuit.bridge.mavlink.bridge import MavlinkBridge
    from ddr_pursuit.controller.params import RobotParams
    from ddr_pursuit.runtime.bringup.mavlink_steps import _NoController
    from ddr_pursuit.runtime.mavlink import connect_wait

    robot = RobotParams(vp_max=3.0, b=0.2, r=1.0)
    b = MavlinkBridge(link, _NoController(), robot, evader_system=0, stream_rate_hz=rate_hz,
                      boot_ns=time.monotonic_ns())
    assert connect_wait(b, 20.0), "no heartbeat + pose from the autopilot"
    assert b.limits.complete, b.limits.missing
    inp, trace, commanded = b.inputs, [], []
    for i, (v, omega, secs) in enumerate(steps):
        wl, wr = (v - omega * robot.b) / robot.r, (v + omega * robot.b) / robot.r
        on_step()
        end = time.monotonic() + secs
        while time.monotonic() < end:
            now = time.monotonic_ns()
            b.receive(now)
            link.send(b.setpoint.fill(wl, wr, (now - b.boot_ns) // 1_000_000))
            b.housekeeping(now)
            t_ms = inp._last_ms.get((inp.target_system, inp.target_component, LPN))
            if inp.pose_ns >= 0 and t_ms is not None and (not trace or t_ms * 1e-3 > trace[-1][0]):
                trace.append((t_ms * 1e-3, inp.x, inp.y, inp.theta, i))
            time.sleep(1.0 / rate_hz)
        commanded.append((b.setpoint.last_vx, b.setpoint.last_yaw_rate))
    link.send(b.setpoint.fill_stop(0))
    return trace, commanded


# -- pytest -------------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def sitl_session():
    """One SITL per test session, booted and armed in GUIDED (about 5-15 s of wall time); always killed."""
    firmware_or_skip()
    s = Sitl()
    try:
        s.ready()
        yield s
    finally:
        s.close()


@pytest.fixture
def sitl(sitl_session):
    """The session's SITL, armed, in GUIDED, at rest, real time, no target published."""
    s = sitl_session
    s.target = None
    if s.proc.poll() is not None:
        pytest.fail(f"SITL died: {s.tail()}")
    s.arm_guided(30.0)
    s.wait_still()
    yield s
    s.target = None
