"""``ddr-pursuit decide track`` (chapter 3) and ``decide band`` (chapter 4); called by ``decide``.

Angles on the command line are degrees, everything else SI. ``--json`` prints one JSON
object; bad input (``ve >= vp``, ``L < b``, NaN) raises a ParameterError -> exit 2.
"""
from __future__ import annotations

import json
import math

from ddr_pursuit.runtime.cli import LENGTH, SPEED, finite_float, json_safe

__all__ = ["add_track_arguments", "main_track", "add_band_arguments", "main_band"]


def _common(parser) -> None:
    parser.add_argument("--vp", type=SPEED, required=True, help="pursuer max speed [m/s]")
    parser.add_argument("--ve", type=SPEED, required=True, help="evader max speed [m/s], < vp")
    parser.add_argument("--b", type=LENGTH, required=True, help="half track of the robot [m]")
    parser.add_argument("--L", type=LENGTH, required=True, help="distance evader-pursuer [m], >= b")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def add_track_arguments(parser) -> None:
    """Options of ``decide track``: speeds, ``b``, ``L``, heading ``--theta`` and rod angle ``--phi`` [deg]."""
    _common(parser)
    parser.add_argument("--theta", type=finite_float, required=True, help="pursuer heading [deg]")
    parser.add_argument("--phi", type=finite_float, required=True,
                        help="rod angle, pursuer seen from the evader [deg]")


def _emit(args, out: dict, lines: list[str]) -> int:
    if args.json:
        print(json.dumps(json_safe(out), allow_nan=False))
    else:
        print("\n".join(lines))
    return 0


def main_track(args) -> int:
    """Who wins (Theorem 3.8), the critical ratio (Remark 3.11) and the optimal controls."""
    from ddr_pursuit.controller.params import TrackParams
    from ddr_pursuit.controller.track import TrackingGame, wrap_angle

    g = TrackingGame(TrackParams(args.vp, args.ve, args.b, args.L))
    th, ph = math.radians(args.theta), math.radians(args.phi)
    u1, u2 = g.evader_control(th, ph)
    vx, vy = u1 * math.cos(u2), u1 * math.sin(u2)
    u3, u4 = g.pursuer_control(th, ph, vx, vy)
    left, right = g.wheel_speeds(th, ph, vx, vy)
    out = {
        "M": g.M(th, ph),
        "pursuer_wins": g.pursuer_wins(th, ph),
        "critical_ratio": g.critical_ratio(th, ph),
        "speed_ratio": g.rho,
        "delta_deg": math.degrees(wrap_angle(th - ph)),
        "u1_star": u1,
        "u2_star_deg": math.degrees(u2),
        "u3": u3,
        "u4": u4,
        "wheel_left": left,
        "wheel_right": right,
        "min_pursuer_speed": _finite_or_none(g.min_pursuer_speed(th, ph)),
        "max_evader_speed": g.max_evader_speed(th, ph),
    }
    who = "pursuer keeps distance L" if out["pursuer_wins"] else "evader escapes"
    lines = [
        f"{who}: M = {out['M']:.6g} m/s (Ve/Vp = {g.rho:.4f}, critical ratio {out['critical_ratio']:.4f})",
        f"evader optimal: u1* = {u1:.4g} m/s, u2* = {out['u2_star_deg']:.3f} deg",
        f"pursuer: u3 = {u3:.4g} m/s, u4 = {u4:.4g} rad/s, rims (left, right) = ({left:.4g}, {right:.4g}) m/s",
    ]
    return _emit(args, out, lines)


def _finite_or_none(x: float):
    return x if math.isfinite(x) else None  # JSON has no inf


def add_band_arguments(parser) -> None:
    """Options of ``decide band``: speeds, ``b``, ``L``, ``--delta`` [deg], ``--eps`` [m]."""
    _common(parser)
    parser.add_argument("--delta", type=finite_float, required=True, help="theta - phi, wheels to rod [deg]")
    parser.add_argument("--eps", type=LENGTH, default=0.2,
                        help="tolerance of Theorem 4.3 [m] for T* (default 0.2)")


def main_band(args) -> int:
    """Sign of M(L, delta) (4.7), the curve delta*(L), L_o* (B.3, clamped) and T* (4.8)."""
    from ddr_pursuit.controller.band import BandGame
    from ddr_pursuit.controller.params import BandParams

    g = BandGame(BandParams(args.vp, args.ve, args.b, args.L, args.L))
    d = math.radians(args.delta)
    out = {
        "M": g.M(args.L, d),
        "pursuer_controls": g.pursuer_controls(args.L, d),
        "L_o_star": g.L_o_star(),
        "L_o_star_unclamped": g.L_o_star(clamped=False),
        "delta_star_deg": math.degrees(g.delta_star(args.L)),
        "T_star": g.T_star(args.eps),
        "eps": args.eps,
    }
    who = "DDR controls the distance" if out["pursuer_controls"] else "DDR does not control the distance"
    lines = [
        f"{who}: M(L, delta) = {out['M']:.6g} m/s",
        f"delta*(L) = {out['delta_star_deg']:.4f} deg, L_o* = {out['L_o_star']:.4g} m "
        f"(unclamped {out['L_o_star_unclamped']:.4g} m), T*(eps={args.eps:g}) = {out['T_star']:.4g} s",
    ]
    return _emit(args, out, lines)
