"""``ddr-pursuit check capture|track|best-response|self-play``: the analytic solutions against independent numerics / simulation.

Example (the study in docs/theory-check.md)::

    ddr-pursuit check capture --vp 1 --ve 0.5 --b 1 --l 1 --h 0.1 --refine 3 \\
        --plot docs/img/theory-capture-ve05.png

Exit status 0 when the analytic value agrees with the converged numerical
value within the numerical error on at least ``--agree`` of the points (where
both are finite) and the capture/escape decision agrees on as many, else 1
(always 1 with ``--refine 1``: one grid gives no error estimate).
``check track`` exits 1 if any simulated winner differs from the predicted one.
``check best-response`` (tools/best_response.py, docs/theory-check.md section 8) exits 1 if
either player's best-response search beats the library's value by more than ``--tol``.
``check self-play`` (tools/loop_self_play.py, docs/theory-check.md section 12) exits 1 if any game
through the loop ends further than ``--tol`` from the value.
"""
from __future__ import annotations

import json
import math

from ddr_pursuit.runtime.cli import LENGTH, SPEED, bounded, finite_float, png_path
from ddr_pursuit.runtime.progress import bar

HELP = "compare the analytic capture solution with an independent numerical one"


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="game", required=True, metavar="{capture,track,best-response,self-play}")
    _add_best_response(sub, parser)
    _add_self_play(sub, parser)
    t = sub.add_parser("track", help="chapter 3: predicted vs simulated winner over a (gamma, delta, rho) sweep")
    t.error = parser.error
    t.add_argument("--gamma", type=finite_float, nargs="+", default=[0.5, 1.0], help="b/L values [-]")
    t.add_argument("--delta", type=finite_float, nargs="+", default=[5, 20, 35, 50, 65, 80, 88],
                   help="theta - phi values [deg]")
    t.add_argument("--factors", type=finite_float, nargs="+", default=[0.6, 0.85, 0.97, 0.99, 1.01, 1.03, 1.15, 1.4],
                   help="evader speed as a multiple of the critical ratio rho_c(delta) [-]")
    t.add_argument("--duration", type=bounded(0, 600, "s", lo_open=True), default=10.0, help="simulated time per run [s]")
    t.add_argument("--json", action="store_true", help="print one JSON object (with every run)")
    p = sub.add_parser("capture", help="chapter 6: numerical HJI value vs the analytic synthesis")
    p.error = parser.error  # one line + exit 2, as the top-level parser
    p.add_argument("--vp", type=SPEED, required=True, help="pursuer max speed [m/s]")
    p.add_argument("--ve", type=SPEED, required=True, help="evader max speed [m/s]")
    p.add_argument("--b", type=LENGTH, required=True, help="half track [m]")
    p.add_argument("--l", type=LENGTH, required=True, help="capture distance [m]")
    p.add_argument("--h", type=LENGTH, default=None, help="coarsest grid spacing [m] (default l/10)")
    p.add_argument("--refine", type=bounded(1, 5, integer=True), default=3, help="number of grids h, h/2, ... (default 3)")
    p.add_argument("--R", type=LENGTH, default=None, help="outer radius [m] (default 4 l)")
    p.add_argument("--far", choices=("upper", "lower"), default="upper",
                   help="outflow data beyond R: guaranteed pursuer time or distance bound")
    p.add_argument("--agree", type=finite_float, default=0.9,
                   help="share of points that must agree within the error for exit 0 (default 0.9)")
    p.add_argument("--plot", type=png_path, default=None,
                   help="write the difference map to this PNG (and the axis profiles to *-profiles.png)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


#: most cells of the finest HJI grid ``check capture`` solves (~100 MB of float64 arrays)
MAX_CELLS = 4e6


def _finite(obj):
    """NaN/inf -> None recursively, so that ``--json`` output is strict JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) or hasattr(obj, "item"):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _add_best_response(sub, parser) -> None:
    b = sub.add_parser("best-response", help="chapter 6: both players' best responses against the library's value "
                                             "(works at fast evaders, where HJI stalls)")
    b.error = parser.error
    b.add_argument("--vp", type=finite_float, default=1.0, help="pursuer max speed [m/s]")
    b.add_argument("--ve", type=finite_float, nargs="+", default=None,
                   help="evader max speeds [m/s] (default: the study's 0.5 0.7 0.9 0.95)")
    b.add_argument("--b", type=finite_float, nargs="+", default=None, help="half tracks [m] (default 0.25 0.5 1)")
    b.add_argument("--l", type=finite_float, default=1.0, help="capture distance [m]")
    b.add_argument("--budget", type=int, default=120, help="simulations per search (default 120)")
    b.add_argument("--tol", type=finite_float, default=0.01, help="allowed relative gain of a search (default 0.01)")
    b.add_argument("--json", action="store_true", help="print one JSON list of the rows")


def _add_self_play(sub, parser) -> None:
    from tools.loop_self_play import POLICIES, RATES

    s = sub.add_parser("self-play", help="chapter 6: the real controller through the loop (lockstep plant) against "
                                         "the library's optimal evader, capture time against the value")
    s.error = parser.error
    s.add_argument("--vp", type=finite_float, default=1.0, help="pursuer max speed [m/s]")
    s.add_argument("--ve", type=finite_float, nargs="+", default=None,
                   help="evader max speeds [m/s] (default: 0.45 and the study's 0.5 0.7 0.9 0.95)")
    s.add_argument("--b", type=finite_float, nargs="+", default=None, help="half tracks [m] (default 0.25 0.5 1)")
    s.add_argument("--l", type=finite_float, default=1.0, help="capture distance [m]")
    s.add_argument("--rates", type=finite_float, nargs="+", default=list(RATES), help="loop rates [Hz] (default 50 100 500)")
    s.add_argument("--policy", choices=POLICIES, default="default",
                   help="capture law (default: the runtime's choice for the speed ratio)")
    s.add_argument("--tol", type=finite_float, default=0.01, help="allowed |T/V - 1| (default 0.01)")
    s.add_argument("--json", action="store_true", help="print one JSON object (runs and worst per set)")


def _main_self_play(args) -> int:
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.controller.params import CaptureParams
    from ddr_pursuit.runtime.cli import UsageError
    from tools import loop_self_play as lsp

    if not 0.0 <= args.tol < 1.0:
        raise UsageError(f"--tol={args.tol}: must be in [0, 1)")
    for hz in args.rates:
        if not 1.0 <= hz <= 2000.0:
            raise UsageError(f"--rates {hz:g}: must be in [1, 2000] Hz")
    if args.ve is None and args.b is None and args.vp == 1.0 and args.l == 1.0:
        sets = list(lsp.SWEEP_SETS)
    else:
        ves = args.ve or sorted({s[1] for s in lsp.SWEEP_SETS})
        bs = args.b or sorted({s[2] for s in lsp.SWEEP_SETS})
        sets = [(args.vp, ve, b, args.l) for ve in ves for b in bs]
    try:
        # a barrier that splits the space leaves no capture state to play from (section 10 plays those)
        sets = [s for s in sets if not CaptureGame(CaptureParams(*s)).barrier_splits_space]
    except ValueError as e:  # ParameterError: impossible speeds or lengths
        raise UsageError(str(e)) from None
    rows = lsp.sweep(sets, tuple(args.rates), policy=args.policy,
                     progress=None if args.json else (lambda r: print(lsp.format_row(r), flush=True)))
    worst = lsp.worst_per_set(rows)
    bad = [r for r in rows if not abs(r["excess"]) <= args.tol]
    if args.json:
        w = [{**{k: v for k, v in item.items() if isinstance(k, str)},
              "worst": {f"{k:g}": {"excess": v[0], "start": v[1]} for k, v in item.items() if isinstance(k, float)}}
             for item in worst]
        print(json.dumps(_finite({"runs": rows, "worst": w}), allow_nan=False))
    else:
        print(lsp.format_worst(worst))
        print(f"{len(rows)} games, {len(bad)} further than {100 * args.tol:g} % from the value")
    return 0 if rows and not bad else 1


def main(args) -> int:
    if args.game == "self-play":
        return _main_self_play(args)
    if args.game == "track":
        return _main_track(args)
    if args.game == "best-response":
        return _main_best_response(args)
    return _main_capture(args)


def _main_best_response(args) -> int:
    from ddr_pursuit.runtime.cli import UsageError
    from tools import best_response as br

    if args.budget < 4:
        raise UsageError(f"--budget={args.budget}: must be >= 4")
    if not 0.0 <= args.tol < 1.0:
        raise UsageError(f"--tol={args.tol}: must be in [0, 1)")
    ves = args.ve or sorted({s[1] for s in br.STUDY_SETS})
    bs = args.b or sorted({s[2] for s in br.STUDY_SETS})
    sets = [(args.vp, ve, b, args.l) for ve in ves for b in bs]
    if not args.json:
        print(br.TABLE_HEAD)
    with bar(len(sets), "best-response sets", quiet=args.json) as b:
        def row_done(r):  # the bar counts finished parameter sets; the rows print whole above it
            b.echo(br.format_row(r))
            b.set(sets.index((r["vp"], r["ve"], r["b"], r["l"])))
        rows = br.study(sets, budget=args.budget, progress=None if args.json else row_done)
    # a pursuer that beats the library evader counts only if the evader's reply cannot restore V
    bad = [r for r in rows if r["T_E"] > r["V"] * (1 + args.tol)
           or (r["T_P"] < r["V"] * (1 - args.tol) and not r["T_PE"] >= r["V"] * (1 - args.tol))]
    if args.json:
        print(json.dumps(_finite(rows), allow_nan=False))
    else:
        print(f"{len(rows)} states, {len(bad)} beaten by more than {100 * args.tol:g} %")
    return 0 if rows and not bad else 1


def _main_track(args) -> int:
    from ddr_pursuit.runtime.cli import UsageError
    from tools.theory_check import track_confusion

    if not args.duration > 0.0:
        raise UsageError(f"--duration={args.duration}: must be > 0 [s]")
    for g in args.gamma:
        if not 0.0 < g <= 1.0:
            raise UsageError(f"--gamma={g}: must be in (0, 1] (L >= b)")
    for f in args.factors:
        if not f > 0.0:
            raise UsageError(f"--factors: {f} must be > 0")
    with bar(1, "track runs", quiet=args.json) as b:
        out = track_confusion(tuple(args.gamma), tuple(args.delta), tuple(args.factors), duration=args.duration,
                              progress=b)
    c = out["confusion"]
    wrong = c["pursuer->evader"] + c["evader->pursuer"]
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        print("chapter 3 winner, predicted (Theorem 3.8) -> simulated (SIL, both optimal):")
        for k, v in c.items():
            print(f"  {k:<18}{v:>5}")
        for r in out["runs"]:
            if r["predicted"] != r["simulated"]:
                print(f"  mismatch: gamma={r['gamma']:g} delta={r['delta_deg']:g} deg rho={r['rho']:.4f} "
                      f"(rho_c={r['rho_c']:.4f}) predicted {r['predicted']}, simulated {r['simulated']}")
    return 0 if wrong == 0 else 1


def _main_capture(args) -> int:
    from ddr_pursuit.controller.params import CaptureParams
    from ddr_pursuit.runtime.cli import UsageError
    from tools.hji.refine import refine_capture
    from tools.theory_check import (
        compare_capture,
        format_capture_report,
        plot_capture_difference,
        plot_capture_profiles,
    )

    params = CaptureParams(args.vp, args.ve, args.b, args.l)
    if not 1 <= args.refine <= 5:
        raise UsageError(f"--refine={args.refine}: must be 1..5")
    if not 0.0 <= args.agree <= 1.0:
        raise UsageError(f"--agree={args.agree}: must be in [0, 1]")
    h = params.l / 10.0 if args.h is None else args.h
    if not h > 0.0:
        raise UsageError(f"--h={h}: must be > 0")
    R = 4.0 * params.l if args.R is None else args.R
    cells = (2.0 * R / (h / 2 ** (args.refine - 1))) ** 2
    if cells > MAX_CELLS:
        raise UsageError(f"--R {R:g} / --h {h:g} / --refine {args.refine}: the finest grid has {cells:.3g} cells, "
                         f"at most {MAX_CELLS:g} (memory and time)")
    with bar(1, f"HJI grids h..h/{2 ** (args.refine - 1)}", quiet=args.json) as b:
        ref = refine_capture(params, h, args.refine, R=args.R, far=args.far, progress=b)
    cmp = compare_capture(params, ref)
    from ddr_pursuit.runtime.plots import skipped
    if args.plot and not skipped("check"):  # without matplotlib: one warning line, the comparison still stands
        plot_capture_difference(cmp, args.plot)
        stem = args.plot[:-4] if args.plot.lower().endswith(".png") else args.plot
        plot_capture_profiles(cmp, stem + "-profiles.png")
    stats = cmp.region_stats()
    share = stats["all"]["share_beyond_error"]
    decided = cmp.decision_agreement()
    # one grid (--refine 1) has no error estimate: every point's error is then inf, so
    # "within the error" holds vacuously -- no agreement can be claimed from it
    estimated = math.isfinite(ref.error_estimate_median)
    ok = estimated and math.isfinite(share) and (1.0 - share) >= args.agree and decided >= args.agree
    if args.json:
        out = {
            "params": params.key(),
            "h": [s.grid.h for s in ref.levels],
            "diffs_max": ref.diffs_max, "diffs_median": ref.diffs_median, "order": ref.order,
            "error_estimate": ref.error_estimate, "error_estimate_median": ref.error_estimate_median,
            "regions": stats, "surfaces": cmp.surface_stats(),
            "decision": cmp.decision_confusion(), "decision_agreement": decided, "agree": ok,
        }
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        print(format_capture_report(cmp))
        print("agreement:", "yes" if ok else "no", f"({100 * (1 - share):.1f}% of the finite values within the error, "
              f"{100 * decided:.1f}% same decision)"
              + ("" if estimated else "; no error estimate from one grid: use --refine >= 2"))
    return 0 if ok else 1
