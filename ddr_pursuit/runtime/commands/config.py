"""``ddr-pursuit config``: check a robot file, print a commented template, or print its reference.

Examples::

    ddr-pursuit config check examples/odrive-can.toml              # the derived robot and game
    ddr-pursuit config check robot.toml --plot out/partition.png    # and the partition picture
    ddr-pursuit config example --drive cia402 > robot.toml          # a template from the schema
    ddr-pursuit config doc                                          # the key reference of docs/robot-file.md

Exit status: 0 the file is valid (whether or not the game is winnable), 1 the
picture could not be written, 2 the file is invalid (the key, value and rule on
one line).
"""
from __future__ import annotations

import json
import sys

from ddr_pursuit.runtime.cli import json_safe, png_path

HELP = "check a robot file (the robot and game it describes) or print a template"


def add_arguments(parser) -> None:
    from ddr_pursuit.runtime.robotfile.render import DRIVES
    sub = parser.add_subparsers(dest="action", required=True, metavar="{check,example,doc}")
    c = sub.add_parser("check", help="validate FILE and print the robot and game it describes")
    c.add_argument("file", metavar="FILE", help="robot file (TOML)")
    c.add_argument("--plot", metavar="PNG", type=png_path, default=None,
                   help="also write the partition picture of the game (capture, band; needs the [plot] extra)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    e = sub.add_parser("example", help="print a commented robot file generated from the schema")
    e.add_argument("--drive", choices=tuple(DRIVES), default="odrive", help="the template's output (default odrive)")
    sub.add_parser("doc", help="print the key reference (the generated part of docs/robot-file.md)")


def _text(d: dict, source: str) -> str:
    lines = [f"{source}: valid",
             f"  robot: Vp = {d['vp_m_s']:.4g} m/s (max_motor_speed x wheel_radius / gear_ratio), wheel "
             f"{d['max_wheel_rate_rad_s']:.4g} rad/s at most, b = {d['half_track_b_m']:.4g} m, turn rate "
             f"{d['turn_rate_max_rad_s']:.4g} rad/s at most, gear {d['gear_ratio']:g}, directions "
             f"{d['directions'][0]:+d}/{d['directions'][1]:+d}",
             f"  game: {d['game']}, Ve = {d['ve_m_s']:.4g} m/s, Ve/Vp = {d['rho_v']:.4f}"
             + (f", l = {d['capture_radius_m']:.4g} m, y_c = {d['y_c_m']:.4g} m, S = {d['S_deg']:.2f} deg"
                if d["game"] == "capture" else ""),
             f"  winnable: {'yes' if d['winnable'] else 'NO'}: {d['why']}",
             f"  {d['transport']} output, target from {d['target']}"]
    return "\n".join(lines)


def _plot(rf, path: str) -> int:
    from ddr_pursuit.runtime.report import PLOT_HINT, plotting_available
    if not plotting_available():
        sys.stderr.write(f"ddr-pursuit config: {PLOT_HINT}\n")
        return 1
    mode, params = rf["game.mode"], rf.params()
    if mode == "capture":
        from ddr_pursuit.runtime.plots.partition_capture import plot_capture_partition
        plot_capture_partition(params, path)
    elif mode == "band":
        from ddr_pursuit.runtime.plots.partition_band import plot_band_partition
        plot_band_partition(params, path)
    else:
        sys.stderr.write("ddr-pursuit config: the track game has no partition picture (thesis chapter 3 has none)\n")
        return 1
    return 0


def main(args) -> int:
    from ddr_pursuit.runtime.robotfile import load
    from ddr_pursuit.runtime.robotfile.render import example, markdown
    if args.action == "example":
        sys.stdout.write(example(args.drive))
        return 0
    if args.action == "doc":
        sys.stdout.write(markdown())
        return 0
    try:
        rf = load(args.file)
    except OSError as e:
        sys.stderr.write(f"ddr-pursuit config: error: {args.file!r}: {e.strerror or e}\n")
        return 2
    d = rf.derived()
    status = 0
    if args.plot:
        status = _plot(rf, args.plot)
        if status == 0:
            d["plot"] = args.plot
    if args.json:
        print(json.dumps(json_safe(d), allow_nan=False))
    else:
        print(_text(d, args.file) + (f"\n  partition picture: {args.plot}" if "plot" in d else ""))
    return status
