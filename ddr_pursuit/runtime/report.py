"""The run summary for humans (one text block per transport) or machines (one JSON line), and the plot."""
from __future__ import annotations

import json
import sys

from ddr_pursuit.runtime.plots import PLOT_HINT, skipped
from ddr_pursuit.runtime.plots import available as plotting_available

__all__ = ["print_summary", "write_plot", "text", "PLOT_HINT", "plotting_available"]


def _f(v, unit: str = "") -> str:
    return "-" if v is None else (f"{v:.3f}{unit}" if isinstance(v, float) else f"{v}{unit}")


def _head(s: dict, where: str) -> list[str]:
    # a target from outside the process (udp) is not the scenario's evader: no forecast, no thesis verdict
    own = not isinstance(s.get("target"), dict)
    predicted = f", predicted {_f(s['predicted_time_to_capture'], ' s')}" if own else ""
    return [f"{s['scenario']} over {where}, {s['clock']} clock, {s['rate_hz']:g} Hz: {s['outcome']}"
            + (f" (thesis: {s['expected']})" if s.get("expected") and own else "") + f" [{s['end']}]",
            f"  time {_f(s['time'], ' s')}, capture {_f(s['capture_time'], ' s')}{predicted}, distance min "
            f"{_f(s['min_distance'], ' m')} final {_f(s['final_distance'], ' m')}, switches {s['switches']}"] + _stale(s)


def _stale(s: dict) -> list[str]:
    """The ticks the robot was held still because its target or pose was older than the timeout (as replay counts
    them), said whenever there were any: a lost target is not a quiet timeout."""
    c = s.get("controller") or {}
    n, ticks = c.get("stale_ticks") or 0, c.get("ticks") or s.get("ticks") or 0
    if not n:
        return []
    share = f" ({100.0 * n / ticks:.0f} % of {ticks})" if ticks else ""
    return [f"  stopped ticks {n}{share} (stale {n}): the target or the pose was older than the timeout, the robot "
            "held still"]


def _can(s: dict) -> list[str]:
    b = s["bus"]
    load = f"{100 * b['bus_load']:.2f} %" if "bus_load" in b else "-"
    lines = _head(s, f"CAN ({s['bus_spec']}, {s['drive']} nodes {s['nodes'][0]},{s['nodes'][1]})")
    lines.append(f"  bus: {b['tx']} frames sent, {b['rx']} received, {b['ignored_unknown'] + b['ignored_malformed']} "
                 f"ignored, {b['error_frames']} error frames, {b['tx_failed']} failed sends, load {load} of "
                 f"{b['bitrate'] / 1000:g} kbit/s, odometry error {_f(s['odometry_error'], ' m')}"
                 + (f", {s['drive_side_dropped']} frames dropped by the drive side" if s.get("drive_side_dropped") else ""))
    lines += _wheel_response(s.get("wheel_response"))
    if s.get("halt_reason") and s["outcome"] == "halted":
        lines.append(f"  HALTED: {s['halt_reason']}")
    return lines


def _wheel_response(w) -> list[str]:
    """The wheel response the run identified on line (runtime.can), when it saw anything."""
    if not isinstance(w, dict) or all(w.get(f"{k}_state") in (None, "not seen") for k in
                                      ("max_wheel_accel", "motor_lag", "dead_time")):
        return []
    a, tau, d = w.get("max_wheel_accel"), w.get("motor_lag"), w.get("dead_time")
    parts = [f"accel {a:.3g} rad/s^2 ({w['max_wheel_accel_state']})" if a is not None else
             f"accel >= {w.get('max_wheel_accel_min') or 0:.3g} rad/s^2",
             f"lag {tau * 1e3:.0f} ms ({w['motor_lag_state']})" if tau is not None else "lag ?",
             f"dead time {d * 1e3:.0f} ms" if d is not None else "dead time ?"]
    return [f"  wheel response (identified on line, {w.get('episodes', 0)} steps): " + ", ".join(parts)]


def _mavlink(s: dict) -> list[str]:
    lk = s["link"]
    lines = _head(s, "MAVLink")
    lines.append(f"  link {s['url']}: in {lk['msgs_in']} ({lk['msgs_in_per_s']}/s), out {lk['msgs_out']} "
                 f"({lk['msgs_out_per_s']}/s), bad {lk['bad_data']}, rejected unsigned {lk['rejected_unsigned']}; "
                 f"autopilot {s['autopilot_mode']}, halts {s['halts']}")
    sil = s.get("sil") or {}
    if "outcome" in sil:
        lines.append(f"  sil ground truth: {sil['outcome']} at t={sil['time']} s, "
                     f"setpoints accepted {sil['autopilot']['setpoints_accepted']}")
    return lines + _law_lines(s.get("law_model"))


def _law_lines(law) -> list[str]:
    """What the vehicle fit changed at connect and why (the game played is not the robot file's), or nothing."""
    if not isinstance(law, dict) or not law.get("rebuilt"):
        return []
    return ([f"  game played: the vehicle's, not the robot file's: Vp {law['vp']:.4g} m/s (file {law['file_vp']:.4g}), "
             f"b {law['b']:.4g} m (file {law['file_b']:.4g}); the law rebuilt at connect"]
            + [f"    because {why}" for why in law.get("why") or []])


def _ros2(s: dict) -> list[str]:
    i, o = s["inputs"], s["outputs"]
    lines = _head(s, f"ROS 2 (DDS domain {s['domain_id']})")
    lines.append(f"  in: target {s['target']} {i['targets_in']} ({i['target_accepted']} accepted, {i['target_jumps']} "
                 f"jumps, {i['wrong_frame']} in another frame), odometry {s['odometry']} {i['odometry_in']} "
                 f"({i['odometry_wrong_frame']} in another frame); "
                 f"out: {s['cmd_vel']} {o['twists_out']} Twists ({o['zero_twists_out']} zero, {o['stale_ticks']} "
                 f"ticks stopped for stale input), {o['statuses_out']} statuses on {s['status_topic']}")
    if "rejected" in i:
        lines.append(f"  refused: target {_reasons(i['rejected'])}; odometry {_reasons(i['odometry_rejected'])}")
    sil = s.get("sil") or {}
    if "twists_in" in sil:
        lines.append(f"  sil robot: {sil['twists_in']} Twists in ({sil['zero_twists_in']} zero, last "
                     f"{sil['last_twist']}), final distance {sil['final_distance']} m")
    return lines


_TEXT = {"can": _can, "mavlink": _mavlink, "plant": lambda s: _head(s, "the in-process plant"),
         "ros2": _ros2}


def text(s: dict) -> str:
    """The human summary of run summary ``s``."""
    if "error" in s:
        return f"{s.get('transport', 'run')}: {s['error']}"
    return "\n".join(_TEXT[s["transport"]](s) + _extra(s))


def _extra(s: dict) -> list[str]:
    """The lines of a udp target and of continuous operation, on any transport that has them."""
    lines = []
    t = s.get("target")
    if isinstance(t, dict):
        lines.append(_target_line(t))
    lines += _refused_lines(s)
    rec = s.get("record")
    if rec:
        lines.append(f"  record {rec['path']}: {rec['ticks']} ticks, {rec['dropped']} dropped"
                     + (f", ERROR {rec['error']}" if rec.get("error") else ""))
    c = s.get("continuous")
    if c:
        times = ", ".join(f"{x:g}" for x in c["capture_times"][:10]) + (" ..." if len(c["capture_times"]) > 10 else "")
        lines.append(f"  continuous ({c['on_capture']}): {c['captures']} captures" + (f" at {times} s" if times else "")
                     + f", resumed {c['resumed']} times, held {c['held_ticks']} ticks")
    return lines


def _target_line(t: dict) -> str:
    """The target source's line: what came, what was taken, and every refusal by reason."""
    came = (f"{t['received']} datagrams" if "received" in t else f"{t['msgs_in']} messages" if "msgs_in" in t
            else f"{t.get('put', 0)} puts")
    return f"  target: {came}, {t.get('accepted', 0)} accepted; refused: {_reasons(t.get('rejected'))}"


def _refused_lines(s: dict) -> list[str]:
    """``  can bus refused: 3 ignored_unknown, 1 error_frames`` for the bus and the link, when they refused any
    (the counters of :mod:`ddr_pursuit.runtime.record_inputs`, the record's ``/ddr/inputs`` words)."""
    from .record_inputs import CAN_REFUSED, LINK_REFUSED
    lines = []
    for name, key, names in (("can bus", "bus", CAN_REFUSED), ("mavlink link", "link", LINK_REFUSED)):
        c = s.get(key)
        rej = {k: c[k] for k in names if c.get(k)} if isinstance(c, dict) else {}
        if rej:
            lines.append(f"  {name} refused: {_reasons(dict(sorted(rej.items(), key=lambda kv: (-kv[1], kv[0]))))}")
    return lines


def _reasons(rej) -> str:
    """``456 not_json, 114 stale`` of a reason -> count dict, or ``none``."""
    return ", ".join(f"{v} {k}" for k, v in rej.items()) if rej else "none"


def print_summary(s: dict, as_json: bool, plot: str | None = None) -> None:
    """Print ``s`` (JSON: one line, never NaN/Infinity) and flush, before anything optional is written.

    ``plot`` is the path the plot is about to be written to (reported as ``plot``).
    """
    if plot:
        s["plot"] = plot
    if as_json:
        sys.stdout.write(json.dumps(s, allow_nan=False, default=str) + "\n")
    else:
        print(text(s) + (f"\n  plot: {plot}" if plot else ""))
    sys.stdout.flush()


def write_plot(result, path: str) -> int:
    """Write the trajectory plot atomically; 0, or 1 with one line on stderr when it cannot be written.

    Without matplotlib: one warning line (:data:`PLOT_HINT`) and 0: a skipped optional plot is no failure."""
    if skipped("run"):
        return 0
    from ddr_pursuit.runtime.plots import result as plots
    try:
        plots.plot_result(result, path)
    except OSError as e:
        sys.stderr.write(f"ddr-pursuit run: plot {path!r} not written: {e.strerror or e}\n")
        return 1
    return 0
