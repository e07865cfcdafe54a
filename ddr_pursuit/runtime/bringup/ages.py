"""How old each source's observations are: the ``bringup`` check lines, and the age a run hands its law.

Every source that stamps its samples measures their ages
(:class:`ddr_pursuit.controller.clock_offset.ClockOffset`): the UDP target on the
shared wall clock, ROS 2 header stamps on the system clock, the autopilot's
``time_boot_ms`` once TIMESYNC has measured its offset, the MAVLink target's
``time_boot_ms`` (another vehicle's clock: only the jitter above its fastest
message). CAN frames carry no stamp: what a bus shows is the feedback's arrival
interval and its jitter (:class:`ddr_pursuit.bridge.can.odometry.ArrivalJitter`);
the age itself (the drive's sampling to its frame on the wire) is not measurable
from here and is said so.

:func:`age_check` is one ``bringup`` line per source (``target udp: age 42 ms
median, 61 ms p95 ...``); :func:`delay_to_tell` the age worth handing to the
capture law at connect (``PursuitController.tell_robot(delay=...)``): the median of
honest stamps (a shared or round-trip-synced clock, enough samples, no clock
mismatch), None otherwise (the law then measures the age itself from the heading).
"""
from __future__ import annotations

from .checks import FAIL, PASS, SKIP, Check

__all__ = ["age_check", "delay_to_tell", "jitter_check", "mavlink_age_checks", "MIN_SAMPLES", "AGE_WARN_S", "TELL_MAX_S"]

#: samples an age needs before it is told to the law [-] (a second of a 20 Hz stream)
MIN_SAMPLES = 20
#: a p95 age above this costs capture time the robot file should know of [s]
AGE_WARN_S = 0.1
#: the largest age the capture law takes once built [s] (``controller.capture.robust.DELAY_ID_MAX``)
TELL_MAX_S = 0.15


def delay_to_tell(est) -> float | None:
    """The median age [s] of ``est`` (a ClockOffset) if its stamps are honest and it has :data:`MIN_SAMPLES`,
    clipped to [0, TELL_MAX_S]; None when the age is not known (a free clock, a mismatch, too few samples)."""
    s = est.summary()
    if s["mode"] == "free" or s["n"] < MIN_SAMPLES or s["clock_mismatch"] or s["median_s"] is None:
        return None
    return min(max(0.0, s["median_s"]), TELL_MAX_S)


def age_check(est, *, name: str | None = None, warn_s: float = AGE_WARN_S) -> Check:
    """One ``bringup`` line (``name``, default ``age <source>``) for the source ``est`` measured (a ClockOffset):
    PASS with its ages (a free clock: the jitter above the fastest sample, said so in the measured column),
    FAIL on a clock mismatch or a p95 above ``warn_s`` [s], SKIP before a stamped sample."""
    s = est.summary()
    name = name or f"age {est.name}"
    expected = f"p95 <= {warn_s * 1e3:.0f} ms"
    if not s["n"]:
        return Check(name, "no stamped sample", expected, SKIP, "the source sent nothing stamped during the check")
    words = est.words()
    if s["clock_mismatch"]:
        return Check(name, words, expected, FAIL, "the sender's clock runs ahead of ours: synchronise the machines "
                                                  "(NTP / chrony) or its stamps make every sample look fresher")
    if s["p95_s"] is not None and s["p95_s"] > warn_s:
        if s["mode"] == "free":  # only the jitter is known, and it alone is too much
            return Check(name, words, expected, FAIL, "the samples arrive in bursts: a loaded link or a slow stream")
        return Check(name, words, expected, FAIL, f"put delay = {s['median_s']:.3f} in the robot file's [robot] "
                                                  "section, or shorten the path (a faster stream, a wired link)")
    return Check(name, words, expected, PASS)


def mavlink_age_checks(bridge, evader_sysid: int) -> list:
    """The MAVLink bring-up's ``age.pose`` (the rover's time_boot_ms through TIMESYNC) and ``age.target`` (the
    target's, its own clock) lines, from ``bridge`` (a :class:`ddr_pursuit.bridge.mavlink.bridge.MavlinkBridge`)."""
    inp = bridge.inputs
    out = []
    for name, attr in (("age.pose", "pose_ages"), ("age.target", "target_ages")):
        est = getattr(inp, attr, None)
        if name == "age.target" and not evader_sysid:
            out.append(Check(name, "-", "no target system configured", SKIP, "mavlink.evader_sysid = 0"))
        elif est is None:
            out.append(Check(name, "-", f"p95 <= {AGE_WARN_S * 1e3:.0f} ms", SKIP, "these inputs measure no ages"))
        else:
            out.append(age_check(est, name=name))
    return out


def jitter_check(name: str, jitter, *, warn_s: float = AGE_WARN_S) -> Check:
    """One ``bringup`` line for a source without stamps (CAN feedback): its arrival interval and jitter."""
    s = jitter.summary()
    expected = "feedback every period, jitter below the period"
    if s["n"] < 2:
        return Check(name, "no feedback interval", expected, SKIP, "the drives sent no feedback during the check")
    words = jitter.words()
    late = s["p95_s"] is not None and s["median_s"] is not None and s["p95_s"] - s["median_s"] > warn_s
    return Check(name, words, expected, FAIL if late else PASS,
                 "feedback arrives in bursts: a loaded bus or a slow adapter (can.bitrate, the adapter's latency "
                 "timer)" if late else "")
