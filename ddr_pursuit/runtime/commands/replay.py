"""``ddr-pursuit replay``: summarise and draw a run record (``run --record PATH.mcap``).

Examples::

    ddr-pursuit replay out/run.mcap                      # summary: duration, outcome, stops, regions, wheels,
                                                         # every input surface's refusals by reason
    ddr-pursuit replay out/run.mcap --plot out/run.png   # + paths, wheel speeds, region and reason over time
    ddr-pursuit replay out/run.mcap --json               # the summary as one JSON line

The record is read with the ``mcap`` package (every chunk's CRC checked); the
channels and fields are described in docs/records.md. A record that ends early
(the ``PATH.mcap.part`` a SIGKILL or a power cut left) is read up to its last
complete chunk and the summary says "recovered, incomplete" with what was kept.
Exit status: 0 read (a recovered record too; a plot skipped because matplotlib
is missing is one warning line, not a failure), 1 the plot could not be written,
2 bad input: a file that is not a record (not MCAP, nothing recoverable, not ours)
is one line.
"""
from __future__ import annotations

import json
import math
import sys

from ddr_pursuit.runtime.cli import UsageError, png_path

HELP = "summarise and draw a run record (MCAP) written by `ddr-pursuit run --record`"


def add_arguments(parser) -> None:
    parser.add_argument("record", metavar="PATH.mcap", help="the run record")
    parser.add_argument("--plot", metavar="PNG", type=png_path, default=None,
                        help="draw paths, wheel speeds over time, region and reasons over time (needs [plot])")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON line")


def _stops(ticks: list) -> dict:
    """Ticks whose sent command is zero, by the controller's reason [-], and their spans (t0, t1 [s], reason)."""
    by_reason: dict[str, int] = {}
    spans: list = []  # [t0, t1, reason, index of the span's last tick]
    for k, m in enumerate(ticks):
        s = m.get("sent", {})
        if (s.get("left") or 0.0) != 0.0 or (s.get("right") or 0.0) != 0.0:
            continue
        why = m["reason"] if m["reason"] != "ok" else "zero command"
        by_reason[why] = by_reason.get(why, 0) + 1
        if spans and spans[-1][2] == why and spans[-1][3] == k - 1:
            spans[-1][1], spans[-1][3] = m.get("t"), k
        else:
            spans.append([m.get("t"), m.get("t"), why, k])
    return {"ticks": sum(by_reason.values()), "by_reason": by_reason,
            "spans": [[_r(a), _r(b), why] for a, b, why, _ in spans[:50]], "span_count": len(spans)}


def _r(v):
    return None if v is None else round(v, 6)


def _shares(ticks: list, key: str) -> dict:
    """Share of the ticks [-] per value of ``key`` (region, reason, mode), largest first."""
    n = len(ticks) or 1
    counts: dict[str, int] = {}
    for m in ticks:
        counts[m[key]] = counts.get(m[key], 0) + 1
    return {k: round(v / n, 4) for k, v in sorted(counts.items(), key=lambda kv: -kv[1])}


def _max_abs(ticks: list, group: str, side: str) -> float | None:
    vals = [abs(v) for m in ticks if (v := m.get(group, {}).get(side)) is not None]
    return max(vals) if vals else None


def _outcome(events: list, end: dict, complete: bool = True, scenario: dict | None = None,
             d_final: float | None = None) -> str:
    """The run's own outcome word (:meth:`ddr_pursuit.runtime.games.GameSpec.verdict`) from the record: its
    capture events, its end and the scenario ``/ddr/config`` holds (``d_final`` [m] the last distance)."""
    if any(e["event"] == "capture" for e in events):
        return "captured"
    if not end and not complete:
        return "incomplete"
    why = str(end.get("end", ""))
    if why.startswith("signal"):
        return "interrupted"
    if why.startswith(("halted", "not ready", "exception")):
        return "halted"
    return _verdict(scenario if isinstance(scenario, dict) else {}, why, d_final) if why else "unknown"


def _verdict(sc: dict, why: str, d_final: float | None) -> str:
    """The game's word for a run that ended ``why`` without a capture event: as the run printed it."""
    game = sc.get("game", "capture")
    if game == "capture":  # decided without a capture is not possible; at the time limit: the thesis's verdict
        return "escaped" if sc.get("expected") == "escaped" else "timeout"
    if why == "decided":
        return "lost"
    if game == "band" and d_final is not None and sc.get("goal_L") is not None and sc.get("eps") is not None:
        return "tracked" if abs(d_final - sc["goal_L"]) <= sc["eps"] else "lost"
    return "tracked"


def _refusals(rec) -> dict:
    """Surface -> ``accepted``, ``refused``, ``rejected`` (by reason), ``detail`` [-], ``t`` [s] of the count and
    ``final`` (false: the last periodic count of a record that ended early) from ``/ddr/inputs``."""
    out = {}
    for name, m in rec.refusals().items():
        out[name] = {"accepted": m.get("accepted"), "refused": m.get("refused", 0),
                     "rejected": m.get("rejected") or {}, "detail": m.get("detail") or {}, "t": _r(m.get("t")),
                     "final": bool(m.get("final"))}
    return out


def _game(rec) -> dict:
    """The game the run played (``/ddr/game``: the law's Vp [m/s], b [m], Ve [m/s], l [m] after the vehicle fit),
    else the robot file's as ``/ddr/config`` has it (a record from before ``/ddr/game``, a run that never armed);
    ``source`` says which, ``changed`` what the vehicle fit changed and why."""
    g = rec.game
    if g:
        fit = g.get("fit") or {}
        keep = ("mode", "vp_max", "ve_max", "b", "track_width", "r", "wheel_rate_max", "l", "L", "L_min", "L_max")
        return {"source": "played", **{k: g[k] for k in keep if k in g}, "rebuilt": bool(fit.get("rebuilt")),
                "changed": list(fit.get("why") or []), "robot": g.get("robot")}
    p = ((rec.config.get("options") or {}).get("scenario") or {}).get("params") or {}
    given = ("vp_max", "ve_max", "b", "r", "l", "L", "L_min", "L_max")
    return {"source": "robot file (no /ddr/game)", **{k: p[k] for k in given if isinstance(p.get(k), (int, float))},
            "rebuilt": False, "changed": [], "robot": None}


def summarize(rec) -> dict:
    """The summary of a :class:`ddr_pursuit.runtime.record_read.Record` (times [s], wheel speeds [rad/s], shares [-])."""
    ticks = rec.ticks
    end = rec.end()
    t0 = ticks[0].get("t", 0.0) if ticks else 0.0
    t1 = ticks[-1].get("t", 0.0) if ticks else 0.0
    d = [m["distance"] for m in ticks if m.get("distance") is not None]
    return {
        "record": rec.config.get("scenario"), "transport": rec.config.get("transport"),
        "rate_hz": rec.config.get("rate_hz"), "duration_s": round(t1 - t0, 6), "ticks": len(ticks),
        "record_state": "complete" if rec.recovered is None else "recovered, incomplete",
        "recovered": rec.recovered,
        "outcome": _outcome(rec.events, end, rec.recovered is None,
                            (rec.config.get("options") or {}).get("scenario"), d[-1] if d else None),
        "end": end.get("end"),
        "exit_status": end.get("exit_status"), "dropped": end.get("dropped", 0),
        "captures": [_r(e.get("t")) for e in rec.events if e["event"] == "capture"],
        "events": [[_r(e.get("t")), e["event"], e.get("detail", "")] for e in rec.events
                   if e["event"] not in ("start", "end")][:50],
        "stops": _stops(ticks),
        "region_shares": _shares(ticks, "region"), "reason_shares": _shares(ticks, "reason"),
        "mode_shares": _shares(ticks, "mode"),
        "max_wheel_rad_s": {"left": _max_abs(ticks, "sent", "left"), "right": _max_abs(ticks, "sent", "right")},
        "distance_m": {"min": min(d) if d else None, "final": d[-1] if d else None},
        "inputs": _refusals(rec),
        "game": _game(rec),
    }


def _pct(shares: dict) -> str:
    return ", ".join(f"{k} {100 * v:.1f} %" for k, v in shares.items()) or "-"


def text(s: dict) -> str:
    """The human summary of :func:`summarize`'s ``s``."""
    def f(v, u=""):
        return "-" if v is None else f"{v:.3f}{u}"
    st = s["stops"]
    why = ", ".join(f"{k} {v}" for k, v in st["by_reason"].items()) or "none"
    rate = "-" if s["rate_hz"] is None else f"{s['rate_hz']:g}"
    lines = [f"{s['record']} over {s['transport']}, {rate} Hz: {s['outcome']} [{s['end'] or '-'}]",
             f"  duration {f(s['duration_s'], ' s')}, {s['ticks']} ticks ({s['dropped']} dropped), captures "
             + (", ".join(f"{t:g}" for t in s["captures"][:10]) + " s" if s["captures"] else "-")
             + f", distance min {f(s['distance_m']['min'], ' m')} final {f(s['distance_m']['final'], ' m')}",
             f"  stopped ticks {st['ticks']} in {st['span_count']} spans ({why})",
             f"  regions: {_pct(s['region_shares'])}",
             f"  reasons: {_pct(s['reason_shares'])}",
             f"  max wheel speed sent: left {f(s['max_wheel_rad_s']['left'], ' rad/s')}, right "
             f"{f(s['max_wheel_rad_s']['right'], ' rad/s')}"]
    lines.append(_game_line(s.get("game") or {}))
    lines += [f"    changed at connect: {w}" for w in (s.get("game") or {}).get("changed", [])]
    for name, c in s.get("inputs", {}).items():
        why = ", ".join(f"{v} {k}" for k, v in c["rejected"].items()) or "none"
        took = "" if c["accepted"] is None else f"{c['accepted']} accepted, "
        when = "" if c["final"] else f" (the last count kept, at t={f(c['t'], ' s')}: the record ended early)"
        lines.append(f"  {name}: {took}{c['refused']} refused: {why}{when}")
    r = s.get("recovered")
    if r:
        lines.insert(1, f"  recovered, incomplete: {r['messages']} messages ({s['ticks']} ticks) from the first "
                        f"{r['bytes_used']} of {r['bytes_total']} bytes; the rest: {r['why']}")
    return "\n".join(lines)


def _game_line(g: dict) -> str:
    """``  game played: Vp 1.5 m/s, b 0.716 m, Ve 0.5 m/s, l 1 m (rebuilt for the vehicle)`` of :func:`_game`."""
    names = (("vp_max", "Vp", " m/s"), ("b", "b", " m"), ("ve_max", "Ve", " m/s"), ("l", "l", " m"),
             ("L", "L", " m"), ("L_min", "L_min", " m"), ("L_max", "L_max", " m"))
    parts = ", ".join(f"{n} {g[k]:.4g}{u}" for k, n, u in names if isinstance(g.get(k), (int, float))) or "-"
    what = "game played" if g.get("source") == "played" else "game (the robot file's; the record has no /ddr/game)"
    return f"  {what}: {parts}" + (" (the law rebuilt for the vehicle at connect)" if g.get("rebuilt") else "")


def _series(ticks: list, *path) -> list:
    out = []
    for m in ticks:
        v = m
        for p in path:
            v = None if v is None else v.get(p)
        out.append(math.nan if v is None else v)
    return out


def _categorical(ax, t: list, labels: list, title: str) -> None:
    names = list(dict.fromkeys(labels))
    ax.step(t, [names.index(v) for v in labels], where="post", lw=1.2)
    ax.set_yticks(range(len(names)), names)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("t [s]")


def plot_record(rec, path: str) -> None:
    """Paths (controller's view, truth where recorded), wheel speeds over time, region and reason over time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddr_pursuit.runtime.files import save_png
    ticks = rec.ticks
    t = _series(ticks, "t")
    fig, ax = plt.subplots(2, 2, figsize=(13, 8))
    a = ax[0][0]
    a.plot(_series(ticks, "pursuer", "x"), _series(ticks, "pursuer", "y"), label="pursuer", color="tab:blue")
    a.plot(_series(ticks, "evader", "x"), _series(ticks, "evader", "y"), label="evader", color="tab:red")
    for e in rec.events:
        if e["event"] == "capture":
            k = min(range(len(t)), key=lambda i: abs(t[i] - e.get("t", math.nan)), default=None)
            p = ticks[k].get("pursuer", {}) if k is not None else {}
            if "x" in p and "y" in p:
                a.plot(p["x"], p["y"], "k*", ms=10)
    a.set_aspect("equal", adjustable="datalim")
    a.set_title("paths [m] (* capture)", fontsize=9)
    a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)  # beside the data, never over it
    w = ax[0][1]
    w.plot(t, _series(ticks, "sent", "left"), label="left (sent)", color="tab:green")
    w.plot(t, _series(ticks, "sent", "right"), label="right (sent)", color="tab:purple")
    w.plot(t, _series(ticks, "command", "left"), ":", color="tab:green", lw=0.8, label="left (command)")
    w.plot(t, _series(ticks, "command", "right"), ":", color="tab:purple", lw=0.8, label="right (command)")
    g = _game(rec)
    top = g.get("wheel_rate_max") or (g["vp_max"] / g.get("r", 1.0) if g.get("vp_max") else None)
    if top:  # the top wheel speed of the game played (the vehicle's, where the fit changed it)
        for sign in (1.0, -1.0):
            w.axhline(sign * top, color="0.5", lw=0.8, ls="--", label="Vp / r (played)" if sign > 0 else None)
    w.set_title("wheel speeds [rad/s]", fontsize=9)
    w.set_xlabel("t [s]")
    w.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    _categorical(ax[1][0], t, [m["region"] for m in ticks], "region")
    _categorical(ax[1][1], t, [m["reason"] for m in ticks], "reason")
    fig.suptitle(f"record: {rec.config.get('scenario')} over {rec.config.get('transport')}\n"
                 f"{_game_line(g).strip()}", fontsize=10)
    fig.tight_layout()
    save_png(fig, path, dpi=100)


#: the one line a plot skipped for want of matplotlib gets (the summary is the command's job: exit 0)
PLOT_SKIPPED = "plot skipped: matplotlib is not installed (pip install 'ddr-pursuit[plot]')"


def _plot(rec, path: str) -> tuple[int, str | None]:
    """Draw ``rec`` to ``path``: (exit status, the one stderr line or None). A missing matplotlib skips
    the optional plot (0 and a warning); a plot that cannot be written is a failure (1)."""
    from ddr_pursuit.runtime.report import plotting_available
    if not plotting_available():
        return 0, PLOT_SKIPPED
    try:
        plot_record(rec, path)
    except OSError as e:
        return 1, f"plot {path!r} not written: {e.strerror or e}"
    return 0, None


def main(args) -> int:
    from ddr_pursuit.runtime.record_read import RecordError, being_written, read_record
    try:
        rec = read_record(args.record, recover=True)
    except RecordError as e:
        raise UsageError(f"{args.record}: {e}") from None
    s = summarize(rec)
    notes = []
    if rec.recovered is not None:
        live = being_written(args.record)
        s["recovered"]["being_written"] = live
        notes.append(f"{args.record}: recovered, incomplete: read up to its last complete chunk ("
                     + ("still being written by a running process" if live else "the run did not end cleanly")
                     + ")")
    status, line = (0, None) if not args.plot else _plot(rec, args.plot)
    written = bool(args.plot) and status == 0 and line is None
    s["plot"] = args.plot if written else None
    if args.plot and not written and line is not None:
        s["plot_skipped" if status == 0 else "plot_error"] = line
        notes.append(line)
    sys.stdout.write((json.dumps(s, allow_nan=False) if args.json else text(s)
                      + (f"\n  plot: {args.plot}" if written else "")) + "\n")
    sys.stdout.flush()
    for n in notes:
        sys.stderr.write(f"ddr-pursuit replay: {n}\n")
    return status
