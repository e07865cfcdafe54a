"""``std_msgs/Header`` stamps <-> the loop's monotonic clock.

ROS 2 stamps with the system clock (``RCL_SYSTEM_TIME``: ns since the Unix
epoch, ``use_sim_time`` off); the loop runs on ``time.monotonic_ns``. One
offset, measured at configure time (``time.time_ns() - time.monotonic_ns()``),
maps one onto the other. A stamp of zero (ROS's "no stamp") or a stamp that is
not a valid ``Time`` maps to the receive time: such a sample is as fresh as its
arrival. A stamp more than the input timeout in the future or in the past is
refused where the sample is admitted (:func:`age_reason`: ``future_stamp``,
``stale``), never taken as the newest: one sample stamped a day ahead would
otherwise make every later genuine one "older" and lock the robot out (a clock
mismatch between the machines is a fault, reported, not something to hide).
The ages of the admitted samples are measured where they are admitted
(:class:`bridge.ros2.target.TargetSource`'s ``target_ages``, ``odometry_ages``:
:class:`controller.clock_offset.ClockOffset` on this shared clock).
"""
from __future__ import annotations

import time

__all__ = ["StampClock", "NS_PER_S", "age_reason"]

NS_PER_S = 1_000_000_000


def age_reason(stamp_ns: int, now_ns: int, tolerance_ns: int) -> str | None:
    """None if loop time ``stamp_ns`` [ns] is within ``tolerance_ns`` [ns] of ``now_ns`` either way, else
    ``stale`` (older) or ``future_stamp`` (ahead). Integer arithmetic: no stamp overflows it."""
    age = now_ns - stamp_ns
    if age > tolerance_ns:
        return "stale"
    if age < -tolerance_ns:
        return "future_stamp"
    return None


class StampClock:
    """Converts between ROS 2 ``Time`` stamps and loop times [ns].

    ``offset_ns`` [ns] is ROS time minus loop time (measured now when None);
    ``use_header`` False ignores the header and stamps every sample with its
    receive time (for publishers whose clock is not synchronised with ours).
    """

    def __init__(self, offset_ns: int | None = None, *, use_header: bool = True,
                 wall=time.time_ns, mono=time.monotonic_ns) -> None:
        self.offset_ns = int(wall() - mono()) if offset_ns is None else int(offset_ns)
        self.use_header = bool(use_header)

    def to_loop(self, sec: int, nanosec: int, receive_ns: int) -> int:
        """The loop time [ns] of stamp ``sec`` [s] + ``nanosec`` [ns] received at ``receive_ns`` [ns]."""
        if not self.use_header or (sec == 0 and nanosec == 0) or not 0 <= nanosec < NS_PER_S:
            return receive_ns
        return sec * NS_PER_S + nanosec - self.offset_ns

    def stamped(self, sec: int, nanosec: int) -> bool:
        """True when :meth:`to_loop` takes the header's stamp (not the receive time): an honest age."""
        return self.use_header and not (sec == 0 and nanosec == 0) and 0 <= nanosec < NS_PER_S

    def to_ros(self, loop_ns: int) -> tuple[int, int]:
        """``(sec [s], nanosec [ns])`` of loop time ``loop_ns`` [ns] (sec clamped to int32)."""
        sec, nsec = divmod(int(loop_ns) + self.offset_ns, NS_PER_S)
        return max(-2**31, min(2**31 - 1, sec)), nsec
