"""``ddr-pursuit sim``: play a named scenario or a free-form start in lockstep (SIL plant).

Examples::

    ddr-pursuit sim --list
    ddr-pursuit sim fig6.13 --json --plot out/fig6.13.png
    ddr-pursuit sim --game capture --vp 1 --ve 0.5 --b 1 --l 1 --x 2 --y 0 --evader capture-optimal --json
    ddr-pursuit sim --game track --vp 1 --ve 0.41 --b 1 --L 1 --theta 40 --phi 180 --json

Angles on the command line are in degrees; everything in the JSON is SI ([m], [s], [rad]).
The simulated robot (``--accel-max``, ``--tau``, ``--delay``, ``--noise``) is also what the game is told:
the capture law plans with it, and the track game's configure-time check refuses (exit 2, with the
reason) a start those wheels cannot hold within +-10 % of L, the tolerance such a run is then judged by.
"""
from __future__ import annotations

import json
import math
import sys

from ddr_pursuit.runtime.cli import COORD, LENGTH, SEED, SPEED, UsageError, bounded, json_safe, png_path
from ddr_pursuit.runtime.games import cli_options, spec
from ddr_pursuit.runtime.games import names as game_names
from ddr_pursuit.sim.pursuers import pursuer_names

HELP = "run a SIL scenario (controller + simulated robot + evader), lockstep"


def add_arguments(parser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario name (see --list)")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plot", metavar="PNG", type=png_path, help="write a figure (realistic + reduced/game space)")
    parser.add_argument("--dt", type=bounded(1e-4, 1.0, "s"), help="lockstep period [s] (default: the scenario's, 0.01)")
    parser.add_argument("--seed", type=SEED, default=0, help="seed of the random evader and encoder noise")
    parser.add_argument("--duration", type=bounded(0, 3600, "s", lo_open=True), help="simulated time limit [s]")
    parser.add_argument("--evader", help="evader strategy (overrides the scenario's)")
    parser.add_argument("--pursuer", choices=pursuer_names(), help="pursuer (default optimal)")
    parser.add_argument("--gain", type=bounded(0, 1000, "1/s", lo_open=True),
                        help="pure pursuit: heading gain [1/s] (default 2)")
    parser.add_argument("--reverse", action="store_true", help="pure pursuit: may drive backwards (aims the nearer end)")
    parser.add_argument("--policy", choices=("robust", "exact"), default="robust",
                        help="capture law of the optimal pursuer (default robust; exact: the thesis's bang-bang)")
    parser.add_argument("--direct", action="store_true",
                        help="call the game policy directly (default: through controller.loop for capture and band)")
    parser.add_argument("--no-baselines", action="store_true", help="capture: skip the baseline pursuers")
    parser.add_argument("--tau", type=bounded(0, 10, "s"), default=0.0, help="plant: motor lag time constant [s] (0: ideal)")
    parser.add_argument("--accel-max", dest="accel_max", type=bounded(0, 1e4, "rad/s^2"), default=0.0,
                        help="plant: wheel acceleration bound [rad/s^2] (0: unlimited)")
    parser.add_argument("--delay", type=bounded(0, 2, "s"), default=0.0,
                        help="sensing: the whole observation arrives this late [s] (0: none)")
    parser.add_argument("--noise", type=bounded(0, 10, "m"), default=0.0,
                        help="sensing: sigma of the evader position noise [m] (0: none)")
    parser.add_argument("--ve-true", dest="ve_true", type=bounded(0, 100, "m/s", lo_open=True),
                        help="the evader's real speed [m/s] when it differs from the Ve the pursuer assumes")
    g = parser.add_argument_group("free-form start (instead of SCENARIO)")
    g.add_argument("--game", choices=game_names())
    g.add_argument("--vp", type=SPEED, help="pursuer max speed [m/s]")
    g.add_argument("--ve", type=SPEED, help="evader max speed [m/s]")
    g.add_argument("--b", type=LENGTH, help="half track [m]")
    for o in cli_options():  # each game declares its own (ddr_pursuit.runtime.games)
        g.add_argument(o.flag, dest=o.dest, type=_KINDS[o.kind], default=o.default, help=o.help)


#: CliOption kinds -> argparse types (bounds in the messages)
_KINDS = {"length": LENGTH, "coord": COORD, "angle": bounded(-3600.0, 3600.0, "deg")}

def _scenario(args):
    from ddr_pursuit.sim import scenarios
    if args.scenario and args.game:
        raise UsageError("give either SCENARIO or --game ..., not both")
    if args.scenario:
        return scenarios.get(args.scenario)
    if not args.game:
        raise UsageError("give a SCENARIO (see --list) or --game capture|track|band with its parameters")
    missing = [n for n in ("vp", "ve", "b") if getattr(args, n) is None]
    if missing:
        raise UsageError(f"--game {args.game} needs --{', --'.join(missing)}")
    s = spec(args.game)
    fields = {o.dest: (math.radians(getattr(args, o.dest)) if o.kind == "angle" else getattr(args, o.dest))
              for o in s.cli}
    common = dict(vp=args.vp, ve=args.ve, b=args.b, evader=args.evader or "", pursuer="optimal",
                  duration=args.duration or 30.0, evader_options={})
    return s.custom(common, fields)


def _imperfections(args, sc) -> dict:
    """``runner.run`` keywords for ``--delay``, ``--noise``, ``--ve-true``, the pursuer's options and
    the capture law (which is told the robot's delay, lag, acceleration bound and noise)."""
    kw: dict = {}
    for name in ("delay", "noise"):
        if getattr(args, name) < 0:
            raise UsageError(f"--{name}={getattr(args, name)}: must be >= 0")
    if args.delay or args.noise:
        from ddr_pursuit.sim.sensing import Sensing
        kw["sensing"] = Sensing(args.delay, args.noise, args.dt or sc.dt, seed=args.seed)
    if args.ve_true is not None:
        if not 0 < args.ve_true < sc.params.vp_max:
            raise UsageError(f"--ve-true={args.ve_true}: must be > 0 and < vp = {sc.params.vp_max} [m/s]")
        kw["ve_true"] = args.ve_true
    if args.pursuer == "pure-pursuit":
        kw["pursuer_options"] = {"k_heading": 2.0 if args.gain is None else args.gain, "reverse": args.reverse}
    elif args.gain is not None or args.reverse:
        raise UsageError("--gain and --reverse are options of --pursuer pure-pursuit")
    elif sc.game == "capture" and args.pursuer in (None, "optimal"):
        co = {"policy": args.policy}
        if args.policy == "robust":
            co.update(delay=args.delay, noise=args.noise, accel_max=args.accel_max, tau=args.tau,
                      period=args.dt or sc.dt)
        kw["pursuer_options"] = {"capture_options": co}
    elif sc.game == "track" and args.pursuer in (None, "optimal"):
        kw["pursuer_options"] = _track_options(args, sc)
    return kw


def _track_options(args, sc) -> dict:
    """The track game's pursuer options: the simulated robot's delay [s], lag [s], acceleration bound
    [rad/s^2] and noise [m] as the declared ``robot`` (the configure-time real-wheel check refuses a start
    they lose, with the reason), and for a noisy target the estimator's steady-state (Kalata) gains at the
    lockstep period, as a robot file's run gets them (runtime.robotfile.load)."""
    robot = {"delay": args.delay, "tau": args.tau, "accel_max": args.accel_max, "noise": args.noise}
    opts: dict = {"robot": robot} if any(robot.values()) else {}
    if args.noise > 0.0:
        from ddr_pursuit.controller.capture.robust import kalata_gains
        a, b = kalata_gains(args.noise, args.dt or sc.dt)
        opts["estimator"] = {"estimator_alpha": a, "estimator_beta": b}
    return opts


def _track_tolerance(args, sc):
    """The scenario judged at the real-wheel tolerance (``controller.track_check.REAL_WHEEL_TOL`` of L, the one
    the configure-time check judges) once a real wheel or sensor is simulated: a start the check accepted
    is never called lost by the ideal figures' tighter ``track_tol``; the ideal game keeps its own."""
    if sc.game != "track" or not (args.delay or args.tau or args.accel_max or args.noise):
        return sc
    from ddr_pursuit.controller.track_check import REAL_WHEEL_TOL
    return sc.with_(track_tol=max(sc.track_tol, REAL_WHEEL_TOL))


def _text(s: dict) -> str:
    def f(v, unit=""):
        return "-" if v is None else (f"{v:.3f}{unit}" if isinstance(v, float) else f"{v}{unit}")
    lines = [f"{s['scenario']}: {s['outcome']}" + (f" (thesis: {s['expected']})" if s.get("expected") else ""),
             f"  pursuer {s['pursuer']} vs evader {s['evader']}: time {f(s['time'], ' s')}, "
             f"capture {f(s['capture_time'], ' s')}, predicted {f(s['predicted_time_to_capture'], ' s')}, "
             f"distance min {f(s['min_distance'], ' m')} final {f(s['final_distance'], ' m')}, switches {s['switches']}"]
    for name, b in (s.get("baselines") or {}).items():
        lines.append(f"  baseline {name}: {b['outcome']}, time {f(b['time'], ' s')}, min distance "
                     f"{f(b['min_distance'], ' m')}, switches {b['switches']}")
    return "\n".join(lines)


def main(args) -> int:
    from ddr_pursuit.sim import runner, scenarios
    if args.list:
        if args.json:
            print(json.dumps({n: {"title": s.title, "game": s.game, "ref": s.ref, "expected": s.expected}
                              for n, s in scenarios.SCENARIOS.items()}))
        else:
            w = max(map(len, scenarios.names()))
            for n, s in scenarios.SCENARIOS.items():
                print(f"{n:<{w}}  {s.game:<7}  {s.ref:<16}  {s.title}")
        return 0
    sc = _scenario(args)
    if args.dt is not None and not args.dt > 0:
        raise UsageError(f"--dt={args.dt}: must be > 0 [s]")
    if args.duration is not None:
        if not args.duration > 0:
            raise UsageError(f"--duration={args.duration}: must be > 0 [s]")
        sc = sc.with_(duration=args.duration)
    sc = _track_tolerance(args, sc)
    kw = dict(dt=args.dt, seed=args.seed, sil=False if args.direct else None)
    if args.tau or args.accel_max:
        from ddr_pursuit.sim.plant import PlantConfig
        p = sc.params
        kw["plant_config"] = PlantConfig.ideal(p.vp_max, p.b, p.r, tau=args.tau, accel_max=args.accel_max,
                                               seed=args.seed)
    kw.update(_imperfections(args, sc))
    if args.evader:
        kw["evader"] = args.evader
    if args.pursuer:
        kw["pursuer"] = args.pursuer
    games = runner.games_for(sc)
    from ddr_pursuit.runtime.games import prepare
    from ddr_pursuit.runtime.progress import bar
    with bar(1, "policy table", quiet=args.json) as pb:  # the table build, on a terminal's stderr only
        prepare(sc, pb)
    if spec(sc.game).baselines and not args.no_baselines:
        main_r, base = runner.run_with_baselines(sc, games=games, **kw)
    else:
        main_r, base = runner.run(sc, games=games, **kw), None
    summary = runner.summarize(main_r, base, games=games)
    from ddr_pursuit.runtime.plots import available
    plot_wanted, args.plot = args.plot, args.plot if available() else None  # never name an unwritten path
    if args.plot:
        summary["plot"] = args.plot  # the path written (png_path: no suffix is added)
    if args.json:  # the summary first: nothing optional may lose it
        json.dump(json_safe(summary), sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(_text(summary) + (f"\n  plot: {args.plot}" if args.plot else ""))
    sys.stdout.flush()
    if args.plot:
        from ddr_pursuit.runtime.plots import result as plots
        try:
            plots.plot_result(main_r, args.plot, baselines=base, games=games)
        except OSError as e:
            sys.stderr.write(f"ddr-pursuit sim: plot {args.plot!r} not written: {e.strerror or e}\n")
            return 1
    if plot_wanted and not args.plot:
        from ddr_pursuit.runtime.plots import skipped
        skipped("sim")  # one warning line; a skipped optional plot is no failure
    return 0
