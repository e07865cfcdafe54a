"""Every input surface of a run and its refusals by reason, read off the transport: for the record and the status line.

A surface is one way input gets into a run, validated in one place that counts what it refuses:

* the target source (``target udp``, ``target mavlink``, ``target python``, ``ros2 target``): the reasons of
  :data:`ddr_pursuit.bridge.target.reasons.REASONS`, the same dict as the summary's ``target.rejected``
  (ROS 2: ``inputs.rejected``); ``accepted`` the targets the gate let through;
* ROS 2 odometry (``ros2 odometry``): the same reasons, the summary's ``inputs.odometry_rejected``;
* the CAN bus (``can bus``): the :class:`ddr_pursuit.bridge.can.stats.BusStats` counters of what was received
  and not used (:data:`CAN_REFUSED`), by the names the summary's ``bus`` has;
* the MAVLink link of ``output.transport = "mavlink"`` (``mavlink link``): the
  :class:`ddr_pursuit.bridge.mavlink.stats.LinkStats` counters of refused input (:data:`LINK_REFUSED`), by the
  names the summary's ``link`` has, and the rover's pose ages (time_boot_ms through TIMESYNC);
* the target of that link (``mavlink evader``; not the ``target mavlink`` source of a CAN run): the evader's
  local positions refused because they are relative to the evader's own EKF origin (``evader_local_ignored``;
  its duplicates and replays are the link's), and its ages (its own clock: the jitter only).

A surface whose samples tell their age (:class:`ddr_pursuit.controller.clock_offset.ClockOffset`: the UDP
target's ``t``, ROS 2 header stamps, the autopilot's and the MAVLink target's ``time_boot_ms``) or at least
their arrival interval (CAN feedback: :class:`ddr_pursuit.bridge.can.odometry.ArrivalJitter`, no stamp)
also has ``ages``: the median and p95 age [s], the clock offset and round trip where known, resets and
refused stamps by reason; the status line shows the median and p95 of each.

The counts in ``rejected`` are disjoint (their sum is ``refused``); counters that are a part of one of them
(``crc_errors`` of ``bad_data``, ``bus_off`` of ``error_frames``, the signing policy's ``bad_signatures`` and
``replays``) are in ``detail``. Only counters are read, never written: safe from the record's writer thread.
"""
from __future__ import annotations

__all__ = ["Surface", "surfaces", "CAN_REFUSED", "CAN_DETAIL", "LINK_REFUSED", "LINK_DETAIL", "status_words",
           "age_words"]

#: BusStats counters of received frames that were not used [-]: error frames, a configured node's ids no
#: decoder knows, known ids with a wrong DLC, a non-finite or implausible payload, frames the protocol
#: library logged an error for (``filtered``: other nodes' traffic, and ``dropped``: a fault injector's, are not
#: refusals of this run's input; ``tx_failed`` is output)
CAN_REFUSED = ("error_frames", "ignored_unknown", "ignored_malformed", "library_errors")
#: parts of a CAN_REFUSED counter: error frames flagging bus-off
CAN_DETAIL = ("bus_off",)
#: LinkStats counters of refused input [-]: unparsable bytes (CRC errors included), command-type and steering
#: messages the signing policy refused, unsigned steering input ignored on a signed link, duplicate or
#: replayed samples, and datagrams from a sender that is not the locked peer (a counter a link may not have:
#: read as 0 then)
LINK_REFUSED = ("bad_data", "rejected_unsigned", "rejected_inputs", "unsigned_inputs_ignored", "stale_dropped",
                "replays_dropped", "foreign_datagrams")
#: parts of a LINK_REFUSED counter: checksum errors (of bad_data), wrong signatures and replayed signatures (of
#: the policy's refusals, or let through unsigned where the policy allows it)
LINK_DETAIL = ("crc_errors", "bad_signatures", "replays")


class Surface:
    """One input surface: ``name`` (``target udp``, ``can bus`` ...), ``short`` (its word in the status line)
    and :meth:`counts`; ``ages`` its samples' age estimator (a ``summary()``, or None). ``ages`` may be given
    as a function returning it: read each time (the MAVLink bridge exists only once the transport is open,
    and a restart of our clock replaces its estimators)."""

    __slots__ = ("name", "short", "_read", "_ages")

    def __init__(self, name: str, short: str, read, ages=None) -> None:
        self.name, self.short, self._read = str(name), str(short), read
        self._ages = ages

    @property
    def ages(self):
        """The age estimator (with a ``summary()``), or None."""
        a = self._ages
        if a is not None and not hasattr(a, "summary") and callable(a):
            a = a()
        return a if a is not None and hasattr(a, "summary") else None

    def counts(self) -> dict:
        """``{"accepted": n or None, "refused": n, "rejected": {reason: n}, "detail": {counter: n}}`` [-], the
        reasons most frequent first, reasons with no refusal left out; ``ages`` (the estimator's summary [s])
        when the surface has one."""
        accepted, rejected, detail = self._read()
        rejected = {k: int(v) for k, v in rejected.items() if v}
        out = {"accepted": None if accepted is None else int(accepted), "refused": sum(rejected.values()),
               "rejected": dict(sorted(rejected.items(), key=lambda kv: (-kv[1], kv[0]))),
               "detail": {k: int(v) for k, v in detail.items()}}
        ages = self.ages
        if ages is not None:
            out["ages"] = ages.summary()
        return out


def _target(src) -> Surface | None:
    rej = getattr(src, "rejections", None)
    if rej is None:
        return None

    def read():
        rejected = getattr(src, "rejected", None)  # a source that adds its link's refusals (mavlink)
        gate = getattr(src, "gate", None)
        accepted = getattr(getattr(gate, "jump", gate), "accepted", None)
        return accepted, (rejected() if callable(rejected) else rej.as_dict()), {}
    ages = getattr(src, "ages", None) or getattr(src, "target_ages", None)
    if ages is None:  # a MAVLink target: the target's time_boot_ms, in its own InputState
        ages = getattr(getattr(src, "inputs", None), "target_ages", None)
    return Surface(rej.surface, "target", read, ages)


def _odometry(src) -> Surface | None:
    rej = getattr(src, "odom_rejections", None)
    if rej is None:
        return None
    return Surface(rej.surface, "odometry", lambda: (None, rej.as_dict(), {}), getattr(src, "odometry_ages", None))


def _stats(stats, refused: tuple, detail: tuple):
    return lambda: (None, {k: getattr(stats, k, 0) for k in refused}, {k: getattr(stats, k, 0) for k in detail})


def surfaces(transport) -> list[Surface]:
    """The input surfaces of ``transport`` (a run's transport): its real target source (``evader``, or a ROS 2
    transport's ``source``) and ROS 2 odometry, its CAN bus (``bus.stats``), its MAVLink link (``link.stats``).
    A simulated evader refuses nothing and is no surface."""
    out = []
    for name in ("evader", "source"):
        src = getattr(transport, name, None)
        s = _target(src)
        if s is not None:
            out.append(s)
            odo = _odometry(src)
            if odo is not None:
                out.append(odo)
            break
    stats = getattr(getattr(transport, "bus", None), "stats", None)
    if stats is not None and hasattr(stats, "error_frames"):
        arrivals = getattr(getattr(transport, "odometry", None), "arrivals", None)  # no stamp: the intervals
        out.append(Surface("can bus", "can", _stats(stats, CAN_REFUSED, CAN_DETAIL), arrivals))
    stats = getattr(getattr(transport, "link", None), "stats", None)
    if stats is not None and hasattr(stats, "bad_data"):
        out.append(Surface("mavlink link", "link", _stats(stats, LINK_REFUSED, LINK_DETAIL),
                           lambda: _bridge_ages(transport, "pose_ages")))
        if getattr(getattr(transport, "opts", None), "evader_sysid", 0):
            out.append(Surface("mavlink evader", "target", lambda: _mavlink_target(transport),
                               lambda: _bridge_ages(transport, "target_ages")))
    wheels = getattr(transport, "wheel_surface", None)  # CAN: the wheel response identified on line
    if isinstance(wheels, Surface):
        out.append(wheels)
    return out


def _bridge_ages(transport, name: str):
    """The MAVLink bridge's ``pose_ages`` / ``target_ages`` (None before the transport is open)."""
    return getattr(getattr(getattr(transport, "bridge", None), "inputs", None), name, None)


def _mavlink_target(transport) -> tuple:
    inp = getattr(getattr(transport, "bridge", None), "inputs", None)
    return None, {"evader_local_ignored": getattr(inp, "evader_local_ignored", 0)}, {}


def status_words(surfaces_: list, skip: tuple = ("target",)) -> str:
    """`` can refused=3 (error_frames=2 ignored_unknown=1)`` for every surface but those ``skip`` names (the
    target's words come from :func:`ddr_pursuit.runtime.targets.input_status`) that refused something ("" when
    none did: a clean bus or link adds nothing to the line), after :func:`age_words`."""
    from ddr_pursuit.bridge.target.reasons import words
    text = age_words(surfaces_)
    for s in surfaces_:
        if s.short in skip:
            continue
        c = s.counts()
        if c["refused"]:
            text += f" {s.short} refused={c['refused']} ({words(c['rejected'])})"
    return text


def age_words(surfaces_: list) -> str:
    """`` age target 42/61 ms link 3/5 ms`` (median/p95 [ms] of each surface that measured an age or, CAN, a
    feedback interval: ``can interval 10/12 ms``); a free clock's jitter is marked ``~``, a clock mismatch
    ``!``; "" when none has a sample yet."""
    text = ""
    for s in surfaces_:
        ages = s.ages
        if ages is None:
            continue
        a = ages.summary()
        med, p95 = a.get("median_s"), a.get("p95_s")
        if med is None or p95 is None:
            continue
        word = "interval" if "mode" not in a else "age"
        mark = "~" if a.get("mode") == "free" else ("!" if a.get("clock_mismatch") else "")
        text += f" {s.short} {word} {mark}{med * 1e3:.0f}/{p95 * 1e3:.0f} ms"
    return text
