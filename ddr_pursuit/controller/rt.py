"""Optional real-time settings: SCHED_FIFO, CPU affinity, mlockall.

This is the one module of :mod:`controller` allowed to make OS calls, kept
apart so the math stays pure. Every setting is *applied where permitted and
reported where not*: an unprivileged process (no ``CAP_SYS_NICE`` /
``CAP_IPC_LOCK``, or a container) gets a report saying what failed and why,
never an exception, because the loop still works without them, only with
worse jitter. :meth:`RtSettings.restore` undoes what was applied.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass, field

from .errors import ParameterError

__all__ = ["RtSettings", "RtReport"]

_MCL_CURRENT, _MCL_FUTURE = 1, 2  # <sys/mman.h> on Linux


@dataclass
class RtReport:
    """What was asked, what was applied, and why not. ``{setting: message}``."""

    applied: dict = field(default_factory=dict)
    refused: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"applied": dict(self.applied), "refused": dict(self.refused)}


class RtSettings:
    """Real-time settings for the calling process.

    Parameters
    ----------
    fifo_priority : int or None
        SCHED_FIFO priority [1..99]; None leaves the scheduler alone.
    cpus : iterable of int or None
        CPU set to pin to; None leaves affinity alone.
    lock_memory : bool
        ``mlockall(MCL_CURRENT | MCL_FUTURE)``: no page faults in the loop.
    """

    def __init__(self, fifo_priority: int | None = None, cpus=None, lock_memory: bool = False) -> None:
        if fifo_priority is not None:
            fifo_priority = int(fifo_priority)
            if not 1 <= fifo_priority <= 99:
                raise ParameterError(f"fifo_priority={fifo_priority!r}: must be in [1, 99]")
        if cpus is not None:
            cpus = {int(c) for c in cpus}
            if not cpus or min(cpus) < 0:
                raise ParameterError(f"cpus={sorted(cpus)!r}: must be a non-empty set of CPU indices >= 0")
        self.fifo_priority = fifo_priority
        self.cpus = cpus
        self.lock_memory = bool(lock_memory)
        self._saved_sched: tuple[int, int] | None = None   # (policy, priority) to restore
        self._saved_affinity: set[int] | None = None
        self._locked = False

    def apply(self) -> RtReport:
        """Apply each requested setting; failures are reported, not raised."""
        rep = RtReport()
        if self.fifo_priority is not None:
            if not hasattr(os, "sched_setscheduler"):
                rep.refused["sched_fifo"] = "not supported on this OS"
            else:
                try:
                    prev = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.fifo_priority))
                    self._saved_sched = prev
                    rep.applied["sched_fifo"] = f"priority {self.fifo_priority}"
                except OSError as e:
                    rep.refused["sched_fifo"] = f"{e.strerror} (needs CAP_SYS_NICE or rtprio limit)"
        if self.cpus is not None:
            if not hasattr(os, "sched_setaffinity"):
                rep.refused["affinity"] = "not supported on this OS"
            else:
                try:
                    prev_aff = os.sched_getaffinity(0)
                    os.sched_setaffinity(0, self.cpus)
                    self._saved_affinity = prev_aff
                    rep.applied["affinity"] = f"cpus {sorted(self.cpus)}"
                except OSError as e:
                    rep.refused["affinity"] = f"{e.strerror} (cpus {sorted(self.cpus)})"
        if self.lock_memory:
            libc = _libc()
            if libc is None or not hasattr(libc, "mlockall"):
                rep.refused["mlockall"] = "libc mlockall not available"
            elif libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
                err = ctypes.get_errno()
                rep.refused["mlockall"] = f"{os.strerror(err)} (needs CAP_IPC_LOCK or memlock limit)"
            else:
                self._locked = True
                rep.applied["mlockall"] = "MCL_CURRENT|MCL_FUTURE"
        return rep

    def restore(self) -> None:
        """Undo what :meth:`apply` applied (idempotent; errors ignored, best effort)."""
        if self._saved_sched is not None:
            policy, prio = self._saved_sched
            try:
                os.sched_setscheduler(0, policy, os.sched_param(prio))
            except OSError:
                pass
            self._saved_sched = None
        if self._saved_affinity is not None:
            try:
                os.sched_setaffinity(0, self._saved_affinity)
            except OSError:
                pass
            self._saved_affinity = None
        if self._locked:
            libc = _libc()
            if libc is not None and hasattr(libc, "munlockall"):
                libc.munlockall()
            self._locked = False

    def __enter__(self) -> RtReport:
        return self.apply()

    def __exit__(self, *exc) -> None:
        self.restore()


def _libc():
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name, use_errno=True)
    except OSError:
        return None
