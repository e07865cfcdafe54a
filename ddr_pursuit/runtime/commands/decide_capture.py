"""``ddr-pursuit decide capture`` (chapter 6); called by ``ddr_pursuit.runtime.commands.decide``.

One state ``(x, y)`` of the reduced space [m] -> region, surface, time to capture [s],
winner and the DDR's bang-bang control. Bad input (``ve >= vp``, ``l < b``, NaN, a state
on/inside the capture circle) raises a ValueError subclass -> one line, exit 2.
"""
from __future__ import annotations

import json

from ddr_pursuit.runtime.cli import COORD, LENGTH, SEED, SPEED, json_safe

__all__ = ["add_arguments", "main"]


def add_arguments(parser) -> None:
    """Options: ``--vp --ve --b --l --x --y`` (SI units), ``--seed``, ``--json``."""
    parser.add_argument("--vp", type=SPEED, required=True, help="pursuer max speed [m/s]")
    parser.add_argument("--ve", type=SPEED, required=True, help="evader max speed [m/s], < vp")
    parser.add_argument("--b", type=LENGTH, required=True, help="half track of the robot [m]")
    parser.add_argument("--l", type=LENGTH, required=True, help="capture distance [m], >= b")
    parser.add_argument("--x", type=COORD, required=True, help="evader to the pursuer's right [m] (reduced space)")
    parser.add_argument("--y", type=COORD, required=True, help="evader along the pursuer's heading [m]")
    parser.add_argument("--seed", type=SEED, default=0, help="seed of the coin flip on the dispersal surface")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def main(args) -> int:
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.controller.errors import StateError
    from ddr_pursuit.controller.params import CaptureParams

    g = CaptureGame(CaptureParams(args.vp, args.ve, args.b, args.l), seed=args.seed)
    p = g.params
    if args.x * args.x + args.y * args.y <= p.l * p.l:
        raise StateError(f"state ({args.x:g}, {args.y:g}) is on/inside the capture circle l={p.l:g} m: already captured")
    d = g.classify(args.x, args.y)
    out = {
        "region": d.region,
        "quadrant": d.quadrant,
        "surface": d.surface,
        "time_to_capture": d.time_to_capture,
        "pursuer_wins": d.pursuer_wins,
        "barrier_splits_space": g.barrier_splits_space,
        "control": d.control_name,
        "evader_heading_rad": g.evader_heading(args.x, args.y),
        "y_c": p.y_c,
        "s_c_rad": p.s_c,
        "S_rad": p.S,
    }
    if args.json:
        print(json.dumps(json_safe(out), allow_nan=False))
        return 0
    t = "escapes (no capture)" if d.time_to_capture is None else f"captured in {d.time_to_capture:.4f} s"
    where = f"region {d.region}, quadrant {d.quadrant}" + (f", on the {d.surface}" if d.surface else "")
    split = "the barrier splits the space" if g.barrier_splits_space else "capture is possible everywhere"
    print(f"{'pursuer wins' if d.pursuer_wins else 'evader wins'}: evader {t}")
    print(f"{where}; DDR control: {d.control_name}; evader heading {out['evader_heading_rad']:.4f} rad")
    print(f"{split} (Ve/Vp = {p.rho_v:.4f}, y_c = {p.y_c:.4g} m, s_c = {p.s_c:.4f} rad, S = {p.S:.4f} rad)")
    return 0
