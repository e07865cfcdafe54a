"""Target sources of the transports that have no target of their own (CAN drives, the plant): a registry.

A target source has ``publish(box, now_ns)`` (put the target's world position,
stamped, into the controller's evader box), ``decide(t, xp, yp, thp)`` (a
simulated evader picks its next velocity; a real one ignores it) and ``xy``
(its last world position [m]). :func:`open_target` binds it to the controller,
:func:`target_report` and :func:`close_target` end it. A new source is one
factory plus one line in :data:`TARGETS` (or an entry point).

Every real source (udp, mavlink, python) admits its samples through
:class:`bridge.target.gate.TargetGate` (timeout, robot-frame placement, jump
gate) and reports its counters in the run summary under ``target``; the
controller's evader input goes stale after ``target.timeout`` (the robot stops).
docs/targets.md describes each source.
"""
from __future__ import annotations

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.registry import Registry

__all__ = ["TARGETS", "make_target", "open_target", "target_report", "close_target", "input_status"]


def _gate_kw(opts, scenario) -> dict:
    """The shared admission's figures (:class:`bridge.target.gate.TargetGate`) of a run's target options."""
    t, prm = opts.target, scenario.params
    return dict(ve_max=prm.ve_max, timeout_s=t.timeout_s, gate_margin=t.gate_margin, slack_m=t.gate_slack_m)


def _key(what: str, path: str):
    """The 32-byte key in ``path`` ("" none); ParameterError naming the key (never its bytes)."""
    if not path:
        return None
    from ddr_pursuit.bridge.target.auth import load_key
    try:
        return load_key(path)
    except ParameterError as e:
        raise ParameterError(f"{what}: {e}") from None


def _udp(opts, scenario, games):
    from ddr_pursuit.bridge.target.udp import UdpTargetSource
    t, prm = opts.target, scenario.params
    key = _key("target udp", t.udp_key_file)
    try:
        return UdpTargetSource(t.host, t.port, vp_max=prm.vp_max, omega_max=prm.vp_max / prm.b,
                               world_frame=t.world_frame, allow=t.udp_allow, key=key, **_gate_kw(opts, scenario))
    except OSError as e:
        raise ParameterError(f"target udp {t.host}:{t.port}: cannot listen: {e.strerror or e}") from None


def _python(opts, scenario, games):
    from ddr_pursuit.bridge.target.feed import PythonTargetSource, TargetFeed
    feed = opts.target.feed
    if not isinstance(feed, TargetFeed):
        raise ParameterError("target source python: the targets come from a bridge.target.feed.TargetFeed in this "
                             "process; start the run with ddr_pursuit.runtime.background.run_in_background(opts, feed) "
                             "(docs/targets.md), not from the command line or a robot file alone")
    prm = scenario.params
    return PythonTargetSource(feed, vp_max=prm.vp_max, omega_max=prm.vp_max / prm.b, **_gate_kw(opts, scenario))


def _mavlink(opts, scenario, games):
    from ddr_pursuit.bridge.target.mavlink import MavlinkTargetSource
    t = opts.target
    origin = (t.origin_lat, t.origin_lon)
    key = _key("target mavlink", t.mavlink_key_file)
    try:
        return MavlinkTargetSource(t.mavlink_url, target_sysid=t.mavlink_sysid, origin=origin,
                                   origin_sysid=t.origin_sysid, heading_deg=t.origin_heading_deg,
                                   allow=t.mavlink_allow, key=key, **_gate_kw(opts, scenario))
    except OSError as e:
        raise ParameterError(f"target mavlink {t.mavlink_url}: cannot listen: {e.strerror or e}") from None
    except ParameterError as e:  # the link's own words name --mavlink: say which URL this is
        raise ParameterError(f"target mavlink: {str(e).replace('--mavlink ', 'url=')}") from None


#: target source name -> factory ``(RunOptions, scenario, games) -> source``; another package adds one
#: through the ``ddr_pursuit.targets`` entry-point group. "sim" is the simulator's, named by string only.
TARGETS = Registry("ddr_pursuit.targets", {
    "sim": "ddr_pursuit.sim.plant_transport:simulated_target",
    "udp": "ddr_pursuit.runtime.targets:_udp",
    "mavlink": "ddr_pursuit.runtime.targets:_mavlink",
    "python": "ddr_pursuit.runtime.targets:_python",
}, what="target source")


def make_target(opts, scenario, games):
    """The target source ``opts.target.source`` of run options ``opts``."""
    return TARGETS.load(opts.target.source)(opts, scenario, games)


def open_target(source, controller) -> None:
    """Give a source that places robot-frame targets the controller's pose (x [m], y [m], theta [rad])."""
    bind = getattr(source, "bind", None)
    if bind is not None:
        status = controller.status
        bind(lambda: status.pursuer)


def target_report(source) -> dict:
    """The source's counters for the run summary (``{}`` for a simulated evader)."""
    counters = getattr(source, "counters", None)
    return {"target": counters()} if counters is not None else {}


def input_status(transport):
    """For the status line: a callable giving `` target ok=12 refused=3 (stale=2 not_json=1)`` of the
    transport's real target source (its ``evader``, or a ROS 2 transport's ``source``), or None (a
    simulated evader refuses nothing). Reads counters only: safe from the tap's writer thread."""
    for name in ("evader", "source"):
        src = getattr(transport, name, None)
        if getattr(src, "rejections", None) is not None:
            return lambda: _status_words(src)
    return None


def _status_words(src) -> str:
    from ddr_pursuit.bridge.target.reasons import words
    rejected = getattr(src, "rejected", None)
    counts = rejected() if callable(rejected) else src.rejections.as_dict()
    gate = getattr(src, "gate", None)
    ok = getattr(getattr(gate, "jump", gate), "accepted", "-")
    text = words(counts)
    return f" target ok={ok} refused={sum(counts.values())}" + (f" ({text})" if text else "")


def close_target(source) -> None:
    close = getattr(source, "close", None)
    if close is not None:
        close()
