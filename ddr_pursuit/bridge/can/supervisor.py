"""Fault supervision between the control loop and a :class:`WheelDrive`: halt and say why.

Each tick the loop calls :meth:`DriveSupervisor.poll` (frames in, faults
checked) and then :meth:`DriveSupervisor.command` (wheel speeds out). A fault
latches a *halt*: from then on only zero commands go out (they still feed the
drive watchdog, harmlessly) until :meth:`recover`. Faults:

* the drive's own health: heartbeat missing for its timeout, drive in error,
  left closed loop, feedback missing, arming timed out;
* bus errors: an error frame flagging bus-off, or error frames arriving
  faster than ``error_frames_max`` per ``error_window_s`` (a leaky bucket: the
  SocketCAN and virtual backends always report ``BusState.ACTIVE``, so the bus
  state can only be inferred from error frames);
* ``tx_fail_max`` consecutive ticks whose command could not be sent.

Nothing here raises once started: the loop must keep its rhythm.
"""
from __future__ import annotations

from ddr_pursuit.controller.params import check_positive

from .drive import WheelDrive

__all__ = ["DriveSupervisor"]


class DriveSupervisor:
    """Halts ``drive`` on faults. ``stats`` is the drive bus's :class:`BusStats`."""

    def __init__(self, drive: WheelDrive, stats, *, error_frames_max: float = 10.0, error_window_s: float = 1.0,
                 tx_fail_max: int = 5) -> None:
        self.drive = drive
        self.stats = stats
        self.error_frames_max = check_positive("error_frames_max", error_frames_max)
        self.leak_per_ns = self.error_frames_max / (check_positive("error_window_s", error_window_s) * 1e9)
        self.tx_fail_max = int(tx_fail_max)
        self.halted = False
        self.reason: str | None = None
        self.halt_ns = 0
        self.halts = 0
        self.commands_sent = 0
        self.zero_commands = 0
        self._bucket = 0.0
        self._err_seen = stats.error_frames
        self._busoff_seen = stats.bus_off
        self._last_ns: int | None = None
        self._tx_fails = 0
        self.started = False

    def start(self, now_ns: int) -> None:
        """Arm the drive (non-blocking: it is armed when it says so)."""
        self.drive.arm(now_ns)
        self._last_ns = now_ns
        self.started = True

    def halt(self, now_ns: int, reason: str) -> None:
        """Latch a halt with ``reason`` (the first reason wins until :meth:`recover`)."""
        if not self.halted:
            self.halted = True
            self.reason = reason
            self.halt_ns = now_ns
            self.halts += 1

    def recover(self, now_ns: int) -> None:
        """Clear the drives' faults, re-arm, and lift the halt."""
        self.drive.clear_faults(now_ns)
        self.halted = False
        self.reason = None
        self._bucket = 0.0
        self._err_seen = self.stats.error_frames
        self._busoff_seen = self.stats.bus_off
        self._tx_fails = 0

    def poll(self, now_ns: int) -> bool:
        """Take in the drive's frames and check every fault; True while not halted."""
        drive, st = self.drive, self.stats
        try:
            drive.poll(now_ns)
            why = drive.health(now_ns) if self.started else "not started"
        except Exception as e:  # a bug in a profile must halt the robot, not kill the loop
            why = f"drive {drive.name} raised {type(e).__name__}: {e}"
        if why is not None:
            self.halt(now_ns, why)
        if st.bus_off != self._busoff_seen:
            self._busoff_seen = st.bus_off
            self.halt(now_ns, "bus-off (inferred from an error frame)")
        new = st.error_frames - self._err_seen
        self._err_seen = st.error_frames
        dt = now_ns - self._last_ns if self._last_ns is not None else 0
        self._last_ns = now_ns
        b = self._bucket - dt * self.leak_per_ns
        b = (b if b > 0.0 else 0.0) + new
        self._bucket = b
        if b > self.error_frames_max:
            self.halt(now_ns, f"bus errors: {st.error_frames} error frames, more than "
                              f"{self.error_frames_max:g} per {self.error_frames_max / self.leak_per_ns / 1e9:g} s")
        return not self.halted

    def command(self, now_ns: int, left: float, right: float) -> bool:
        """Send ``left, right`` [rad/s] if armed and not halted, else zero. True if the command went out."""
        drive = self.drive
        go = self.started and not self.halted and drive.armed
        try:
            ok = drive.send_wheel_rates(left, right) if go else drive.send_wheel_rates(0.0, 0.0)
        except Exception as e:
            ok = False
            self.halt(now_ns, f"drive {drive.name} send raised {type(e).__name__}: {e}")
        if ok:
            self._tx_fails = 0
        else:
            self._tx_fails += 1
            if self._tx_fails >= self.tx_fail_max:
                self.halt(now_ns, f"bus send failed {self._tx_fails} ticks in a row")
        if go and ok:
            self.commands_sent += 1
        else:
            self.zero_commands += 1
        return go and ok
