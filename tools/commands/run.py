"""``ddr-pursuit run``: the controller loop against motor drives over CAN or an autopilot over MAVLink.

Examples::

    ddr-pursuit run --sil                                   # virtual CAN, emulated ODrives, capture-default
    ddr-pursuit run --sil --can socketcan:vcan0 --drive cia402 --json
    ddr-pursuit run --can socketcan:can0 --drive odrive --nodes 0,1 --bitrate 500000
    ddr-pursuit run --sil --mavlink udpin:127.0.0.1:14550

With ``--sil`` the drive side is emulated on the same bus (``sim.drives``) and
drives the simulated robot; without it, real drives must answer on ``--can``.
The evader is always the scenario's simulated one. Exit status 0 when the run
ended normally, 1 when it halted (drive fault, bus errors) or a drive could not
be set up, 2 for bad input.
"""
from __future__ import annotations

import json
import sys

from tools.cli import UsageError, finite_float

HELP = "run the controller loop against drives over CAN or an autopilot over MAVLink"
DEFAULT_SIL_BUS = "virtual:ddr-sil"
DEFAULT_PLOT = "out/run-sil.png"


def add_arguments(parser) -> None:
    t = parser.add_mutually_exclusive_group()
    t.add_argument("--can", metavar="IFACE:CHANNEL",
                   help="CAN bus: socketcan:vcan0, socketcan:can0, virtual:NAME or any python-can iface:channel")
    t.add_argument("--mavlink", metavar="URL", help="MAVLink connection, e.g. udpin:127.0.0.1:14550")
    parser.add_argument("--sil", action="store_true",
                        help=f"also start the simulated side (drives + robot; default bus {DEFAULT_SIL_BUS})")
    parser.add_argument("--scenario", default="capture-default", help="scenario name (default capture-default)")
    parser.add_argument("--seconds", type=finite_float, default=None, help="run length [s] (default: the scenario's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout when the run ends")
    parser.add_argument("--plot", metavar="PNG", default=None,
                        help=f"write the trajectory plot (CAN --sil default: {DEFAULT_PLOT})")
    parser.add_argument("--no-plot", action="store_true", help="do not write a plot")
    g = parser.add_argument_group("CAN (with --can, or --sil without --mavlink)")
    g.add_argument("--drive", choices=("odrive", "cia402"), default="odrive", help="motor-driver profile")
    g.add_argument("--nodes", metavar="LEFT,RIGHT", default=None,
                   help="node ids of the left and right drive (default 0,1 for odrive, 1,2 for cia402)")
    g.add_argument("--rate", type=finite_float, default=100.0, help="control rate [Hz] (default 100)")
    g.add_argument("--bitrate", type=int, default=1_000_000, help="nominal bitrate for the bus-load figure [bit/s]")
    g.add_argument("--arm-timeout", type=finite_float, default=3.0, help="drives must arm within this [s]")
    g.add_argument("--sim-time", action="store_true",
                   help="SIL on simulated time (lockstep with the emulated drives) instead of the wall clock")
    g.add_argument("--drop", type=finite_float, default=0.0,
                   help="SIL: fraction of frames the drive side loses, seeded [-] (fault injection)")
    g.add_argument("--seed", type=int, default=0, help="seed of the evader, encoder noise and frame loss")
    g.add_argument("--evader", default=None, help="evader strategy (overrides the scenario's)")
    try:
        from bridge.mavlink.run import add_arguments_mavlink
    except ImportError as e:  # the CAN path must keep working if the MAVLink side cannot load
        parser.set_defaults(_mavlink_import_error=str(e))
        return
    add_arguments_mavlink(parser)


def _text(s: dict) -> str:
    def f(v, unit=""):
        return "-" if v is None else (f"{v:.3f}{unit}" if isinstance(v, float) else f"{v}{unit}")
    b = s["bus"]
    lines = [f"{s['scenario']} over CAN ({s['bus_spec']}, {s['drive']} nodes {s['nodes'][0]},{s['nodes'][1]}, "
             f"{s['clock']} clock): {s['outcome']}" + (f" (thesis: {s['expected']})" if s.get("expected") else ""),
             f"  time {f(s['time'], ' s')}, capture {f(s['capture_time'], ' s')}, predicted "
             f"{f(s['predicted_time_to_capture'], ' s')}, distance min {f(s['min_distance'], ' m')} final "
             f"{f(s['final_distance'], ' m')}, switches {s['switches']}, odometry error {f(s['odometry_error'], ' m')}",
             f"  bus: {b['tx']} frames sent, {b['rx']} received, {b['ignored_unknown'] + b['ignored_malformed']} "
             f"ignored, {b['error_frames']} error frames, {b['tx_failed']} failed sends, load "
             f"{100 * b.get('bus_load', 0.0):.2f} % of {b['bitrate'] / 1000:g} kbit/s"
             + (f", {s['drive_side_dropped']} frames dropped by the drive side" if s.get("drive_side_dropped") else "")]
    if s.get("halt_reason") and s["outcome"] == "halted":
        lines.append(f"  HALTED: {s['halt_reason']}")
    if s.get("plot"):
        lines.append(f"  plot: {s['plot']}")
    return "\n".join(lines)


def main(args) -> int:
    if args.mavlink:
        if getattr(args, "_mavlink_import_error", None):
            raise UsageError(f"--mavlink is not available: {args._mavlink_import_error}")
        from bridge.mavlink.run import run_mavlink
        return int(run_mavlink(args) or 0)
    if args.can is None and not args.sil:
        raise UsageError("give --can IFACE:CHANNEL (real drives), --sil (simulated drives) or --mavlink URL")
    from bridge.can.drive import DriveSetupError, drive_class, parse_nodes
    from bridge.run_can import CanRunOptions, run_can

    if args.drop and not args.sil:
        raise UsageError("--drop needs --sil (it drops frames on the simulated drive side)")
    if args.sim_time and not args.sil:
        raise UsageError("--sim-time needs --sil (real drives run on the wall clock)")
    if not 0.0 <= args.drop < 1.0:
        raise UsageError(f"--drop={args.drop!r}: must be in [0, 1)")
    cls = drive_class(args.drive)
    nodes = parse_nodes(args.nodes, 0 if args.drive == "odrive" else 1, 63 if args.drive == "odrive" else 127) \
        if args.nodes else cls.default_nodes
    opts = CanRunOptions(bus=args.can or DEFAULT_SIL_BUS, drive=args.drive, nodes=nodes, sil=args.sil,
                         scenario=args.scenario, seconds=args.seconds, rate_hz=args.rate,
                         clock="sim" if args.sim_time else "wall", drop_rate=args.drop, seed=args.seed,
                         bitrate=args.bitrate, arm_timeout_s=args.arm_timeout, evader=args.evader)
    try:
        summary, result = run_can(opts)
    except DriveSetupError as e:
        sys.stderr.write(f"ddr-pursuit run: drive setup failed: {e}\n")
        return 1
    plot = None if args.no_plot else (args.plot or (DEFAULT_PLOT if args.sil else None))
    if plot:
        from sim import plots
        summary["plot"] = plots.plot_result(result, plot)
    if args.json:
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        print(_text(summary))
    return 1 if summary["outcome"] == "halted" else 0
