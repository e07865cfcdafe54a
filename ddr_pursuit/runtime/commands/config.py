"""``ddr-pursuit config``: check a robot file, print a commented template, or print its reference.

Examples::

    ddr-pursuit config check examples/odrive-can.toml              # the derived robot and game
    ddr-pursuit config check robot.toml --plot out/partition.png    # and the partition picture
    ddr-pursuit config example --drive cia402 > robot.toml          # a template from the schema
    ddr-pursuit config doc                                          # the key reference of docs/robot-file.md

The report lists the keys the file left to their defaults (among the sections its
transport reads), says which of the robot's imperfection keys (sensing delay and noise,
wheel acceleration bound, motor lag) are undeclared -- left out, which is not a declared
0: the capture law measures them or assumes conservative values -- and warns about values outside what real robots have (a motor
speed in rpm where rad/s is meant, a wheel radius in cm): a warning names the
unit the key is in and what the value would be in the likely other unit.

Exit status: 0 the file is valid (whether or not the game is winnable, with or
without warnings; a partition picture skipped for want of matplotlib is a
warning on stderr), 1 the picture could not be written, 2 the file is invalid
(the key, value and rule on one line; a track game whose declared imperfections eat its
speed margin is refused so, with the reason).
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
    n = len(d["warnings"])
    lines = [f"{source}: valid" + (f", {n} warning{'s' if n > 1 else ''}" if n else ""),
             f"  robot: Vp = {d['vp_m_s']:.4g} m/s (max_motor_speed x wheel_radius / gear_ratio), wheel "
             f"{d['max_wheel_rate_rad_s']:.4g} rad/s at most, b = {d['half_track_b_m']:.4g} m, turn rate "
             f"{d['turn_rate_max_rad_s']:.4g} rad/s at most, gear {d['gear_ratio']:g}, directions "
             f"{d['directions'][0]:+d}/{d['directions'][1]:+d}",
             f"  game: {d['game']}, Ve = {d['ve_m_s']:.4g} m/s, Ve/Vp = {d['rho_v']:.4f}"
             + (f", l = {d['capture_radius_m']:.4g} m, y_c = {d['y_c_m']:.4g} m, S = {d['S_deg']:.2f} deg"
                if d["game"] == "capture" else ""),
             f"  winnable: {'yes' if d['winnable'] else 'NO'}: {d['why']}",
             f"  {d['transport']} output, target from {d['target']}"]
    if "plot" in d:
        lines.append(f"  partition picture: {d['plot']}")
    lines += [f"  warning: {w}" for w in d["warnings"]]
    return "\n".join(lines + _defaults_text(d["defaults"], d["sections_missing"], d["undeclared"]) + _undeclared_text(d["undeclared"]))


def _undeclared_text(undeclared: dict) -> list[str]:
    """The imperfection keys the file leaves out: undeclared (not a declared 0), and what the run does."""
    if not undeclared:
        return ["  undeclared: none (the file declares every imperfection key; a 0 is a declared ideal)"]
    lines = [f"  undeclared (left out, not a declared 0; write the key to declare it, 0 for ideal), "
             f"{len(undeclared)} key{'s' if len(undeclared) > 1 else ''}:"]
    return lines + [f"    {path}: {what}" for path, what in undeclared.items()]


def _defaults_text(defaults: dict, missing: list, undeclared: dict) -> list[str]:
    """The defaults the file left out, one wrapped paragraph per section (a missing section said so); an
    ``undeclared`` imperfection key is shown as such, not as the 0 it would be if declared."""
    from ddr_pursuit.runtime.robotfile.render import toml_value
    from ddr_pursuit.runtime.robotfile.schema import key
    if not defaults:
        return ["  defaults: none (the file gives every key its transport reads)"]
    lines = [f"  defaults (not in the file, {len(defaults)} keys):"]
    by_section: dict[str, list[str]] = {}
    for path, value in defaults.items():
        k = key(path)
        by_section.setdefault(k.section, []).append(
            f"{k.name} undeclared" if path in undeclared else
            f"{k.name} = {toml_value(value)}" + ("" if k.unit == "-" else f" {k.unit}"))
    for section, items in by_section.items():
        head = f"[{section}]" + (" (no such section in the file)" if section in missing else "")
        lines += _wrap(head, items)
    return lines


def _wrap(head: str, items: list[str], width: int = 110) -> list[str]:
    """``head item, item, ...`` on lines of at most ``width`` characters, broken between items only."""
    out, line = [], f"    {head}"
    for i, item in enumerate(items):
        piece = item + ("," if i < len(items) - 1 else "")
        if len(line) + 1 + len(piece) > width and line.strip() != head:
            out.append(line)
            line = "     "
        line += " " + piece
    return out + [line]


def _plot(rf, path: str) -> int:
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


def _report(rf) -> dict:
    """What ``config check`` prints: the derived robot and game, the warnings and the defaults filled in."""
    from ddr_pursuit.runtime.robotfile.plausible import defaults, warnings
    d = rf.derived()
    filled = defaults(rf)
    sections = {p.split(".")[0] for p in filled}
    d.update(warnings=warnings(rf), defaults=filled, sections_missing=sorted(sections - rf.sections),
             undeclared=rf.undeclared())
    return d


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
    d = _report(rf)
    status = 0
    from ddr_pursuit.runtime.plots import available, skipped
    if args.plot and available():
        status = _plot(rf, args.plot)
        if status == 0:
            d["plot"] = args.plot
    if args.json:
        print(json.dumps(json_safe(d), allow_nan=False))
    else:
        print(_text(d, args.file))
    if args.plot and not available():
        skipped("config")  # after the report: one warning line, the file is still valid (exit 0)
    return status
