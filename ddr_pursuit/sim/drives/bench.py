"""The drive side of the SIL: emulated drives on a bus turning the plant's wheels.

``DriveBench.step(now_ns)``: take in the frames that arrived, run the drives'
watchdogs, command the plant with what the drives now output, advance the
plant to ``now_ns`` and publish the heartbeats / feedback that are due. Call it
from a thread on wall-clock time (:meth:`start`) or from a test on simulated
time. Position feedback is the plant's wheel angle at the drive's own resolution.
"""
from __future__ import annotations

import random
import threading
import time

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["DriveBench", "SeededDrop"]


class SeededDrop:
    """Callable returning True for a seeded fraction ``rate`` [-] of calls (frame loss)."""

    def __init__(self, rate: float, seed: int = 0) -> None:
        if not 0.0 <= rate < 1.0:
            raise ParameterError(f"drop rate={rate!r}: must be in [0, 1)")
        self.rate = float(rate)
        self._rng = random.Random(seed)
        self.dropped = 0

    def __call__(self) -> bool:
        if self._rng.random() < self.rate:
            self.dropped += 1
            return True
        return False


class DriveBench:
    """Emulated drives (``emulators``: ODriveEmulators / CiA402Emulators) + ``plant`` (DDRPlant).

    ``plant_encoders``: report the plant's quantised encoder angles (its
    ``ticks_per_rev``) instead of the true wheel angles; by default each drive
    applies its own resolution (ODrive: float32 [rev]; CiA 402: INT32 increments).
    """

    def __init__(self, emulators, plant, plant_encoders: bool = False) -> None:
        self.emulators = emulators
        self.plant = plant
        self.plant_encoders = bool(plant_encoders)
        self.lock = threading.Lock()   # the plant is not thread-safe; pose readers take it too
        self.last_ns: int | None = None
        self.steps = 0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None

    def step(self, now_ns: int) -> None:
        """Advance the drive side to ``now_ns`` [ns]."""
        em, plant = self.emulators, self.plant
        em.poll(now_ns)
        em.update(now_ns)
        with self.lock:
            left, right = em.wheel_commands()
            plant.set_wheel_command(left, right)
            if self.last_ns is not None and now_ns > self.last_ns:
                plant.step((now_ns - self.last_ns) * 1e-9)
            angles = plant.encoder_angles if self.plant_encoders else plant.wheel_angles
            speeds = plant.wheel_speeds
        self.last_ns = now_ns if self.last_ns is None or now_ns > self.last_ns else self.last_ns
        em.publish(now_ns, angles, speeds)
        self.steps += 1

    def pose(self) -> tuple[float, float, float]:
        """True pose of the plant (x [m], y [m], theta [rad])."""
        with self.lock:
            return self.plant.pose

    # -- wall-clock thread -----------------------------------------------------------
    def start(self, period_s: float = 0.002, clock=time.monotonic_ns) -> None:
        """Step on ``clock`` every ``period_s`` [s] in a daemon thread until :meth:`stop`."""
        if self._thread is not None:
            return
        self._stop.clear()
        period_ns = int(period_s * 1e9)

        def run() -> None:
            due = clock()
            try:
                while not self._stop.is_set():
                    self.step(clock())
                    due += period_ns
                    delay = (due - clock()) * 1e-9
                    if delay > 0:
                        self._stop.wait(delay)
                    else:
                        due = clock()  # overrun: restart the grid rather than burst
            except BaseException as e:  # surfaced by stop(); a dead bench must not pass silently
                self.error = e

        self._thread = threading.Thread(target=run, name="drive-bench", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread (idempotent); re-raises an exception the thread died of."""
        t, self._thread = self._thread, None
        if t is not None:
            self._stop.set()
            t.join(timeout=5.0)
        if self.error is not None:
            e, self.error = self.error, None
            raise e

    def close(self) -> None:
        try:
            self.stop()
        finally:
            self.emulators.close()
