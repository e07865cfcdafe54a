"""``ddr-pursuit profile``: run the fixed-rate loop against the SIL plant and report its timing.

Reports period jitter and wake-up lateness (median, p99, p99.9, max), compute time
per stage, deadline misses, allocations per tick and gc collections. ``--json``
prints one JSON object; ``--plot FILE.png`` writes histograms.

Extra statistics (e.g. the CAN bridge's ``bus_load``) join the JSON through
:func:`ddr_pursuit.sim.profiler.register_extra_stats`.

``--can IFACE:CHANNEL`` also sends each tick's wheel command over that bus to
emulated drives (``--drive odrive|cia402``, ``--nodes LEFT,RIGHT``) and reports
the bus load of the timed run against ``--bitrate``::

    ddr-pursuit profile --hz 1000 --seconds 5 --can virtual:prof --drive cia402 --json
"""
from __future__ import annotations

import json
import math
import sys

from ddr_pursuit.runtime.cli import UsageError, bounded, finite_float, png_path

HELP = "run the fixed-rate loop and report jitter, lateness, compute time, allocations"


def add_arguments(parser) -> None:
    from ddr_pursuit.bridge.can.drive import drive_names

    parser.add_argument("--hz", type=bounded(1, 100_000, "Hz"), default=1000.0, help="loop rate [Hz] (default 1000)")
    parser.add_argument("--seconds", type=bounded(0, 3600, "s", lo_open=True), default=5.0, help="run time [s] (default 5)")
    parser.add_argument("--mode", choices=("capture", "track", "band"), default="capture",
                        help="controller mode (default capture)")
    parser.add_argument("--spin-us", type=finite_float, default=200.0,
                        help="busy-wait margin before each deadline [us] (default 200)")
    parser.add_argument("--rt-priority", type=bounded(1, 99, integer=True), default=None, metavar="PRIO",
                        help="try SCHED_FIFO at this priority (1..99); reported if not permitted")
    parser.add_argument("--cpus", type=str, default=None, metavar="LIST",
                        help="try to pin to these CPUs, e.g. 1 or 0,1; reported if not permitted")
    parser.add_argument("--mlock", action="store_true", help="try mlockall(); reported if not permitted")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="FILE.png", type=png_path, default=None,
                        help="write lateness/jitter/compute histograms (a missing folder below the current one is created)")
    g = parser.add_argument_group("CAN (the wheel command also goes to emulated drives over a bus)")
    g.add_argument("--can", metavar="IFACE:CHANNEL", default=None,
                   help="bus: virtual:NAME, socketcan:vcan0 or any python-can iface:channel")
    g.add_argument("--drive", choices=drive_names(), default="odrive", help="motor-driver profile (default odrive)")
    g.add_argument("--nodes", metavar="LEFT,RIGHT", default=None,
                   help="node ids of the left and right drive (default: the profile's)")
    g.add_argument("--bitrate", type=bounded(10_000, 8_000_000, "bit/s", integer=True), default=1_000_000, help="nominal bitrate for the bus load [bit/s] (default 1000000)")


def _cpus(text):
    if text is None:
        return None
    try:
        return {int(t) for t in text.split(",") if t.strip()}
    except ValueError:
        raise UsageError(f"--cpus {text!r}: must be a comma-separated list of CPU indices") from None


def _can_options(args):
    """``--can``/``--drive``/``--nodes``/``--bitrate`` -> CanOptions, or None without ``--can``."""
    if args.can is None:
        if args.nodes is not None or args.drive != "odrive" or args.bitrate != 1_000_000:
            raise UsageError("--drive, --nodes and --bitrate need --can IFACE:CHANNEL")
        return None
    from ddr_pursuit.bridge.can.bus import parse_bus_spec
    from ddr_pursuit.bridge.can.drive import drive_class, parse_nodes
    from ddr_pursuit.runtime import CanOptions

    parse_bus_spec(args.can, args.bitrate)  # BusSpecError (a ValueError) before anything opens
    nodes = None
    if args.nodes is not None:
        nodes = parse_nodes(args.nodes, *drive_class(args.drive).node_range)
    return CanOptions(bus=args.can, drive=args.drive, nodes=nodes, bitrate=args.bitrate)


def main(args) -> int:
    from ddr_pursuit.controller.rt import RtSettings
    from ddr_pursuit.sim.profiler import collect_extra_stats, plot, profile

    if args.spin_us < 0.0:
        raise UsageError(f"--spin-us {args.spin_us!r}: must be >= 0")
    if args.plot is not None and not args.plot.lower().endswith(".png"):
        raise UsageError(f"--plot {args.plot!r}: must name a .png file")
    cpus = _cpus(args.cpus)
    rt = None
    if args.rt_priority is not None or cpus is not None or args.mlock:
        rt = RtSettings(fifo_priority=args.rt_priority, cpus=cpus, lock_memory=args.mlock)
    can = _can_options(args)
    try:
        report, perf = profile(args.hz, args.seconds, args.mode, args.spin_us, rt=rt, can=can,
                               progress=not args.json)  # bars only on a terminal (ddr_pursuit.runtime.progress)
    except RuntimeError as e:
        from ddr_pursuit.bridge.can.drive import DriveSetupError
        if not isinstance(e, DriveSetupError):
            raise
        sys.stderr.write(f"ddr-pursuit profile: drive setup failed: {e}\n")
        return 1
    report.update(collect_extra_stats())
    from ddr_pursuit.runtime.plots import available, skipped
    drawn = bool(args.plot) and available()
    if drawn:
        report["plot"] = args.plot  # the path about to be written
    if args.json:  # the report first: nothing optional may lose it
        print(json.dumps(_finite(report), sort_keys=True, allow_nan=False))
    else:
        print(_text(report))
    sys.stdout.flush()
    if drawn:
        period_ns = int(round(1e9 / args.hz))
        try:
            plot(perf, period_ns, args.plot, title=f"{args.mode} @ {args.hz:g} Hz, {report['ticks']} cycles")
        except OSError as e:
            sys.stderr.write(f"ddr-pursuit profile: plot {args.plot!r} not written: {e.strerror or e}\n")
            return 1
    elif args.plot:
        skipped("profile")  # one warning line; a skipped optional plot is no failure
    return 0


def _finite(obj):
    """JSON has no NaN: non-finite floats become null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _num(v, fmt: str) -> str:
    """``v`` formatted, or '-' where it was not measured (NaN or None)."""
    return "-" if v is None or v != v else format(v, fmt)


def _pairs(d) -> str:
    """A counter dict as ``name value, ...`` (a list or a string as it is)."""
    if isinstance(d, dict):
        return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in d.items())
    if isinstance(d, (list, tuple)):
        return ", ".join(str(v) for v in d)
    return str(d)


def _text(r: dict) -> str:
    lines = [
        f"mode {r['mode']}  rate {r['hz']:g} Hz  run {r['seconds']:g} s  cycles {r['ticks']}",
        f"deadline misses {r['deadline_misses']} ({100.0 * r['miss_ratio']:.3f} %), skipped periods {r['skipped_periods']}",
        "wake-up lateness [us]  p50 {:.1f}  p99 {:.1f}  p99.9 {:.1f}  max {:.1f}".format(
            r["lateness_p50_us"], r["lateness_p99_us"], r["lateness_p99_9_us"], r["lateness_max_us"]),
        "period jitter    [us]  p50 {:.1f}  p99 {:.1f}  p99.9 {:.1f}  max {:.1f}".format(
            r["jitter_p50_us"], r["jitter_p99_us"], r["jitter_p99_9_us"], r["jitter_max_us"]),
        "stage p50 [ns]   read {:.0f}  compute {:.0f}  write {:.0f}   compute p99 {:.0f}".format(
            r["read_p50_ns"], r["step_p50_ns"], r["write_p50_ns"], r["step_p99_ns"]),
        "allocated blocks per tick {}  gc collections {}".format(
            _num(r["alloc_blocks_per_tick"], ".4f"), r["gc_collections"]),
        "controller " + _pairs(r["controller"]) + "  (ticks include the warm-up)",
    ]
    if r.get("rt"):
        lines.append(f"real-time: applied {_pairs(r['rt']['applied']) or 'none'}  "
                     f"refused {_pairs(r['rt']['refused']) or 'none'}")
    if "bus_load" in r and "frames_sent" in r:
        lines.append("CAN {} ({} nodes {}): load {:.2f} % of {:g} kbit/s ({:.0f} bit/s), frames sent {} received {} "
                     "ignored {} error {}{}".format(
                         r["bus_spec"], r["bus_drive"], ",".join(str(n) for n in r["bus_nodes"]),
                         100.0 * r["bus_load"], r["bus_bitrate"] / 1e3, r["bus_bits_per_s"], r["frames_sent"],
                         r["frames_received"], r["frames_ignored"], r["error_frames"],
                         f"  HALTED: {r['bus_halt_reason']}" if r.get("bus_halt_reason") else ""))
    extra = {k: v for k, v in r.items() if k not in _CORE and k not in _BUS}
    for k, v in extra.items():  # registered extra stats, and the plot written
        lines.append(f"{k.replace('_', ' ')}: {_pairs(v)}")
    return "\n".join(lines)


_CORE = {"hz", "seconds", "mode", "ticks", "deadline_misses", "skipped_periods", "miss_ratio",
         "lateness_p50_us", "lateness_p99_us", "lateness_p99_9_us", "lateness_max_us", "jitter_p50_us",
         "jitter_p99_us", "jitter_p99_9_us", "jitter_max_us", "step_p50_ns", "step_p99_ns", "read_p50_ns",
         "write_p50_ns", "cycle_p99_ns", "cycle_max_ns", "alloc_blocks_per_tick", "alloc_blocks_growth",
         "gc_collections", "captures", "controller", "rt"}

#: keys of the bus report (``ddr_pursuit.sim.profiler._bus_report``), printed on the CAN line
_BUS = {"bus_spec", "bus_drive", "bus_nodes", "bus_load", "bus_bits_per_s", "bus_bitrate", "bus_bits", "bus_duration_s",
        "frames_sent", "frames_received", "frames_ignored", "frames_filtered", "error_frames", "bus_tx_failed",
        "bus_commands_sent", "bus_zero_commands", "bus_halt_reason"}
